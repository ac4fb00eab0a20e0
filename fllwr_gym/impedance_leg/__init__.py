"""The second source system: the impedance-controlled lander of seed 001 (Mitros, Garyfallidis,
Papadopoulos, "On impedance control for landing mechanisms on comets and planets").

A single leg (Sec. 2) or a tripod (Sec. 6) under the impedance controller of Sec. 3 (Eq. 9-14) lands on
a Kelvin-Voigt comet ground; :func:`simulate_impedance_landing` is the one pipeline, the envs
``ImpedanceLegLanding-v0`` and ``ImpedanceTripodLanding-v0`` (registered by
:func:`fllwr_gym.envs.register`) and the Sec. 4 search (:mod:`fllwr_gym.impedance_leg.search`) call it.
See ``docs/impedance_leg.md``.
"""

from __future__ import annotations

from fllwr_gym.impedance_leg.params import (
    CASE_A,
    PAPER_CONDITIONS,
    Criteria,
    ImpedanceConditions,
    ImpedanceParams,
    LegParams,
    SimOptions,
    TripodParams,
)
from fllwr_gym.impedance_leg.simulate import simulate_impedance_landing

__all__ = [
    "CASE_A",
    "PAPER_CONDITIONS",
    "Criteria",
    "ImpedanceConditions",
    "ImpedanceParams",
    "LegParams",
    "SimOptions",
    "TripodParams",
    "simulate_impedance_landing",
]
