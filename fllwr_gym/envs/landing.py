"""``FLLWRLanding-v0``: choose the landing controller's compliance parameters for a descent condition.

The env is :class:`~fllwr_gym.envs.base.ConditionToParamsEnv` on the FLLWR
(:class:`~fllwr_gym.fllwr.system.FllwrSystem`) plus rendering (:mod:`fllwr_gym.envs.rendering`). The
tables of its docstring are generated from :class:`~fllwr_gym.parameter_space.ParameterSpace` and the
condition ranges (:func:`action_table`, :func:`observation_table`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import NDArray

from fllwr_gym.envs.base import ConditionToParamsEnv
from fllwr_gym.envs.rendering import (
    STILL_QUALITY,
    STILL_SIZE,
    VIDEO_QUALITY,
    VIDEO_SIZE,
    VIEWS,
    HumanViewer,
    LandingReplay,
    RenderQuality,
    ReplayRendered,
    coerce_quality,
)
from fllwr_gym.fllwr.forms import coerce_options
from fllwr_gym.fllwr.objectives import RewardWeights, reward_table
from fllwr_gym.fllwr.params import (
    BASELINE_PARAMS,
    PAPER_CASES,
    ComplianceParams,
    DescentConditions,
    RobotParams,
)
from fllwr_gym.fllwr.params.faults import Faults
from fllwr_gym.fllwr.simulation.simulate import LandingResult, SimulationOptions, landing_model
from fllwr_gym.fllwr.spaces import (
    DEFAULT_CONDITION_RANGES,
    DEFAULT_TUNED,
    NAVIGATION_CONDITION_RANGES,
    NAVIGATION_HIDDEN,
    coerce_conditions,
    compliance_space,
    condition_values,
)
from fllwr_gym.fllwr.system import FllwrSystem
from fllwr_gym.parameter_space import ParameterSpace
from fllwr_gym.provenance import param_info
from fllwr_gym.task import ConditionSpace

__all__ = [
    "DEFAULT_CONDITION_RANGES",
    "NAVIGATION_CONDITION_RANGES",
    "NAVIGATION_HIDDEN",
    "FLLWRLandingEnv",
    "action_table",
    "condition_values",
    "observation_table",
    "resolve_condition_ranges",
]


def resolve_condition_ranges(
    ranges: Mapping[str, tuple[float, float]] | None,
) -> Mapping[str, tuple[float, float]]:
    """The ranges :class:`FLLWRLandingEnv` draws for its ``condition_ranges`` argument: None gives
    :data:`DEFAULT_CONDITION_RANGES`; ranges of fault fields only (``faults.<field>``) are added to them
    (the descent still varies as by default); ranges naming any ``DescentConditions`` field are used as
    given (those fields, and the fault fields named, vary; no others). To add a descent field to the
    defaults, name them too: ``{**DEFAULT_CONDITION_RANGES, "slope": (0.0, 0.1)}``."""
    if ranges is None:
        return dict(DEFAULT_CONDITION_RANGES)
    if (
        isinstance(ranges, Mapping)
        and ranges
        and all(isinstance(name, str) and name.startswith("faults.") for name in ranges)
    ):
        return {**DEFAULT_CONDITION_RANGES, **ranges}
    return ranges


def action_table(space: ParameterSpace, indent: str = "    ") -> str:
    """The docstring's action table: :meth:`ParameterSpace.table`."""
    return "\n".join(indent + row for row in space.table().splitlines())


def observation_table(space: ConditionSpace[DescentConditions], indent: str = "    ") -> str:
    """The docstring's observation table: index, field, low, high, unit, scale of each observed value."""
    rows = [
        "| Num | Observation | Min | Max | Unit | Scale |",
        "|-----|-------------|-----|-----|------|-------|",
    ]
    i = 0
    for r in space.observed:
        if r.name.startswith("faults."):
            info = param_info(Faults, r.name.removeprefix("faults."))
        else:
            info = param_info(DescentConditions, r.name)
        for name in r.components:
            scale = "log" if r.log else "linear"
            rows.append(f"| {i} | `{name}`, {info.doc} | {r.low:g} | {r.high:g} | {info.unit} | {scale} |")
            i += 1
    return "\n".join(indent + row for row in rows)


_DOC = """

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

{action_table}

    ## Observation Space

    ``Box(-1, 1, (m,), float32)``: the fields that ``condition_ranges`` varies, in ``DescentConditions``
    field order (``env.observation_names``), each mapped linearly (log where the range spans a decade)
    from [low, high] onto [−1, 1]; a range with low == high reads 0. Default (m = 9):

{observation_table}

    Other fields may be varied too: ``gravity`` [m/s²], the terrain (``fllwr_gym.fllwr.model.terrain``:
    ``slope`` and ``slope_direction`` [rad], ``foot_offsets`` [m] (one range for all four legs, observed as
    ``foot_offset_1..4``), ``rock_density`` [1/m²], ``rock_size`` [m], ``terrain_seed`` [-], drawn as a
    whole number), ``release_height`` [m], and the faults (``fllwr_gym.fllwr.params.faults.Faults``) as
    ``faults.<field>``: ``faults.latency`` [s], ``faults.imu_noise`` [rad], ``faults.velocity_error``
    [m/s], ``faults.idu_scale`` [-] (one range for all 12 IDUs, observed as
    ``faults.idu_scale.leg1_side`` ... ``leg4_rocker``) ... (docs/faults.md). Fault fields alone are
    added to the default ranges: ``condition_ranges={"faults.latency": (0.0, 0.005)}`` varies the nine
    fields above and the latency. Ranges naming a ``DescentConditions`` field replace the defaults (only
    the fields named vary, fault fields named with them included); to add one to the defaults, name
    them too: ``{**DEFAULT_CONDITION_RANGES, "slope": (0.0, 0.1)}`` (``resolve_condition_ranges``).
    Conditions given to
    ``reset`` must lie inside the ranges of the observed fields (``ValueError`` otherwise); unobserved
    fields may take any admissible value, and ``info["unobserved_changes"]`` lists every one that differs
    from ``base_conditions`` (``{name: value}``, at ``reset`` and ``step``): a slope the agent did not see.

    ``hidden`` names fields of ``condition_ranges`` that ``reset`` draws but the observation leaves out
    (hidden context). ``NAVIGATION_CONDITION_RANGES`` with ``hidden=NAVIGATION_HIDDEN``
    (``fllwr_gym.fllwr.spaces``) observes what a lander measures before touchdown: the velocities,
    attitude and payload (navigation), the slope, its direction and the rock density (the descent
    camera's hazard map); the ground's stiffness, damping and friction and the rock layout vary unseen.

    ## Rewards

    ``reward = reward_torque + reward_clearance + reward_bounce + reward_tilt + reward_failure +
    reward_weakest`` (``fllwr_gym.fllwr.objectives``; the reward is their correctly rounded sum,
    ``math.fsum``), with τ_cmd the largest IDU command [N·m], τ_max = 200 N·m, the height margin (h_min −
    0.2575 m) / 0.2575 m, the largest foot bounce z_b [m] against z_lim = 5 mm, and the peak roll/pitch
    θ_max [deg] against θ_tip = 45°; every term is dimensionless [-]. A successful landing keeps both
    margins ≥ 0 and z_b ≤ 5 mm, so its terms lie in the ranges of the success column (with the default
    weights, ``RewardWeights()``):

{reward_table}

    S = w_τ + w_h + w_min + w_b + w_θ is the width of the success range [−w_b − w_θ, w_τ + w_h + w_min]
    and P (``RewardWeights.failure``) the gap: every failure scores at least P below every success, for
    every weight vector ``RewardWeights`` admits (``fllwr_gym.fllwr.objectives.reward_bounds`` gives the
    ranges; with the default weights a success scores in [−1.2, 2], a failure in [−9, −2]).
    ``info`` also carries every metric of the landing
    (``LandingResult.metrics``: ``peak_torque`` [N·m], ``torque_margin``, ``min_body_height`` [m],
    ``height_margin``, ``max_roll_deg``, ``max_pitch_deg`` [deg], times [s], ``bounce_height``,
    ``foot_slip`` [m], ``energy_dissipated`` [J], ``success``, ``failure_reason`` ...), the constraint
    values ``constraint_torque``, ``constraint_clearance``, ``constraint_bounce``, ``constraint_tip_over``,
    ``constraint_joint_overspeed``, ``constraint_settling`` and ``constraint_failure`` (≤ 0 feasible, for
    Optuna's ``trial.set_constraint``; ``docs/constraints.md``; shifted by ``margin``), the simulated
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
    | ``condition_ranges`` | ``DEFAULT_CONDITION_RANGES`` | ``{field: (low, high)}`` at reset (faults add) |
    | ``hidden`` | ``()`` | names of ``condition_ranges`` drawn but not observed (hidden context) |
    | ``base_conditions`` | ``"vertical"`` | the fixed fields (a ``DescentConditions`` or a preset name) |
    | ``robot`` | ``RobotParams()`` | the robot |
    | ``sim_options`` | ``SimulationOptions()`` | start, time after touchdown [s], rates [Hz] ... |
    | ``reward_weights`` | ``RewardWeights()`` | weights of the reward terms [-] |
    | ``margin`` | 0 | design margin the constraints require, a fraction of each rating in [0, 1) [-] |
    | ``render_mode`` | ``None`` | ``"human"``, ``"rgb_array"`` or ``"rgb_array_list"`` |
    | ``width``, ``height`` | ``None`` | frame size [pixel]: 480 × 360, 320 × 240 for ``rgb_array_list`` |
    | ``camera`` | ``"side"`` | a view of ``VIEWS`` (``"side"``, ``"front"``, ``"above"``) or an MJCF camera |
    | ``render_quality`` | ``None`` | ``"video"`` for ``rgb_array_list``, else ``"still"`` (Rendering) |

    Unknown arguments raise ``TypeError``; invalid values and ranges ``ValueError`` naming them.

    ## Rendering

    ``"rgb_array"``: ``render()`` returns the current state, an (height, width, 3) uint8 frame: the end of
    the last landing, or before the first step the robot at its initial posture. ``"rgb_array_list"``:
    the first ``render()`` after a step returns the landing replayed (``LandingResult.qpos`` on
    ``landing_model``) at ``metadata["render_fps"]`` frames per simulated second, later ones the current
    state. The list is a video: by default 320 × 240 frames at ``VIDEO_QUALITY`` (no shadow, no
    anti-aliasing, no sky: ~1.6 ms of CPU a frame in software GL, a landing's 32 frames ~1.7× the landing
    itself); ``"rgb_array"`` draws a still, 480 × 360 at ``STILL_QUALITY`` (the spotlight's shadow, 4×
    multisampling: ~27 ms). ``width``, ``height`` and ``render_quality`` choose otherwise
    (``fllwr_gym.envs.rendering.RenderQuality``: ``shadows``, ``shadow_size`` [pixel], ``samples`` [per
    pixel], ``skybox``, ``slices`` [-], ``floor_size`` [m]; or a dict of them, or ``"video"`` /
    ``"still"``). Video: :class:`fllwr_gym.wrappers.RecordLandingVideo` (``RecordVideo`` recording every
    frame of the list; Gymnasium's own ``RecordVideo`` keeps one frame per step, so two per landing),
    MP4 with the ``video`` extra; ``fllwr_gym.envs.rendering.save_video`` writes frames as an animated
    GIF without extra dependencies. Measured figures: docs/performance.md (``fllwr evaluate
    video-benchmark``).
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


class FLLWRLandingEnv(ReplayRendered, ConditionToParamsEnv[DescentConditions, ComplianceParams]):
    _RENDER_RESOURCES = ("_renderer", "_viewer")
    metadata = {"render_modes": ["human", "rgb_array", "rgb_array_list"], "render_fps": 30}  # noqa: RUF012

    def __init__(
        self,
        tuned: Sequence[str] = DEFAULT_TUNED,
        base_params: ComplianceParams = BASELINE_PARAMS,
        param_ranges: Mapping[str, tuple[float, float]] | None = None,
        condition_ranges: Mapping[str, tuple[float, float]] | None = None,
        hidden: Sequence[str] = (),
        base_conditions: DescentConditions | str = "vertical",
        robot: RobotParams | None = None,
        sim_options: SimulationOptions | Mapping[str, Any] | None = None,
        reward_weights: RewardWeights | None = None,
        margin: float = 0.0,
        render_mode: str | None = None,
        width: int | None = None,
        height: int | None = None,
        camera: str = "side",
        render_quality: RenderQuality | Mapping[str, Any] | str | None = None,
    ) -> None:
        parameter_space = compliance_space(tuple(tuned), base_params, param_ranges)
        if isinstance(base_conditions, str):
            base_conditions = coerce_conditions(base_conditions, PAPER_CASES["vertical"])
        if not isinstance(base_conditions, DescentConditions):
            raise ValueError(
                f"base_conditions must be a DescentConditions or a preset name, got {base_conditions!r}"
            )
        robot = RobotParams() if robot is None else robot
        if not isinstance(robot, RobotParams):
            raise ValueError(f"robot must be a RobotParams, got {type(robot).__name__}")
        system = FllwrSystem(
            coerce_options(sim_options),
            robot,
            RewardWeights() if reward_weights is None else reward_weights,
            margin=margin,
        )
        condition_space = system.condition_space(resolve_condition_ranges(condition_ranges))
        condition_space = condition_space.with_hidden(hidden)
        super().__init__(system, parameter_space, condition_space, base_conditions)
        self.condition_ranges = {r.name: (r.low, r.high, r.log) for r in condition_space.ranges}
        self.hidden = condition_space.hidden
        self.robot, self.sim_options, self.reward_weights = (
            system.robot,
            system.options,
            system.reward_weights,
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.render_mode = render_mode
        model = landing_model(base_conditions, self.robot, self.sim_options)
        video = render_mode == "rgb_array_list"
        width = (VIDEO_SIZE if video else STILL_SIZE)[0] if width is None else width
        height = (VIDEO_SIZE if video else STILL_SIZE)[1] if height is None else height
        self.render_quality = coerce_quality(render_quality, VIDEO_QUALITY if video else STILL_QUALITY)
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
        self.last_result: LandingResult | None = None
        self._landing_unrendered = False
        self._renderer: LandingReplay | None = None
        self._viewer: HumanViewer | None = None

    def _reset_landing(self) -> None:
        self.last_result = None
        self._landing_unrendered = False

    def _landed(self, params: ComplianceParams) -> None:
        assert self.last_landing is not None
        self.last_result = self.last_landing.result
        self._landing_unrendered = True
        if self.render_mode == "human":
            self._human_replay(self.last_result)

    # ---- rendering ---------------------------------------------------------------------------------
    def _replay(self) -> LandingReplay:
        return self._replay_of(self.conditions, self.render_quality)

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

    def _current_qpos(self, replay: LandingReplay) -> NDArray[np.float64]:
        if self.last_result is not None and len(self.last_result.qpos):
            return self.last_result.qpos[-1]
        return replay.initial_qpos()

    def _human_replay(self, result: LandingResult) -> None:
        if self._viewer is None:
            self._viewer = HumanViewer(self.robot, self.sim_options, self.metadata["render_fps"])
        self._viewer.replay(result)


FLLWRLandingEnv.__doc__ = (
    _DOC.replace("{action_table}", action_table(compliance_space(DEFAULT_TUNED, BASELINE_PARAMS)))
    .replace("{observation_table}", observation_table(FllwrSystem().condition_space()))
    .replace("{reward_table}", reward_table(RewardWeights(), indent="    "))
)
