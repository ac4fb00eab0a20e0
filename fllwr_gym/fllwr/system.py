"""The FLLWR of seed 000 as a :class:`~fllwr_gym.task.LandingSystem`.

One landing is :func:`~fllwr_gym.simulate_landing`; its reward and constraints are those of
:mod:`fllwr_gym.fllwr.objectives`; the parameters are the tuned :class:`ComplianceParams` fields
(:class:`~fllwr_gym.parameter_space.ParameterSpace`), the conditions the ``DescentConditions`` fields
that ``condition_ranges`` varies (:data:`DEFAULT_CONDITION_RANGES`).

**Faults as condition fields.** The nested :class:`~fllwr_gym.fllwr.params.faults.Faults` is flat everywhere a
condition is a name: ``faults.<field>`` names a fault field (``condition_ranges={"faults.latency":
(0.0, 0.01)}``, ``--ranges faults.imu_noise=0:0.01``, a reset dict, an atlas axis), observed as
``faults.<field>`` for a scalar and ``faults.<field>.<component>`` for a tuple (one range for all its
values, as ``foot_offsets``: ``faults.idu_scale.leg1_side`` ... ``leg4_rocker``, ``faults.imu_bias.roll``,
``faults.payload_com_offset.x``); ``locked_joints`` (booleans) is set, not drawn. Varied fault fields
follow the ``DescentConditions`` fields, in ``Faults`` field order. :func:`condition_values` (the env's
``info``) lists every fault value so; the dict form of files keeps ``faults`` as one object."""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeVar

import numpy as np

from fllwr_gym.fllwr.objectives import (
    CONSTRAINT_NAMES,
    RewardWeights,
    check_margin,
    landing_constraints,
    landing_reward,
    total_reward,
)
from fllwr_gym.fllwr.params import (
    BASELINE_PARAMS,
    PAPER_CASES,
    ComplianceParams,
    DescentConditions,
    RobotParams,
)
from fllwr_gym.fllwr.params.faults import Faults
from fllwr_gym.fllwr.simulation.simulate import LandingResult, SimulationOptions, simulate_landing
from fllwr_gym.parameter_space import DEFAULT_TUNED, LOG_DECADE, ParameterSpace
from fllwr_gym.provenance import check_type, param_info
from fllwr_gym.task import ConditionRange, ConditionSpace, Landing

__all__ = [
    "DEFAULT_CONDITION_RANGES",
    "FllwrSystem",
    "coerce_condition_ranges",
    "coerce_conditions",
    "coerce_options",
    "condition_values",
    "conditions_from_dict",
    "conditions_to_dict",
    "faults_from_dict",
    "faults_to_dict",
    "options_from_dict",
    "params_from_dict",
    "params_to_dict",
    "replace_conditions",
]

DEFAULT_CONDITION_RANGES: dict[str, tuple[float, float]] = {
    "vertical_velocity": (-3.0, -1.0),
    "horizontal_velocity": (-0.6, 0.6),
    "lateral_velocity": (-0.6, 0.6),
    "payload": (0.0, 140.0),
    "ground_stiffness": (6000.0, 24000.0),
    "ground_damping": (1000.0, 4000.0),
    "friction": (0.5, 1.0),
    "roll": (-0.1, 0.1),
    "pitch": (-0.1, 0.1),
}
"""The descent conditions drawn at ``reset`` by default, ``{DescentConditions field: (low, high)}`` in the
field's unit (m/s, kg, N/m, N·s/m, -, rad); the other fields stay at the paper's vertical case. Assumed:
around 000 Table 3's case (v_z −2.1 m/s, v_x 0.4 m/s, 140 kg, K_g 12000 N/m, B_g 2000 N·s/m), ±50 % in
v_z, up to the paper's 140 kg payload (000 Sec. 2), ground stiffness and damping ×/÷ 2, regolith-like
friction 0.5-1.0, and up to 5.7° of roll and pitch at the start."""

T = TypeVar("T")
_FOOT_FIELDS = tuple(f"foot_offset_{leg}" for leg in range(1, 5))
_FIELDS = {f.name: f for f in dataclasses.fields(DescentConditions)}
_FAULTS = "faults."
_FAULT_FIELDS = {f.name: f for f in dataclasses.fields(Faults)}
_VARIED_FAULTS = tuple(name for name in _FAULT_FIELDS if name != "locked_joints")
"""The fault fields ``condition_ranges`` may vary (every numeric one)."""
_RANGE_NAMES = (*(name for name in _FIELDS if name != "faults"), *(_FAULTS + n for n in _VARIED_FAULTS))
"""Every name ``condition_ranges`` takes, in observation order."""


def condition_values(conditions: DescentConditions) -> dict[str, float]:
    """Every field of ``conditions`` as a flat ``{name: value}`` (``foot_offsets`` as ``foot_offset_1..4``,
    the faults as ``faults.<field>[.<component>]``), in ``DescentConditions`` field order."""
    values = {}
    for name in _FIELDS:
        if name == "foot_offsets":
            values.update(zip(_FOOT_FIELDS, map(float, conditions.foot_offsets), strict=True))
        elif name == "faults":
            values.update({_FAULTS + k: v for k, v in conditions.faults.flat().items()})
        else:
            values[name] = float(getattr(conditions, name))
    return values


def replace_conditions(base: DescentConditions, values: Mapping[str, Any]) -> DescentConditions:
    """``base`` with fields replaced: ``DescentConditions`` fields by name (``faults`` a ``Faults`` or a
    dict of its fields), fault fields also flat as ``faults.<field>[.<component>]``; ``ValueError`` naming
    an unknown name."""
    fields, faults = {}, {}
    for name, value in values.items():
        if name.startswith(_FAULTS):
            faults[name.removeprefix(_FAULTS)] = value
        elif name in _FIELDS:
            fields[name] = value
        else:
            raise ValueError(
                f"unknown DescentConditions field {name!r}; known: {sorted(_FIELDS)} and faults.<field> "
                f"of {sorted(_FAULT_FIELDS)}"
            )
    if isinstance(fields.get("faults"), Mapping):
        fields["faults"] = faults_from_dict(fields["faults"])
    if isinstance(fields.get("foot_offsets"), list | np.ndarray):
        fields["foot_offsets"] = tuple(fields["foot_offsets"])
    if faults:
        fields["faults"] = fields.get("faults", base.faults).replace_flat(faults)
    return dataclasses.replace(base, **fields)


def _range_info(name: str):
    """The ``ParamInfo`` and declared type of a ``condition_ranges`` name."""
    if name.startswith(_FAULTS):
        field = name.removeprefix(_FAULTS)
        return param_info(Faults, field), _FAULT_FIELDS[field].type, f"Faults.{field}"
    return param_info(DescentConditions, name), _FIELDS[name].type, f"DescentConditions.{name}"


def _components(name: str) -> tuple[str, ...]:
    if name == "foot_offsets":
        return _FOOT_FIELDS
    if name.startswith(_FAULTS):
        parts = Faults.components(name.removeprefix(_FAULTS))
        return tuple(f"{name}.{part}" for part in parts) or (name,)
    return (name,)


def coerce_condition_ranges(ranges: object) -> list[ConditionRange]:
    """The :class:`ConditionRange` of each field of ``{field: (low, high)}``, in ``DescentConditions``
    order, each checked against the field's admissible range (``ValueError`` naming it)."""
    if not isinstance(ranges, Mapping) or not ranges:
        raise ValueError(
            f"condition_ranges must map at least one DescentConditions field to (low, high), got {ranges!r}"
        )
    out = {}
    for name, bounds in ranges.items():
        if name not in _RANGE_NAMES:
            raise ValueError(
                f"condition_ranges names unknown DescentConditions field {name!r}; known: "
                f"{sorted(_RANGE_NAMES)}"
            )
        if not isinstance(bounds, tuple | list | np.ndarray) or len(bounds) != 2:
            raise ValueError(f"condition_ranges[{name!r}] must be (low, high), got {bounds!r}")
        low, high = (check_type(f"condition_ranges[{name!r}]", float, b) for b in bounds)
        info, kind, declared = _range_info(name)
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ValueError(
                f"condition_ranges[{name!r}] must be finite (low, high) with low <= high, got {bounds!r}"
            )
        too_low = info.low is not None and (low < info.low or (low == info.low and not info.low_inclusive))
        if too_low or (info.high is not None and high > info.high):
            raise ValueError(
                f"condition_ranges[{name!r}] = {(low, high)} leaves {declared}'s admissible "
                f"range [{info.low}, {info.high}] {info.unit}"
            )
        out[name] = ConditionRange(
            name,
            low,
            high,
            log=bool(low > 0.0 and high / low >= LOG_DECADE),
            components=_components(name),
            integer=kind in (int, "int"),
        )
    return [out[name] for name in _RANGE_NAMES if name in out]


def coerce_conditions(value: object, base: DescentConditions) -> DescentConditions:
    """``DescentConditions`` from an instance, a preset name of ``PAPER_CASES`` or a dict of fields
    replacing ``base``'s."""
    if isinstance(value, DescentConditions):
        return value
    if isinstance(value, str):
        if value not in PAPER_CASES:
            raise ValueError(f"unknown condition preset {value!r}; presets: {sorted(PAPER_CASES)}")
        return PAPER_CASES[value]
    if isinstance(value, Mapping):
        unknown = sorted(k for k in value if k not in _FIELDS and not str(k).startswith(_FAULTS))
        if unknown:
            raise ValueError(f"unknown DescentConditions fields {unknown}")
        return replace_conditions(base, value)
    raise ValueError(
        f"options['conditions'] must be a DescentConditions, a preset name or a dict, got {value!r}"
    )


def coerce_options(options: object) -> SimulationOptions:
    """``SimulationOptions`` from None (the defaults), an instance or a dict of fields."""
    if options is None:
        return SimulationOptions()
    if isinstance(options, SimulationOptions):
        return options
    if isinstance(options, Mapping):
        known = {f.name for f in dataclasses.fields(SimulationOptions)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ValueError(f"unknown SimulationOptions fields {unknown}; known: {sorted(known)}")
        return SimulationOptions(**options)
    raise ValueError(f"sim_options must be a SimulationOptions or a dict, got {options!r}")


def _from_dict(
    cls: type[T], values: object, what: str, *, complete: bool = False, fill: T | None = None
) -> T:
    """``cls(**values)`` with every problem named after ``what`` (the key path, e.g. ``sets[2].params``):
    ``values`` not an object, unknown fields, and (``complete``, no ``fill``) missing ones; the fields'
    own checks (types, ranges) name the field. ``fill``: an instance that supplies missing fields."""
    if not isinstance(values, Mapping):
        raise ValueError(f"{what} must be an object of {cls.__name__} fields, got {values!r}")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise ValueError(f"{what}: unknown {cls.__name__} fields {unknown}; known: {names}")
    missing = [name for name in names if name not in values]
    if complete and missing and fill is None:
        raise ValueError(
            f"{what} is a partial set, missing {missing}: give every field, or fill the missing ones "
            "from the baseline (fill_from_baseline=True, --fill-from-baseline)"
        )
    hints = typing.get_type_hints(cls)
    fields = {
        k: tuple(v) if isinstance(v, list) and typing.get_origin(hints[k]) is tuple else v
        for k, v in values.items()
    }
    try:
        return cls(**fields) if fill is None else dataclasses.replace(fill, **fields)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{what}: {error}") from None


def params_to_dict(params: ComplianceParams) -> dict[str, float]:
    return dataclasses.asdict(params)


def params_from_dict(
    values: Mapping[str, Any], *, fill_from_baseline: bool = False, what: str = "params"
) -> ComplianceParams:
    """A :class:`ComplianceParams` from a dict of all its fields (``ValueError`` naming ``what`` and the
    field otherwise); ``fill_from_baseline``: missing fields take :data:`BASELINE_PARAMS`' values."""
    fill = BASELINE_PARAMS if fill_from_baseline else None
    return _from_dict(ComplianceParams, values, what, complete=True, fill=fill)


def conditions_to_dict(conditions: DescentConditions) -> dict[str, Any]:
    """Every field as JSON values (tuples as lists; ``faults`` as :func:`faults_to_dict`'s object)."""
    values = dataclasses.asdict(conditions)
    values["foot_offsets"] = list(values["foot_offsets"])
    values["faults"] = faults_to_dict(conditions.faults)
    return values


def conditions_from_dict(values: Mapping[str, Any], what: str = "conditions") -> DescentConditions:
    """A :class:`DescentConditions` from a dict of its fields (missing ones: the defaults; ``faults`` an
    object of :class:`~fllwr_gym.fllwr.params.faults.Faults` fields, missing ones the perfect robot's)."""
    if isinstance(values, Mapping) and isinstance(values.get("faults"), Mapping):
        values = {**values, "faults": faults_from_dict(values["faults"], f"{what}.faults")}
    return _from_dict(DescentConditions, values, what)


def faults_to_dict(faults: Faults) -> dict[str, Any]:
    """Every :class:`~fllwr_gym.fllwr.params.faults.Faults` field as JSON values (nested tuples as lists)."""

    def plain(value: Any) -> Any:
        return [plain(v) for v in value] if isinstance(value, tuple) else value

    return {name: plain(getattr(faults, name)) for name in _FAULT_FIELDS}


def faults_from_dict(values: Mapping[str, Any], what: str = "faults") -> Faults:
    """A :class:`~fllwr_gym.fllwr.params.faults.Faults` from a dict of its fields (missing ones: the perfect
    robot's)."""
    return _from_dict(Faults, values, what)


RETIRED_OPTIONS: dict[str, Any] = {"controller": "compiled"}
"""``SimulationOptions`` fields that files and studies of 0.1.0 may hold and that are gone, with the one
value that stays what they meant: ``controller`` (the compiled tick is the only controller; the Python
reference controller is gone)."""


def options_from_dict(values: Mapping[str, Any], what: str = "options") -> SimulationOptions:
    """A :class:`SimulationOptions` from a dict of its fields (missing ones: the defaults); a retired
    field (:data:`RETIRED_OPTIONS`) at the value that remains is dropped, at any other refused."""
    if isinstance(values, Mapping) and RETIRED_OPTIONS.keys() & values.keys():
        for name, kept in RETIRED_OPTIONS.items():
            if name in values and values[name] != kept:
                raise ValueError(
                    f"{what}: {name}={values[name]!r} is no longer available (only {kept!r}, now the "
                    f"only behaviour); the file or study was made by an older fllwr_gym"
                )
        values = {k: v for k, v in values.items() if k not in RETIRED_OPTIONS}
    return _from_dict(SimulationOptions, values, what)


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
    env_id: ClassVar[str] = "FLLWRLanding-v0"
    objective_names: ClassVar[Mapping[str, tuple[str, ...]]] = {
        "margins": ("torque_margin", "height_margin"),
        "reward": ("reward",),
    }
    margin_names: ClassVar[tuple[str, ...]] = ("torque_margin", "height_margin")
    constraint_names: ClassVar[tuple[str, ...]] = CONSTRAINT_NAMES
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
    presets: ClassVar[Mapping[str, DescentConditions]] = PAPER_CASES
    rounds_params: ClassVar[bool] = False
    replays: ClassVar[bool] = True
    parameter_ratios: ClassVar[tuple[tuple[str, str], ...]] = ()

    def atlas_title(self, criteria: Mapping[str, Any]) -> str:
        return "best safe set per descent condition (red ×: no safe set found)"

    def __post_init__(self) -> None:
        object.__setattr__(self, "margin", check_margin(self.margin))
        if not isinstance(self.robot, RobotParams):
            raise ValueError(f"robot must be a RobotParams, got {type(self.robot).__name__}")
        if not isinstance(self.reward_weights, RewardWeights):
            raise ValueError(
                f"reward_weights must be a RewardWeights, got {type(self.reward_weights).__name__}"
            )

    def with_options(self, options: SimulationOptions) -> FllwrSystem:
        return dataclasses.replace(self, options=options)

    # --- the pieces -----------------------------------------------------------------------------------
    def default_conditions(self) -> DescentConditions:
        return DescentConditions()

    def default_base(self) -> ComplianceParams:
        return BASELINE_PARAMS

    def default_tuned(self) -> tuple[str, ...]:
        return DEFAULT_TUNED

    def default_options(self) -> SimulationOptions:
        return SimulationOptions()

    def space(
        self,
        tuned: Sequence[str],
        base: ComplianceParams,
        ranges: Mapping[str, tuple[float, float]] | None = None,
    ) -> ParameterSpace:
        return ParameterSpace(tuple(tuned), base, ranges=ranges or {})

    def condition_space(
        self, ranges: Mapping[str, tuple[float, float]] | None = None
    ) -> ConditionSpace[DescentConditions]:
        return ConditionSpace(
            coerce_condition_ranges(DEFAULT_CONDITION_RANGES if ranges is None else ranges),
            condition_values,
            replace_conditions,
            hint="; widen condition_ranges to observe it",
        )

    def coerce_conditions(self, value: object, base: DescentConditions) -> DescentConditions:
        return coerce_conditions(value, base)

    def condition_info(self, conditions: DescentConditions) -> dict[str, float]:
        return condition_values(conditions)

    def check(self, conditions: object, base: object, options: object) -> None:
        """Raise ``ValueError`` when a spec's parts are not this system's types."""
        _check_types(self, conditions, base, options)

    # --- one landing ----------------------------------------------------------------------------------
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

    def lander(
        self, options: SimulationOptions
    ) -> Callable[[DescentConditions, ComplianceParams], Landing[ComplianceParams]]:
        """``land`` with ``options`` (reusable)."""
        return self.with_options(options).land

    def replay(self, conditions: DescentConditions, params: ComplianceParams) -> LandingResult:
        """The landing's time series (:class:`~fllwr_gym.fllwr.simulation.simulate.LandingResult`)."""
        return simulate_landing(conditions, params, self.robot, self.options)

    # --- dict forms -----------------------------------------------------------------------------------
    def conditions_to_dict(self, conditions: DescentConditions) -> dict[str, Any]:
        return conditions_to_dict(conditions)

    def conditions_from_dict(self, values: Mapping[str, Any]) -> DescentConditions:
        return conditions_from_dict(values)

    def params_to_dict(self, params: ComplianceParams) -> dict[str, Any]:
        return dataclasses.asdict(params)

    def params_from_dict(self, values: Mapping[str, Any], fill_from_base: bool = False) -> ComplianceParams:
        return params_from_dict(values, fill_from_baseline=fill_from_base)

    def options_to_dict(self, options: SimulationOptions) -> dict[str, Any]:
        return dataclasses.asdict(options)

    def options_from_dict(self, values: Mapping[str, Any]) -> SimulationOptions:
        return options_from_dict(values)

    # --- condition grids and command lines ------------------------------------------------------------
    def options_from_flags(
        self,
        duration: float | None = None,
        start: str | None = None,
        torque_limit: float | None = None,
        bounce_limit: float | None = None,
    ) -> SimulationOptions:
        """The options of a command line's flags (``duration`` after touchdown, ``start`` mode; the
        torque limit is the robot's IDU limit and the bounce limit fixed, so those two are not used)."""
        default = SimulationOptions()
        return SimulationOptions(
            start=default.start if start is None else start,
            duration_after_touchdown=default.duration_after_touchdown if duration is None else duration,
        )

    def with_axes(self, base: DescentConditions, values: Mapping[str, Any]) -> DescentConditions:
        return replace_conditions(base, values)

    def axis_values(self, conditions: DescentConditions) -> dict[str, float]:
        return {axis: float(getattr(conditions, axis)) for axis in self.axes}

    def velocity_limits(self) -> tuple[float, float]:
        info = param_info(DescentConditions, "vertical_velocity")
        return (float(info.low), float(info.high))

    def describe(self, c: DescentConditions) -> str:
        """The descent condition in one line: velocities, payload, and the terrain where it is not flat."""
        parts = [
            f"v_z {c.vertical_velocity:g} m/s, v_x {c.horizontal_velocity:g} m/s, "
            f"v_y {c.lateral_velocity:g} m/s",
            f"payload {c.payload:g} kg",
            f"slope {c.slope:g} rad" + (f" towards {c.slope_direction:g} rad" if c.slope else ""),
        ]
        if any(c.foot_offsets):
            parts.append(f"steps {' '.join(f'{h:g}' for h in c.foot_offsets)} m")
        if c.rock_density:
            parts.append(f"rocks {c.rock_density:g}/m² of {c.rock_size:g} m (seed {c.terrain_seed})")
        if not c.faults.perfect:
            parts.append(f"faults: {c.faults.describe()}")
        return ", ".join(parts)

    def summary(self, metrics: Mapping[str, Any]) -> str:
        """One line on a landing for the command lines."""
        reason = metrics.get("failure_reason")
        return (
            f"torque margin {100 * metrics['torque_margin']:.1f} %, height margin "
            f"{100 * metrics['height_margin']:.1f} %, peak {metrics['peak_torque']:.1f} N·m "
            f"(commanded {metrics['peak_command_torque']:.1f}), lowest {metrics['min_body_height']:.4f} m"
            f"{f', fails: {reason}' if reason else ', safe'}"
        )


def _check_types(system: FllwrSystem, conditions: object, base: object, options: object) -> None:
    for what, value, cls in (
        ("conditions", conditions, type(system.default_conditions())),
        ("base", base, type(system.default_base())),
        ("options", options, type(system.default_options())),
    ):
        if not isinstance(value, cls):
            raise ValueError(
                f"system {system.name!r} needs {what} of type {cls.__name__}, got {type(value).__name__}"
            )
