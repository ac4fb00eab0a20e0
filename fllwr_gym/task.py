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
* the dict forms of conditions, parameters and options (study attributes, parameter-set files).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "BoxParameterSpace",
    "ConditionRange",
    "ConditionSpace",
    "Landing",
    "LandingSystem",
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
    ``tolerance``: relative slack of the range check (float rounding of a value given at a bound)."""

    def __init__(
        self,
        ranges: Sequence[ConditionRange],
        flatten: Callable[[C], Mapping[str, float]],
        replace: Callable[[C, Mapping[str, Any]], C],
        tolerance: float = 0.0,
        hint: str = "",
    ) -> None:
        self.ranges = tuple(ranges)
        self.flatten = flatten
        self.replace = replace
        self.tolerance = tolerance
        self.hint = hint
        self.observation_names = tuple(c for r in self.ranges for c in r.components)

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
        for r in self.ranges:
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
    """What the env and the tuning tools need of a landing system (see the module docstring).

    An instance carries its options (:attr:`options`); :meth:`with_options` gives one with others."""

    name: str
    """The ``--system`` name."""
    env_id: str
    """The Gymnasium id of its env."""
    options: O
    objective_names: Mapping[str, tuple[str, ...]]
    """The values of each objective mode (``"margins"``, ``"reward"``), all maximised."""
    margin_names: tuple[str, ...]
    constraint_names: tuple[str, ...]
    summary_metrics: tuple[str, ...]
    axes: tuple[str, ...]
    """The condition fields an atlas grid spans (the first is the descent velocity)."""
    presets: Mapping[str, C]
    """Named descent conditions (``--preset``); may be empty."""
    rounds_params: bool
    """Whether a landed set is the suggested one rounded through the float32 action (the study then
    records the landed set, its action and the reward)."""
    replays: bool
    """Whether :meth:`replay` gives a time series to plot (the base-vs-best landing comparison)."""
    parameter_ratios: tuple[tuple[str, str], ...]
    """(numerator, denominator) parameter pairs whose ratios the atlas also plots; may be empty."""

    def atlas_title(self, criteria: Mapping[str, Any]) -> str:
        """The atlas figure's title, given the saved options' ``criteria`` (empty if it has none)."""
        ...

    def with_options(self, options: O) -> LandingSystem[C, P, O]: ...

    def default_conditions(self) -> C: ...

    def default_base(self) -> P: ...

    def default_tuned(self) -> tuple[str, ...]: ...

    def default_options(self) -> O: ...

    def space(self, tuned: Sequence[str], base: P) -> BoxParameterSpace[P]: ...

    def condition_space(self, ranges: Any = None) -> ConditionSpace[C]:
        """The conditions drawn and observed (None: the env's defaults). ``ranges``: a ``{field: (low,
        high)}`` mapping of condition fields, every system (only those fields drawn, the rest from the
        base: what ``--ranges`` gives the policy and the robust sweeps; ``ValueError`` naming an unknown
        field or a bound outside the field's admissible range); the impedance lander also takes its
        env's ``ConditionBounds``."""
        ...

    def coerce_conditions(self, value: object, base: C) -> C:
        """Conditions from a value given to ``reset`` (an instance, a preset name, a dict of fields)."""
        ...

    def condition_info(self, conditions: C) -> dict[str, float]:
        """The conditions as ``info`` reports them (``condition_<name>``, without the prefix)."""
        ...

    def land(self, conditions: C, params: P) -> Landing[P]: ...

    def lander(self, options: O) -> Callable[[C, P], Landing[P]]: ...

    def replay(self, conditions: C, params: P) -> Any: ...

    def check(self, conditions: object, base: object, options: object) -> None: ...

    def conditions_to_dict(self, conditions: C) -> dict[str, Any]: ...

    def conditions_from_dict(self, values: Mapping[str, Any]) -> C: ...

    def params_to_dict(self, params: P) -> dict[str, Any]: ...

    def params_from_dict(self, values: Mapping[str, Any], fill_from_base: bool = False) -> P: ...

    def options_to_dict(self, options: O) -> dict[str, Any]: ...

    def options_from_dict(self, values: Mapping[str, Any]) -> O: ...

    def options_from_flags(
        self,
        duration: float | None = None,
        start: str | None = None,
        torque_limit: float | None = None,
        bounce_limit: float | None = None,
    ) -> O:
        """The options of the command lines' flags (None: the default; a flag the system has no use for
        is ignored)."""
        ...

    def with_axes(self, base: C, values: Mapping[str, Any]) -> C:
        """``base`` with the fields in ``values`` replaced (flat names: the atlas axes, ``--vz``'s field,
        ``ground_stiffness``, ...)."""
        ...

    def axis_values(self, conditions: C) -> dict[str, float]: ...

    def velocity_limits(self) -> tuple[float, float]: ...

    def describe(self, conditions: C) -> str: ...

    def summary(self, metrics: Mapping[str, Any]) -> str: ...
