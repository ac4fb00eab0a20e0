"""The one condition → parameters env: observe a descent condition, choose a parameter set, land once.

:class:`ConditionToParamsEnv` runs any :class:`~fllwr_gym.task.LandingSystem`: ``reset``
draws the conditions from the system's :class:`~fllwr_gym.task.ConditionSpace` (or takes
``options={"conditions": ...}``), the observation is their normalised form, the action a point of the
system's :class:`~fllwr_gym.task.BoxParameterSpace`, and ``step`` is one
:meth:`~fllwr_gym.task.LandingSystem.land`: the reward, and in ``info`` every metric, the
reward terms, the constraints ``constraint_<name>`` (≤ 0 feasible), the landed parameters
``param_<name>`` and the conditions ``condition_<name>``; ``info["unobserved_changes"]`` (at ``reset``
and ``step``) maps every condition value the observation leaves out and that differs from the base
conditions to its value (a hidden range's draw, a field set at ``reset``): what changed the landing
unseen by the agent. Every episode is one step.
What the env needs of a system beyond its landing is :class:`EnvConditions`, its part ``system.env``
(an :class:`EnvSystem`). ``FLLWRLanding-v0`` (:mod:`fllwr_gym.envs.landing`, which adds rendering),
``ImpedanceLegLanding-v0`` and ``ImpedanceTripodLanding-v0`` (:mod:`fllwr_gym.envs.impedance_leg`) are
this env.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Generic, Protocol, TypeVar

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from fllwr_gym.task import BoxParameterSpace, ConditionSpace, Landing, LandingSystem

__all__ = ["ConditionToParamsEnv", "EnvConditions", "EnvSystem", "reset_conditions"]

C = TypeVar("C")
P = TypeVar("P")


class EnvConditions(Protocol[C]):
    """A system's conditions as the env takes them at ``reset`` and reports them in ``info``."""

    def coerce_conditions(self, value: object, base: C) -> C:
        """Conditions from a value given to ``reset`` (an instance, a preset name, a dict of fields)."""
        ...

    def condition_info(self, conditions: C) -> dict[str, float]:
        """The conditions as ``info`` reports them (``condition_<name>``, without the prefix)."""
        ...


class EnvSystem(LandingSystem[C, P, Any], Protocol):
    """A system the env runs: its landing and its :class:`EnvConditions`."""

    @property
    def env(self) -> EnvConditions[C]: ...


def reset_conditions(options: object) -> object | None:
    """The conditions a ``reset(options=...)`` names (``{"conditions": ...}``; None: none, the env draws
    them); ``ValueError`` for options that are not a dict or hold another key."""
    if options is not None and not isinstance(options, Mapping):
        raise ValueError(f"options must be a dict, got {options!r}")
    unknown = sorted(set(options or {}) - {"conditions"})
    if unknown:
        raise ValueError(f"unknown reset options {unknown}; known: ['conditions']")
    return (options or {}).get("conditions")


class ConditionToParamsEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]], Generic[C, P]):
    """One landing per episode of ``system`` (module docstring)."""

    metadata = {"render_modes": []}  # noqa: RUF012 (Gymnasium's convention is a class dict)

    def __init__(
        self,
        system: EnvSystem[C, P],
        parameter_space: BoxParameterSpace[P],
        condition_space: ConditionSpace[C],
        base_conditions: C,
    ) -> None:
        self.system = system
        self.parameter_space = parameter_space
        self.condition_space = condition_space
        self.base_conditions = base_conditions
        self.observation_names = condition_space.observation_names
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(len(parameter_space),), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(len(condition_space),), dtype=np.float32)
        self.conditions: C = base_conditions
        self.last_landing: Landing[P] | None = None

    # ---- conversions -------------------------------------------------------------------------------
    def action_to_params(self, action: Any) -> P:
        """The parameter set an action lands (``ValueError`` naming a bad component)."""
        return self.parameter_space.to_params(action)

    def params_to_action(self, params: P) -> NDArray[np.float32]:
        """The float32 action of ``params`` (``ValueError`` naming a field outside its tuned range)."""
        return self.parameter_space.to_action(params)

    def conditions_to_observation(self, conditions: C) -> NDArray[np.float32]:
        """The normalised observation of ``conditions`` (order ``observation_names``); ``ValueError``
        naming an observed field outside its range."""
        if not isinstance(conditions, type(self.base_conditions)):
            raise ValueError(
                f"conditions must be a {type(self.base_conditions).__name__}, got {type(conditions).__name__}"
            )
        return self.condition_space.observe(conditions)

    def sample_conditions(self, rng: np.random.Generator) -> C:
        """Draw conditions from the env's distribution with ``rng``."""
        return self.condition_space.sample(rng, self.base_conditions)

    def _condition_info(self) -> dict[str, Any]:
        info: dict[str, Any] = {
            f"condition_{k}": v for k, v in self.system.env.condition_info(self.conditions).items()
        }
        info["unobserved_changes"] = self.condition_space.unobserved_changes(
            self.conditions, self.base_conditions
        )
        return info

    # ---- Gymnasium API -------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        given = reset_conditions(options)
        if given is not None:
            conditions = self.system.env.coerce_conditions(given, self.base_conditions)
        else:
            conditions = self.sample_conditions(self.np_random)
        obs = self.conditions_to_observation(conditions)
        self.conditions = conditions
        self.last_landing = None
        self._reset_landing()
        return obs, self._condition_info()

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        params = self.parameter_space.to_params(action)
        landing = self.system.land(self.conditions, params)
        info: dict[str, Any] = dict(landing.metrics)
        info.update(landing.reward_terms)
        info.update(
            {f"constraint_{name}": landing.constraints[name] for name in self.system.constraint_names}
        )
        info.update({f"param_{k}": v for k, v in self.parameter_space.values(params).items()})
        info.update(self._condition_info())
        self.last_landing = landing
        self._landed(params)
        obs = self.conditions_to_observation(self.conditions)
        return obs, landing.reward, True, False, info

    # ---- hooks of subclasses that render ---------------------------------------------------------------
    def _reset_landing(self) -> None:
        """Called at ``reset`` (a rendering env forgets the last landing)."""

    def _landed(self, params: P) -> None:
        """Called after each landing (a rendering env keeps its time series)."""
