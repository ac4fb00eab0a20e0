"""``ImpedanceLegLanding-v0``: choose the impedance filter of 001's single-leg lander for a descent."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from fllwr_gym.impedance_leg.params import (
    PAPER_CONDITIONS,
    ConditionBounds,
    Criteria,
    DescentConditions,
    GroundParams,
    ImpedanceBounds,
    ImpedanceParams,
    LegParams,
    SimOptions,
    TripodParams,
)
from fllwr_gym.impedance_leg.simulate import METRIC_KEYS, simulate_impedance_landing

__all__ = [
    "OBSERVATION_NAMES",
    "PARAM_NAMES",
    "ImpedanceLegLandingEnv",
    "action_to_params",
    "conditions_to_observation",
    "params_to_action",
]

PARAM_NAMES = ("m_fx", "m_fy", "b_fx", "b_fy", "k_fx", "k_fy")
"""Order of the action's components."""
OBSERVATION_NAMES = ("velocity", "gravity", "ground_stiffness", "ground_damping")
"""Order of the observation's components."""
_BOUND_OF_PARAM = ("mass", "mass", "damping", "damping", "stiffness", "stiffness")
_LOG_CONDITIONS = (False, True, True, True)
_ACTION_TOLERANCE = 1.0e-6
"""Actions may leave [−1, 1] by this much (float32 rounding) and are then clipped; beyond, ValueError."""


def action_to_params(action: Any, bounds: ImpedanceBounds | None = None) -> ImpedanceParams:
    """The impedance parameters of an action in [−1, 1]⁶ (order :data:`PARAM_NAMES`, log-scaled)."""
    bounds = ImpedanceBounds() if bounds is None else bounds
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (len(PARAM_NAMES),):
        raise ValueError(f"action must have shape ({len(PARAM_NAMES)},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {action!r}")
    if np.any(np.abs(a) > 1.0 + _ACTION_TOLERANCE):
        raise ValueError(f"action must lie in [-1, 1], got {action!r}")
    a = np.clip(a, -1.0, 1.0)
    values = {}
    for name, bound, x in zip(PARAM_NAMES, _BOUND_OF_PARAM, a, strict=True):
        low, high = getattr(bounds, bound)
        values[name] = float(low * (high / low) ** (0.5 * (x + 1.0)))
    return ImpedanceParams(**values)


def params_to_action(params: ImpedanceParams, bounds: ImpedanceBounds | None = None) -> NDArray[np.float32]:
    """The action of ``params``, the inverse of :func:`action_to_params`; ``ValueError`` outside bounds."""
    bounds = ImpedanceBounds() if bounds is None else bounds
    if not isinstance(params, ImpedanceParams):
        raise ValueError(f"params must be an ImpedanceParams, got {params!r}")
    action = np.empty(len(PARAM_NAMES), dtype=np.float32)
    for i, (name, bound) in enumerate(zip(PARAM_NAMES, _BOUND_OF_PARAM, strict=True)):
        low, high = getattr(bounds, bound)
        value = getattr(params, name)
        if not low <= value <= high:
            raise ValueError(
                f"ImpedanceParams.{name} = {value!r} lies outside the action range [{low}, {high}]"
            )
        action[i] = 2.0 * math.log(value / low) / math.log(high / low) - 1.0
    return action


def _condition_values(conditions: DescentConditions) -> tuple[float, float, float, float]:
    g = conditions.ground
    return (conditions.velocity, conditions.gravity, g.stiffness, g.damping)


def conditions_to_observation(
    conditions: DescentConditions, bounds: ConditionBounds | None = None
) -> NDArray[np.float32]:
    """The normalised observation of ``conditions`` (order :data:`OBSERVATION_NAMES`), in [−1, 1]⁴.

    Raises ``ValueError`` for conditions outside ``bounds``.
    """
    bounds = ConditionBounds() if bounds is None else bounds
    obs = np.empty(len(OBSERVATION_NAMES), dtype=np.float32)
    for i, (name, log, value) in enumerate(
        zip(OBSERVATION_NAMES, _LOG_CONDITIONS, _condition_values(conditions), strict=True)
    ):
        low, high = getattr(bounds, name)
        if not low - 1e-12 * abs(low) <= value <= high + 1e-12 * abs(high):
            raise ValueError(f"condition {name} = {value!r} lies outside the env's range [{low}, {high}]")
        if high == low:
            obs[i] = 0.0
        elif log:
            obs[i] = 2.0 * math.log(value / low) / math.log(high / low) - 1.0
        else:
            obs[i] = 2.0 * (value - low) / (high - low) - 1.0
    return np.clip(obs, -1.0, 1.0)


def _sample_conditions(
    rng: np.random.Generator, bounds: ConditionBounds, base: DescentConditions
) -> DescentConditions:
    values = []
    for name, log in zip(OBSERVATION_NAMES, _LOG_CONDITIONS, strict=True):
        low, high = getattr(bounds, name)
        u = float(rng.uniform(0.0, 1.0))
        values.append(low * (high / low) ** u if log else low + (high - low) * u)
    velocity, gravity, stiffness, damping = values
    ground = dataclasses.replace(base.ground, stiffness=stiffness, damping=damping)
    return dataclasses.replace(base, velocity=velocity, gravity=gravity, ground=ground)


def _coerce_conditions(value: Any, base: DescentConditions) -> DescentConditions:
    if isinstance(value, DescentConditions):
        return value
    if isinstance(value, dict):
        fields = dict(value)
        ground = fields.pop("ground", base.ground)
        if isinstance(ground, dict):
            ground = GroundParams(**ground)
        for key in ("ground_stiffness", "ground_damping", "friction"):
            if key in fields:
                attr = key.removeprefix("ground_")
                ground = dataclasses.replace(ground, **{attr: float(fields.pop(key))})
        unknown = set(fields) - {f.name for f in dataclasses.fields(DescentConditions)}
        if unknown:
            raise ValueError(f"unknown condition fields {sorted(unknown)}")
        return dataclasses.replace(base, ground=ground, **fields)
    raise ValueError(f"options['conditions'] must be a DescentConditions or a dict, got {value!r}")


class ImpedanceLegLandingEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """
    ## Description

    The single-leg lander of Mitros, Garyfallidis and Papadopoulos (seed 001, Sec. 2): a main mass of
    30 kg sliding vertically on a two-segment leg (1 m / 10 kg / 10 kg·m² and 0.5 m / 5 kg / 10 kg·m²)
    whose hip and knee motors run the impedance controller of Sec. 3 (Eq. 9-14), landing on a
    Kelvin-Voigt ground on a comet (g = 1 mm/s²). The agent picks the impedance filter for the descent
    it observes; one step simulates the whole landing (``simulate_impedance_landing``) and the episode
    ends. A soft landing keeps the main mass's bounce under 0.8 m and both joint torques under 100 N·m
    (Sec. 4's criteria, ``Criteria``).

    ## Action Space

    ``Box(-1, 1, (6,), float32)``, log-scaled onto ``ImpedanceBounds`` (``action_to_params`` /
    ``params_to_action`` map both ways):

    | Num | Parameter | Min | Max | Unit |
    |-----|-----------|-----|-----|------|
    | 0 | m_fx, horizontal apparent mass | 1 | 100 | kg |
    | 1 | m_fy, vertical apparent mass | 1 | 100 | kg |
    | 2 | b_fx, horizontal damping | 1 | 10000 | N·s/m |
    | 3 | b_fy, vertical damping | 1 | 10000 | N·s/m |
    | 4 | k_fx, horizontal stiffness | 1 | 10000 | N/m |
    | 5 | k_fy, vertical stiffness | 1 | 10000 | N/m |

    ## Observation Space

    ``Box(-1, 1, (4,), float32)``, the descent conditions normalised onto ``ConditionBounds``
    (``conditions_to_observation``); a fixed condition (low == high) reads 0:

    | Num | Observation | Min | Max | Unit | Scale |
    |-----|-------------|-----|-----|------|-------|
    | 0 | release velocity of the main mass (from 10.85 m) | −2.0 | −0.1 | m/s | linear |
    | 1 | gravity | 2e-4 | 5e-3 | m/s² | log |
    | 2 | ground stiffness K | 3000 | 30000 | N/m | log |
    | 3 | ground damping B | 300 | 3000 | N·s/m | log |

    ## Rewards

    ``reward = reward_soft + reward_bounce + reward_torque + reward_failure`` (each term is in ``info``
    and they sum exactly to the reward):

    | Term | Value |
    |------|-------|
    | reward_soft | ``soft_weight`` if the landing is a success (bounce and torques within limits), else 0 |
    | reward_bounce | −``bounce_weight`` · min(max(bounce, 0) / bounce_limit, 10) |
    | reward_torque | −``torque_weight`` · min(peak torque / torque_limit, 10) |
    | reward_failure | −``failure_penalty`` if the simulation diverged or the leg folded, else 0 |

    ``info`` also carries every metric of the landing (``METRIC_KEYS``: bounce height [m], peak hip and
    knee torques [N·m], foot bounce [m], slip [m], touchdown time [s], ``success``, ``failure_reason``),
    the constraint values ``constraint_torque`` [N·m] and ``constraint_bounce`` [m] (≤ 0 feasible, for
    Optuna's ``set_constraint``), the decoded parameters ``param_<name>`` and the conditions
    ``condition_<name>``.

    ## Starting State

    ``reset`` samples each condition uniformly (log-uniformly where log-scaled) within
    ``ConditionBounds``, or takes ``options={"conditions": DescentConditions | dict}`` (dict keys:
    ``velocity``, ``height``, ``gravity``, ``ground_stiffness``, ``ground_damping``, ``friction``,
    unspecified ones from 001 Sec. 5). The lander starts at rest relative to itself, released 10.85 m up.

    ## Episode End

    Every episode is one step: ``terminated=True``, ``truncated=False``.

    ## Arguments

    | Argument | Default | Meaning |
    |----------|---------|---------|
    | ``lander`` | ``LegParams()`` | the leg (``TripodParams`` in ``ImpedanceTripodLanding-v0``) |
    | ``options`` | ``SimOptions()`` | timestep [s], window after touchdown [s], ground law |
    | ``criteria`` | ``Criteria()`` | torque limit 100 N·m, bounce limit 0.8 m (001 Sec. 4) |
    | ``action_bounds`` | ``ImpedanceBounds()`` | ranges of the action |
    | ``condition_bounds`` | ``ConditionBounds()`` | ranges of the sampled conditions and the observation |
    | ``soft_weight`` | 1.0 | reward of a successful landing [-] |
    | ``bounce_weight`` | 1.0 | weight of the normalised bounce [-] |
    | ``torque_weight`` | 0.1 | weight of the normalised peak torque [-] |
    | ``failure_penalty`` | 10.0 | penalty of a failed simulation [-] |
    """

    metadata = {"render_modes": []}  # noqa: RUF012 (Gymnasium's convention is a class dict)

    def __init__(
        self,
        lander: LegParams | TripodParams | None = None,
        options: SimOptions | None = None,
        criteria: Criteria | None = None,
        action_bounds: ImpedanceBounds | None = None,
        condition_bounds: ConditionBounds | None = None,
        soft_weight: float = 1.0,
        bounce_weight: float = 1.0,
        torque_weight: float = 0.1,
        failure_penalty: float = 10.0,
    ) -> None:
        self.lander = LegParams() if lander is None else lander
        if not isinstance(self.lander, LegParams | TripodParams):
            raise ValueError(f"lander must be a LegParams or TripodParams, got {lander!r}")
        self.sim_options = SimOptions() if options is None else options
        self.criteria = Criteria() if criteria is None else criteria
        self.action_bounds = ImpedanceBounds() if action_bounds is None else action_bounds
        self.condition_bounds = ConditionBounds() if condition_bounds is None else condition_bounds
        for name, value in (
            ("soft_weight", soft_weight),
            ("bounce_weight", bounce_weight),
            ("torque_weight", torque_weight),
            ("failure_penalty", failure_penalty),
        ):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self.soft_weight = soft_weight
        self.bounce_weight = bounce_weight
        self.torque_weight = torque_weight
        self.failure_penalty = failure_penalty
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(len(PARAM_NAMES),), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(len(OBSERVATION_NAMES),), dtype=np.float32)
        self.conditions: DescentConditions = PAPER_CONDITIONS

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        if options and options.get("conditions") is not None:
            conditions = _coerce_conditions(options["conditions"], PAPER_CONDITIONS)
        else:
            conditions = _sample_conditions(self.np_random, self.condition_bounds, PAPER_CONDITIONS)
        obs = conditions_to_observation(conditions, self.condition_bounds)
        self.conditions = conditions
        return obs, self._condition_info()

    def _condition_info(self) -> dict[str, Any]:
        values = _condition_values(self.conditions)
        return {f"condition_{name}": float(v) for name, v in zip(OBSERVATION_NAMES, values, strict=True)}

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        params = action_to_params(action, self.action_bounds)
        result = simulate_impedance_landing(
            self.conditions, params, self.lander, self.sim_options, self.criteria
        )
        m = result.metrics
        failed = bool(m["failure_reason"])
        bounce = max(float(m["bounce_height"]), 0.0)
        terms = {
            "reward_soft": self.soft_weight if m["success"] else 0.0,
            "reward_bounce": -self.bounce_weight * min(bounce / self.criteria.bounce_limit, 10.0),
            "reward_torque": -self.torque_weight
            * min(float(m["peak_torque"]) / self.criteria.torque_limit, 10.0),
            "reward_failure": -self.failure_penalty if failed else 0.0,
        }
        reward = 0.0
        for value in terms.values():
            reward += value
        info: dict[str, Any] = {key: m[key] for key in METRIC_KEYS}
        info.update(terms)
        info.update(
            {f"param_{name}": float(v) for name, v in zip(PARAM_NAMES, params.as_tuple(), strict=True)}
        )
        info.update(self._condition_info())
        obs = conditions_to_observation(self.conditions, self.condition_bounds)
        return obs, float(reward), True, False, info
