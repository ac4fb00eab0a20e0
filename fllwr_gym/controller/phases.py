"""State switching (000 Sec. 4.2): leg and body phases as Enums with explicit transitions.

Each leg is AERIAL until its virtual tiptoe force (Eq. 19-20) exceeds the touchdown threshold, then
GROUNDED for the rest of the landing. The body is in LANDING_PREPARATION while every leg is aerial,
SYNERGY_ADJUSTMENT while some are grounded, FULL_SUPPORT once all are; it never goes back.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["BODY_TRANSITIONS", "BodyPhase", "LegPhase", "next_body_phase", "touched_down"]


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
