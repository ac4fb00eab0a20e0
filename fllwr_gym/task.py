"""One shape for every landing system: conditions → parameters → a landing with metrics, constraints, reward.

The FLLWR of seed 000 (:class:`fllwr_gym.fllwr.system.FllwrSystem`) and the impedance lander of seed 001
(:class:`fllwr_gym.impedance_leg.system.ImpedanceSystem`) both implement :class:`LandingSystem`; the env
(:class:`fllwr_gym.envs.base.ConditionToParamsEnv`), the sweeps, the atlas and the robustness runs only
use that protocol. Its pieces:

* the **parameters** and their space, a :class:`BoxParameterSpace` built from the ``param`` ranges of
  the parameter dataclass (names, bounds, the map onto actions in [−1, 1]ⁿ, ``values`` / ``from_values``
  for Optuna): both systems' is the one :class:`~fllwr_gym.parameter_space.ParameterSpace`, given
  their differences as data;
* the **conditions** and their space, a :class:`ConditionSpace` (the one condition sampler and
  normaliser: uniform or log-uniform draws, observations in [−1, 1]);
* :meth:`LandingSystem.land` ``(conditions, params) -> Landing``: the metrics of one landing, its
  constraints (≤ 0 feasible) and its reward terms and reward, with the options the system was made with;
* :func:`condition_ranges`: the one check of a ``{field: (low, high)}`` mapping of varied conditions.

The rest a front needs of a system it reaches through a part the front's own protocol names: the dict
forms of files and studies (``system.forms``, :class:`fllwr_gym.param_sets.SystemForms`), the env's
condition handling (``system.env``, :class:`fllwr_gym.envs.base.EnvConditions`), the tuning tools'
(``system.tuning``, :class:`fllwr_gym.tuning.part.TuningPart`) and the command lines' words
(``system.presentation``, :class:`fllwr_gym.tuning.part.Presentation`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from fllwr_gym.parameter_space import LOG_DECADE
from fllwr_gym.provenance import ParamInfo, check_type

__all__ = [
    "BoxParameterSpace",
    "ConditionRange",
    "ConditionSpace",
    "Landing",
    "LandingSystem",
    "RangeField",
    "condition_ranges",
    "constraints_met",
]

P = TypeVar("P")
"""A parameter set (``ComplianceParams``, ``ImpedanceParams``)."""
C = TypeVar("C")
"""Descent conditions (``DescentConditions``, ``ImpedanceConditions``)."""
O = TypeVar("O")  # noqa: E741
"""The options of a landing (``SimulationOptions``, ``EnvOptions``)."""


def constraints_met(constraints: Mapping[str, float]) -> bool:
    """Whether a landing with these constraint values is safe: every one ≤ 0 (the contract every front
    shares)."""
    return all(v <= 0.0 for v in constraints.values())


@dataclass(frozen=True)
class Landing(Generic[P]):
    """One landing as the env and the tuning tools see it."""

    metrics: dict[str, Any]
    reward_terms: dict[str, float]
    reward: float
    constraints: dict[str, float]
    """``{name: value}``, ≤ 0 feasible, in the system's ``constraint_names`` order."""
    params: P
    """The set actually landed (the impedance lander: rounded through its float32 action)."""
    action: list[float] | None = None
    """The action that landed it, where the landed set is the suggested one rounded through an action."""
    result: Any = None
    """The simulator's own result (time series included), for replays and plots."""

    @property
    def safe(self) -> bool:
        """Every constraint ≤ 0 (:func:`constraints_met`)."""
        return constraints_met(self.constraints)


@runtime_checkable
class BoxParameterSpace(Protocol[P]):
    """The tuned fields of a parameter set and their map onto a box [−1, 1]ⁿ (the rest at ``base``); its
    one implementation is :class:`~fllwr_gym.parameter_space.ParameterSpace`."""

    names: tuple[str, ...]
    base: P

    def __len__(self) -> int: ...

    def bounds(self, name: str) -> tuple[float, float, bool]:
        """(low, high, log-scaled) of a tuned field."""
        ...

    def to_params(self, action: Any) -> P: ...

    def to_action(self, params: P) -> NDArray[np.float32]: ...

    def from_values(self, values: Mapping[str, float]) -> P: ...

    def values(self, params: P) -> dict[str, float]: ...


@dataclass(frozen=True)
class ConditionRange:
    """The range of one varied condition field: drawn uniformly (``log``: log-uniformly), observed as
    ``components`` (one per drawn value; several for a tuple field such as ``foot_offsets``)."""

    name: str
    low: float
    high: float
    log: bool
    components: tuple[str, ...] = ()
    integer: bool = False
    """Drawn as a whole number (``terrain_seed``)."""

    def __post_init__(self) -> None:
        if not self.components:
            object.__setattr__(self, "components", (self.name,))

    def draw(self, rng: np.random.Generator) -> float | tuple[float, ...]:
        low, high = self.low, self.high
        draws = []
        for u in rng.uniform(0.0, 1.0, len(self.components)):
            x = float(u)
            value = low * (high / low) ** x if self.log else low + (high - low) * x
            value = min(max(value, low), high)
            if self.integer:
                value = min(max(round(value), math.ceil(low)), math.floor(high))
            draws.append(value)
        return tuple(draws) if len(draws) > 1 else draws[0]

    def normalise(self, value: float) -> float:
        """``value`` mapped from [low, high] onto [−1, 1] (0 for a fixed range)."""
        low, high = self.low, self.high
        if high == low:
            return 0.0
        if self.log:
            return 2.0 * math.log(value / low) / math.log(high / low) - 1.0
        return 2.0 * (value - low) / (high - low) - 1.0


class ConditionSpace(Generic[C]):
    """The one condition sampler and normaliser of the envs.

    ``ranges``: the varied fields, in observation order; ``flatten(conditions)``: every observable value
    by component name; ``replace(base, {name: value})``: ``base`` with drawn fields replaced;
    ``tolerance``: relative slack of the range check (float rounding of a value given at a bound);
    ``hidden``: names of ``ranges`` drawn but left out of the observation (hidden context: their values
    unchecked, as every field no range names)."""

    def __init__(
        self,
        ranges: Sequence[ConditionRange],
        flatten: Callable[[C], Mapping[str, float]],
        replace: Callable[[C, Mapping[str, Any]], C],
        tolerance: float = 0.0,
        hint: str = "",
        hidden: Sequence[str] = (),
    ) -> None:
        self.ranges = tuple(ranges)
        self.flatten = flatten
        self.replace = replace
        self.tolerance = tolerance
        self.hint = hint
        if isinstance(hidden, str) or not all(isinstance(name, str) for name in hidden):
            raise ValueError(f"hidden must be a sequence of condition names, got {hidden!r}")
        names = [r.name for r in self.ranges]
        unknown = sorted(set(hidden) - set(names))
        if unknown:
            raise ValueError(f"hidden names {unknown}, which no condition range varies; varied: {names}")
        self.hidden = tuple(name for name in names if name in set(hidden))
        self.observed = tuple(r for r in self.ranges if r.name not in self.hidden)
        """The ranges observed, in observation order."""
        self.observation_names = tuple(c for r in self.observed for c in r.components)

    def with_hidden(self, hidden: Sequence[str]) -> ConditionSpace[C]:
        """The same space with ``hidden`` drawn but not observed."""
        return ConditionSpace(self.ranges, self.flatten, self.replace, self.tolerance, self.hint, hidden)

    def unobserved_changes(self, conditions: C, base: C) -> dict[str, float]:
        """``{component name: value}`` of every value of ``conditions`` that the observation leaves out
        and that differs from ``base``'s (a hidden range's draw, or a field set at ``reset``)."""
        observed = set(self.observation_names)
        values, reference = self.flatten(conditions), self.flatten(base)
        return {
            name: value
            for name, value in values.items()
            if name not in observed and value != reference.get(name)
        }

    def __len__(self) -> int:
        return len(self.observation_names)

    def sample(self, rng: np.random.Generator, base: C) -> C:
        """Conditions drawn with ``rng``: each range in order, the other fields from ``base``."""
        return self.replace(base, {r.name: r.draw(rng) for r in self.ranges})

    def observe(self, conditions: C) -> NDArray[np.float32]:
        """The normalised observation of ``conditions`` (order ``observation_names``), in [−1, 1];
        ``ValueError`` naming an observed value outside its range."""
        values = self.flatten(conditions)
        obs = np.empty(len(self.observation_names), dtype=np.float64)
        i = 0
        for r in self.observed:
            slack_low, slack_high = self.tolerance * abs(r.low), self.tolerance * abs(r.high)
            for name in r.components:
                v = values[name]
                if not r.low - slack_low <= v <= r.high + slack_high:
                    where = f"the env's range [{r.low}, {r.high}]{self.hint}"
                    raise ValueError(f"condition {name} = {v!r} lies outside {where}")
                obs[i] = r.normalise(v)
                i += 1
        return np.clip(obs, -1.0, 1.0).astype(np.float32)


class LandingSystem(Protocol[C, P, O]):
    """The landing of a system: its conditions, parameters and options, and one landing of them (see the
    module docstring).

    An instance carries its options (:attr:`options`); :meth:`with_options` gives one with others. What
    a front needs beyond the landing (files, the env, tuning, presentation) it reaches through a part of
    the system that the front's own protocol names (``system.forms``, ``.env``, ``.tuning``,
    ``.presentation``)."""

    name: str
    """The ``--system`` name."""
    options: O
    constraint_names: tuple[str, ...]
    """The keys of :attr:`Landing.constraints` (≤ 0 feasible)."""

    def with_options(self, options: O) -> LandingSystem[C, P, O]: ...

    def default_conditions(self) -> C: ...

    def default_base(self) -> P: ...

    def default_options(self) -> O: ...

    def space(self, tuned: Sequence[str], base: P) -> BoxParameterSpace[P]: ...

    def condition_space(self, ranges: Any = None) -> ConditionSpace[C]:
        """The conditions drawn and observed (None: the env's defaults). ``ranges``: a ``{field: (low,
        high)}`` mapping of condition fields, every system (only those fields drawn, the rest from the
        base: what ``--ranges`` gives the policy and the robust sweeps; ``ValueError`` naming an unknown
        field or a bound outside the field's admissible range, :func:`condition_ranges`); the impedance
        lander also takes its env's ``ConditionBounds``."""
        ...

    def land(self, conditions: C, params: P) -> Landing[P]: ...


@dataclass(frozen=True)
class RangeField:
    """What :func:`condition_ranges` checks a ``(low, high)`` of one condition name against."""

    declared: str
    """The declaration named in messages (``DescentConditions.payload``, ``Faults.latency``)."""
    info: ParamInfo
    """The field's ``param`` declaration: its admissible range and unit."""
    components: tuple[str, ...] = ()
    """The observed names of its drawn values (empty: the name itself)."""
    integer: bool = False
    """Drawn as a whole number."""
    log: bool | None = None
    """None: log-scaled where low > 0 and high / low spans :data:`LOG_DECADE`; True / False: the
    system's own rule for the field (True only where low > 0)."""


def condition_ranges(ranges: object, fields: Mapping[str, RangeField], what: str) -> list[ConditionRange]:
    """The :class:`ConditionRange` of each entry of ``{name: (low, high)}``, in ``fields`` order: ``ranges``
    a non-empty mapping of names of ``fields``, each bound a real number, finite, low <= high and within
    the field's admissible range (``ValueError`` naming the entry; ``what``: the conditions' type name)."""
    if not isinstance(ranges, Mapping) or not ranges:
        raise ValueError(
            f"condition_ranges must map at least one {what} field to (low, high), got {ranges!r}"
        )
    out = {}
    for name, bounds in ranges.items():
        if name not in fields:
            raise ValueError(f"condition_ranges names unknown {what} field {name!r}; known: {sorted(fields)}")
        if not isinstance(bounds, tuple | list | np.ndarray) or len(bounds) != 2:
            raise ValueError(f"condition_ranges[{name!r}] must be (low, high), got {bounds!r}")
        low, high = (check_type(f"condition_ranges[{name!r}]", float, b) for b in bounds)
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ValueError(
                f"condition_ranges[{name!r}] must be finite (low, high) with low <= high, got {bounds!r}"
            )
        field = fields[name]
        info = field.info
        too_low = info.low is not None and (low < info.low or (low == info.low and not info.low_inclusive))
        if too_low or (info.high is not None and high > info.high):
            raise ValueError(
                f"condition_ranges[{name!r}] = {(low, high)} leaves {field.declared}'s admissible "
                f"range [{info.low}, {info.high}] {info.unit}"
            )
        if field.log is None:
            log = bool(low > 0.0 and high / low >= LOG_DECADE)
        else:
            log = field.log and low > 0.0
        out[name] = ConditionRange(
            name, low, high, log=log, components=field.components, integer=field.integer
        )
    return [out[name] for name in fields if name in out]
