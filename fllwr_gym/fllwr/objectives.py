"""Constraints and reward of one landing, from its metrics
(:func:`fllwr_gym.fllwr.simulation.metrics.landing_metrics`).

Shared by ``FLLWRLanding-v0`` (``info["constraint_*"]``, ``info["reward_*"]``, the reward) and Optuna
objectives (``for name, value in landing_constraints(m).items(): trial.set_constraint(name, value)``,
≤ 0 feasible). Symbols: τ_cmd = ``peak_command_torque`` (the controller's largest command, before the
IDU clips it) and τ_max the IDU limit (200 N·m, 000 Sec. 2.3); h_min = ``min_body_height`` and
h_c = 0.2575 m the clearance requirement (000 Sec. 6); z_b = ``bounce_height`` and z_lim =
:data:`~fllwr_gym.fllwr.simulation.metrics.BOUNCE_LIMIT` (5 mm); θ_max = max(``max_roll_deg``,
``max_pitch_deg``) and θ_tip = :data:`TIP_OVER_ANGLE` (45°).

Constraints (``landing_constraints``; each ≤ 0 where that requirement holds, :data:`CONSTRAINTS`; the
table is ``docs/constraints.md``, rendered by :func:`constraints_markdown`). ``margin`` = m is the
design margin a landing must keep (0 by default): the capacities (the IDU torque and speed ratings, the
nozzle clearance) count as met only with a fraction m of them to spare, so every landing feasible at m
is feasible at any smaller margin, and at m = 0 "all constraints ≤ 0" is ``metrics["success"]``
exactly (``failure`` makes it so: a landing can also fail by divergence, a body contact or a height of
exactly h_c; the others give the sampler the size of each violation). The bounce and tip-over limits
are not capacities a design spends (a hop and a tilt are judged as they are), so the margin leaves
them alone; the settling requirement is a yes or no of the landing's end, likewise.

Reward (``landing_reward`` returns the terms; ``total_reward`` sums them) with the weights of
:class:`RewardWeights` (w_τ, w_h, w_b, w_θ, w_min, P). A successful landing keeps τ_cmd ≤ τ_max, a
height margin > 0 and z_b ≤ z_lim (``metrics["success"]``), so its terms are clipped to those ranges
(which changes no landing's reward; it makes the bounds below hold for any metrics given):

{reward_table}

A success therefore scores in [−w_b − w_θ, w_τ + w_h + w_min] and a failure in
[−(P + S) − S − 9 w_b, −P − w_b − w_θ] (:func:`reward_bounds`): every failure scores at least P below
every success, for every weight vector :class:`RewardWeights` admits (each weight in [0, 100], P in
[0.01, 100]; the gap P is far above the rounding of the sums, below 1e-13 there). With the default
weights the penalty is P + S = 0.8 + 3.2 = 4. ``reward_weakest`` (off by default, w_min = 0) rewards the
margin a per-condition sweep maximises (the weaker of the two, ``evaluate.compare_methods``' optimum),
for policies trained on it (``train.policy --weakest-weight``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from fllwr_gym.fllwr.params import IDU_SPEED_LIMIT, IDU_TORQUE_LIMIT
from fllwr_gym.fllwr.simulation.metrics import (
    BOUNCE_LIMIT,
    SETTLE_HEIGHT_TOLERANCE,
    SETTLE_HOLD,
    SETTLE_SPEED,
)
from fllwr_gym.fllwr.simulation.stopping import TIP_OVER_ANGLE as _TIP_OVER_ANGLE_RAD
from fllwr_gym.provenance import param, validate

__all__ = [
    "CONSTRAINTS",
    "CONSTRAINT_NAMES",
    "REWARD_TERMS",
    "TIP_OVER_ANGLE",
    "Constraint",
    "RewardWeights",
    "check_margin",
    "constraints_markdown",
    "landing_constraints",
    "landing_reward",
    "reward_bounds",
    "reward_table",
    "total_reward",
]

TIP_OVER_ANGLE = math.degrees(_TIP_OVER_ANGLE_RAD)
"""Roll or pitch past which the robot has tipped over [deg] (the tip-over stop of ``simulate_landing``)."""


@dataclass(frozen=True)
class Constraint:
    """One constraint of :func:`landing_constraints`: its name, its value and when it is violated."""

    name: str
    value: str
    violated: str


CONSTRAINTS = (
    Constraint(
        "torque",
        "τ_cmd / τ_max − (1 − m)",
        "a command exceeds the IDU torque rating (200 N·m, 000 Sec. 2.3) less the margin; at m = 0 the "
        "landing fails as `torque_saturated`",
    ),
    Constraint(
        "clearance",
        "m − height_margin = m − (h_min − h_c) / h_c",
        "the body origin comes below the nozzle clearance h_c = 0.2575 m (000 Sec. 6) raised by the "
        "margin; at m = 0 the landing fails as `height_violation`",
    ),
    Constraint(
        "bounce",
        "z_b / z_lim − 1",
        "a foot rises more than z_lim = 5 mm above where it touched down (`bounced`)",
    ),
    Constraint(
        "tip_over",
        "θ_max / θ_tip − 1",
        "the body tilts past θ_tip = 45° (`tipped_over`)",
    ),
    Constraint(
        "joint_overspeed",
        "ω_peak / ω_max − (1 − m)",
        "a joint turns faster than the IDU speed rating ω_max = 5.236 rad/s (000 Sec. 2.3) less the "
        "margin, at any time from the first contact on; at m = 0 the landing fails as `joint_overspeed`",
    ),
    Constraint(
        "settling",
        "settle_excess if the landing failed as `not_settled`, else 0",
        f"the body has not settled by the end of the simulated window: over its last {SETTLE_HOLD:g} s, "
        f"its height strays more than {1000 * SETTLE_HEIGHT_TOLERANCE:g} mm from its final value or its "
        f"vertical speed exceeds {SETTLE_SPEED:g} m/s (`not_settled`)",
    ),
    Constraint("failure", "0 if `success` else 1", "the landing failed for any reason"),
)
"""The constraints of :func:`landing_constraints`, in order (module docstring)."""
CONSTRAINT_NAMES = tuple(c.name for c in CONSTRAINTS)
"""Keys of :func:`landing_constraints`, in order."""
SYMBOLS = (
    ("τ_cmd", "`peak_command_torque`: the controller's largest IDU command, before the IDU clips it [N·m]"),
    ("τ_max", "the IDU torque rating, `RobotParams.torque_limit` (200 N·m, 000 Sec. 2.3)"),
    ("h_min", "`min_body_height`: the body origin's lowest height above the ground below it [m]"),
    ("h_c", "the nozzle clearance requirement, 0.2575 m (000 Sec. 6)"),
    ("z_b", "`bounce_height`: the highest a foot rose above where it touched down [m]"),
    ("θ_max", "max(`max_roll_deg`, `max_pitch_deg`) [deg]"),
    (
        "ω_peak",
        "`peak_joint_speed`: the largest joint speed of the twelve IDU joints from the first contact on "
        "(MuJoCo's joint velocities) [rad/s]",
    ),
    ("ω_max", "the IDU speed rating, `RobotParams.speed_limit` (5.236 rad/s, 000 Sec. 2.3)"),
    (
        "settle_excess",
        "over the window's last settling hold, the largest of the height's distance from its final "
        "value over its tolerance and the vertical speed over its limit, minus 1 (≤ 0: settled)",
    ),
    ("m", "the required design margin, `margin` (0 by default; `--margin` of the sweeps and the atlas)"),
)
"""The symbols of the constraints table."""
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
WEIGHT_MAX = 100.0
"""The largest weight :class:`RewardWeights` admits [-] (a hundred times the margins' default weight)."""
GAP_MIN = 0.01
"""The smallest gap P between the best failure and the worst success :class:`RewardWeights` admits [-]:
far above the rounding error of the reward's sums (below 1e-13 with every weight at most
:data:`WEIGHT_MAX`), so the ordering holds in floating point too."""
_NEEDED = (
    "peak_command_torque",
    "height_margin",
    "bounce_height",
    "max_roll_deg",
    "max_pitch_deg",
    "peak_joint_speed",
    "settle_excess",
)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (module docstring)."""

    torque: float = param(
        1.0,
        unit="-",
        source="assumed (torque and height margins weigh equally, as 000 Sec. 5-6 report them side by side)",
        doc="w_τ, weight of the torque margin",
        low=0.0,
        high=WEIGHT_MAX,
    )
    clearance: float = param(
        1.0,
        unit="-",
        source="assumed (see torque)",
        doc="w_h, weight of the height margin",
        low=0.0,
        high=WEIGHT_MAX,
    )
    bounce: float = param(
        0.2,
        unit="-",
        source="assumed (a bounce at the 5 mm limit costs 0.2, a tenth of the margins' range)",
        doc="w_b, weight of the normalised bounce",
        low=0.0,
        high=WEIGHT_MAX,
    )
    tilt: float = param(
        1.0,
        unit="-",
        source="assumed (tilting to the 45° tip-over angle costs as much as losing a whole margin)",
        doc="w_θ, weight of the normalised peak tilt",
        low=0.0,
        high=WEIGHT_MAX,
    )
    failure: float = param(
        0.8,
        unit="-",
        source="assumed (the penalty P + S is then 4 with the default weights, S = 3.2)",
        doc="P, gap between the best failed and the worst successful landing (penalty: P + S)",
        low=GAP_MIN,
        high=WEIGHT_MAX,
    )
    weakest: float = param(
        0.0,
        unit="-",
        source="assumed (off: the margins weigh by w_τ and w_h alone; > 0 also rewards the weaker one)",
        doc="w_min, weight of the weaker of the torque and height margins",
        low=0.0,
        high=WEIGHT_MAX,
    )

    def __post_init__(self) -> None:
        validate(self)

    @property
    def span(self) -> float:
        """S = w_τ + w_h + w_min + w_b + w_θ: the width of a successful landing's reward range (the
        correctly rounded sum)."""
        return math.fsum((self.torque, self.clearance, self.weakest, self.bounce, self.tilt))

    @property
    def penalty(self) -> float:
        """P + S, the penalty of a failed landing (``-reward_failure``; the correctly rounded sum)."""
        return math.fsum((self.failure, self.torque, self.clearance, self.weakest, self.bounce, self.tilt))


_REWARD_ROWS = (
    ("reward_torque", "{w_t} · clip(1 − τ_cmd / τ_max, 0, 1)", "{w_t} · clip(1 − τ_cmd / τ_max, −1, 1)"),
    ("reward_clearance", "{w_h} · clip(height margin, 0, 1)", "{w_h} · clip(height margin, −1, 1)"),
    ("reward_bounce", "−{w_b} · min(z_b / z_lim, 1)", "−{w_b} · min(z_b / z_lim, 10)"),
    ("reward_tilt", "−{w_th} · min(θ_max / θ_tip, 1)", "−{w_th} · min(θ_max / θ_tip, 1)"),
    ("reward_failure", "0", "{penalty}"),
    ("reward_weakest", "{w_min} · clip(min(both margins), 0, 1)", "{w_min} · clip(min(both margins), −1, 1)"),
)
"""Each term of :func:`landing_reward` as a success and as a failure scores it, in :data:`REWARD_TERMS`
order: the one statement :func:`reward_table` writes for this module's and the env's docstrings."""


def reward_table(weights: RewardWeights | None = None, indent: str = "") -> str:
    """The Markdown table of the reward's terms (term, success, failure): in symbols (w_τ, w_h, w_b,
    w_θ, w_min, P, S), or with the values of ``weights``."""
    if weights is None:
        names = {"w_t": "w_τ", "w_h": "w_h", "w_b": "w_b", "w_th": "w_θ", "w_min": "w_min"}
        names["penalty"] = "−(P + S), S = w_τ + w_h + w_min + w_b + w_θ"
    else:
        fields = {"w_t": "torque", "w_h": "clearance", "w_b": "bounce", "w_th": "tilt", "w_min": "weakest"}
        names = {key: f"{getattr(weights, field):g}" for key, field in fields.items()}
        names["penalty"] = f"−(P + S) = −({weights.failure:g} + {weights.span:g}) = −{weights.penalty:g}"
    assert tuple(row[0] for row in _REWARD_ROWS) == REWARD_TERMS
    rows = ["| term | success | failure |", "|------|---------|---------|"]
    rows += [
        f"| {term} | {win.format(**names)} | {loss.format(**names)} |" for term, win, loss in _REWARD_ROWS
    ]
    return "\n".join(indent + row for row in rows)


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


def _limit(limit: float, name: str = "torque_limit", unit: str = "N·m") -> float:
    if not (isinstance(limit, int | float) and math.isfinite(limit) and limit > 0):
        raise ValueError(f"{name} must be a finite number > 0 {unit}, got {limit!r}")
    return float(limit)


def check_margin(margin: object) -> float:
    """``margin`` as a float, or ``ValueError`` unless it is a finite number in [0, 1)."""
    if isinstance(margin, bool) or not isinstance(margin, int | float) or not 0.0 <= margin < 1.0:
        raise ValueError(f"margin must be a number in [0, 1) (a fraction of each rating), got {margin!r}")
    return float(margin)


def landing_constraints(
    metrics: Mapping[str, object],
    *,
    torque_limit: float = IDU_TORQUE_LIMIT,
    speed_limit: float = IDU_SPEED_LIMIT,
    margin: float = 0.0,
) -> dict[str, float]:
    """The constraint values of a landing (≤ 0 feasible; :data:`CONSTRAINTS`, module docstring).

    ``torque_limit`` is τ_max [N·m] (``RobotParams.torque_limit``), ``speed_limit`` ω_max [rad/s]
    (``RobotParams.speed_limit``), ``margin`` the required design margin m in [0, 1). Raises
    ``ValueError`` naming a missing or non-finite metric or a bad limit or margin.
    """
    m = _numbers(metrics)
    margin = check_margin(margin)
    tilt = max(m["max_roll_deg"], m["max_pitch_deg"])
    reason = metrics.get("failure_reason", "" if metrics["success"] else None)
    if not isinstance(reason, str):
        raise ValueError(f"metrics['failure_reason'] must be a str, got {reason!r}")
    return {
        "torque": m["peak_command_torque"] / _limit(torque_limit, "torque_limit", "N·m") - 1.0 + margin,
        "clearance": -m["height_margin"] + margin,
        "bounce": m["bounce_height"] / BOUNCE_LIMIT - 1.0,
        "tip_over": tilt / TIP_OVER_ANGLE - 1.0,
        "joint_overspeed": m["peak_joint_speed"] / _limit(speed_limit, "speed_limit", "rad/s") - 1.0 + margin,
        "settling": max(m["settle_excess"], 0.0) if reason == "not_settled" else 0.0,
        "failure": 0.0 if metrics["success"] else 1.0,
    }


def constraints_markdown() -> str:
    """``docs/constraints.md``: the table of :data:`CONSTRAINTS` and their symbols (``python -m
    tools.constraints_table`` writes it; a test fails when the file is stale)."""
    lines = [
        "# Constraints",
        "",
        "<!-- Generated from fllwr_gym/fllwr/objectives.py by `python -m tools.constraints_table`; "
        "do not edit -->",
        "",
        "A landing's constraints (`fllwr_gym.fllwr.objectives.landing_constraints`, the env's",
        "`info['constraint_*']`, the sweeps' `trial.set_constraint`): each ≤ 0 where its requirement",
        "holds. With the design margin m = 0 (the default), every constraint ≤ 0 exactly when the landing",
        "succeeds (`metrics['success']`); a margin m > 0 asks for a fraction m of the IDU torque and speed",
        "ratings and of the nozzle clearance to spare.",
        "",
        "| name | value | violated when |",
        "| --- | --- | --- |",
        *(f"| `{c.name}` | {c.value} | {c.violated} |" for c in CONSTRAINTS),
        "",
        "| symbol | meaning |",
        "| --- | --- |",
        *(f"| {symbol} | {meaning} |" for symbol, meaning in SYMBOLS),
        "",
    ]
    return "\n".join(lines)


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
    success = metrics["success"]
    low, bounce_cap = (0.0, 1.0) if success else (-1.0, _BOUNCE_CAP)

    def clip(x: float) -> float:
        return min(max(x, low), 1.0)

    torque_margin = 1.0 - m["peak_command_torque"] / _limit(torque_limit)
    tilt = max(m["max_roll_deg"], m["max_pitch_deg"])
    return {
        "reward_torque": w.torque * clip(torque_margin),
        "reward_clearance": w.clearance * clip(m["height_margin"]),
        "reward_bounce": -w.bounce * min(max(m["bounce_height"], 0.0) / BOUNCE_LIMIT, bounce_cap),
        "reward_tilt": -w.tilt * min(max(tilt, 0.0) / TIP_OVER_ANGLE, 1.0),
        "reward_failure": 0.0 if success else -w.penalty,
        "reward_weakest": w.weakest * clip(min(torque_margin, m["height_margin"])),
    }


def reward_bounds(weights: RewardWeights | None = None) -> dict[str, tuple[float, float]]:
    """The range [low, high] of the reward of a successful and of a failed landing under ``weights``
    (module docstring): ``{"success": (−w_b − w_θ, w_τ + w_h + w_min), "failure": (−(P + S) − S −
    9 w_b, −P − w_b − w_θ)}``, each bound the reward of an extreme landing (margins of ±1, the bounce
    and tilt at their caps or 0), attained exactly. The failure's high bound is P below the success's
    low one (to the rounding of the sums, below 1e-13)."""
    w = RewardWeights() if weights is None else weights
    if not isinstance(w, RewardWeights):
        raise ValueError(f"weights must be a RewardWeights, got {type(w).__name__}")
    best = (w.torque, w.clearance, w.weakest)  # margins of 1, no bounce, no tilt
    return {  # the rewards of the extreme landings, so that each bound is attained exactly
        "success": (math.fsum((-w.bounce, -w.tilt)), math.fsum(best)),
        "failure": (
            math.fsum((*(-x for x in best), -w.bounce * _BOUNCE_CAP, -w.tilt, -w.penalty)),
            math.fsum((*best, -w.penalty)),
        ),
    }


def total_reward(terms: Mapping[str, float]) -> float:
    """The reward: the correctly rounded sum (``math.fsum``) of the terms, whatever their order."""
    return math.fsum(terms.values())


__doc__ = __doc__.replace("{reward_table}", reward_table())  # the table, written once: _REWARD_ROWS
