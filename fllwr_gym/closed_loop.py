"""Closed-loop policies of ``FLLWRLandingControl-v0``: the observation scaling, their files, one landing.

A policy acts at every agent step on the control env's observation divided by :func:`observation_scale`
(:class:`ScaledObservation`: each component over a physical bound of its unit, so that an MLP sees values of
order one without statistics to ship). :func:`make_env` builds the wrapped env from a configuration's
``env`` entry; :func:`load_closed_loop_policy` reads an SB3 archive and the ``config.json`` beside it;
:func:`land` runs one episode (a policy, or the zero action: the paper's controller) and returns the last
step's ``info`` with the body's height at every step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from fllwr_gym.envs.landing_control import ACTIONS, FLLWRLandingControlEnv
from fllwr_gym.fllwr.params import DescentConditions
from fllwr_gym.fllwr.params.compliance import RESIDUAL_DAMPING_SPAN, RESIDUAL_STIFFNESS_SPAN
from fllwr_gym.fllwr.params.constants import IDU_SPEED_LIMIT, IDU_TORQUE_LIMIT, LUNAR_GRAVITY
from fllwr_gym.policy import PolicyLoadError, algorithm_class, check_spaces, read_policy_config

__all__ = [
    "CLOSED_LOOP_FORMAT",
    "ClosedLoopPolicy",
    "ScaledObservation",
    "land",
    "load_closed_loop_policy",
    "make_env",
    "observation_scale",
]

CLOSED_LOOP_FORMAT = "fllwr_gym.closed_loop_policy/1"
"""The ``format`` of a closed-loop policy's ``config.json``."""

_ENV_KEYS = ("action", "duration_after_touchdown")

_SCALES = {
    "time": 3.0,  # [s]: the default window after touchdown
    "angle": math.pi,  # [rad]
    "speed": IDU_SPEED_LIMIT,  # [rad/s]: the IDU's rated speed, 5.24 rad/s (000 Sec. 2.3)
    "torque": IDU_TORQUE_LIMIT,  # [N·m]: the IDU's limit (000 Sec. 2.3)
    "imu_roll": 0.5,  # [rad]: about the tip-over tilt
    "imu_pitch": 0.5,
    "imu_roll_rate": 5.0,  # [rad/s]
    "imu_pitch_rate": 5.0,
    "imu_vertical_accel": 10.0 * LUNAR_GRAVITY,  # [m/s²]
    "body_phase": 2.0,  # [-]: phases 0, 1, 2
    "grounded": 1.0,
    "stiffness": 2.0 * RESIDUAL_STIFFNESS_SPAN,  # [N·m/rad]: the schedule's stiffest plus a full residual
    "damping": 2.0 * RESIDUAL_DAMPING_SPAN,  # [N·m·s/rad]
}
"""Each observation's scale, by the prefix of its name (assumed: a physical bound of its unit, so that a
component lies in about [-1, 1]; the observed conditions already do)."""


def observation_scale(names: tuple[str, ...]) -> NDArray[np.float32]:
    """The scale of each observation component of ``names`` (``FLLWRLandingControlEnv.observation_names``)."""
    scale = []
    for name in names:
        if name.startswith("condition_"):
            scale.append(1.0)
            continue
        key = next((k for k in sorted(_SCALES, key=len, reverse=True) if name.startswith(k)), None)
        if key is None:
            raise ValueError(f"no scale for observation {name!r}")
        scale.append(_SCALES[key])
    return np.asarray(scale, np.float32)


class ScaledObservation(gym.ObservationWrapper):
    """The control env's observation divided by :func:`observation_scale`."""

    def __init__(self, env: FLLWRLandingControlEnv) -> None:
        super().__init__(env)
        self.scale = observation_scale(env.observation_names)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, env.observation_space.shape, np.float32)

    def observation(self, observation: NDArray[np.float32]) -> NDArray[np.float32]:
        return (observation / self.scale).astype(np.float32)


def make_env(env: Mapping[str, Any] | None = None, **kwargs: Any) -> ScaledObservation:
    """The scaled control env of a configuration's ``env`` entry (``action``, ``duration_after_touchdown``
    [s]); ``kwargs`` go to ``FLLWRLandingControlEnv`` (``base_params``, ``condition_ranges``, ...)."""
    values = dict(env or {})
    unknown = sorted(set(values) - set(_ENV_KEYS))
    if unknown:
        raise ValueError(f"unknown env keys {unknown}; known: {list(_ENV_KEYS)}")
    action = values.get("action", "compliance")
    if action not in ACTIONS:
        raise ValueError(f"action must be one of {list(ACTIONS)}, got {action!r}")
    options = {"duration_after_touchdown": float(values.get("duration_after_touchdown", 3.0))}
    return ScaledObservation(FLLWRLandingControlEnv(action=action, sim_options=options, **kwargs))


@dataclass
class ClosedLoopPolicy:
    """A loaded SB3 model and its configuration; :meth:`act` is its deterministic action."""

    model: Any
    config: dict[str, Any]
    path: Path | None = None
    env: ScaledObservation = field(init=False)

    def __post_init__(self) -> None:
        self.env = make_env(self.config.get("env"))
        check_spaces(self.model, self.env, str(self.path) if self.path else "model")

    @property
    def action(self) -> str:
        return self.env.unwrapped.action

    def act(self, observation: NDArray[np.float32]) -> NDArray[np.float32]:
        action, _ = self.model.predict(observation, deterministic=True)
        return np.clip(np.asarray(action, np.float32), -1.0, 1.0)


def load_closed_loop_policy(path: str | Path, device: str = "cpu") -> ClosedLoopPolicy:
    """An SB3 archive and the ``config.json`` beside it (``format`` :data:`CLOSED_LOOP_FORMAT`,
    ``algorithm``, ``env``); ``PolicyLoadError`` names what is missing or wrong."""
    path = Path(path)
    if not path.is_file():
        raise PolicyLoadError(f"no model file at {path}")
    config = read_policy_config(path.with_name("config.json"), CLOSED_LOOP_FORMAT)
    try:
        model = algorithm_class(str(config.get("algorithm", ""))).load(path, device=device)
    except PolicyLoadError:
        raise
    except Exception as error:  # SB3 raises many kinds on a damaged archive
        raise PolicyLoadError(f"{path} could not be loaded ({type(error).__name__}: {error})") from error
    return ClosedLoopPolicy(model=model, config=config, path=path)


def land(
    env: ScaledObservation,
    conditions: DescentConditions,
    act: Callable[[NDArray[np.float32]], NDArray[np.float32]] | None = None,
) -> tuple[dict[str, Any], NDArray[np.float64]]:
    """One episode of ``env`` on ``conditions``: ``act(observation)``'s actions (``ClosedLoopPolicy.act``),
    or zero (the paper's controller on ``env``'s compliance set). The last step's ``info`` and the body's
    height [m] after each step."""
    obs, _ = env.reset(options={"conditions": conditions})
    zero = np.zeros(env.action_space.shape, np.float32)
    heights = [float(env.unwrapped.landing.data.qpos[2])]
    while True:
        obs, _, terminated, truncated, info = env.step(zero if act is None else act(obs))
        heights.append(float(env.unwrapped.landing.data.qpos[2]))
        if terminated or truncated:
            return info, np.asarray(heights)
