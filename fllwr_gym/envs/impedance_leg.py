"""``ImpedanceLegLanding-v0`` / ``ImpedanceTripodLanding-v0``: choose the impedance filter of 001's lander
(single leg, or tripod through the registration's ``lander=TripodParams()``) for a descent."""

from __future__ import annotations

from fllwr_gym.envs.base import ConditionToParamsEnv
from fllwr_gym.impedance_leg.params import (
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
from fllwr_gym.impedance_leg.spaces import (
    OBSERVATION_NAMES,
    PARAM_NAMES,
    action_to_params,
    condition_space,
    conditions_to_observation,
    impedance_space,
    params_to_action,
)
from fllwr_gym.impedance_leg.system import EnvOptions, ImpedanceSystem
from fllwr_gym.parameter_space import ParameterSpace
from fllwr_gym.provenance import param_info
from fllwr_gym.task import ConditionSpace

__all__ = [
    "OBSERVATION_NAMES",
    "PARAM_NAMES",
    "ImpedanceLegLandingEnv",
    "action_table",
    "action_to_params",
    "conditions_to_observation",
    "observation_table",
    "params_to_action",
]


def action_table(space: ParameterSpace[ImpedanceParams], indent: str = "    ") -> str:
    """The docstring's action table: each component's parameter, range and unit (``ImpedanceParams``
    and the ``ImpedanceBounds`` declarations), log-scaled."""
    rows = [
        "| Num | Parameter | Min | Max | Unit | Scale |",
        "|-----|-----------|-----|-----|------|-------|",
    ]
    for i, name in enumerate(space.names):
        low, high, log = space.bounds(name)
        info = param_info(ImpedanceParams, name)
        scale = "log" if log else "linear"
        rows.append(f"| {i} | `{name}`, {info.doc} | {low:g} | {high:g} | {info.unit} | {scale} |")
    return "\n".join(indent + row for row in rows)


def observation_table(space: ConditionSpace[ImpedanceConditions], indent: str = "    ") -> str:
    """The docstring's observation table: each observed condition's range and unit (the
    ``ConditionBounds`` declarations) and scale."""
    rows = [
        "| Num | Observation | Min | Max | Unit | Scale |",
        "|-----|-------------|-----|-----|------|-------|",
    ]
    for i, r in enumerate(space.ranges):
        info = param_info(ConditionBounds, r.name)
        scale = "log" if r.log else "linear"
        rows.append(f"| {i} | `{r.name}`, {info.doc} | {r.low:g} | {r.high:g} | {info.unit} | {scale} |")
    return "\n".join(indent + row for row in rows)


_DOC = """
    ## Description

    The single-leg lander of Mitros, Garyfallidis and Papadopoulos (seed 001, Sec. 2): a main mass of
    30 kg sliding vertically on a two-segment leg (1 m / 10 kg / 10 kg·m² and 0.5 m / 5 kg / 10 kg·m²)
    whose hip and knee motors run the impedance controller of Sec. 3 (Eq. 9-14), landing on a
    Kelvin-Voigt ground on a comet (g = 1 mm/s²). The agent picks the impedance filter for the descent
    it observes; one step simulates the whole landing (``simulate_impedance_landing``) and the episode
    ends. A soft landing keeps the main mass's bounce under 0.8 m and both joint torques under 100 N·m
    (Sec. 4's criteria, ``Criteria``).

    ``ImpedanceTripodLanding-v0`` is this env with ``lander=TripodParams()`` (001 Sec. 6): a main mass of
    m_l = 90 kg on three copies of the leg at 120°, every leg running its own impedance controller with
    the same filter parameters, the computed torque of Eq. 14 using the coupled 7-DoF model; peak
    torques, foot bounce and slip are the largest over the legs. By symmetry a vertical descent lands as
    the single leg does (``tests/test_impedance_leg.py`` checks this).

    ## Action Space

    ``Box(-1, 1, (6,), float32)``, log-scaled onto ``ImpedanceBounds`` (``action_to_params`` /
    ``params_to_action`` map both ways):

{action_table}

    ## Observation Space

    ``Box(-1, 1, (4,), float32)``, the descent conditions normalised onto ``ConditionBounds``
    (``conditions_to_observation``); a fixed condition (low == high) reads 0:

{observation_table}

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
    ``ConditionBounds``, or takes ``options={"conditions": ImpedanceConditions | dict}`` (dict keys:
    ``velocity``, ``height``, ``gravity``, ``ground_stiffness``, ``ground_damping``, ``friction``,
    unspecified ones from 001 Sec. 5). The lander starts at rest relative to itself, released 10.85 m up.

    ## Episode End

    Every episode is one step: ``terminated=True``, ``truncated=False``.

    ## Arguments

    | Argument | Default | Meaning |
    |----------|---------|---------|
    | ``lander`` | ``LegParams()`` | the leg (``TripodParams()`` in ``ImpedanceTripodLanding-v0``) |
    | ``options`` | ``SimOptions()`` | timestep [s], window after touchdown [s], ground law |
    | ``criteria`` | ``Criteria()`` | torque limit 100 N·m, bounce limit 0.8 m (001 Sec. 4) |
    | ``action_bounds`` | ``ImpedanceBounds()`` | ranges of the action |
    | ``condition_bounds`` | ``ConditionBounds()`` | ranges of the sampled conditions and the observation |
    | ``soft_weight`` | 1.0 | reward of a successful landing [-] |
    | ``bounce_weight`` | 1.0 | weight of the normalised bounce [-] |
    | ``torque_weight`` | 0.1 | weight of the normalised peak torque [-] |
    | ``failure_penalty`` | 10.0 | penalty of a failed simulation [-] |
"""


class ImpedanceLegLandingEnv(ConditionToParamsEnv[ImpedanceConditions, ImpedanceParams]):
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
        env_options = EnvOptions(
            SimOptions() if options is None else options,
            Criteria() if criteria is None else criteria,
            soft_weight,
            bounce_weight,
            torque_weight,
            failure_penalty,
        )
        system = ImpedanceSystem(lander_params=LegParams() if lander is None else lander, options=env_options)
        space = system.space(PARAM_NAMES, system.default_base(), action_bounds)
        super().__init__(system, space, system.condition_space(condition_bounds), PAPER_CONDITIONS)
        self.lander, self.sim_options, self.criteria = (
            system.lander_params,
            env_options.sim,
            env_options.criteria,
        )
        self.action_bounds = ImpedanceBounds() if action_bounds is None else action_bounds
        self.condition_bounds = ConditionBounds() if condition_bounds is None else condition_bounds
        self.soft_weight, self.bounce_weight = soft_weight, bounce_weight
        self.torque_weight, self.failure_penalty = torque_weight, failure_penalty


ImpedanceLegLandingEnv.__doc__ = _DOC.replace(
    "{action_table}", action_table(impedance_space(PARAM_NAMES))
).replace("{observation_table}", observation_table(condition_space()))
