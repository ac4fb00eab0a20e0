"""The landing controller's compliance set: :class:`ComplianceParams` and the calibrated
:data:`BASELINE_PARAMS`."""

from __future__ import annotations

from dataclasses import dataclass

from fllwr_gym.provenance import param, validate

__all__ = [
    "BASELINE_PARAMS",
    "RESIDUAL_DAMPING_SPAN",
    "RESIDUAL_STIFFNESS_SPAN",
    "RESIDUAL_TORQUE_SPAN",
    "SHORTEST_COMPRESSION",
    "ComplianceParams",
]

_UNPUBLISHED = "assumed (000 prints no value; BASELINE_PARAMS holds the values calibrated against 000 Sec. 5)"
"""Source of a default the paper does not print: a starting point, not the calibrated baseline."""


SHORTEST_COMPRESSION = 0.02
"""Shortest compression the controller plans [s] (assumed: 80 ticks of the 4 kHz loop, the bound of
``ComplianceParams.compression_duration``; a touchdown too fast to stop within d in longer still plans
this)."""

RESIDUAL_STIFFNESS_SPAN = 2000.0
"""Largest change a residual makes to a leg's scheduled thigh/rocker stiffness, either way [N·m/rad]
(``FLLWRLandingControl-v0``'s action ±1; assumed: about the stiffest value of the baseline's schedule,
``BASELINE_PARAMS.k2`` = 1974 N·m/rad, so that a residual can remove it or double it, and give a leg in
transition 1's zero-force state up to that stiffness)."""
RESIDUAL_DAMPING_SPAN = 75.0
"""Largest change a residual makes to a leg's scheduled thigh/rocker damping, either way [N·m·s/rad]
(assumed: about the most damped value of the baseline's schedule, ``BASELINE_PARAMS.b3`` = 73.3
N·m·s/rad, as :data:`RESIDUAL_STIFFNESS_SPAN`)."""
RESIDUAL_TORQUE_SPAN = 50.0
"""Largest torque a residual adds to an IDU's commanded torque, either way [N·m] (``FLLWRLandingControl-v0``
with ``action="torque_residual"``, action ±1; assumed: a quarter of the IDU's 200 N·m limit (000 Sec. 2.3),
so that a residual corrects the controller's command without commanding a landing of its own, and cannot
by itself drive an IDU into its limit)."""


@dataclass(frozen=True)
class ComplianceParams:
    """The landing controller's tunable compliance set and its other constants (000 Sec. 4.2-4.5).

    Stiffness in N·m/rad and damping in N·m·s/rad are joint-impedance gains of Eq. 18. The paper names
    the symbols but prints none of their values; every default here is an assumed starting point. Ranges
    (``low``/``high``) are the admissible values, also the bounds the environment's action maps onto.
    """

    k0: float = param(
        400.0,
        unit="N·m/rad",
        source=_UNPUBLISHED,
        doc="K0, thigh/shank stiffness before touchdown",
        low=0.0,
        high=5000.0,
    )
    b0: float = param(
        5.0,
        unit="N·m·s/rad",
        source=_UNPUBLISHED,
        doc="B0, thigh/shank damping before touchdown",
        low=0.0,
        high=200.0,
    )
    k2: float = param(
        800.0,
        unit="N·m/rad",
        source=_UNPUBLISHED,
        doc="K2, stiffness reached by transition 2 (side joints: always)",
        low=0.0,
        high=5000.0,
    )
    b2: float = param(
        25.0,
        unit="N·m·s/rad",
        source=_UNPUBLISHED,
        doc="B2, median damping reached by transition 2",
        low=0.0,
        high=200.0,
    )
    b3: float = param(
        60.0,
        unit="N·m·s/rad",
        source=_UNPUBLISHED,
        doc="B3, damping reached by transition 3 (side joints: always)",
        low=0.0,
        high=300.0,
    )
    transition1_duration: float = param(
        0.01,
        unit="s",
        source=_UNPUBLISHED,
        doc="grounded leg to the zero-tiptoe-force state",
        low=1e-3,
        high=0.2,
    )
    transition2_duration: float = param(
        0.05, unit="s", source=_UNPUBLISHED, doc="full support: to K2, B2", low=1e-3, high=0.5
    )
    transition3_start: float = param(
        0.10,
        unit="s",
        source=_UNPUBLISHED,
        doc="delay after full support before transition 3",
        low=0.0,
        high=1.0,
    )
    transition3_duration: float = param(0.10, unit="s", source=_UNPUBLISHED, doc="to B3", low=1e-3, high=0.5)
    compression: float = param(
        -0.35,
        unit="m",
        source=_UNPUBLISHED,
        doc="d = z_body1 − z_body0, the deepest active compression planned (Eq. 22; shallower for a slow "
        "touchdown)",
        low=-0.5,
        high=0.0,
    )
    compression_duration: float = param(
        0.40,
        unit="s",
        source=_UNPUBLISHED,
        doc="T of Eq. 21-22, the longest the compression lasts (shorter when d is reached sooner)",
        low=SHORTEST_COMPRESSION,
        high=2.0,
    )
    kp_height: float = param(100.0, unit="1/s²", source=_UNPUBLISHED, doc="k_p,z of Eq. 27", low=0.0)
    ki_height: float = param(10.0, unit="1/s³", source=_UNPUBLISHED, doc="k_i,z of Eq. 27", low=0.0)
    kd_height: float = param(20.0, unit="1/s", source=_UNPUBLISHED, doc="k_d,z of Eq. 27", low=0.0)
    kp_attitude: float = param(200.0, unit="1/s²", source=_UNPUBLISHED, doc="k_p,θ of Eq. 28", low=0.0)
    ki_attitude: float = param(10.0, unit="1/s³", source=_UNPUBLISHED, doc="k_i,θ of Eq. 28", low=0.0)
    kd_attitude: float = param(30.0, unit="1/s", source=_UNPUBLISHED, doc="k_d,θ of Eq. 28", low=0.0)
    virtual_stiffness: float = param(
        3000.0,
        unit="N·m/rad",
        source=_UNPUBLISHED,
        doc="K_virtual of Eq. 19 (virtual_force detector)",
        positive=True,
    )
    virtual_damping: float = param(
        30.0,
        unit="N·m·s/rad",
        source=_UNPUBLISHED,
        doc="B_virtual of Eq. 19 (virtual_force detector)",
        low=0.0,
    )
    touchdown_threshold: float = param(
        30.0,
        unit="N",
        source=_UNPUBLISHED,
        doc="|F_virtual,z| that marks a touchdown (Sec. 4.2; touchdown_detector='virtual_force' only)",
        positive=True,
    )
    touchdown_jump_ratio: float = param(
        0.05,
        unit="-",
        source="assumed (well under an impact's first-sample jump; evaluate.touchdown_grid --wide)",
        doc="change of a tiptoe's velocity relative to the body within TOUCHDOWN_JUMP_WINDOW (one joint "
        "sample at 4 kHz), per unit descent speed, that marks a touchdown (impact detector)",
        positive=True,
    )
    touchdown_jump_share: float = param(
        0.5,
        unit="-",
        source="assumed (an impact-jolted aerial foot jumps by under a third of the striking foot's jump)",
        doc="fraction of the largest simultaneous jump of the other tiptoes a jump must exceed (impact)",
        low=0.0,
    )
    touchdown_jump_floor: float = param(
        0.01,
        unit="m/s",
        source="assumed (a jump a 1 mm/s-resolved speed cannot fake)",
        doc="least change of a tiptoe's velocity relative to the body within TOUCHDOWN_JUMP_WINDOW for a "
        "touchdown (impact)",
        positive=True,
    )

    def __post_init__(self) -> None:
        validate(self)


BASELINE_PARAMS = ComplianceParams(
    k0=520.8483,
    b0=0.1698127,
    k2=1974.061,
    b2=7.638379,
    b3=73.26264,
    transition1_duration=0.009544961,
    transition2_duration=0.09553705,
    transition3_start=0.9745564,
    transition3_duration=0.153805,
    compression=-0.3365362,
    compression_duration=0.7610945,
    kp_height=3.883928,
    kd_height=1.712589,
    kp_attitude=109.4758,
    kd_attitude=0.5574943,
)
"""The documented baseline that ``simulate_landing(params=None)`` uses. Calibrated: the 15 values above
(7 significant digits) are trial 23 of study ``baseline-calibration-mechanism-refine`` of ``fllwr evaluate
calibrate --trials 1800 --refine-trials 1200`` (multi-objective TPE, seed 0, release timeline), in the
order of 000 Sec. 4.4 by construction: K0 521 < K2 1974 N·m/rad, B0 0.17 < B2 7.64 < B3 73.3 N·m·s/rad.
Both paper landings succeed, each with its peak on a thigh IDU in the compression (0.110 / 0.124 s after
touchdown): 143.1 / 187.0 N·m (155 / 167.6 ± 10 %: the parabolic one 1.2 bands high), lowest body height
0.3934 / 0.3933 m (0.3983 / 0.3965 ± 5 %, the parabolic one lower), joints under the 5.236 rad/s rating
(4.56 / 5.06 rad/s), settled 0.68 / 0.87 s after touchdown. Of 3001 trials none meets every hard
constraint of the calibration; this one misses one: the parabolic side joints deflect 2.36° (1° asked). It
also misses the parabolic pitch (−0.76° against −7.898° ± 30 %; no trial with the gains in the paper's
order comes within 2.8 bands of it) and the peak times (the paper's 0.211 / 0.268 s after touchdown): the
sets with the vertical peak near 0.21 s put it on a rocker IDU (``docs/calibration_pareto.png``, the
paper results page). The others keep ComplianceParams' assumed defaults."""
