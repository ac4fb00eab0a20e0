"""State switching (000 Sec. 4.2): leg and body phases as Enums with explicit transitions.

Each leg is AERIAL until its touchdown is detected, then GROUNDED for the rest of the landing. Two
detectors (:data:`TOUCHDOWN_DETECTORS`, ``SimulationOptions.touchdown_detector``):

- ``"impact"`` (default): the tiptoe's velocity relative to the body, J(q) q̇ from the encoders, changes
  within one joint sample by more than ``touchdown_jump_ratio`` × the descent speed (and
  ``touchdown_jump_floor``) (:func:`fllwr_gym.controller._compiled.impact`).
- ``"virtual_force"`` (the paper's): the virtual tiptoe force of Eq. 19-20 (high virtual K/B on the joint
  errors) pushes down harder than ``touchdown_threshold``.

Why the default is not the paper's: an aerial leg with a soft K0 is swung towards the body when the first
legs' impacts rotate the body; the virtual force of that swing passes the threshold before its foot
lands. Measured (``python -m evaluate.touchdown_grid --detector virtual_force``, the CI grid of 3072
legs: 8 terrains × K0 0-5000 × B0 0-200 × 2 transition-1 durations × 2 descents): the virtual-force
detector declared 601 touchdowns early (up to 0.5 s) and 64 late. The impact criterion on the
descent speed alone (``--wide --jump-share 0 --jump-ratio 0.1``) was early on 6 of the wide grid's
18432 legs (stiff legs jolted by a stiff, damped ground) and at a ratio of 0.15 missed 269 (soft,
lightly damped ground); with the share criterion it is never early and exactly one tick after the first
contact on all 18432 legs (``--wide``) and on the CI grid (``tests/test_touchdown.py``), and stays so
with the share anywhere from 0.25 to 0.8 on the hardest terrains. It needs nothing the robot lacks:
the joint encoders the virtual force uses, and the descent speed the controller already estimates.

The body is in LANDING_PREPARATION while every leg is aerial, SYNERGY_ADJUSTMENT while some are
grounded, FULL_SUPPORT once all are; it never goes back.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "BODY_TRANSITIONS",
    "TOUCHDOWN_DETECTORS",
    "BodyPhase",
    "LegPhase",
    "detector_index",
    "next_body_phase",
    "touched_down",
]

TOUCHDOWN_DETECTORS = ("impact", "virtual_force")
"""The touchdown detectors a landing may use (see the module docstring)."""


def detector_index(name: object) -> int:
    """The index of touchdown detector ``name`` in :data:`TOUCHDOWN_DETECTORS` (``ValueError`` naming it
    otherwise)."""
    if name not in TOUCHDOWN_DETECTORS:
        raise ValueError(f"touchdown_detector must be one of {list(TOUCHDOWN_DETECTORS)}, got {name!r}")
    return TOUCHDOWN_DETECTORS.index(name)


class LegPhase(IntEnum):
    AERIAL = 0
    GROUNDED = 1


class BodyPhase(IntEnum):
    LANDING_PREPARATION = 0
    SYNERGY_ADJUSTMENT = 1
    FULL_SUPPORT = 2


BODY_TRANSITIONS: dict[BodyPhase, frozenset[BodyPhase]] = {
    BodyPhase.LANDING_PREPARATION: frozenset(
        {BodyPhase.LANDING_PREPARATION, BodyPhase.SYNERGY_ADJUSTMENT, BodyPhase.FULL_SUPPORT}
    ),
    BodyPhase.SYNERGY_ADJUSTMENT: frozenset({BodyPhase.SYNERGY_ADJUSTMENT, BodyPhase.FULL_SUPPORT}),
    BodyPhase.FULL_SUPPORT: frozenset({BodyPhase.FULL_SUPPORT}),
}
"""Allowed body transitions (a simultaneous four-leg touchdown goes straight to full support)."""


def touched_down(virtual_force_z: ArrayLike, threshold: float) -> np.ndarray:
    """Legs whose virtual tiptoe force pushes down on the ground harder than ``threshold`` [N].

    ``virtual_force_z`` is the y_l (vertical) component of F_virtual, the force the tiptoe exerts on its
    surroundings (kinematics convention): a foot pressed by the ground gives a negative value."""
    return -np.asarray(virtual_force_z, dtype=float) > threshold


def next_body_phase(current: BodyPhase, legs: ArrayLike) -> BodyPhase:
    """The body phase implied by the legs' phases, checked against :data:`BODY_TRANSITIONS`."""
    grounded = np.asarray(legs) == LegPhase.GROUNDED
    if grounded.all():
        proposed = BodyPhase.FULL_SUPPORT
    elif grounded.any():
        proposed = BodyPhase.SYNERGY_ADJUSTMENT
    else:
        proposed = BodyPhase.LANDING_PREPARATION
    if proposed not in BODY_TRANSITIONS[current]:
        return current
    return proposed
