"""The FLLWR of seed 000 as a :class:`~fllwr_gym.task.LandingSystem`.

One landing is :func:`~fllwr_gym.simulate_landing`; its reward and constraints are those of
:mod:`fllwr_gym.fllwr.objectives`; the parameters are the tuned :class:`ComplianceParams` fields
(:func:`~fllwr_gym.fllwr.spaces.compliance_space`), the conditions the ``DescentConditions`` fields
that ``condition_ranges`` varies (:data:`~fllwr_gym.fllwr.spaces.DEFAULT_CONDITION_RANGES`).

Its parts, one per front: ``forms`` (:class:`~fllwr_gym.fllwr.forms.FllwrForms`), ``env``
(:class:`~fllwr_gym.fllwr.spaces.FllwrEnv`), ``tuning`` (:class:`FllwrTuning`) and ``presentation``
(:class:`~fllwr_gym.fllwr.presentation.FllwrPresentation`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from fllwr_gym.fllwr.forms import FllwrForms
from fllwr_gym.fllwr.objectives import (
    CONSTRAINT_NAMES,
    RewardWeights,
    check_margin,
    landing_constraints,
    landing_reward,
    total_reward,
)
from fllwr_gym.fllwr.params import BASELINE_PARAMS, ComplianceParams, DescentConditions, RobotParams
from fllwr_gym.fllwr.presentation import FllwrPresentation
from fllwr_gym.fllwr.simulation.simulate import LandingResult, SimulationOptions, simulate_landing
from fllwr_gym.fllwr.spaces import (
    DEFAULT_CONDITION_RANGES,
    DEFAULT_TUNED,
    FllwrEnv,
    coerce_condition_ranges,
    compliance_space,
    condition_values,
    replace_conditions,
)
from fllwr_gym.parameter_space import ParameterSpace
from fllwr_gym.provenance import param_info
from fllwr_gym.task import ConditionSpace, Landing

__all__ = ["FllwrSystem", "FllwrTuning"]


@dataclass(frozen=True)
class FllwrSystem:
    """The FLLWR: :func:`~fllwr_gym.simulate_landing` with ``options`` on ``robot``, rewarded with
    ``reward_weights``; margins (torque margin, height margin); ``margin``: the design margin its
    constraints require (:func:`~fllwr_gym.fllwr.objectives.landing_constraints`, 0 by default)."""

    options: SimulationOptions = field(default_factory=SimulationOptions)
    robot: RobotParams = field(default_factory=RobotParams)
    reward_weights: RewardWeights = field(default_factory=RewardWeights)
    margin: float = 0.0

    name: ClassVar[str] = "fllwr"
    constraint_names: ClassVar[tuple[str, ...]] = CONSTRAINT_NAMES
    forms: ClassVar[FllwrForms] = FllwrForms()
    env: ClassVar[FllwrEnv] = FllwrEnv()
    presentation: ClassVar[FllwrPresentation] = FllwrPresentation()

    def __post_init__(self) -> None:
        object.__setattr__(self, "margin", check_margin(self.margin))
        if not isinstance(self.robot, RobotParams):
            raise ValueError(f"robot must be a RobotParams, got {type(self.robot).__name__}")
        if not isinstance(self.reward_weights, RewardWeights):
            raise ValueError(
                f"reward_weights must be a RewardWeights, got {type(self.reward_weights).__name__}"
            )

    @property
    def tuning(self) -> FllwrTuning:
        return FllwrTuning(self)

    def with_options(self, options: SimulationOptions) -> FllwrSystem:
        return dataclasses.replace(self, options=options)

    def default_conditions(self) -> DescentConditions:
        return DescentConditions()

    def default_base(self) -> ComplianceParams:
        return BASELINE_PARAMS

    def default_options(self) -> SimulationOptions:
        return SimulationOptions()

    def space(
        self,
        tuned: Sequence[str],
        base: ComplianceParams,
        ranges: Mapping[str, tuple[float, float]] | None = None,
    ) -> ParameterSpace:
        return compliance_space(tuple(tuned), base, ranges)

    def condition_space(
        self, ranges: Mapping[str, tuple[float, float]] | None = None
    ) -> ConditionSpace[DescentConditions]:
        return ConditionSpace(
            coerce_condition_ranges(DEFAULT_CONDITION_RANGES if ranges is None else ranges),
            condition_values,
            replace_conditions,
            hint="; widen condition_ranges to observe it",
        )

    def land(self, conditions: DescentConditions, params: ComplianceParams) -> Landing[ComplianceParams]:
        result = simulate_landing(conditions, params, self.robot, self.options)
        metrics = result.metrics
        terms = self.reward_terms(metrics)
        constraints = self.constraints(metrics)
        return Landing(metrics, terms, total_reward(terms), constraints, params, result=result)

    def constraints(self, metrics: Mapping[str, Any]) -> dict[str, float]:
        """The constraint values of a landing's metrics under this system's IDU ratings and margin (what
        :meth:`land` records)."""
        return landing_constraints(
            metrics,
            torque_limit=self.robot.torque_limit,
            speed_limit=self.robot.speed_limit,
            margin=self.margin,
        )

    def reward_terms(self, metrics: Mapping[str, Any]) -> dict[str, float]:
        """The reward terms of a landing's metrics under this system's weights and IDU limit (what
        :meth:`land` scores; also for landings recorded elsewhere, e.g. an atlas's trials)."""
        return landing_reward(metrics, self.reward_weights, torque_limit=self.robot.torque_limit)


@dataclass(frozen=True)
class FllwrTuning:
    """What the sweeps, the atlas and the robustness runs need of ``system`` beyond its landing
    (:class:`fllwr_gym.tuning.part.TuningPart`)."""

    system: FllwrSystem

    objective_names: ClassVar[Mapping[str, tuple[str, ...]]] = {
        "margins": ("torque_margin", "height_margin"),
        "reward": ("reward",),
    }
    margin_names: ClassVar[tuple[str, ...]] = ("torque_margin", "height_margin")
    summary_metrics: ClassVar[tuple[str, ...]] = (
        "torque_margin",
        "height_margin",
        "peak_torque",
        "peak_command_torque",
        "min_body_height",
        "max_pitch_deg",
        "max_roll_deg",
        "bounce_height",
        "foot_slip",
        "settling_time",
    )
    axes: ClassVar[tuple[str, ...]] = ("vertical_velocity", "horizontal_velocity", "payload")
    rounds_params: ClassVar[bool] = False
    replays: ClassVar[bool] = True

    def default_tuned(self) -> tuple[str, ...]:
        return DEFAULT_TUNED

    def lander(
        self, options: SimulationOptions
    ) -> Callable[[DescentConditions, ComplianceParams], Landing[ComplianceParams]]:
        """``land`` with ``options`` (reusable)."""
        return self.system.with_options(options).land

    def replay(self, conditions: DescentConditions, params: ComplianceParams) -> LandingResult:
        """The landing's time series (:class:`~fllwr_gym.fllwr.simulation.simulate.LandingResult`)."""
        return simulate_landing(conditions, params, self.system.robot, self.system.options)

    def check(self, conditions: object, base: object, options: object) -> None:
        """Raise ``ValueError`` when a spec's parts are not this system's types."""
        system = self.system
        for what, value, cls in (
            ("conditions", conditions, type(system.default_conditions())),
            ("base", base, type(system.default_base())),
            ("options", options, type(system.default_options())),
        ):
            if not isinstance(value, cls):
                raise ValueError(
                    f"system {system.name!r} needs {what} of type {cls.__name__}, got {type(value).__name__}"
                )

    def with_axes(self, base: DescentConditions, values: Mapping[str, Any]) -> DescentConditions:
        return replace_conditions(base, values)

    def axis_values(self, conditions: DescentConditions) -> dict[str, float]:
        return {axis: float(getattr(conditions, axis)) for axis in self.axes}

    def velocity_limits(self) -> tuple[float, float]:
        info = param_info(DescentConditions, "vertical_velocity")
        return (float(info.low), float(info.high))
