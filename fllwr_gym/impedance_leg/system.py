"""The impedance lander of seed 001 (single leg or tripod) as a
:class:`~fllwr_gym.task.LandingSystem`.

One landing is :func:`~fllwr_gym.impedance_leg.simulate.simulate_impedance_landing`; the reward terms
are ``reward_soft + reward_bounce + reward_torque + reward_failure``, the constraints
``constraint_torque`` and ``constraint_bounce`` (001 Sec. 4: both joint torques under
``Criteria.torque_limit``, the main mass's bounce under ``Criteria.bounce_limit``), the margins
``torque_margin = −constraint_torque / torque_limit`` and ``bounce_margin = −constraint_bounce /
bounce_limit`` (≥ 0 ⇔ within the limit; a failed landing's constraints are ≥ 1, so its margins are < 0).

The parameters are the six of :class:`ImpedanceParams` on a log-scaled box (the one
:class:`~fllwr_gym.parameter_space.ParameterSpace`, :func:`~fllwr_gym.impedance_leg.spaces.impedance_space`:
ranges ``ImpedanceBounds``); the conditions (release velocity, gravity, ground stiffness and damping)
are drawn and observed within ``ConditionBounds`` (velocity linear, the others log-scaled). The action
is float32, so the set a sweep lands is the suggested one rounded through the action (a relative change
of order 1e-7): :meth:`ImpedanceTuning.lander` lands that rounded set and returns it with its action.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from fllwr_gym.impedance_leg.params import (
    CASE_A,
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
from fllwr_gym.impedance_leg.simulate import METRIC_KEYS, ImpedanceLandingResult, simulate_impedance_landing
from fllwr_gym.impedance_leg.spaces import (
    PARAM_NAMES,
    condition_space,
    condition_values,
    impedance_space,
    replace_conditions,
    unnest_ground,
)
from fllwr_gym.parameter_space import ParameterSpace
from fllwr_gym.task import ConditionSpace, Landing

__all__ = [
    "REWARD_TERMS",
    "EnvOptions",
    "ImpedanceEnv",
    "ImpedanceForms",
    "ImpedancePresentation",
    "ImpedanceSystem",
    "ImpedanceTuning",
]

REWARD_TERMS = ("reward_soft", "reward_bounce", "reward_torque", "reward_failure")


def _weight(name: str, value: object) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class EnvOptions:
    """What changes an impedance landing or its reward (the env's keyword arguments of that kind)."""

    sim: SimOptions = field(default_factory=SimOptions)
    """``SimOptions``: timestep, window after touchdown, ground law, ..."""
    criteria: Criteria = field(default_factory=Criteria)
    """``Criteria``: torque limit (100 N·m) and bounce limit (0.8 m) of 001 Sec. 4."""
    soft_weight: float = 1.0
    bounce_weight: float = 1.0
    torque_weight: float = 0.1
    failure_penalty: float = 10.0

    def __post_init__(self) -> None:
        if not isinstance(self.sim, SimOptions):
            raise ValueError(f"EnvOptions.sim must be a SimOptions, got {self.sim!r}")
        if not isinstance(self.criteria, Criteria):
            raise ValueError(f"EnvOptions.criteria must be a Criteria, got {self.criteria!r}")
        for name in ("soft_weight", "bounce_weight", "torque_weight", "failure_penalty"):
            _weight(name, getattr(self, name))

    def env_kwargs(self) -> dict[str, Any]:
        return {
            "options": self.sim,
            "criteria": self.criteria,
            "soft_weight": self.soft_weight,
            "bounce_weight": self.bounce_weight,
            "torque_weight": self.torque_weight,
            "failure_penalty": self.failure_penalty,
        }

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> EnvOptions:
        values = dict(values)
        unknown = sorted(set(values) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"options: unknown EnvOptions fields {unknown}")
        if isinstance(values.get("sim"), Mapping):
            values["sim"] = SimOptions(**values["sim"])
        if isinstance(values.get("criteria"), Mapping):
            values["criteria"] = Criteria(**values["criteria"])
        return cls(**values)


@dataclass(frozen=True)
class ImpedanceSystem:
    """The single leg (``lander`` a ``LegParams``) or the tripod (a ``TripodParams``) with ``options``;
    ``env_id``: the Gymnasium id of its env (``forms.env_id``)."""

    name: str = "impedance-leg"
    env_id: str = "ImpedanceLegLanding-v0"
    lander_params: LegParams | TripodParams = field(default_factory=LegParams)
    options: EnvOptions = field(default_factory=EnvOptions)

    constraint_names: ClassVar[tuple[str, ...]] = ("torque", "bounce")

    def __post_init__(self) -> None:
        if not isinstance(self.lander_params, LegParams | TripodParams):
            raise ValueError(f"lander must be a LegParams or TripodParams, got {self.lander_params!r}")
        if not isinstance(self.options, EnvOptions):
            raise ValueError(f"options must be an EnvOptions, got {self.options!r}")

    @property
    def forms(self) -> ImpedanceForms:
        return ImpedanceForms(self.env_id)

    @property
    def env(self) -> ImpedanceEnv:
        return ImpedanceEnv()

    @property
    def tuning(self) -> ImpedanceTuning:
        return ImpedanceTuning(self)

    @property
    def presentation(self) -> ImpedancePresentation:
        return ImpedancePresentation(self.env_id)

    def with_options(self, options: EnvOptions) -> ImpedanceSystem:
        return dataclasses.replace(self, options=options)

    def default_conditions(self) -> ImpedanceConditions:
        return PAPER_CONDITIONS

    def default_base(self) -> ImpedanceParams:
        return CASE_A

    def default_options(self) -> EnvOptions:
        return EnvOptions()

    def space(
        self, tuned: Sequence[str], base: ImpedanceParams, bounds: ImpedanceBounds | None = None
    ) -> ParameterSpace[ImpedanceParams]:
        return impedance_space(tuple(tuned), base, bounds)

    def condition_space(
        self, ranges: ConditionBounds | Mapping[str, tuple[float, float]] | None = None
    ) -> ConditionSpace[ImpedanceConditions]:
        """The env's conditions (a ``ConditionBounds``, None: the defaults) or, from a ``{field: (low,
        high)}`` mapping, only those fields drawn (:func:`.spaces.condition_space`)."""
        return condition_space(ranges)

    def land(self, conditions: ImpedanceConditions, params: ImpedanceParams) -> Landing[ImpedanceParams]:
        """The landing of exactly ``params`` (the env's step); metrics ``METRIC_KEYS``."""
        o = self.options
        result = simulate_impedance_landing(conditions, params, self.lander_params, o.sim, o.criteria)
        m = result.metrics
        failed = bool(m["failure_reason"])
        bounce = max(float(m["bounce_height"]), 0.0)
        terms = {
            "reward_soft": o.soft_weight if m["success"] else 0.0,
            "reward_bounce": -o.bounce_weight * min(bounce / o.criteria.bounce_limit, 10.0),
            "reward_torque": -o.torque_weight * min(float(m["peak_torque"]) / o.criteria.torque_limit, 10.0),
            "reward_failure": -o.failure_penalty if failed else 0.0,
        }
        reward = 0.0
        for value in terms.values():
            reward += value
        metrics = {key: m[key] for key in METRIC_KEYS}
        constraints = {"torque": metrics["constraint_torque"], "bounce": metrics["constraint_bounce"]}
        return Landing(metrics, terms, float(reward), constraints, params, result=result)


@dataclass(frozen=True)
class ImpedanceForms:
    """The impedance lander's dict forms (:class:`fllwr_gym.param_sets.SystemForms`)."""

    env_id: str

    def conditions_to_dict(self, conditions: ImpedanceConditions) -> dict[str, Any]:
        return dataclasses.asdict(conditions)

    def conditions_from_dict(self, values: Mapping[str, Any]) -> ImpedanceConditions:
        """Conditions from their dict (an old nested ``ground`` dict too)."""
        return ImpedanceConditions(**unnest_ground(values))

    def params_to_dict(self, params: ImpedanceParams) -> dict[str, Any]:
        return dataclasses.asdict(params)

    def params_from_dict(self, values: Mapping[str, Any], fill_from_base: bool = False) -> ImpedanceParams:
        return dataclasses.replace(CASE_A, **values) if fill_from_base else ImpedanceParams(**values)

    def options_to_dict(self, options: EnvOptions) -> dict[str, Any]:
        return dataclasses.asdict(options)

    def options_from_dict(self, values: Mapping[str, Any]) -> EnvOptions:
        return EnvOptions.from_dict(values)


class ImpedanceEnv:
    """The impedance lander's conditions as the env takes and reports them
    (:class:`fllwr_gym.envs.base.EnvConditions`)."""

    def coerce_conditions(self, value: object, base: ImpedanceConditions) -> ImpedanceConditions:
        """Conditions from an instance or a dict (``velocity``, ``height``, ``gravity``, ``ground`` or
        the flat ``ground_stiffness``, ``ground_damping``, ``friction``; the rest from ``base``)."""
        if isinstance(value, ImpedanceConditions):
            return value
        if isinstance(value, dict):
            fields = unnest_ground(value)
            unknown = set(fields) - {f.name for f in dataclasses.fields(ImpedanceConditions)}
            if unknown:
                raise ValueError(f"unknown condition fields {sorted(unknown)}")
            return replace_conditions(base, fields)
        raise ValueError(f"options['conditions'] must be an ImpedanceConditions or a dict, got {value!r}")

    def condition_info(self, conditions: ImpedanceConditions) -> dict[str, float]:
        return condition_values(conditions)


@dataclass(frozen=True)
class ImpedanceTuning:
    """What the sweeps, the atlas and the robustness runs need of ``system`` beyond its landing
    (:class:`fllwr_gym.tuning.part.TuningPart`)."""

    system: ImpedanceSystem

    objective_names: ClassVar[Mapping[str, tuple[str, ...]]] = {
        "margins": ("torque_margin", "bounce_margin"),
        "reward": ("reward",),
    }
    margin_names: ClassVar[tuple[str, ...]] = ("torque_margin", "bounce_margin")
    summary_metrics: ClassVar[tuple[str, ...]] = (
        "torque_margin",
        "bounce_margin",
        "peak_torque_hip",
        "peak_torque_knee",
        "peak_torque",
        "bounce_height",
        "foot_bounce",
        "slip",
        "settled",
    )
    axes: ClassVar[tuple[str, ...]] = ("velocity", "gravity", "ground_stiffness")
    rounds_params: ClassVar[bool] = True
    replays: ClassVar[bool] = False

    def default_tuned(self) -> tuple[str, ...]:
        return PARAM_NAMES

    def check(self, conditions: object, base: object, options: object) -> None:
        for what, value, cls in (
            ("conditions", conditions, ImpedanceConditions),
            ("base", base, ImpedanceParams),
            ("options", options, EnvOptions),
        ):
            if not isinstance(value, cls):
                raise ValueError(
                    f"system {self.system.name!r} needs {what} of type {cls.__name__}, "
                    f"got {type(value).__name__}"
                )

    def replay(self, conditions: ImpedanceConditions, params: ImpedanceParams) -> ImpedanceLandingResult:
        """The landing's time series."""
        system = self.system
        o = system.options
        return simulate_impedance_landing(conditions, params, system.lander_params, o.sim, o.criteria)

    def lander(
        self, options: EnvOptions
    ) -> Callable[[ImpedanceConditions, ImpedanceParams], Landing[ImpedanceParams]]:
        """A sweep's landing with ``options``: the set rounded through the float32 action, landed, with
        the margins added to the metrics and the action recorded."""
        system = self.system.with_options(options)
        space = impedance_space(PARAM_NAMES)
        criteria = options.criteria

        def land(conditions: ImpedanceConditions, params: ImpedanceParams) -> Landing[ImpedanceParams]:
            action = space.to_action(params)
            landing = system.land(conditions, space.to_params(action))
            torque, bounce = (float(landing.constraints[k]) for k in ("torque", "bounce"))
            metrics = {
                **landing.metrics,
                "torque_margin": -torque / criteria.torque_limit,
                "bounce_margin": -bounce / criteria.bounce_limit,
            }
            return dataclasses.replace(
                landing,
                metrics=metrics,
                constraints={"torque": torque, "bounce": bounce},
                action=[float(a) for a in action],
            )

        return land

    def with_axes(self, base: ImpedanceConditions, values: Mapping[str, Any]) -> ImpedanceConditions:
        return replace_conditions(base, values)

    def axis_values(self, conditions: ImpedanceConditions) -> dict[str, float]:
        flat = condition_values(conditions)
        return {axis: flat[axis] for axis in self.axes}

    def velocity_limits(self) -> tuple[float, float]:
        low, high = ConditionBounds().velocity
        return float(low), float(high)


@dataclass(frozen=True)
class ImpedancePresentation:
    """The impedance lander's command-line options and one-line descriptions (it has no presets)."""

    env_id: str

    presets: ClassVar[Mapping[str, ImpedanceConditions]] = {}
    parameter_ratios: ClassVar[tuple[tuple[str, str], ...]] = (("k_fy", "k_fx"), ("b_fy", "b_fx"))
    """001 Fig. 2a plots these ratios of the impedance parameters against the descent velocity."""

    def atlas_title(self, criteria: Mapping[str, Any]) -> str:
        return (
            f"{self.env_id}: best set per release velocity with τ1, τ2 < {criteria['torque_limit']:g} N·m "
            f"and bounce < {criteria['bounce_limit']:g} m (red ×: none found; cf. 001 Fig. 2)"
        )

    def options_from_flags(
        self,
        duration: float | None = None,
        start: str | None = None,
        torque_limit: float | None = None,
        bounce_limit: float | None = None,
    ) -> EnvOptions:
        """The env options of a command line's flags (``duration``: ``SimOptions.window``; torque and
        bounce limits: ``Criteria``; the start is always the release of 001 Sec. 5, so ``start`` is not
        used); the rest at their defaults."""
        options = EnvOptions()
        criteria = options.criteria
        if torque_limit is not None:
            criteria = dataclasses.replace(criteria, torque_limit=torque_limit)
        if bounce_limit is not None:
            criteria = dataclasses.replace(criteria, bounce_limit=bounce_limit)
        sim = options.sim if duration is None else dataclasses.replace(options.sim, window=duration)
        return dataclasses.replace(options, sim=sim, criteria=criteria)

    def describe(self, c: ImpedanceConditions) -> str:
        return (
            f"released from {c.height:g} m at {c.velocity:g} m/s, g {c.gravity:g} m/s², ground "
            f"{c.ground_stiffness:g} N/m, {c.ground_damping:g} N·s/m"
        )

    def summary(self, metrics: Mapping[str, Any]) -> str:
        reason = f", {metrics['failure_reason']}" if metrics.get("failure_reason") else ""
        return (
            f"torque margin {100 * metrics['torque_margin']:.1f} %, bounce margin "
            f"{100 * metrics['bounce_margin']:.1f} %, peak τ1 / τ2 {metrics['peak_torque_hip']:.1f} / "
            f"{metrics['peak_torque_knee']:.1f} N·m, bounce {1e3 * metrics['bounce_height']:.1f} mm{reason}"
        )
