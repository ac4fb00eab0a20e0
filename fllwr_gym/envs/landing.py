"""``FLLWRLanding-v0``: choose the landing controller's compliance parameters for a descent condition."""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import NDArray

from fllwr_gym.model import ModelIndex
from fllwr_gym.objectives import (
    CONSTRAINT_NAMES,
    RewardWeights,
    landing_constraints,
    landing_reward,
    total_reward,
)
from fllwr_gym.parameter_space import DEFAULT_TUNED, LOG_DECADE, ParameterSpace
from fllwr_gym.params import (
    BASELINE_PARAMS,
    PAPER_CASES,
    ComplianceParams,
    DescentConditions,
    RobotParams,
)
from fllwr_gym.provenance import check_type, param_info
from fllwr_gym.simulate import (
    LandingResult,
    SimulationOptions,
    initial_state,
    landing_model,
    simulate_landing,
)

__all__ = [
    "DEFAULT_CONDITION_RANGES",
    "VIEWS",
    "FLLWRLandingEnv",
    "condition_values",
    "render_landing_frames",
    "save_frame",
    "save_video",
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

_FOOT_FIELDS = tuple(f"foot_offset_{leg}" for leg in range(1, 5))


def condition_values(conditions: DescentConditions) -> dict[str, float]:
    """Every field of ``conditions`` as a flat ``{name: value}`` (``foot_offsets`` as ``foot_offset_1..4``),
    in ``DescentConditions`` field order."""
    values = {}
    for f in dataclasses.fields(DescentConditions):
        if f.name == "foot_offsets":
            values.update(zip(_FOOT_FIELDS, map(float, conditions.foot_offsets), strict=True))
        else:
            values[f.name] = float(getattr(conditions, f.name))
    return values


def _observed_fields(ranges: Mapping[str, tuple[float, float]]) -> tuple[str, ...]:
    names = []
    for f in dataclasses.fields(DescentConditions):
        if f.name in ranges:
            names.extend(_FOOT_FIELDS if f.name == "foot_offsets" else (f.name,))
    return tuple(names)


def _coerce_ranges(ranges: Any) -> dict[str, tuple[float, float, bool]]:
    if not isinstance(ranges, Mapping) or not ranges:
        raise ValueError(
            f"condition_ranges must map at least one DescentConditions field to (low, high), got {ranges!r}"
        )
    known = {f.name for f in dataclasses.fields(DescentConditions)}
    out = {}
    for name, bounds in ranges.items():
        if name not in known:
            raise ValueError(
                f"condition_ranges names unknown DescentConditions field {name!r}; known: {sorted(known)}"
            )
        if not isinstance(bounds, tuple | list | np.ndarray) or len(bounds) != 2:
            raise ValueError(f"condition_ranges[{name!r}] must be (low, high), got {bounds!r}")
        low, high = (check_type(f"condition_ranges[{name!r}]", float, b) for b in bounds)
        info = param_info(DescentConditions, name)
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ValueError(
                f"condition_ranges[{name!r}] must be finite (low, high) with low <= high, got {bounds!r}"
            )
        too_low = info.low is not None and (low < info.low or (low == info.low and not info.low_inclusive))
        if too_low or (info.high is not None and high > info.high):
            raise ValueError(
                f"condition_ranges[{name!r}] = {(low, high)} leaves DescentConditions.{name}'s admissible "
                f"range [{info.low}, {info.high}] {info.unit}"
            )
        out[name] = (low, high, bool(low > 0.0 and high / low >= LOG_DECADE))
    return out


def _coerce_conditions(value: Any, base: DescentConditions) -> DescentConditions:
    if isinstance(value, DescentConditions):
        return value
    if isinstance(value, str):
        if value not in PAPER_CASES:
            raise ValueError(f"unknown condition preset {value!r}; presets: {sorted(PAPER_CASES)}")
        return PAPER_CASES[value]
    if isinstance(value, Mapping):
        known = {f.name for f in dataclasses.fields(DescentConditions)}
        unknown = sorted(set(value) - known)
        if unknown:
            raise ValueError(f"unknown DescentConditions fields {unknown}")
        fields = dict(value)
        if isinstance(fields.get("foot_offsets"), list | np.ndarray):
            fields["foot_offsets"] = tuple(fields["foot_offsets"])
        return dataclasses.replace(base, **fields)
    raise ValueError(
        f"options['conditions'] must be a DescentConditions, a preset name or a dict, got {value!r}"
    )


def _coerce_options(options: Any) -> SimulationOptions:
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


class FLLWRLandingEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """
    ## Description

    The four-legged landing and walking robot of Yin et al. (2022, seed 000), 40 kg plus payload, lands
    on a Kelvin-Voigt ground in lunar gravity under the paper's landing controller (Sec. 4: touchdown
    detection, the three compliance transitions, the Eq. 21-22 active compression, the PID/VTLSA
    stabiliser), its 12 IDUs limited to 200 N·m and 5.24 rad/s. The agent observes the descent
    condition and chooses the controller's compliance parameters; one step simulates the whole landing
    (``fllwr_gym.simulate_landing``) and the episode ends. A safe landing keeps every IDU command within
    200 N·m and the body origin above 0.2575 m (000 Sec. 6), does not bounce or tip over.

    ## Action Space

    ``Box(-1, 1, (n,), float32)``, one component per tuned ``ComplianceParams`` field (``tuned``,
    default ``DEFAULT_TUNED``, n = 11); the others stay at ``base_params`` (default the calibrated
    ``BASELINE_PARAMS``). ``a = −1`` is the field's low end, ``a = 0`` its base value, ``a = +1`` its
    high end, log-scaled on each side where the range spans a decade (``fllwr_gym.ParameterSpace``;
    ``env.action_to_params`` / ``env.params_to_action`` map both ways, so the baseline's action is
    exactly 0). Default:

    | Num | Parameter | Min | Base | Max | Unit | Scale |
    |-----|-----------|-----|------|-----|------|-------|
    | 0 | k0, K0, thigh/shank stiffness before touchdown | 10 | 1187.14 | 5000 | N·m/rad | log |
    | 1 | b0, B0, damping before touchdown | 0.1 | 1.62943 | 200 | N·m·s/rad | log |
    | 2 | k2, K2, stiffness reached by transition 2 | 10 | 556.497 | 5000 | N·m/rad | log |
    | 3 | b2, B2, damping reached by transition 2 | 0.1 | 9.47456 | 200 | N·m·s/rad | log |
    | 4 | b3, B3, damping reached by transition 3 | 0.1 | 170.207 | 300 | N·m·s/rad | log |
    | 5 | transition1_duration, to the zero-tiptoe-force state | 0.001 | 0.002866 | 0.2 | s | log |
    | 6 | transition2_duration, full support to K2, B2 | 0.001 | 0.058941 | 0.5 | s | log |
    | 7 | transition3_start, delay after full support | 0 | 0.096773 | 1 | s | linear |
    | 8 | transition3_duration, to B3 | 0.001 | 0.03536 | 0.5 | s | log |
    | 9 | compression, d of Eq. 22 | −0.5 | −0.336743 | 0 | m | linear |
    | 10 | compression_duration, T of Eq. 21-22 | 0.02 | 0.70823 | 2 | s | log |

    ## Observation Space

    ``Box(-1, 1, (m,), float32)``: the fields that ``condition_ranges`` varies, in ``DescentConditions``
    field order (``env.observation_names``), each mapped linearly (log where the range spans a decade)
    from [low, high] onto [−1, 1]; a range with low == high reads 0. Default (m = 9):

    | Num | Observation | Min | Max | Unit |
    |-----|-------------|-----|-----|------|
    | 0 | vertical_velocity, v_z at first touchdown | −3.0 | −1.0 | m/s |
    | 1 | horizontal_velocity, v_x | −0.6 | 0.6 | m/s |
    | 2 | lateral_velocity, v_y | −0.6 | 0.6 | m/s |
    | 3 | payload | 0 | 140 | kg |
    | 4 | ground_stiffness, K_g | 6000 | 24000 | N/m |
    | 5 | ground_damping, B_g | 1000 | 4000 | N·s/m |
    | 6 | friction, Coulomb coefficient | 0.5 | 1.0 | - |
    | 7 | roll at the start | −0.1 | 0.1 | rad |
    | 8 | pitch at the start | −0.1 | 0.1 | rad |

    Other fields may be varied too: ``gravity`` [m/s²], the terrain (``fllwr_gym.terrain``: ``slope`` and
    ``slope_direction`` [rad], ``foot_offsets`` [m] (one range for all four legs, observed as
    ``foot_offset_1..4``), ``rock_density`` [1/m²], ``rock_size`` [m], ``terrain_seed`` [-], drawn as a
    whole number), ``release_height`` [m]. Conditions given to ``reset`` must lie inside the ranges of the
    observed fields (``ValueError`` otherwise); unobserved fields may take any admissible value.

    ## Rewards

    ``reward = reward_torque + reward_clearance + reward_bounce + reward_tilt + reward_failure``
    (``fllwr_gym.objectives``; the reward is their correctly rounded sum, ``math.fsum``), with τ_cmd the
    largest IDU command [N·m], τ_max = 200 N·m, the height margin (h_min − 0.2575 m) / 0.2575 m, the
    largest foot bounce z_b [m] against 5 mm, and the peak roll/pitch θ_max [deg] against 45°:

    | Term | Value (default weights ``RewardWeights()``) |
    |------|-------|
    | reward_torque | 1 · clip(1 − τ_cmd / τ_max, −1, 1) |
    | reward_clearance | 1 · clip(height margin, −1, 1) |
    | reward_bounce | −0.2 · min(z_b / 5 mm, 10) |
    | reward_tilt | −1 · min(θ_max / 45°, 1) |
    | reward_failure | −4 if the landing failed (any ``failure_reason``), else 0 |

    Every failure scores below every success. ``info`` also carries every metric of the landing
    (``LandingResult.metrics``: ``peak_torque`` [N·m], ``torque_margin``, ``min_body_height`` [m],
    ``height_margin``, ``max_roll_deg``, ``max_pitch_deg`` [deg], times [s], ``bounce_height``,
    ``foot_slip`` [m], ``energy_dissipated`` [J], ``success``, ``failure_reason`` ...), the constraint
    values ``constraint_torque``, ``constraint_clearance``, ``constraint_bounce``, ``constraint_tip_over``
    and ``constraint_failure`` (≤ 0 feasible, for Optuna's ``trial.set_constraint``), the simulated
    parameters ``param_<field>`` and the conditions ``condition_<field>``.

    ## Starting State

    ``reset`` draws each field of ``condition_ranges`` uniformly (log-uniformly where log-scaled) from
    ``env.np_random`` (seeded by ``reset(seed=...)``), the others from ``base_conditions``; or takes
    ``options={"conditions": c}`` with ``c`` a ``DescentConditions``, a preset name of ``PAPER_CASES``
    (``"vertical"``, ``"parabolic"``) or a dict of fields replacing ``base_conditions``'. The landing
    starts as ``sim_options.start`` says: ``"touchdown"`` (default, the lowest foot 2 mm above the
    ground at the condition's velocity) or ``"release"`` (from rest at ``release_height``).

    ## Episode End

    Every episode is one step: ``terminated=True``, ``truncated=False``. A landing that diverges, tips
    over or hits the body is a failure (``info["failure_reason"]``), never an exception.

    ## Arguments

    | Argument | Default | Meaning |
    |----------|---------|---------|
    | ``tuned`` | ``DEFAULT_TUNED`` | the ``ComplianceParams`` fields of the action, in order |
    | ``base_params`` | ``BASELINE_PARAMS`` | the untuned fields and the action's centre |
    | ``param_ranges`` | ``None`` | ``{field: (low, high)}`` narrowing a tuned field's range |
    | ``condition_ranges`` | ``DEFAULT_CONDITION_RANGES`` | ``{field: (low, high)}`` drawn at reset |
    | ``base_conditions`` | ``"vertical"`` | the fixed fields (a ``DescentConditions`` or a preset name) |
    | ``robot`` | ``RobotParams()`` | the robot |
    | ``sim_options`` | ``SimulationOptions()`` | start, time after touchdown [s], rates [Hz] ... |
    | ``reward_weights`` | ``RewardWeights()`` | weights of the reward terms [-] |
    | ``render_mode`` | ``None`` | ``"human"``, ``"rgb_array"`` or ``"rgb_array_list"`` |
    | ``width``, ``height`` | 480, 360 | frame size [pixel] |
    | ``camera`` | ``"side"`` | a view of ``VIEWS`` (``"side"``, ``"front"``, ``"above"``) or an MJCF camera |

    Unknown arguments raise ``TypeError``; invalid values and ranges ``ValueError`` naming them.

    ## Rendering

    ``"rgb_array"``: ``render()`` returns the current state, an (height, width, 3) uint8 frame: the end of
    the last landing, or before the first step the robot at its initial posture. ``"rgb_array_list"``:
    the first ``render()`` after a step returns the landing replayed (``LandingResult.qpos`` on
    ``landing_model``) at ``metadata["render_fps"]`` frames per simulated second, later ones the current
    state. Video: :class:`fllwr_gym.wrappers.RecordLandingVideo` (``RecordVideo`` recording every frame
    of the list; Gymnasium's own ``RecordVideo`` keeps one frame per step, so two per landing), MP4 with
    the ``video`` extra; ``save_video`` writes frames as an animated GIF without extra dependencies.
    ``"human"``: each step replays the landing in real time in MuJoCo's viewer (needs a display; Xvfb
    works). Headless, ``import fllwr_gym`` sets ``MUJOCO_GL=egl`` (or ``osmesa``) itself when mujoco is
    not imported yet (:mod:`fllwr_gym._gl`); otherwise set ``MUJOCO_GL`` before importing mujoco.

    ## Vector envs

    Every episode is one step, so use Gymnasium's ``AutoresetMode.SAME_STEP``: each vector step is then a
    landing, the observation returned is the next condition's (the landing's own is
    ``info["final_obs"]``, its metrics ``info["final_info"]``). With the default ``NEXT_STEP`` every
    second step is a reset with reward 0::

        envs = gym.make_vec("FLLWRLanding-v0", num_envs=4, vectorization_mode="async",
                            vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP})

    SB3's ``make_vec_env`` / ``SubprocVecEnv`` reset done envs themselves and need nothing.

    ## Version History

    * v0: initial version (MuJoCo 3.3+, Gymnasium 1.1+).
    """

    metadata = {"render_modes": ["human", "rgb_array", "rgb_array_list"], "render_fps": 30}  # noqa: RUF012

    def __init__(
        self,
        tuned: Sequence[str] = DEFAULT_TUNED,
        base_params: ComplianceParams = BASELINE_PARAMS,
        param_ranges: Mapping[str, tuple[float, float]] | None = None,
        condition_ranges: Mapping[str, tuple[float, float]] | None = None,
        base_conditions: DescentConditions | str = "vertical",
        robot: RobotParams | None = None,
        sim_options: SimulationOptions | Mapping[str, Any] | None = None,
        reward_weights: RewardWeights | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        camera: str = "side",
    ) -> None:
        self.parameter_space = ParameterSpace(names=tuple(tuned), base=base_params, ranges=param_ranges or {})
        if isinstance(base_conditions, str):
            base_conditions = _coerce_conditions(base_conditions, PAPER_CASES["vertical"])
        if not isinstance(base_conditions, DescentConditions):
            raise ValueError(
                f"base_conditions must be a DescentConditions or a preset name, got {base_conditions!r}"
            )
        self.base_conditions = base_conditions
        self.condition_ranges = _coerce_ranges(
            DEFAULT_CONDITION_RANGES if condition_ranges is None else condition_ranges
        )
        self.observation_names = _observed_fields(self.condition_ranges)
        self.robot = RobotParams() if robot is None else robot
        if not isinstance(self.robot, RobotParams):
            raise ValueError(f"robot must be a RobotParams, got {type(self.robot).__name__}")
        self.sim_options = _coerce_options(sim_options)
        self.reward_weights = RewardWeights() if reward_weights is None else reward_weights
        if not isinstance(self.reward_weights, RewardWeights):
            raise ValueError(
                f"reward_weights must be a RewardWeights, got {type(self.reward_weights).__name__}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.render_mode = render_mode
        model = landing_model(base_conditions, self.robot, self.sim_options)
        for name, value, limit in (
            ("width", width, model.vis.global_.offwidth),
            ("height", height, model.vis.global_.offheight),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or not 0 < value <= limit:
                raise ValueError(f"{name} must be an int in [1, {limit}] pixels, got {value!r}")
        if not isinstance(camera, str) or (
            camera not in VIEWS and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0
        ):
            names = [*VIEWS, *(model.camera(i).name for i in range(model.ncam))]
            raise ValueError(f"camera must be a view or an MJCF camera, one of {names}, got {camera!r}")
        self.width, self.height, self.camera = width, height, camera

        n = len(self.parameter_space)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(
            -1.0, 1.0, shape=(len(self.observation_names),), dtype=np.float32
        )
        self.conditions: DescentConditions = base_conditions
        self.last_result: LandingResult | None = None
        self._landing_unrendered = False
        self._renderer: _Replay | None = None
        self._viewer: Any = None
        self._viewer_threads: set[threading.Thread] = set()
        self._viewer_conditions: DescentConditions | None = None

    # ---- conversions -------------------------------------------------------------------------------
    def action_to_params(self, action: Any) -> ComplianceParams:
        """The ``ComplianceParams`` an action simulates (``ValueError`` naming a bad component)."""
        return self.parameter_space.to_params(action)

    def params_to_action(self, params: ComplianceParams) -> NDArray[np.float32]:
        """The float32 action of ``params`` (``ValueError`` naming a field outside its tuned range)."""
        return self.parameter_space.to_action(params)

    def conditions_to_observation(self, conditions: DescentConditions) -> NDArray[np.float32]:
        """The normalised observation of ``conditions`` (order ``observation_names``); ``ValueError``
        naming an observed field outside its range."""
        if not isinstance(conditions, DescentConditions):
            raise ValueError(f"conditions must be a DescentConditions, got {type(conditions).__name__}")
        values = condition_values(conditions)
        obs = np.empty(len(self.observation_names), dtype=np.float64)
        for i, name in enumerate(self.observation_names):
            low, high, log = self.condition_ranges["foot_offsets" if name in _FOOT_FIELDS else name]
            v = values[name]
            if not low <= v <= high:
                raise ValueError(
                    f"condition {name} = {v!r} lies outside the env's range [{low}, {high}]; widen "
                    "condition_ranges to observe it"
                )
            if high == low:
                obs[i] = 0.0
            elif log:
                obs[i] = 2.0 * math.log(v / low) / math.log(high / low) - 1.0
            else:
                obs[i] = 2.0 * (v - low) / (high - low) - 1.0
        return np.clip(obs, -1.0, 1.0).astype(np.float32)

    def sample_conditions(self, rng: np.random.Generator) -> DescentConditions:
        """Draw conditions from the env's distribution with ``rng``."""
        fields: dict[str, Any] = {}
        for f in dataclasses.fields(DescentConditions):
            if f.name not in self.condition_ranges:
                continue
            low, high, log = self.condition_ranges[f.name]
            count = 4 if f.name == "foot_offsets" else 1
            u = rng.uniform(0.0, 1.0, count)
            draws = [float(low * (high / low) ** x) if log else float(low + (high - low) * x) for x in u]
            draws = [min(max(d, low), high) for d in draws]
            if f.type in (int, "int"):  # terrain_seed: a whole number drawn uniformly over the range
                draws = [min(max(round(d), math.ceil(low)), math.floor(high)) for d in draws]
            fields[f.name] = tuple(draws) if count == 4 else draws[0]
        return dataclasses.replace(self.base_conditions, **fields)

    # ---- Gymnasium API -------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"options must be a dict, got {options!r}")
        unknown = sorted(set(options or {}) - {"conditions"})
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; known: ['conditions']")
        if options and options.get("conditions") is not None:
            conditions = _coerce_conditions(options["conditions"], self.base_conditions)
        else:
            conditions = self.sample_conditions(self.np_random)
        obs = self.conditions_to_observation(conditions)
        self.conditions = conditions
        self.last_result = None
        self._landing_unrendered = False
        return obs, {f"condition_{k}": v for k, v in condition_values(conditions).items()}

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        params = self.parameter_space.to_params(action)
        result = simulate_landing(self.conditions, params, self.robot, self.sim_options)
        metrics = result.metrics
        limit = self.robot.torque_limit
        terms = landing_reward(metrics, self.reward_weights, torque_limit=limit)
        constraints = landing_constraints(metrics, torque_limit=limit)
        info: dict[str, Any] = dict(metrics)
        info.update(terms)
        info.update({f"constraint_{name}": constraints[name] for name in CONSTRAINT_NAMES})
        info.update({f"param_{k}": v for k, v in self.parameter_space.values(params).items()})
        info.update({f"condition_{k}": v for k, v in condition_values(self.conditions).items()})
        self.last_result = result
        self._landing_unrendered = True
        if self.render_mode == "human":
            self._human_replay(result)
        obs = self.conditions_to_observation(self.conditions)
        return obs, total_reward(terms), True, False, info

    # ---- rendering ---------------------------------------------------------------------------------
    def _replay(self) -> _Replay:
        if self._renderer is None or self._renderer.conditions != self.conditions:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = _Replay(
                self.conditions, self.robot, self.sim_options, self.width, self.height, self.camera
            )
        return self._renderer

    def render(self) -> NDArray[np.uint8] | list[NDArray[np.uint8]] | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to the env")
            return None
        if self.render_mode == "human":
            if self.last_result is not None:
                self._human_replay(self.last_result)
            return None
        replay = self._replay()
        if self.render_mode == "rgb_array_list":
            if self.last_result is not None and self._landing_unrendered:
                self._landing_unrendered = False
                return replay.frames(self.last_result, self.metadata["render_fps"])
            return [replay.frame(self._current_qpos(replay))]
        return replay.frame(self._current_qpos(replay))

    def _current_qpos(self, replay: _Replay) -> NDArray[np.float64]:
        if self.last_result is not None and len(self.last_result.qpos):
            return self.last_result.qpos[-1]
        return replay.initial_qpos()

    def _human_replay(self, result: LandingResult) -> None:
        import mujoco.viewer

        model = landing_model(result.conditions, self.robot, self.sim_options)
        if (
            self._viewer is None
            or not self._viewer.is_running()
            or self._viewer_conditions != result.conditions
        ):
            self._close_viewer()
            self._viewer_data = mujoco.MjData(model)
            before = set(threading.enumerate())
            self._viewer = mujoco.viewer.launch_passive(model, self._viewer_data)
            self._viewer_threads = set(threading.enumerate()) - before
            self._viewer.opt.geomgroup[:4] = 1  # the body box and feet (group 3) too
            self._viewer_model = model
            self._viewer_conditions = result.conditions
        start = time.perf_counter()
        for k in _frame_indices(result.t, self.metadata["render_fps"]):
            if not self._viewer.is_running():
                break
            self._viewer_data.qpos[:] = result.qpos[k]
            mujoco.mj_fwdPosition(self._viewer_model, self._viewer_data)
            self._viewer.sync()
            delay = (result.t[k] - result.t[0]) - (time.perf_counter() - start)
            if delay > 0:
                time.sleep(delay)

    def _close_viewer(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
            # The viewer's thread tears its window down after close() returns; one still doing so when
            # the interpreter exits crashes it (segmentation fault), so wait for it.
            for thread in self._viewer_threads:
                thread.join(timeout=5.0)
            self._viewer_threads = set()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._close_viewer()
        super().close()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for key in ("_renderer", "_viewer", "_viewer_data", "_viewer_model", "_viewer_threads"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._renderer = None
        self._viewer = None
        self._viewer_threads = set()


VIEWS: dict[str, tuple[float, float, float]] = {
    "side": (90.0, -12.0, 3.6),
    "front": (180.0, -12.0, 3.6),
    "above": (135.0, -35.0, 4.8),
}
"""Named views, (azimuth [deg], elevation [deg], distance [m]) of a free camera that follows the body's
x, y: "side" looks along +y (the parabolic case's v_x crosses the frame), "front" along −x. Assumed
(the whole 1.35 m wide robot and the ground under it in frame)."""
VIEW_HEIGHT = 0.45
"""Height the views look at [m] (assumed: between the feet and the body of a robot standing 0.4 m high)."""


def _frame_indices(t: NDArray[np.float64], fps: float) -> NDArray[np.intp]:
    """Rows of a landing's time series at 1 / fps intervals of simulated time, first and last included."""
    if not len(t):
        return np.zeros(0, np.intp)
    times = np.arange(t[0], t[-1], 1.0 / fps)
    rows = np.minimum(np.searchsorted(t, times), len(t) - 1)
    return np.unique(np.append(rows, len(t) - 1))


class _Replay:
    """An offscreen renderer on ``landing_model(conditions)`` that poses it from recorded ``qpos``."""

    def __init__(self, conditions, robot, options, width, height, camera) -> None:
        self.conditions = conditions
        self.robot, self.options = robot, options
        self.model = landing_model(conditions, robot, options)
        self.data = mujoco.MjData(self.model)
        try:
            self.renderer = mujoco.Renderer(self.model, height, width)
        except Exception as error:  # mujoco raises FatalError / RuntimeError / ImportError without GL
            raise RuntimeError(
                f"no OpenGL context for offscreen rendering ({type(error).__name__}: {error}). Without a "
                "display, set MUJOCO_GL=egl or osmesa before mujoco is imported (import fllwr_gym first "
                "does it); OSMesa needs libOSMesa (Debian: apt-get install libosmesa6)"
            ) from error
        # The body box and the feet are geom group 3, which MuJoCo hides by default: show the whole robot.
        self.scene_option = mujoco.MjvOption()
        self.scene_option.geomgroup[:4] = 1
        self.base = ModelIndex(self.model).base_body
        if camera in VIEWS:
            azimuth, elevation, distance = VIEWS[camera]
            self.camera: Any = mujoco.MjvCamera()
            self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
            self.camera.azimuth, self.camera.elevation, self.camera.distance = azimuth, elevation, distance
        else:
            self.camera = camera

    def _aim(self) -> None:
        if isinstance(self.camera, mujoco.MjvCamera):
            x, y, _ = self.data.xpos[self.base]
            self.camera.lookat[:] = (x, y, VIEW_HEIGHT)

    def initial_qpos(self) -> NDArray[np.float64]:
        """The landing's start (:func:`fllwr_gym.simulate.initial_state`: the state before the first tick)."""
        initial_state(self.model, self.data, self.robot, self.conditions, self.options)
        return self.data.qpos.copy()

    def frame(self, qpos: NDArray[np.float64]) -> NDArray[np.uint8]:
        self.data.qpos[:] = qpos
        mujoco.mj_fwdPosition(self.model, self.data)
        self._aim()
        self.renderer.update_scene(self.data, camera=self.camera, scene_option=self.scene_option)
        return self.renderer.render().copy()

    def frames(self, result: LandingResult, fps: float) -> list[NDArray[np.uint8]]:
        return [self.frame(result.qpos[k]) for k in _frame_indices(result.t, fps)]

    def close(self) -> None:
        self.renderer.close()


def render_landing_frames(
    result: LandingResult,
    *,
    robot: RobotParams | None = None,
    options: SimulationOptions | None = None,
    fps: float = 30.0,
    width: int = 480,
    height: int = 360,
    camera: str = "side",
    times: Sequence[float] | None = None,
) -> list[NDArray[np.uint8]]:
    """Frames of a landing replayed on ``landing_model(result.conditions)``: every 1 / ``fps`` s of simulated
    time, or at the given ``times`` [s] (nearest recorded tick). Needs an OpenGL context (MUJOCO_GL)."""
    if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    replay = _Replay(
        result.conditions, robot or RobotParams(), options or SimulationOptions(), width, height, camera
    )
    try:
        if times is None:
            rows = _frame_indices(result.t, fps)
        else:
            rows = [int(np.argmin(np.abs(result.t - float(s)))) for s in times]
        return [replay.frame(result.qpos[k]) for k in rows]
    finally:
        replay.close()


def save_frame(frame: NDArray[np.uint8], path: str | Path) -> Path:
    """Write one (H, W, 3) uint8 frame as a PNG."""
    from PIL import Image

    path = Path(path)
    Image.fromarray(np.asarray(frame, dtype=np.uint8)).save(path, format="PNG", optimize=True)
    return path


def save_video(frames: Sequence[NDArray[np.uint8]], path: str | Path, fps: float = 30.0) -> Path:
    """Write frames as an animated GIF (Pillow, a matplotlib dependency; no ffmpeg needed), looping."""
    from PIL import Image

    if not frames:
        raise ValueError("frames must hold at least one frame")
    if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    path = Path(path)
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    images[0].save(
        path, format="GIF", save_all=True, append_images=images[1:], duration=round(1000.0 / fps), loop=0
    )
    return path
