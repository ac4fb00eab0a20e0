"""The descent: the conditions the robot lands in (:class:`DescentConditions`, on the Kelvin-Voigt ground
of :class:`fllwr_gym.ground.GroundParams`) and the paper's two cases (:data:`PAPER_CASES`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fllwr_gym.fllwr.params.constants import LUNAR_GRAVITY, PAPER_PAYLOAD, PAPER_RELEASE_HEIGHT
from fllwr_gym.fllwr.params.faults import PERFECT, Faults
from fllwr_gym.ground import GroundParams
from fllwr_gym.provenance import param, validate

__all__ = ["PAPER_CASES", "DescentConditions"]


_PAPER_GROUND = GroundParams()
"""The ground of the paper's landings (000 Sec. 5), the default of :class:`DescentConditions`."""


@dataclass(frozen=True)
class DescentConditions:
    """The state the robot lands in: velocities at the first touchdown, payload, gravity, ground, terrain.

    Velocities are those of the body at the first foot's touchdown (000 Table 3). The ``release`` start
    mode of :func:`fllwr_gym.simulate_landing` instead drops the robot from rest at ``release_height``
    (000 Sec. 5's timeline); the paper's 2.25 m release and its −2.1 m/s touchdown speed disagree (free
    fall from 2.25 m reaches 2.20 m/s), so the two modes land the paper cases at slightly different speeds.
    ``faults`` (:class:`fllwr_gym.fllwr.params.faults.Faults`) degrades the robot: its IDUs, its sensors, its
    payload's placement; the default is the perfect robot.

    The ground's whole ranges land as their physics says (``ground_stiffness`` up to 1e7 N/m,
    ``ground_damping`` from 0 to 1e6 N·s/m): a ground damped under about 500 N·s/m brakes a foot too
    gently for the impact detector's 0.25 ms jump, and its free-fall and stopped-foot criteria see the
    touchdown instead (0.06-2.5 ms after the first contact on the paper's vertical case, K_g
    6000-24000 N/m, B_g 0-300 N·s/m, 2-32 kHz: :mod:`fllwr_gym.fllwr.controller.phases`, ``docs/terrain.md``);
    one damped past what the explicit step can follow has its damping integrated implicitly
    (:data:`~fllwr_gym.fllwr.params.GROUND_DAMPING_IMPLICIT_ABOVE`).
    """

    vertical_velocity: float = param(
        -2.1,
        unit="m/s",
        source="000 Table 3",
        doc="v_z at first touchdown (negative: down)",
        low=-6.0,
        high=-0.05,
    )
    horizontal_velocity: float = param(
        0.0, unit="m/s", source="000 Table 3 (v_x)", doc="v_x at touchdown (forward)", low=-2.0, high=2.0
    )
    lateral_velocity: float = param(
        0.0, unit="m/s", source="assumed (0 in 000)", doc="v_y at touchdown", low=-2.0, high=2.0
    )
    payload: float = param(
        PAPER_PAYLOAD, unit="kg", source="000 Sec. 5", doc="payload mass", low=0.0, high=300.0
    )
    gravity: float = param(
        LUNAR_GRAVITY, unit="m/s²", source="000 Sec. 5", doc="gravity magnitude", positive=True, high=30.0
    )
    ground_stiffness: float = param(
        _PAPER_GROUND.stiffness, unit="N/m", source="000 Sec. 5", doc="K_g", positive=True, high=1.0e7
    )
    ground_damping: float = param(
        _PAPER_GROUND.damping, unit="N·s/m", source="000 Sec. 5", doc="B_g", low=0.0, high=1.0e6
    )
    friction: float = param(
        _PAPER_GROUND.friction,
        unit="-",
        source="assumed (see GroundParams)",
        doc="Coulomb coefficient",
        positive=True,
        high=3.0,
    )
    slope: float = param(
        0.0,
        unit="rad",
        source="assumed (flat in 000)",
        doc="ground slope angle (tilts the contact normal)",
        low=0.0,
        high=0.35,
    )
    slope_direction: float = param(
        0.0,
        unit="rad",
        source="assumed",
        doc="direction the ground falls towards, from +x about +z",
        low=-math.pi,
        high=math.pi,
    )
    foot_offsets: tuple[float, float, float, float] = param(
        (0.0, 0.0, 0.0, 0.0),
        unit="m",
        source="assumed (uneven terrain, 000 Sec. 4.2)",
        doc="height of a step under each foot above the (sloped) ground (legs 1-4; 0 = no step)",
        low=0.0,
        high=0.3,
    )
    rock_density: float = param(
        0.0,
        unit="1/m²",
        source=(
            "assumed (000 lands on even ground; fllwr_gym.fllwr.model.terrain: a Poisson field of "
            "half-buried rocks)"
        ),
        doc="rocks per square metre around the touchdown point (0 = none)",
        low=0.0,
        high=10.0,
    )
    rock_size: float = param(
        0.1,
        unit="m",
        source="assumed (decimetre rocks; each rock's diameter is this × U(0.5, 1.5))",
        doc="mean rock diameter (half of it stands above the ground)",
        low=0.01,
        high=0.4,
    )
    terrain_seed: int = param(
        0,
        unit="-",
        source="assumed",
        doc="seed of the rock field (same seed, same rocks)",
        low=0,
        high=2**31 - 1,
    )
    roll: float = param(
        0.0, unit="rad", source="assumed (0 in 000)", doc="body roll at the start", low=-0.5, high=0.5
    )
    pitch: float = param(
        0.0, unit="rad", source="assumed (0 in 000)", doc="body pitch at the start", low=-0.5, high=0.5
    )
    release_height: float = param(
        PAPER_RELEASE_HEIGHT,
        unit="m",
        source="000 Sec. 5",
        doc="body height of the release start mode",
        low=0.5,
        high=20.0,
    )
    faults: Faults = param(  # noqa: RUF009 (a frozen dataclass: immutable)
        PERFECT,
        unit="-",
        source="assumed (fllwr_gym.fllwr.params.faults: each field's own unit and source)",
        doc="faults of the IDUs, imperfect sensors, the payload's placement (default: none)",
    )

    def __post_init__(self) -> None:
        if not (isinstance(self.foot_offsets, tuple) and len(self.foot_offsets) == 4):
            raise ValueError(
                f"DescentConditions.foot_offsets must be a tuple of 4 heights, got {self.foot_offsets!r}"
            )
        if isinstance(self.terrain_seed, bool) or not isinstance(self.terrain_seed, int | np.integer):
            raise ValueError(f"DescentConditions.terrain_seed must be an int, got {self.terrain_seed!r}")
        validate(self)

    @property
    def ground(self) -> GroundParams:
        return GroundParams(
            stiffness=self.ground_stiffness, damping=self.ground_damping, friction=self.friction
        )


PAPER_CASES: dict[str, DescentConditions] = {
    "vertical": DescentConditions(),
    "parabolic": DescentConditions(horizontal_velocity=0.4),
}
"""The two simulated landings of 000 Sec. 5 / Table 3 (180 kg, v_z = −2.1 m/s, v_x = 0 or 0.4 m/s)."""
