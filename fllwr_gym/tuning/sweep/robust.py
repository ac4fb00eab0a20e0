"""Robust sweeps: each trial lands N conditions drawn around the study's condition, and the objectives
are a low-tail statistic of each margin over them.

A :class:`RobustObjective` (``SweepSpec.robust``) names the distribution, ``{field: (low, high)}`` of
condition fields (``--ranges``: whatever fields the system's ``condition_space`` knows; the others stay
at the study's conditions), and draws its ``n`` conditions once, from its own ``seed``, with the
system's one condition sampler (``LandingSystem.condition_space(ranges).sample``). Every trial of the
study lands the same list (common random numbers): two parameter sets are compared on the same
conditions, so a difference between them is theirs, not the draw's, and the study records the list and
each trial a digest of it.

Per trial, for each margin (the system's ``margin_names``) and the reward, over the N landings:

* ``cvar == 0``: the worst case, the smallest value;
* ``0 < cvar <= 1``: CVaR_α with α = ``cvar``, the mean of the k = max(1, ⌈αN⌉) smallest values
  (:func:`cvar`; α = 1 is the mean, α ≤ 1/N the worst case). Margins are maximised, so the low tail is
  the risky one.

Those values are the trial's objectives; its one constraint is ``success``: ``min_success − rate ≤ 0``,
``rate`` the share of the N landings whose every constraint is ≤ 0 (what makes a one-condition trial
feasible). The default ``min_success = 1``: a set is safe only if it lands every drawn condition,
the one-condition sweep's feasibility over the whole sample; the margins alone do not say it (a
landing can fail by tipping over, bouncing or diverging with both margins positive), so a lower
``min_success`` lets failed landings into the margins' statistic. Each trial records the rate
(``success_rate``), the statistic of each margin under the margin's own name (so the best set, the
verdict and the progress line read them as they read one landing's), the statistic's name
(``robust_statistic``) and every landing's outcome (``robust_outcomes``: per condition its safety,
failure reason, margins, reward and constraints).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from fllwr_gym.parallel import parallel_map
from fllwr_gym.registry import get_system
from fllwr_gym.task import ConditionSpace, Landing, LandingSystem
from fllwr_gym.tuning.part import TunableSystem

__all__ = [
    "CONDITIONS_ATTR",
    "DIGEST_ATTR",
    "OUTCOMES_ATTR",
    "STATISTIC_ATTR",
    "SUCCESS_CONSTRAINT",
    "SUCCESS_RATE_ATTR",
    "RobustObjective",
    "RobustResult",
    "conditions_digest",
    "cvar",
    "evaluate",
    "land_all",
    "tail_size",
]

SUCCESS_RATE_ATTR = "success_rate"
"""Trial user attribute: the share of the N landings that succeeded (every constraint ≤ 0)."""
OUTCOMES_ATTR = "robust_outcomes"
"""Trial user attribute: ``{key: [value of each condition]}`` (``safe``, ``failure_reason``, the margins,
``reward``, ``constraint_NAME``), in the order of the study's ``robust_conditions``."""
STATISTIC_ATTR = "robust_statistic"
"""Trial user attribute: the statistic of the margins, ``"worst case"`` or ``"CVaR 0.25"``."""
DIGEST_ATTR = "robust_conditions_digest"
"""Trial user attribute: :func:`conditions_digest` of the conditions the trial landed."""
CONDITIONS_ATTR = "robust_conditions"
"""Study user attribute: the N drawn conditions (the system's dict form), in landing order."""
SUCCESS_CONSTRAINT = "success"
"""The name of a robust trial's one constraint, ``min_success − success rate``."""

_SLACK = 1e-9
"""Absorbs float rounding of αN in ⌈αN⌉ (α = 0.3, N = 10: 3.0000000000000004 counts as 3)."""


def tail_size(n: int, alpha: float) -> int:
    """k = max(1, ⌈αN⌉), the number of lowest values CVaR_α averages (α = 0: 1, the worst case)."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0, 1], got {alpha!r}")
    return min(n, max(1, math.ceil(alpha * n - _SLACK)))


def cvar(values: Sequence[float], alpha: float) -> float:
    """CVaR_α of ``values`` as a lower tail: the mean (``math.fsum`` / k) of the k = :func:`tail_size`
    smallest values; α = 0 gives the smallest, α = 1 the mean. The mean is kept within those values'
    lowest and highest (the division can round past them: three 0.788 give 0.7879999999999999), so
    the worst case ≤ CVaR_α ≤ the mean holds in floats as it does in reals. ``ValueError`` for no
    values or a NaN."""
    xs = [float(v) for v in values]
    if not xs:
        raise ValueError("cvar of no values")
    if any(math.isnan(x) for x in xs):
        raise ValueError(f"cvar of values with a NaN: {xs}")
    k = tail_size(len(xs), alpha)
    tail = sorted(xs)[:k]
    return min(max(math.fsum(tail) / k, tail[0]), tail[-1])


def _ranges_tuple(ranges: Any) -> tuple[tuple[str, float, float], ...]:
    items = ranges.items() if isinstance(ranges, Mapping) else ((r[0], (r[1], r[2])) for r in ranges)
    out = []
    for name, bounds in items:
        if not isinstance(name, str) or len(bounds) != 2:
            raise ValueError(f"robust ranges must be {{field: (low, high)}}, got {name!r}: {bounds!r}")
        low, high = (float(b) for b in bounds)
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ValueError(f"robust range of {name} must be finite with low <= high, got {(low, high)}")
        out.append((name, low, high))
    names = [name for name, _, _ in out]
    if len(set(names)) != len(names):
        raise ValueError(f"robust ranges name a field twice: {names}")
    return tuple(sorted(out))


@dataclass(frozen=True)
class RobustObjective:
    """What a robust study optimises over (module docstring): ``n`` conditions drawn with ``seed`` from
    ``ranges`` (a ``{field: (low, high)}`` mapping, kept sorted by field), the statistic ``cvar`` (0:
    the worst case, else CVaR_α) and the success rate a feasible set needs, ``min_success``."""

    ranges: Any
    n: int
    seed: int = 0
    cvar: float = 0.0
    min_success: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "ranges", _ranges_tuple(self.ranges))
        if not self.ranges:
            raise ValueError("a robust objective needs at least one condition range")
        if isinstance(self.n, bool) or not isinstance(self.n, int) or self.n < 1:
            raise ValueError(f"robust n (conditions per trial) must be an int >= 1, got {self.n!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"robust seed must be an int, got {self.seed!r}")
        if not 0.0 <= self.cvar <= 1.0:
            raise ValueError(f"cvar (alpha) must be in [0, 1] (0: the worst case), got {self.cvar!r}")
        if not 0.0 <= self.min_success <= 1.0:
            raise ValueError(f"min_success must be in [0, 1], got {self.min_success!r}")
        object.__setattr__(self, "cvar", float(self.cvar))
        object.__setattr__(self, "min_success", float(self.min_success))

    @property
    def range_map(self) -> dict[str, tuple[float, float]]:
        return {name: (low, high) for name, low, high in self.ranges}

    @property
    def statistic(self) -> str:
        """``"worst case"`` or ``"CVaR 0.25"``."""
        return "worst case" if self.cvar == 0.0 else f"CVaR {self.cvar:g}"

    def aggregate(self, values: Sequence[float]) -> float:
        return cvar(values, self.cvar)

    def space(self, system: LandingSystem[Any, Any, Any]) -> ConditionSpace[Any]:
        """The system's condition sampler over :attr:`ranges` (``ValueError`` naming a field it lacks)."""
        try:
            return system.condition_space(self.range_map)
        except ValueError as error:
            raise ValueError(f"robust ranges: {error}") from None

    def draw(self, system: LandingSystem[Any, Any, Any], base: Any) -> list[Any]:
        """The ``n`` conditions, drawn in order with ``numpy.random.default_rng(seed)``: each is ``base``
        with the ranged fields replaced; the same list every time (common random numbers)."""
        space = self.space(system)
        rng = np.random.default_rng(self.seed)
        return [space.sample(rng, base) for _ in range(self.n)]

    def describe(self) -> str:
        ranges = " ".join(f"{name}={low:g}:{high:g}" for name, low, high in self.ranges)
        return (
            f"{self.n} conditions of {ranges} (seed {self.seed}), the {self.statistic} of each margin, "
            f"success rate >= {100 * self.min_success:g} %"
        )

    def to_attrs(self) -> dict[str, Any]:
        return {
            "ranges": {name: [low, high] for name, low, high in self.ranges},
            "n": self.n,
            "seed": self.seed,
            "cvar": self.cvar,
            "min_success": self.min_success,
        }

    @classmethod
    def from_attrs(cls, attrs: Mapping[str, Any]) -> RobustObjective:
        return cls(
            ranges={name: tuple(bounds) for name, bounds in attrs["ranges"].items()},
            n=int(attrs["n"]),
            seed=int(attrs["seed"]),
            cvar=float(attrs["cvar"]),
            min_success=float(attrs["min_success"]),
        )


def conditions_json(system: TunableSystem[Any, Any, Any], conditions: Sequence[Any]) -> list[Any]:
    """The conditions in the system's dict form, as JSON gives them back (tuples as lists)."""
    return json.loads(json.dumps([system.forms.conditions_to_dict(c) for c in conditions]))


def conditions_digest(system: TunableSystem[Any, Any, Any], conditions: Sequence[Any]) -> str:
    """SHA-256 (first 16 hex digits) of the conditions' dict forms at repr precision, in order."""
    text = json.dumps(conditions_json(system, conditions), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=4)
def _lander(system_name: str, options: Any, margin: float = 0.0) -> Any:
    system = get_system(system_name)
    return (replace(system, margin=margin) if margin != 0.0 else system).tuning.lander(options)


def _land(system_name: str, options: Any, margin: float, params: Any, conditions: Any) -> Landing[Any]:
    landing = _lander(system_name, options, margin)(conditions, params)
    return replace(landing, result=None)  # the time series stay in the worker (MB each)


def land_all(
    system_name: str,
    options: Any,
    params: Any,
    conditions: Sequence[Any],
    n_workers: int = 1,
    *,
    margin: float = 0.0,
    executor: Executor | None = None,
) -> list[Landing[Any]]:
    """``params`` landed in each of ``conditions`` by the system's sweep lander (with the design
    ``margin``), on ``n_workers`` processes (:func:`~fllwr_gym.parallel.parallel_map`; 1: in this process;
    ``executor``: through that :class:`concurrent.futures.Executor` instead), in order, each
    :class:`~fllwr_gym.task.Landing` without its time series."""
    land = functools.partial(_land, system_name, options, margin, params)
    return parallel_map(land, conditions, n_workers, what="landing", executor=executor)


@dataclass(frozen=True)
class RobustResult:
    """One trial's N landings summed up: the statistic of each margin and of the reward (``values``), the
    success rate, the ``success`` constraint and the per-condition ``outcomes``."""

    values: dict[str, float]
    success_rate: float
    constraints: dict[str, float]
    outcomes: dict[str, list[Any]]


def evaluate(
    robust: RobustObjective, landings: Sequence[Landing[Any]], margin_names: Sequence[str]
) -> RobustResult:
    """The statistic (:meth:`RobustObjective.aggregate`) of each of ``margin_names`` and of the reward
    over ``landings``, the share that succeeded (every constraint ≤ 0) and each landing's outcome."""
    safe = [landing.safe for landing in landings]
    outcomes: dict[str, list[Any]] = {
        "safe": safe,
        "failure_reason": [str(landing.metrics.get("failure_reason") or "") for landing in landings],
    }
    for name in margin_names:
        outcomes[name] = [float(landing.metrics[name]) for landing in landings]
    outcomes["reward"] = [float(landing.reward) for landing in landings]
    for name in landings[0].constraints:
        outcomes[f"constraint_{name}"] = [float(landing.constraints[name]) for landing in landings]
    values = {name: robust.aggregate(outcomes[name]) for name in (*margin_names, "reward")}
    rate = sum(safe) / len(safe)
    return RobustResult(values, rate, {SUCCESS_CONSTRAINT: robust.min_success - rate}, outcomes)
