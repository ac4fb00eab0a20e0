"""The second source system: the impedance-controlled lander of seed 001 (Mitros, Garyfallidis,
Papadopoulos, "On impedance control for landing mechanisms on comets and planets").

A single leg (Sec. 2) or a tripod (Sec. 6) under the impedance controller of Sec. 3 (Eq. 9-14) lands on
a Kelvin-Voigt comet ground; :func:`simulate_impedance_landing` is the one pipeline, the envs
``ImpedanceLegLanding-v0`` and ``ImpedanceTripodLanding-v0`` (registered by :func:`register_envs`) and
the Sec. 4 search (:mod:`fllwr_gym.impedance_leg.search`) call it. See ``docs/impedance_leg.md``.
"""

from __future__ import annotations

import gymnasium

from fllwr_gym.impedance_leg.params import (
    CASE_A,
    CASE_B,
    COMET_GRAVITY,
    PAPER_CONDITIONS,
    ConditionBounds,
    Criteria,
    ImpedanceBounds,
    ImpedanceConditions,
    ImpedanceParams,
    LegParams,
    SimOptions,
    TripodParams,
)
from fllwr_gym.impedance_leg.simulate import ImpedanceLandingResult, simulate_impedance_landing

__all__ = [
    "CASE_A",
    "CASE_B",
    "COMET_GRAVITY",
    "ENV_IDS",
    "ENV_KWARGS",
    "PAPER_CONDITIONS",
    "ConditionBounds",
    "Criteria",
    "ImpedanceBounds",
    "ImpedanceConditions",
    "ImpedanceLandingResult",
    "ImpedanceParams",
    "LegParams",
    "SimOptions",
    "TripodParams",
    "register_envs",
    "simulate_impedance_landing",
]

ENV_IDS = {
    "ImpedanceLegLanding-v0": "fllwr_gym.envs.impedance_leg:ImpedanceLegLandingEnv",
    "ImpedanceTripodLanding-v0": "fllwr_gym.envs.impedance_leg:ImpedanceLegLandingEnv",
}
"""The env ids and their entry points (one env class; the tripod's registration passes
``lander=TripodParams()``, :data:`ENV_KWARGS`)."""
ENV_KWARGS = {"ImpedanceLegLanding-v0": {}, "ImpedanceTripodLanding-v0": {"lander": TripodParams()}}
"""The registration keyword arguments of each env id."""


def register_envs() -> None:
    """Register ``ImpedanceLegLanding-v0`` and ``ImpedanceTripodLanding-v0`` with Gymnasium (idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(  # no passive checker: see fllwr_gym._register_landing_env
                id=env_id, entry_point=entry_point, kwargs=ENV_KWARGS[env_id], disable_env_checker=True
            )
