"""The landing systems the tuning tools drive, by ``--system`` name.

Each is a :class:`~fllwr_gym.task.LandingSystem`:

* ``"fllwr"``: the FLLWR of seed 000 (:class:`~fllwr_gym.fllwr.system.FllwrSystem`), one landing =
  :func:`~fllwr_gym.simulate_landing`, the reward and constraints of :mod:`fllwr_gym.fllwr.objectives` (what
  ``FLLWRLanding-v0`` computes), margins (torque margin, height margin);
* ``"impedance-leg"`` / ``"impedance-tripod"``: the impedance lander of seed 001
  (:class:`~fllwr_gym.impedance_leg.system.ImpedanceSystem`), one landing = one step of
  ``ImpedanceLegLanding-v0`` / ``ImpedanceTripodLanding-v0`` (the same system): the reward is the env's,
  the constraints its ``constraint_torque`` and ``constraint_bounce``, the margins (torque margin, bounce
  margin). The env's action is float32, so the set an impedance trial lands is the suggested one rounded
  through the action (a relative change of order 1e-7): :attr:`Landing.params` is that landed set, what
  studies record and files hold, so a recorded set stepped through the env again gives its recorded
  metrics bit for bit.

Parameter-set files of every system are one format (:mod:`fllwr_gym.param_sets`); :func:`load_param_file`
reads any of them, old ones included (:func:`fllwr_gym.param_sets.load_param_file`).
"""

from __future__ import annotations

from typing import Literal

from fllwr_gym.fllwr.system import FllwrSystem
from fllwr_gym.impedance_leg.params import TripodParams
from fllwr_gym.impedance_leg.spaces import impedance_space
from fllwr_gym.impedance_leg.system import EnvOptions, ImpedanceSystem
from fllwr_gym.task import Landing, LandingSystem

__all__ = [
    "DEFAULT_SYSTEM",
    "SYSTEM_NAMES",
    "EnvOptions",
    "ImpedanceSystem",
    "Landing",
    "LandingSystem",
    "RegisteredSystem",
    "SystemName",
    "get_system",
    "impedance_space",
]

RegisteredSystem = FllwrSystem | ImpedanceSystem
"""A system of the registry: its landing (:class:`~fllwr_gym.task.LandingSystem`) and the parts every front
reads (``forms``, ``env``, ``tuning``, ``presentation``)."""

_SYSTEMS: dict[str, RegisteredSystem] = {
    system.name: system
    for system in (
        FllwrSystem(),
        ImpedanceSystem(),
        ImpedanceSystem("impedance-tripod", "ImpedanceTripodLanding-v0", TripodParams()),
    )
}
SYSTEM_NAMES: tuple[str, ...] = tuple(_SYSTEMS)
DEFAULT_SYSTEM: str = SYSTEM_NAMES[0]
"""The system of studies and files that name none (those made before systems existed): the FLLWR."""
SystemName = Literal[SYSTEM_NAMES]  # type: ignore[valid-type]
"""The ``--system`` flag's type: one of :data:`SYSTEM_NAMES` (its choices)."""


def get_system(name: str) -> RegisteredSystem:
    """The system ``name`` (one of :data:`SYSTEM_NAMES`) with its default options."""
    if name not in _SYSTEMS:
        raise ValueError(f"system must be one of {SYSTEM_NAMES}, got {name!r}")
    return _SYSTEMS[name]
