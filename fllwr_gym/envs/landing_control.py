"""``FLLWRLandingControl-v0``: re-tune the landing controller's compliance during the landing.

The landing of ``FLLWRLanding-v0`` (:func:`~fllwr_gym.fllwr.simulation.simulate.prepare_landing`), paused
every :data:`AGENT_PERIOD` (:class:`~fllwr_gym.fllwr.simulation.simulate.PreparedLanding`): at each step the
agent sees what the controller's sensors give and, until the next step, sets (``action``) a residual on the
hand-designed schedule's thigh/rocker stiffness and damping of each leg (``"compliance"``), a residual
torque on each IDU's command (``"torque_residual"``), or each IDU's torque with the controller's off
(``"torque"``). Zero action of either residual is the paper's controller: the episode is then the landing
of ``simulate_landing``, bit for bit, and its reward the one-step env's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from fllwr_gym.envs.base import reset_conditions
from fllwr_gym.envs.landing import resolve_condition_ranges
from fllwr_gym.envs.rendering import (
    STILL_QUALITY,
    STILL_SIZE,
    VIEWS,
    LandingReplay,
    ReplayRendered,
    coerce_quality,
)
from fllwr_gym.fllwr.controller.landing_controller import STATE_DTYPE
from fllwr_gym.fllwr.forms import coerce_options
from fllwr_gym.fllwr.hardware.sensors import read_sensors
from fllwr_gym.fllwr.objectives import REWARD_TERMS, RewardWeights, total_reward
from fllwr_gym.fllwr.params import (
    BASELINE_PARAMS,
    LEG_NAMES,
    PAPER_CASES,
    RESIDUAL_DAMPING_SPAN,
    RESIDUAL_STIFFNESS_SPAN,
    RESIDUAL_TORQUE_SPAN,
    ComplianceParams,
    DescentConditions,
    RobotParams,
)
from fllwr_gym.fllwr.simulation.simulate import (
    PreparedLanding,
    SimulationOptions,
    landing_model,
    prepare_landing,
)
from fllwr_gym.fllwr.simulation.stopping import GO_ON
from fllwr_gym.fllwr.spaces import coerce_conditions
from fllwr_gym.fllwr.system import FllwrSystem

__all__ = ["ACTIONS", "AGENT_PERIOD", "AGENT_PERIOD_RANGE", "FLLWRLandingControlEnv", "observation_names"]

AGENT_PERIOD = 0.01
"""The agent's step [s] (assumed: 40 ticks of the 4 kHz loop and 5 samples of the 500 Hz IMU, so that
every step sees whole IMU samples; about transition 1's 9.5 ms (``BASELINE_PARAMS``), the fastest switch
of the schedule, so that the agent acts once per leg's touchdown as it happens; 10 steps in transition 2's
96 ms and ~76 in the 0.76 s compression; ~300 steps in the 3 s window, which an RL agent's credit
assignment still spans)."""
AGENT_PERIOD_RANGE = (0.005, 0.02)
"""Admissible ``agent_period`` [s] (assumed: from half of transition 1's 9.5 ms, two decisions in it, to
twice it)."""

ACTIONS = ("compliance", "torque_residual", "torque")
"""What the action sets (the ``action`` argument): the compliance residual, a residual torque on each IDU,
or each IDU's torque with the controller's command off."""

_JOINTS = ("side", "thigh", "rocker")
_IMU = ("roll", "pitch", "roll_rate", "pitch_rate", "vertical_accel")


def observation_names(condition_names: tuple[str, ...]) -> tuple[str, ...]:
    """The names of the observation's components, in order, after the observed condition fields."""
    joints = [f"{leg}_{joint}" for leg in LEG_NAMES for joint in _JOINTS]
    return (
        *(f"condition_{name}" for name in condition_names),
        "time",
        *(f"angle_{j}" for j in joints),
        *(f"speed_{j}" for j in joints),
        *(f"torque_{j}" for j in joints),
        *(f"imu_{name}" for name in _IMU),
        "body_phase",
        *(f"grounded_{leg}" for leg in LEG_NAMES),
        *(f"stiffness_{leg}" for leg in LEG_NAMES),
        *(f"damping_{leg}" for leg in LEG_NAMES),
    )


def _action_names(action: str) -> tuple[str, ...]:
    if action == "compliance":
        return tuple(f"{kind}_{leg}" for leg in LEG_NAMES for kind in ("stiffness", "damping"))
    return tuple(f"torque_{leg}_{joint}" for leg in LEG_NAMES for joint in _JOINTS)


_DOC = """

    ## Description

    The landing of ``FLLWRLanding-v0`` (the FLLWR of Yin et al. 2022, seed 000, under the paper's landing
    controller), paused every ``agent_period`` (default 10 ms, 40 control ticks): the compiled loop runs
    the ticks of one step and returns with every state kept
    (``fllwr_gym.fllwr.simulation.simulate.PreparedLanding``). At each step the agent sees what the
    controller's sensors give and sets a residual on the hand-designed schedule's thigh/rocker stiffness
    and damping of each leg, held until the next step. Zero action is the paper's controller: the episode
    is then the landing of ``simulate_landing(conditions, base_params)``, bit for bit, and its return the
    one-step env's reward.

    ## Action Space

    ``Box(-1, 1, (8,), float32)``: per leg (``leg1`` .. ``leg4``) a stiffness and a damping component
    (``env.action_names``: ``stiffness_leg1``, ``damping_leg1``, ...). The controller's thigh and rocker
    joints of the leg get K = max(K_schedule + a_K · 2000 N·m/rad, 0) and B = max(B_schedule + a_B · 75
    N·m·s/rad, 0) (``RESIDUAL_STIFFNESS_SPAN``, ``RESIDUAL_DAMPING_SPAN`` in ``fllwr_gym.fllwr.params``),
    K_schedule and B_schedule the schedule's of that tick (Sec. 4.4's three transitions); the side joints
    keep (K2, B3). Additive, so that a leg in transition 1's zero-force state (K = B = 0) can be given
    stiffness. A component that is not finite, outside [-1, 1] or of the wrong shape raises
    ``ValueError`` naming it.

    ``action="torque_residual"``: ``Box(-1, 1, (12,), float32)``, per IDU (``torque_leg1_side``,
    ``torque_leg1_thigh``, ``torque_leg1_rocker``, ... leg-major) a torque a · 50 N·m
    (``RESIDUAL_TORQUE_SPAN``) added to the controller's command ahead of the IDU envelope (200 N·m, the
    speed's derating, faults). Zero action is the paper's controller, bit for bit.

    ``action="torque"``: the same 12 components, each IDU commanded a · ``robot.torque_limit`` (200
    N·m) alone: the controller's command is off, the IDU envelope still applies, at the same rate. The
    controller still reads its sensors, detects touchdowns and runs its schedule, so the observation is
    the same (``stiffness_<leg>``, ``damping_<leg>``: what it would command). Zero action commands
    nothing: the lander falls on limp legs.

    ## Observation Space

    ``Box(-inf, inf, (m + 55,), float32)`` (``env.observation_names``): the descent condition the
    controller is told, as ``FLLWRLanding-v0`` observes it (the fields ``condition_ranges`` varies, each
    in [-1, 1]; default m = 9), then the controller's readout of its latest tick (at ``reset``: the one
    its first tick makes; through the sensors' faults where the conditions have them):

    | Components | Observation | Unit |
    |------------|-------------|------|
    | 1 | ``time``: the landing's time | s |
    | 12 | ``angle_<leg>_<joint>``: joint angles (side, thigh, rocker per leg) | rad |
    | 12 | ``speed_<leg>_<joint>``: joint speeds | rad/s |
    | 12 | ``torque_<leg>_<joint>``: the IDUs' torque sensors | N·m |
    | 5 | ``imu_roll``, ``imu_pitch``, their rates, ``imu_vertical_accel`` (at 500 Hz) | rad, rad/s, m/s² |
    | 1 | ``body_phase``: 0 preparation, 1 synergy adjustment, 2 full support (Sec. 4.2) | - |
    | 4 | ``grounded_<leg>``: 1 once the touchdown detector has seen the leg land | - |
    | 8 | ``stiffness_<leg>``, ``damping_<leg>``: thigh/rocker gains commanded | N·m/rad, N·m·s/rad |

    ## Rewards

    0 at every step but the last; the last's reward is the one-step env's of the finished landing
    (``fllwr_gym.fllwr.objectives``: ``reward_torque + reward_clearance + reward_bounce + reward_tilt +
    reward_failure + reward_weakest``, ``math.fsum``), so an episode's return is that reward, every failure
    below every success. Every step's ``info`` carries the six ``reward_*`` terms, whose ``math.fsum`` is
    the step's reward exactly (zeros before the last step); the last also every metric of the landing, the
    constraints ``constraint_<name>`` (≤ 0 feasible: peak commanded torque, clearance, bounce, tip-over,
    joint overspeed, settling, failure; shifted by ``margin``) and the conditions ``condition_<field>``.
    Every step's ``info`` has ``time`` [s], ``ticks`` [-] and ``stop_reason`` ("" while the landing goes on).

    ## Starting State

    As ``FLLWRLanding-v0``: ``reset`` draws each field of ``condition_ranges`` from ``env.np_random``
    (seeded by ``reset(seed=...)``), or takes ``options={"conditions": c}``; the landing starts as
    ``sim_options.start`` says.

    ## Episode End

    ``terminated`` when the landing stops before its window ends: settled (``early_stop``), tipped over,
    hit the body, diverged (a failure, ``info["failure_reason"] = "diverged"``), or its plan unreachable;
    ``truncated`` when it reaches the window's end, ``duration_after_touchdown`` after the first contact.

    ## Arguments

    | Argument | Default | Meaning |
    |----------|---------|---------|
    | ``action`` | ``"compliance"`` | what it sets: ``"compliance"``, ``"torque_residual"``, ``"torque"`` |
    | ``base_params`` | ``BASELINE_PARAMS`` | the compliance set: the schedule the residual acts on |
    | ``condition_ranges`` | ``DEFAULT_CONDITION_RANGES`` | ``{field: (low, high)}`` at reset (faults add) |
    | ``base_conditions`` | ``"vertical"`` | the fixed fields (a ``DescentConditions`` or a preset name) |
    | ``robot`` | ``RobotParams()`` | the robot |
    | ``sim_options`` | ``SimulationOptions()`` | start, time after touchdown [s], rates [Hz] ... |
    | ``reward_weights`` | ``RewardWeights()`` | weights of the reward terms [-] |
    | ``margin`` | 0 | design margin the constraints require, a fraction of each rating in [0, 1) [-] |
    | ``agent_period`` | 0.01 | the agent's step [s], a whole number of control ticks in [0.005, 0.02] |
    | ``render_mode`` | ``None`` | ``"rgb_array"`` or ``"rgb_array_list"`` (Rendering) |
    | ``width``, ``height`` | 480, 360 | frame size [pixel] |
    | ``camera`` | ``"side"`` | a view of ``VIEWS`` (``"side"``, ``"front"``, ``"above"``) |

    ## Rendering

    ``"rgb_array"``: the current state; ``"rgb_array_list"``: the states of the steps since the last
    ``render()``. One frame per step, at ``metadata["render_fps"]`` = 1 / ``agent_period`` frames per
    simulated second (``FLLWRLanding-v0``'s renderer, ``STILL_QUALITY``); ``RecordLandingVideo`` or
    Gymnasium's ``RecordVideo`` record them.

    ## Version History

    * v0: initial version (``action="compliance"``); the ``action`` argument's torque variants.
    """


class FLLWRLandingControlEnv(ReplayRendered, gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    metadata = {"render_modes": ["rgb_array", "rgb_array_list"], "render_fps": round(1.0 / AGENT_PERIOD)}  # noqa: RUF012

    def __init__(
        self,
        base_params: ComplianceParams = BASELINE_PARAMS,
        condition_ranges: Mapping[str, tuple[float, float]] | None = None,
        base_conditions: DescentConditions | str = "vertical",
        robot: RobotParams | None = None,
        sim_options: SimulationOptions | Mapping[str, Any] | None = None,
        reward_weights: RewardWeights | None = None,
        margin: float = 0.0,
        agent_period: float = AGENT_PERIOD,
        render_mode: str | None = None,
        width: int | None = None,
        height: int | None = None,
        camera: str = "side",
        action: str = "compliance",
    ) -> None:
        if action not in ACTIONS:
            raise ValueError(f"action must be one of {list(ACTIONS)}, got {action!r}")
        if not isinstance(base_params, ComplianceParams):
            raise ValueError(f"base_params must be a ComplianceParams, got {type(base_params).__name__}")
        if isinstance(base_conditions, str):
            base_conditions = coerce_conditions(base_conditions, PAPER_CASES["vertical"])
        if not isinstance(base_conditions, DescentConditions):
            raise ValueError(
                f"base_conditions must be a DescentConditions or a preset name, got {base_conditions!r}"
            )
        robot = RobotParams() if robot is None else robot
        self.system = FllwrSystem(
            coerce_options(sim_options),
            robot,
            RewardWeights() if reward_weights is None else reward_weights,
            margin=margin,
        )
        self.condition_space = self.system.condition_space(resolve_condition_ranges(condition_ranges))
        self.base_params, self.base_conditions = base_params, base_conditions
        self.robot, self.sim_options = self.system.robot, self.system.options
        rate = self.sim_options.control_rate
        low, high = AGENT_PERIOD_RANGE
        ticks = round(agent_period * rate) if isinstance(agent_period, int | float) else 0
        if (
            isinstance(agent_period, bool)
            or not isinstance(agent_period, int | float)
            or not low <= agent_period <= high
            or not math.isclose(ticks / rate, agent_period, rel_tol=1e-9)
        ):
            raise ValueError(
                f"agent_period must be a whole number of control ticks (1 / {rate:g} Hz) in "
                f"[{low:g}, {high:g}] s, got {agent_period!r}"
            )
        self.agent_period, self.ticks_per_step = float(agent_period), ticks
        self.action, self.action_names = action, _action_names(action)
        self.observation_names = observation_names(self.condition_space.observation_names)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(len(self.action_names),), dtype=np.float32)
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, shape=(len(self.observation_names),), dtype=np.float32
        )
        if action == "compliance":
            self._span = np.tile([RESIDUAL_STIFFNESS_SPAN, RESIDUAL_DAMPING_SPAN], 4).reshape(4, 2)
        else:
            span = RESIDUAL_TORQUE_SPAN if action == "torque_residual" else self.robot.torque_limit
            self._span = np.full((4, 3), span)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.agent_period)}
        width = STILL_SIZE[0] if width is None else width
        height = STILL_SIZE[1] if height is None else height
        model = landing_model(base_conditions, self.robot, self.sim_options)
        for name, value, limit in (
            ("width", width, model.vis.global_.offwidth),
            ("height", height, model.vis.global_.offheight),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or not 0 < value <= limit:
                raise ValueError(f"{name} must be an int in [1, {limit}] pixels, got {value!r}")
        if camera not in VIEWS:
            raise ValueError(f"camera must be one of {sorted(VIEWS)}, got {camera!r}")
        self.width, self.height, self.camera = width, height, camera
        self.conditions = base_conditions
        self.landing: PreparedLanding | None = None
        self._condition_observation = np.zeros(len(self.condition_space), np.float32)
        self._renderer: LandingReplay | None = None
        self._unrendered: list[NDArray[np.float64]] = []

    # ---- the landing -------------------------------------------------------------------------------
    def _observe(self, state: np.ndarray) -> NDArray[np.float32]:
        landing = self.landing
        assert landing is not None
        s = state[0]
        torque = landing.loop_config[0]["torque_sensor"]
        parts = (
            self._condition_observation,
            (landing.data.time,),
            s["joint_angle"].ravel(),
            s["joint_speed"].ravel(),
            landing.data.sensordata[torque : torque + 12],
            (s["roll"], s["pitch"], s["roll_rate"], s["pitch_rate"], s["vertical_accel"]),
            (s["body_phase"],),
            s["leg_phase"],
            s["stiffness"],
            s["damping"],
        )
        return np.concatenate([np.asarray(p, np.float64).ravel() for p in parts]).astype(np.float32)

    def _first_readout(self) -> np.ndarray:
        """The controller's state after the readout its first tick makes (a copy: the landing's own is
        left to the loop)."""
        landing = self.landing
        assert landing is not None
        state = np.zeros(1, STATE_DTYPE)
        state[0] = landing.state[0]
        readout = getattr(read_sensors, "from_python", read_sensors)  # plain Python under NUMBA_DISABLE_JIT
        readout(landing.config[0], state[0], landing.data.sensordata)
        return state

    def _offsets(self, action: Any) -> NDArray[np.float64]:
        raw = np.asarray(action)
        if raw.dtype.kind not in "fiu":
            n = len(self.action_names)
            raise ValueError(f"action must be {n} real numbers, got {action!r} (dtype {raw.dtype})")
        a = raw.astype(np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        for i, name in enumerate(self.action_names):
            x = float(a[i])
            if not math.isfinite(x):
                raise ValueError(f"action[{i}] ({name}) must be finite, got {x!r}")
            if not -1.0 <= x <= 1.0:
                raise ValueError(f"action[{i}] ({name}) must lie in [-1, 1], got {x!r}")
        return a.reshape(self._span.shape) * self._span

    # ---- Gymnasium API -----------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        given = reset_conditions(options)
        if given is not None:
            conditions = coerce_conditions(given, self.base_conditions)
        else:
            conditions = self.condition_space.sample(self.np_random, self.base_conditions)
        self._condition_observation = self.condition_space.observe(conditions)
        self.conditions = conditions
        self.landing = prepare_landing(
            conditions, self.base_params, self.robot, self.sim_options, own_data=True
        )
        self.landing.config[0]["controller_off"] = self.action == "torque"
        self._unrendered = [self.landing.data.qpos.copy()]
        info = {"time": self.landing.data.time, "ticks": 0, "stop_reason": ""}
        info.update({f"condition_{k}": v for k, v in self.system.env.condition_info(conditions).items()})
        return self._observe(self._first_readout()), info

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        landing = self.landing
        if landing is None or landing.ended:
            raise RuntimeError("step() needs reset() first (the episode has ended)")
        offsets = self._offsets(action)
        landing.config[0]["compliance_offset" if self.action == "compliance" else "torque_offset"] = offsets
        stop = landing.advance(self.ticks_per_step)
        if self.render_mode is not None:
            self._unrendered.append(landing.data.qpos.copy())
        info: dict[str, Any] = {"time": landing.data.time, "ticks": landing.ticks, "stop_reason": ""}
        obs = self._observe(landing.state)
        if stop == GO_ON:
            terms = dict.fromkeys(REWARD_TERMS, 0.0)
            info.update(terms)
            return obs, total_reward(terms), False, False, info
        metrics = landing.finish().metrics
        terms = self.system.reward_terms(metrics)
        constraints = self.system.constraints(metrics)
        info.update(metrics)
        info.update(terms)
        info.update({f"constraint_{name}": value for name, value in constraints.items()})
        info.update({f"condition_{k}": v for k, v in self.system.env.condition_info(self.conditions).items()})
        truncated = landing.window_ended and metrics["failure_reason"] != "diverged"
        return obs, total_reward(terms), not truncated, truncated, info

    # ---- rendering ---------------------------------------------------------------------------------
    def render(self) -> NDArray[np.uint8] | list[NDArray[np.uint8]] | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to the env")
            return None
        replay = self._replay_of(self.conditions, coerce_quality(None, STILL_QUALITY))
        now = self.landing.data.qpos if self.landing is not None else replay.initial_qpos()
        if self.render_mode == "rgb_array_list":
            states, self._unrendered = self._unrendered or [np.array(now)], []
            return [replay.frame(qpos) for qpos in states]
        return replay.frame(np.array(now))


FLLWRLandingControlEnv.__doc__ = _DOC
