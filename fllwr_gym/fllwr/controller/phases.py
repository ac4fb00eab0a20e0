"""State switching (000 Sec. 4.2): leg and body phases as Enums with explicit transitions.

Each leg is AERIAL until its touchdown is detected, then GROUNDED for the rest of the landing. Two
detectors (:data:`TOUCHDOWN_DETECTORS`, ``SimulationOptions.touchdown_detector``):

- ``"impact"`` (default): the tiptoe's velocity relative to the body, J(q) q̇ from the encoders, changes
  within :data:`~fllwr_gym.fllwr.params.TOUCHDOWN_JUMP_WINDOW` (0.25 ms: one joint sample at the paper's
  4 kHz, the whole number of samples nearest it at other rates) by more than ``touchdown_jump_ratio`` ×
  the descent speed (and ``touchdown_jump_floor``) (:func:`impact`); or, for a ground that brakes the
  foot too gently for that (below), its upward speed relative to the body says the ground has it: while
  every leg is in the air, any upward speed above ``touchdown_jump_floor`` (and the share); once one has
  landed, the upward speed of a foot the ground has stopped (:func:`stopped_foot`).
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

Soft, weakly damped grounds: a Kelvin-Voigt ground pushes a foot with B_g v at once and K_g v t after
that, so with B_g under about 500 N·s/m the foot's velocity changes by less than the threshold within
any 0.25 ms (paper's vertical case, K_g = 12000 N/m: at most 0.044 m/s at B_g = 0 and 0.076 m/s at
300 N·s/m in the first 20 ms, against 0.105 m/s), and the jump criterion alone saw that touchdown
0.09-0.22 s late at B_g = 0 and 1.0-1.6 s late, as the landing ended, at 50-300 N·s/m, the IDUs
saturating meanwhile. The paper's remedy for a touchdown force that "is relatively small owing to the
low coefficients of stiffness and damping" (Sec. 4.2) is sensitivity, and two facts give it without the
virtual force's early calls. In free fall (LANDING_PREPARATION) all parts of the robot accelerate alike
and nothing loads a leg: the tiptoes hold still relative to the body (measured under 5 mm/s over the
paper's 1.36 s fall, K0 0-5000, B0 0-200), so a tiptoe moving up, towards the body, faster than the
jump floor is pushed by the ground: the jump criterion with its window stretched back to the release.
The ground only pushes a foot up; a tiptoe moving down relative to the body in the air shows loaded legs
(on the test rig, ``fllwr_gym.fllwr.simulation.rig``, the legs weigh g_e while the body falls at g_m: they sag
from the release and ring for the whole fall), and switches this criterion off for the landing. Once a leg has
landed, the body's deceleration and rotation swing the aerial legs, but a foot the ground holds moves up
relative to the falling body at the body's own descent speed, which a swinging foot does not reach:
:data:`~fllwr_gym.fllwr.params.TOUCHDOWN_STOP_RATIO` of it, and at least
:data:`~fllwr_gym.fllwr.params.TOUCHDOWN_STOP_FLOOR`. At 4 kHz, on every ground the jump criterion already
caught (``evaluate.touchdown_grid --wide`` and the CI grid, 4608 landings), neither speed criterion fires
before it, so those landings are bit-identical; above 4 kHz the free-fall one fires one tick after the
first contact, before the 0.25 ms window has filled. On the paper's vertical case over B_g
0-2000 N·s/m, K_g 6000-24000 N/m, 0/140 kg and 2/4/32 kHz every leg is detected 0.03-2.5 ms after its
first contact, and each landing fails or succeeds as with a detector that fires on a tiptoe's first
0.1 mm/s (``tests/test_rate_and_damping_ranges.py``, ``docs/terrain.md``). On uneven soft, weakly
damped ground a leg that lands after another is left to the stopped-foot criterion, 4-21 ms after its
contact (``docs/terrain.md``).

The body is in LANDING_PREPARATION while every leg is aerial, SYNERGY_ADJUSTMENT while some are
grounded, FULL_SUPPORT once all are; it never goes back.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike

from fllwr_gym.kernels import jit

__all__ = [
    "TOUCHDOWN_DETECTORS",
    "BodyPhase",
    "LegPhase",
    "body_phase_after",
    "detector_index",
    "impact",
    "next_body_phase",
    "pushes_down",
    "stopped_foot",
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


_PREPARATION, _SYNERGY, _FULL = (int(phase) for phase in BodyPhase)


@jit
def impact(
    jump: float, others: float, descent_speed: float, ratio: float, floor: float, share: float
) -> bool:
    """Whether a tiptoe's velocity relative to the body changed by ``jump`` [m/s] (the norm of the change)
    within the detection window (:data:`~fllwr_gym.fllwr.params.TOUCHDOWN_JUMP_WINDOW`) as only its own impact
    can: by more than ``ratio`` × the descent speed, at least ``floor``, and more than ``share`` × the
    largest jump of the other tiptoes in the same window (``others``).

    Why: the ground stops a foot within a few samples (Kelvin-Voigt damping on a 0.1 kg foot), so its
    velocity relative to the body jumps by a sizeable part of the descent speed at once, in whatever
    direction the ground pushes (a rock's flank pushes it sideways). An aerial foot also jumps relative to
    the body when another leg's impact jolts the body, in the same sample and by a fraction of that leg's
    own jump, which the share criterion rejects; the body's slower motions move it smoothly (measured:
    evaluate/touchdown_grid.py, tests/test_touchdown.py). The window is a fixed time, not one sample:
    the ground decelerates a foot at a finite rate (~2000 m/s² relative to the body in the paper's
    vertical case), so the change within one sample shrinks with the sample time; one-sample differences
    miss the touchdown above ~20 kHz (tests/test_rate_and_damping_ranges.py)."""
    return jump > max(ratio * abs(descent_speed), floor, share * others)


@jit
def stopped_foot(up_velocity: float, descent_speed: float, ratio: float, floor: float) -> bool:
    """Whether a tiptoe moves up relative to the body (``up_velocity`` [m/s], along the body's z, the y_l
    of J(q) q̇) as a foot the ground has stopped does: faster than ``ratio`` × the descent speed [m/s] and
    than ``floor`` [m/s] (:data:`~fllwr_gym.fllwr.params.TOUCHDOWN_STOP_RATIO`,
    :data:`~fllwr_gym.fllwr.params.TOUCHDOWN_STOP_FLOOR`). Why: the ground stops the foot while the body goes
    on falling, so the foot moves up relative to the body at up to the full descent speed, however gently a
    soft, undamped ground brakes it; an aerial leg swung by the body moves at a fraction of that."""
    return up_velocity > max(ratio * abs(descent_speed), floor)


@jit
def pushes_down(virtual_force_z: float, threshold: float) -> bool:
    """The paper's detector: the virtual tiptoe force's y_l (vertical) component, the force the tiptoe
    exerts on its surroundings (kinematics convention, so a foot pressed by the ground gives a negative
    value), pushes down harder than ``threshold`` [N]."""
    return -virtual_force_z > threshold


@jit
def body_phase_after(current: int, grounded: int) -> int:
    """The body phase once ``grounded`` of the four legs are grounded: LANDING_PREPARATION while none is,
    SYNERGY_ADJUSTMENT while some are, FULL_SUPPORT once all are; it never goes back (a simultaneous
    four-leg touchdown goes straight to full support)."""
    proposed = _FULL if grounded == 4 else (_SYNERGY if grounded > 0 else _PREPARATION)
    return max(proposed, current)


def touched_down(virtual_force_z: ArrayLike, threshold: float) -> np.ndarray:
    """:func:`pushes_down` for each leg's ``virtual_force_z``."""
    return np.array([pushes_down(float(f), float(threshold)) for f in np.ravel(virtual_force_z)])


def next_body_phase(current: BodyPhase, legs: ArrayLike) -> BodyPhase:
    """:func:`body_phase_after` for the legs' phases."""
    return BodyPhase(body_phase_after(int(current), int(np.sum(np.asarray(legs) == LegPhase.GROUNDED))))
