"""Constraints and reward of one landing, from its metrics (:func:`fllwr_gym.metrics.landing_metrics`).

Shared by ``FLLWRLanding-v0`` (``info["constraint_*"]``, ``info["reward_*"]``, the reward) and Optuna
objectives (``for name, value in landing_constraints(m).items(): trial.set_constraint(name, value)``,
≤ 0 feasible). Symbols: τ_cmd = ``peak_command_torque`` (the controller's largest command, before the
IDU clips it) and τ_max the IDU limit (200 N·m, 000 Sec. 2.3); h_min = ``min_body_height`` and
h_c = 0.2575 m the clearance requirement (000 Sec. 6); z_b = ``bounce_height`` and z_lim =
:data:`~fllwr_gym.metrics.BOUNCE_LIMIT` (5 mm); θ_max = max(``max_roll_deg``, ``max_pitch_deg``) and
θ_tip = :data:`TIP_OVER_ANGLE` (45°).

Constraints (``landing_constraints``; each ≤ 0 where that requirement holds):

| name | value | violated when |
|------|-------|---------------|
| torque | τ_cmd / τ_max − 1 | a command exceeds the IDU limit (``torque_saturated``) |
| clearance | (h_c − h_min) / h_c = −height_margin | the body origin comes below 0.2575 m |
| bounce | z_b / z_lim − 1 | a foot rises more than 5 mm after touching down |
| tip_over | θ_max / θ_tip − 1 | the body tilts past 45° |
| failure | 0 if ``success`` else 1 | the landing failed for any reason |

``failure`` makes "all constraints ≤ 0" the same as ``metrics["success"]`` exactly (a landing can also
fail by divergence, a body contact or a height of exactly h_c); the other four give the sampler the
size of each violation.

Reward (``landing_reward`` returns the terms; ``total_reward`` sums them) with the weights of
:class:`RewardWeights` (w_τ, w_h, w_b, w_θ, P):

| term | value |
|------|-------|
| reward_torque | w_τ · clip(1 − τ_cmd / τ_max, −1, 1), the torque margin |
| reward_clearance | w_h · clip(height_margin, −1, 1), the height margin |
| reward_bounce | −w_b · min(z_b / z_lim, 10) |
| reward_tilt | −w_θ · min(θ_max / θ_tip, 1) |
| reward_failure | −P if the landing failed (any ``failure_reason``), else 0 |
| reward_weakest | w_min · clip(min(torque margin, height margin), −1, 1), the weaker margin |

A successful landing scores at least −w_b − w_θ (its margins are ≥ 0) and a failed one at most
w_τ + w_h + w_min − P, so with P > w_τ + w_h + w_min + w_b + w_θ (the defaults: 4 > 3.2) every failure
scores below every success. ``reward_weakest`` (off by default, w_min = 0) rewards the margin a
per-condition sweep maximises (the weaker of the two, ``evaluate.compare_methods``' optimum), for
policies trained on it (``train.policy --weakest-weight``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from fllwr_gym.metrics import BOUNCE_LIMIT
from fllwr_gym.params import IDU_TORQUE_LIMIT
from fllwr_gym.provenance import param, validate
from fllwr_gym.simulate import TIP_OVER_ANGLE as _TIP_OVER_ANGLE_RAD

__all__ = [
    "CONSTRAINT_NAMES",
    "REWARD_TERMS",
    "TIP_OVER_ANGLE",
    "RewardWeights",
    "landing_constraints",
    "landing_reward",
    "total_reward",
]

TIP_OVER_ANGLE = math.degrees(_TIP_OVER_ANGLE_RAD)
"""Roll or pitch past which the robot has tipped over [deg] (the tip-over stop of ``simulate_landing``)."""

CONSTRAINT_NAMES = ("torque", "clearance", "bounce", "tip_over", "failure")
"""Keys of :func:`landing_constraints`, in order."""
REWARD_TERMS = (
    "reward_torque",
    "reward_clearance",
    "reward_bounce",
    "reward_tilt",
    "reward_failure",
    "reward_weakest",
)
"""Keys of :func:`landing_reward`, in order."""

_BOUNCE_CAP = 10.0  # the bounce term saturates at ten times the limit, so a hop cannot dominate the sum
_NEEDED = ("peak_command_torque", "height_margin", "bounce_height", "max_roll_deg", "max_pitch_deg")


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (module docstring)."""

    torque: float = param(
        1.0,
        unit="-",
        source="assumed (torque and height margins weigh equally, as 000 Sec. 5-6 report them side by side)",
        doc="w_τ, weight of the torque margin",
        low=0.0,
    )
    clearance: float = param(
        1.0, unit="-", source="assumed (see torque)", doc="w_h, weight of the height margin", low=0.0
    )
    bounce: float = param(
        0.2,
        unit="-",
        source="assumed (a bounce at the 5 mm limit costs 0.2, a tenth of the margins' range)",
        doc="w_b, weight of the normalised bounce",
        low=0.0,
    )
    tilt: float = param(
        1.0,
        unit="-",
        source="assumed (tilting to the 45° tip-over angle costs as much as losing a whole margin)",
        doc="w_θ, weight of the normalised peak tilt",
        low=0.0,
    )
    failure: float = param(
        4.0,
        unit="-",
        source="assumed (> w_τ + w_h + w_b + w_θ = 3.2, so every failure scores below every success)",
        doc="P, penalty of a failed landing",
        low=0.0,
    )
    weakest: float = param(
        0.0,
        unit="-",
        source="assumed (off: the margins weigh by w_τ and w_h alone; > 0 also rewards the weaker one)",
        doc="w_min, weight of the weaker of the torque and height margins",
        low=0.0,
    )

    def __post_init__(self) -> None:
        validate(self)


def _numbers(metrics: Mapping[str, object]) -> dict[str, float]:
    if not isinstance(metrics, Mapping):
        raise ValueError(f"metrics must be a mapping (LandingResult.metrics), got {type(metrics).__name__}")
    out = {}
    for key in _NEEDED:
        if key not in metrics:
            raise ValueError(f"metrics lacks {key!r} (expected LandingResult.metrics)")
        value = metrics[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ValueError(f"metrics[{key!r}] must be a finite number, got {value!r}")
        out[key] = float(value)
    if "success" not in metrics or not isinstance(metrics["success"], bool):
        raise ValueError(f"metrics['success'] must be a bool, got {metrics.get('success')!r}")
    return out


def _limit(torque_limit: float) -> float:
    if not (isinstance(torque_limit, int | float) and math.isfinite(torque_limit) and torque_limit > 0):
        raise ValueError(f"torque_limit must be a finite number > 0 N·m, got {torque_limit!r}")
    return float(torque_limit)


def landing_constraints(
    metrics: Mapping[str, object], *, torque_limit: float = IDU_TORQUE_LIMIT
) -> dict[str, float]:
    """The constraint values of a landing (≤ 0 feasible; table in the module docstring).

    ``torque_limit`` is τ_max [N·m] (``RobotParams.torque_limit``). Raises ``ValueError`` naming a
    missing or non-finite metric.
    """
    m = _numbers(metrics)
    tilt = max(m["max_roll_deg"], m["max_pitch_deg"])
    return {
        "torque": m["peak_command_torque"] / _limit(torque_limit) - 1.0,
        "clearance": -m["height_margin"],
        "bounce": m["bounce_height"] / BOUNCE_LIMIT - 1.0,
        "tip_over": tilt / TIP_OVER_ANGLE - 1.0,
        "failure": 0.0 if metrics["success"] else 1.0,
    }


def landing_reward(
    metrics: Mapping[str, object],
    weights: RewardWeights | None = None,
    *,
    torque_limit: float = IDU_TORQUE_LIMIT,
) -> dict[str, float]:
    """The reward terms ``reward_*`` of a landing (module docstring); the reward is
    :func:`total_reward` of them. Raises ``ValueError`` naming a missing or non-finite metric."""
    w = RewardWeights() if weights is None else weights
    if not isinstance(w, RewardWeights):
        raise ValueError(f"weights must be a RewardWeights, got {type(w).__name__}")
    m = _numbers(metrics)
    torque_margin = 1.0 - m["peak_command_torque"] / _limit(torque_limit)
    tilt = max(m["max_roll_deg"], m["max_pitch_deg"])
    return {
        "reward_torque": w.torque * min(max(torque_margin, -1.0), 1.0),
        "reward_clearance": w.clearance * min(max(m["height_margin"], -1.0), 1.0),
        "reward_bounce": -w.bounce * min(m["bounce_height"] / BOUNCE_LIMIT, _BOUNCE_CAP),
        "reward_tilt": -w.tilt * min(tilt / TIP_OVER_ANGLE, 1.0),
        "reward_failure": 0.0 if metrics["success"] else -w.failure,
        "reward_weakest": w.weakest * min(max(min(torque_margin, m["height_margin"]), -1.0), 1.0),
    }


def total_reward(terms: Mapping[str, float]) -> float:
    """The reward: the correctly rounded sum (``math.fsum``) of the terms, whatever their order."""
    return math.fsum(terms.values())
