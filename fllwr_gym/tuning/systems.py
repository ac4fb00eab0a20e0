"""The landing systems the tuning tools drive: one interface, three systems.

A sweep, an atlas and a robustness run only need, of the thing they tune: its parameter set, descent
conditions and options as dataclasses with a dict form (for the study's attributes and the JSON files),
the tuned space (names, bounds, ``values`` / ``from_values``), one landing returning metrics, reward
terms, reward and constraints (≤ 0 feasible), and the names of the objectives. :class:`System` is that
interface; :func:`get_system` gives one by name:

* ``"fllwr"``: the FLLWR of seed 000, one landing = :func:`~fllwr_gym.simulate_landing`, the reward
  and constraints of :mod:`fllwr_gym.objectives` (what ``FLLWRLanding-v0`` computes), margins
  (torque margin, height margin);
* ``"impedance-leg"`` / ``"impedance-tripod"``: the impedance lander of seed 001, one landing = one
  ``reset`` + ``step`` of ``ImpedanceLegLanding-v0`` / ``ImpedanceTripodLanding-v0`` (the env itself,
  made with :func:`gymnasium.make`): the reward is the env's, the constraints its ``constraint_torque``
  and ``constraint_bounce`` (001 Sec. 4: both joint torques under ``Criteria.torque_limit``, the
  main mass's bounce under ``Criteria.bounce_limit``), the margins ``torque_margin = −constraint_torque /
  torque_limit`` and ``bounce_margin = −constraint_bounce / bounce_limit`` (≥ 0 ⇔ within the limit;
  a failed landing's constraints are ≥ 1, so its margins are < 0).

The env's action is float32, so the set an impedance trial lands is the suggested one rounded through
``params_to_action`` / ``action_to_params`` (a relative change of order 1e-7); :attr:`Landing.params`
is that landed set, and it is what studies record and files hold, so a recorded set stepped through
the env again gives its recorded metrics bit for bit.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

__all__ = [
    "SYSTEM_NAMES",
    "EnvOptions",
    "EnvSetFile",
    "FllwrSystem",
    "ImpedanceSpace",
    "ImpedanceSystem",
    "Landing",
    "System",
    "get_system",
    "load_env_sets",
    "save_env_sets",
]

SYSTEM_NAMES: tuple[str, ...] = ("fllwr", "impedance-leg", "impedance-tripod")


@dataclass(frozen=True)
class Landing:
    """One landing as the tuning tools see it."""

    metrics: dict[str, Any]
    reward_terms: dict[str, float]
    reward: float
    constraints: dict[str, float]
    params: Any
    """The set actually landed (for the impedance systems: rounded through the env's float32 action)."""
    action: list[float] | None = None
    """The env action that landed it (impedance systems), else None."""


class System:
    """What the tuning tools need of a landing system (see the module docstring)."""

    name: str
    objective_names: Mapping[str, tuple[str, ...]]
    margin_names: tuple[str, ...]
    summary_metrics: tuple[str, ...]
    axes: tuple[str, ...]
    """The condition fields an atlas grid spans (the first is the descent velocity)."""

    def default_conditions(self) -> Any:
        raise NotImplementedError

    def default_base(self) -> Any:
        raise NotImplementedError

    def default_tuned(self) -> tuple[str, ...]:
        raise NotImplementedError

    def default_options(self) -> Any:
        raise NotImplementedError

    def space(self, tuned: tuple[str, ...], base: Any) -> Any:
        raise NotImplementedError

    def conditions_to_dict(self, conditions: Any) -> dict[str, Any]:
        raise NotImplementedError

    def conditions_from_dict(self, values: Mapping[str, Any]) -> Any:
        raise NotImplementedError

    def params_to_dict(self, params: Any) -> dict[str, Any]:
        return dataclasses.asdict(params)

    def params_from_dict(self, values: Mapping[str, Any]) -> Any:
        raise NotImplementedError

    def options_to_dict(self, options: Any) -> dict[str, Any]:
        return dataclasses.asdict(options)

    def options_from_dict(self, values: Mapping[str, Any]) -> Any:
        raise NotImplementedError

    def check(self, conditions: Any, base: Any, options: Any) -> None:
        """Raise ``ValueError`` when a spec's parts are not this system's types."""
        for what, value, cls in (
            ("conditions", conditions, type(self.default_conditions())),
            ("base", base, type(self.default_base())),
            ("options", options, type(self.default_options())),
        ):
            if not isinstance(value, cls):
                raise ValueError(
                    f"system {self.name!r} needs {what} of type {cls.__name__}, got {type(value).__name__}"
                )

    def lander(self, options: Any) -> Callable[[Any, Any], Landing]:
        """A function ``(conditions, params) -> Landing`` with these options (reusable, not thread-safe)."""
        raise NotImplementedError

    def with_axes(self, base: Any, values: Mapping[str, float]) -> Any:
        """``base`` conditions with the :attr:`axes` fields in ``values`` replaced."""
        raise NotImplementedError

    def axis_values(self, conditions: Any) -> dict[str, float]:
        return {axis: float(getattr(conditions, axis)) for axis in self.axes}

    def velocity_limits(self) -> tuple[float, float]:
        """Admissible descent velocities (lowest, highest) of the first axis [m/s]."""
        raise NotImplementedError

    def summary(self, metrics: Mapping[str, Any]) -> str:
        """One line on a landing for the command lines."""
        raise NotImplementedError


# --- the FLLWR (seed 000) --------------------------------------------------------------------------


class FllwrSystem(System):
    name = "fllwr"
    objective_names: ClassVar[Mapping[str, tuple[str, ...]]] = {
        "margins": ("torque_margin", "height_margin"),
        "reward": ("reward",),
    }
    margin_names = ("torque_margin", "height_margin")
    summary_metrics = (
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
    axes = ("vertical_velocity", "horizontal_velocity", "payload")

    def default_conditions(self) -> Any:
        from fllwr_gym.params import DescentConditions

        return DescentConditions()

    def default_base(self) -> Any:
        from fllwr_gym.params import BASELINE_PARAMS

        return BASELINE_PARAMS

    def default_tuned(self) -> tuple[str, ...]:
        from fllwr_gym.parameter_space import DEFAULT_TUNED

        return DEFAULT_TUNED

    def default_options(self) -> Any:
        from fllwr_gym.simulate import SimulationOptions

        return SimulationOptions()

    def space(self, tuned: tuple[str, ...], base: Any) -> Any:
        from fllwr_gym.parameter_space import ParameterSpace

        return ParameterSpace(tuple(tuned), base)

    def conditions_to_dict(self, conditions: Any) -> dict[str, Any]:
        from fllwr_gym.io import conditions_to_dict

        return conditions_to_dict(conditions)

    def conditions_from_dict(self, values: Mapping[str, Any]) -> Any:
        from fllwr_gym.io import conditions_from_dict

        return conditions_from_dict(values)

    def params_from_dict(self, values: Mapping[str, Any]) -> Any:
        from fllwr_gym.io import params_from_dict

        return params_from_dict(values)

    def options_from_dict(self, values: Mapping[str, Any]) -> Any:
        from fllwr_gym.io import options_from_dict

        return options_from_dict(values)

    def lander(self, options: Any) -> Callable[[Any, Any], Landing]:
        from fllwr_gym.objectives import landing_constraints, landing_reward, total_reward
        from fllwr_gym.simulate import simulate_landing

        def land(conditions: Any, params: Any) -> Landing:
            metrics = simulate_landing(conditions, params, options=options).metrics
            terms = landing_reward(metrics)
            return Landing(metrics, terms, total_reward(terms), landing_constraints(metrics), params)

        return land

    def with_axes(self, base: Any, values: Mapping[str, float]) -> Any:
        return dataclasses.replace(base, **values)

    def velocity_limits(self) -> tuple[float, float]:
        return (-6.0, -0.05)

    def summary(self, metrics: Mapping[str, Any]) -> str:
        reason = metrics.get("failure_reason")
        return (
            f"torque margin {100 * metrics['torque_margin']:.1f} %, height margin "
            f"{100 * metrics['height_margin']:.1f} %, peak {metrics['peak_torque']:.1f} N·m "
            f"(commanded {metrics['peak_command_torque']:.1f}), lowest {metrics['min_body_height']:.4f} m"
            f"{f', fails: {reason}' if reason else ', safe'}"
        )


# --- the impedance lander (seed 001) ---------------------------------------------------------------


def _default_sim() -> Any:
    from fllwr_gym.impedance_leg.params import SimOptions

    return SimOptions()


def _default_criteria() -> Any:
    from fllwr_gym.impedance_leg.params import Criteria

    return Criteria()


@dataclass(frozen=True)
class EnvOptions:
    """The keyword arguments of the impedance envs that change a landing or its reward."""

    sim: Any = field(default_factory=_default_sim)
    """``SimOptions``: timestep, window after touchdown, ground law, ..."""
    criteria: Any = field(default_factory=_default_criteria)
    """``Criteria``: torque limit (100 N·m) and bounce limit (0.8 m) of 001 Sec. 4."""
    soft_weight: float = 1.0
    bounce_weight: float = 1.0
    torque_weight: float = 0.1
    failure_penalty: float = 10.0

    def __post_init__(self) -> None:
        from fllwr_gym.impedance_leg.params import Criteria, SimOptions

        if not isinstance(self.sim, SimOptions):
            raise ValueError(f"EnvOptions.sim must be a SimOptions, got {self.sim!r}")
        if not isinstance(self.criteria, Criteria):
            raise ValueError(f"EnvOptions.criteria must be a Criteria, got {self.criteria!r}")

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
        from fllwr_gym.impedance_leg.params import Criteria, SimOptions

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
class ImpedanceSpace:
    """The tuned impedance parameters: log-scaled within the env's ``ImpedanceBounds``, the rest at
    ``base``; the interface of :class:`~fllwr_gym.parameter_space.ParameterSpace` the sweeps use."""

    names: tuple[str, ...]
    base: Any

    def __post_init__(self) -> None:
        from fllwr_gym.envs.impedance_leg import PARAM_NAMES
        from fllwr_gym.impedance_leg.params import ImpedanceParams

        object.__setattr__(self, "names", tuple(self.names))
        unknown = [n for n in self.names if n not in PARAM_NAMES]
        if unknown or not self.names or len(set(self.names)) != len(self.names):
            raise ValueError(
                f"tuned impedance parameters must be distinct names of {PARAM_NAMES}, got {self.names}"
            )
        if not isinstance(self.base, ImpedanceParams):
            raise ValueError(f"base must be an ImpedanceParams, got {type(self.base).__name__}")
        from fllwr_gym.envs.impedance_leg import params_to_action

        params_to_action(self.base)  # raises if the base leaves the env's action range

    def __len__(self) -> int:
        return len(self.names)

    def bounds(self, name: str) -> tuple[float, float, bool]:
        from fllwr_gym.impedance_leg.params import ImpedanceBounds

        kind = {"m": "mass", "b": "damping", "k": "stiffness"}[name[0]]
        low, high = getattr(ImpedanceBounds(), kind)
        return float(low), float(high), True

    def from_values(self, values: Mapping[str, float]) -> Any:
        replaced: dict[str, float] = {}
        for name, value in values.items():
            if name not in self.names:
                raise ValueError(f"{name!r} is not a tuned parameter ({self.names})")
            v = float(value)
            low, high, _ = self.bounds(name)
            if not (math.isfinite(v) and low <= v <= high):
                raise ValueError(f"{name} = {v!r} lies outside the tuned range [{low}, {high}]")
            replaced[name] = v
        return dataclasses.replace(self.base, **replaced)

    def values(self, params: Any) -> dict[str, float]:
        from fllwr_gym.impedance_leg.params import ImpedanceParams

        if not isinstance(params, ImpedanceParams):
            raise ValueError(f"params must be an ImpedanceParams, got {type(params).__name__}")
        return {name: float(getattr(params, name)) for name in self.names}


class ImpedanceSystem(System):
    objective_names: ClassVar[Mapping[str, tuple[str, ...]]] = {
        "margins": ("torque_margin", "bounce_margin"),
        "reward": ("reward",),
    }
    margin_names = ("torque_margin", "bounce_margin")
    summary_metrics = (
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
    axes = ("velocity", "gravity", "ground_stiffness")

    def __init__(self, name: str, env_id: str) -> None:
        self.name = name
        self.env_id = env_id

    def default_conditions(self) -> Any:
        from fllwr_gym.impedance_leg.params import PAPER_CONDITIONS

        return PAPER_CONDITIONS

    def default_base(self) -> Any:
        from fllwr_gym.impedance_leg.params import CASE_A

        return CASE_A

    def default_tuned(self) -> tuple[str, ...]:
        from fllwr_gym.envs.impedance_leg import PARAM_NAMES

        return PARAM_NAMES

    def default_options(self) -> Any:
        return EnvOptions()

    def space(self, tuned: tuple[str, ...], base: Any) -> ImpedanceSpace:
        return ImpedanceSpace(tuple(tuned), base)

    def conditions_to_dict(self, conditions: Any) -> dict[str, Any]:
        return dataclasses.asdict(conditions)

    def conditions_from_dict(self, values: Mapping[str, Any]) -> Any:
        from fllwr_gym.impedance_leg.params import DescentConditions, GroundParams

        values = dict(values)
        if isinstance(values.get("ground"), Mapping):
            values["ground"] = GroundParams(**values["ground"])
        return DescentConditions(**values)

    def params_from_dict(self, values: Mapping[str, Any]) -> Any:
        from fllwr_gym.impedance_leg.params import ImpedanceParams

        return ImpedanceParams(**values)

    def options_from_dict(self, values: Mapping[str, Any]) -> Any:
        return EnvOptions.from_dict(values)

    def make_env(self, options: EnvOptions) -> Any:
        import gymnasium

        import fllwr_gym  # noqa: F401 (registers the envs)

        return gymnasium.make(self.env_id, **options.env_kwargs())

    def lander(self, options: Any) -> Callable[[Any, Any], Landing]:
        from fllwr_gym.envs.impedance_leg import PARAM_NAMES, params_to_action
        from fllwr_gym.impedance_leg.params import ImpedanceParams
        from fllwr_gym.impedance_leg.simulate import METRIC_KEYS

        env = self.make_env(options)
        criteria = options.criteria
        terms_names = ("reward_soft", "reward_bounce", "reward_torque", "reward_failure")

        def land(conditions: Any, params: Any) -> Landing:
            env.reset(options={"conditions": conditions})
            action = params_to_action(params)
            _, reward, _, _, info = env.step(action)
            metrics = {key: info[key] for key in METRIC_KEYS}
            metrics["torque_margin"] = -float(info["constraint_torque"]) / criteria.torque_limit
            metrics["bounce_margin"] = -float(info["constraint_bounce"]) / criteria.bounce_limit
            landed = ImpedanceParams(**{n: info[f"param_{n}"] for n in PARAM_NAMES})
            constraints = {
                "torque": float(info["constraint_torque"]),
                "bounce": float(info["constraint_bounce"]),
            }
            terms = {k: float(info[k]) for k in terms_names}
            return Landing(metrics, terms, float(reward), constraints, landed, [float(a) for a in action])

        return land

    def with_axes(self, base: Any, values: Mapping[str, float]) -> Any:
        values = dict(values)
        ground = base.ground
        if "ground_stiffness" in values:
            ground = dataclasses.replace(ground, stiffness=values.pop("ground_stiffness"))
        return dataclasses.replace(base, ground=ground, **values)

    def axis_values(self, conditions: Any) -> dict[str, float]:
        return {
            "velocity": float(conditions.velocity),
            "gravity": float(conditions.gravity),
            "ground_stiffness": float(conditions.ground.stiffness),
        }

    def velocity_limits(self) -> tuple[float, float]:
        from fllwr_gym.impedance_leg.params import ConditionBounds

        low, high = ConditionBounds().velocity
        return float(low), float(high)

    def summary(self, metrics: Mapping[str, Any]) -> str:
        reason = f", {metrics['failure_reason']}" if metrics.get("failure_reason") else ""
        return (
            f"torque margin {100 * metrics['torque_margin']:.1f} %, bounce margin "
            f"{100 * metrics['bounce_margin']:.1f} %, peak τ1 / τ2 {metrics['peak_torque_hip']:.1f} / "
            f"{metrics['peak_torque_knee']:.1f} N·m, bounce {1e3 * metrics['bounce_height']:.1f} mm{reason}"
        )


_SYSTEMS: dict[str, System] = {
    "fllwr": FllwrSystem(),
    "impedance-leg": ImpedanceSystem("impedance-leg", "ImpedanceLegLanding-v0"),
    "impedance-tripod": ImpedanceSystem("impedance-tripod", "ImpedanceTripodLanding-v0"),
}


def get_system(name: str) -> System:
    """The system ``name`` (one of :data:`SYSTEM_NAMES`)."""
    if name not in _SYSTEMS:
        raise ValueError(f"system must be one of {SYSTEM_NAMES}, got {name!r}")
    return _SYSTEMS[name]


# --- parameter-set files of the env systems --------------------------------------------------------


@dataclass(frozen=True)
class EnvSetFile:
    """A parameter-set file of an impedance sweep: the system, the landing's conditions and options, and
    per set the parameters, the env action that landed them and the metrics recorded."""

    system: str
    conditions: Any
    options: Any
    params: list[Any]
    actions: list[list[float]]
    metrics: list[dict[str, Any] | None]


def save_env_sets(
    path: str | Path,
    spec: Any,
    sets: Sequence[tuple[Any, Sequence[float], Mapping[str, Any] | None, Mapping[str, Any] | None]],
    source: Mapping[str, Any] | None = None,
    single: bool = False,
) -> Path:
    """Write ``(params, action, metrics, extra)`` sets of a :class:`~fllwr_gym.tuning.sweep.SweepSpec`
    of an env system: the layout of :mod:`fllwr_gym.io` (``single``: one set at the top level, else a
    ``sets`` list) plus ``system``, ``env`` and, per set, ``action``. Floats at repr precision."""
    from fllwr_gym.io import FORMAT, _clean

    system = get_system(spec.system)
    header: dict[str, Any] = {
        "format": FORMAT,
        "system": spec.system,
        "env": getattr(system, "env_id", None),
        "conditions": system.conditions_to_dict(spec.conditions),
        "options": system.options_to_dict(spec.options),
    }
    if source:
        header["source"] = dict(source)
    entries = []
    for params, action, metrics, extra in sets:
        entry: dict[str, Any] = {
            "params": system.params_to_dict(params),
            "action": [float(a) for a in action],
        }
        if metrics is not None:
            entry["metrics"] = dict(metrics)
        entry.update(extra or {})
        entries.append(entry)
    if single and len(entries) != 1:
        raise ValueError(f"a single-set file holds one set, got {len(entries)}")
    document = {**header, **entries[0]} if single else {**header, "sets": entries}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(document), indent=2) + "\n")
    return path


def load_env_sets(path: str | Path) -> EnvSetFile:
    """Read a file :func:`save_env_sets` wrote; ``ParamFileError`` (a ``ValueError``) naming the path and
    the offending key where it is empty, damaged, not an env system's file or holds a bad value."""
    from fllwr_gym.io import ParamFileError, read_json

    document = read_json(path, ParamFileError)
    if not isinstance(document, dict) or document.get("system", "fllwr") == "fllwr":
        raise ParamFileError(f"{path}: not a parameter-set file of an env system (no 'system' key)")
    try:
        system = get_system(document["system"])
    except (KeyError, ValueError) as error:
        raise ParamFileError(f"{path}: 'system': {error}") from None
    entries = document["sets"] if "sets" in document else [document]
    if not isinstance(entries, list) or not entries:
        raise ParamFileError(f"{path}: 'sets' must be a non-empty list of sets, got {entries!r}")

    def value(key: str, read: Callable[[Any], Any], source: Any) -> Any:
        where = key.split(".")[-1]
        if not isinstance(source, dict) or where not in source:
            raise ParamFileError(f"{path}: '{key}' is missing")
        try:
            return read(source[where])
        except (TypeError, ValueError, KeyError, AttributeError) as error:
            raise ParamFileError(f"{path}: '{key}': {error}") from None

    prefix = (lambda i: f"sets[{i}].") if "sets" in document else (lambda i: "")
    return EnvSetFile(
        system=system.name,
        conditions=value("conditions", system.conditions_from_dict, document),
        options=value("options", system.options_from_dict, document),
        params=[value(f"{prefix(i)}params", system.params_from_dict, e) for i, e in enumerate(entries)],
        actions=[value(f"{prefix(i)}action", _finite_list, e) for i, e in enumerate(entries)],
        metrics=[e.get("metrics") if isinstance(e, dict) else None for e in entries],
    )


def _finite_list(values: Any) -> list[float]:
    if not isinstance(values, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in values
    ):
        raise ValueError(f"must be a list of finite numbers, got {values!r}")
    return [float(v) for v in values]
