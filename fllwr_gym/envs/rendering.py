"""Rendering of recorded landings: an offscreen replay of ``LandingResult.qpos`` on its model, MuJoCo's
passive viewer replaying a landing in real time, and PNG / animated-GIF writers."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from fllwr_gym.atomic import atomic_path
from fllwr_gym.model import ModelIndex
from fllwr_gym.params import DescentConditions, RobotParams
from fllwr_gym.simulate import LandingResult, SimulationOptions, initial_state, landing_model

__all__ = [
    "VIEWS",
    "VIEW_HEIGHT",
    "HumanViewer",
    "LandingReplay",
    "frame_indices",
    "render_landing_frames",
    "save_frame",
    "save_video",
]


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


def frame_indices(t: NDArray[np.float64], fps: float) -> NDArray[np.intp]:
    """Rows of a landing's time series at 1 / fps intervals of simulated time, first and last included."""
    if not len(t):
        return np.zeros(0, np.intp)
    times = np.arange(t[0], t[-1], 1.0 / fps)
    rows = np.minimum(np.searchsorted(t, times), len(t) - 1)
    return np.unique(np.append(rows, len(t) - 1))


class LandingReplay:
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
        return [self.frame(result.qpos[k]) for k in frame_indices(result.t, fps)]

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
    replay = LandingReplay(
        result.conditions, robot or RobotParams(), options or SimulationOptions(), width, height, camera
    )
    try:
        if times is None:
            rows = frame_indices(result.t, fps)
        else:
            rows = [int(np.argmin(np.abs(result.t - float(s)))) for s in times]
        return [replay.frame(result.qpos[k]) for k in rows]
    finally:
        replay.close()


def save_frame(frame: NDArray[np.uint8], path: str | Path) -> Path:
    """Write one (H, W, 3) uint8 frame as a PNG."""
    from PIL import Image

    path = Path(path)
    with atomic_path(path) as tmp:
        Image.fromarray(np.asarray(frame, dtype=np.uint8)).save(tmp, format="PNG", optimize=True)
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
    with atomic_path(path) as tmp:
        images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=round(1000.0 / fps), loop=0
        )
    return path


class HumanViewer:
    """MuJoCo's passive viewer replaying landings in real time (needs a display; Xvfb works)."""

    def __init__(self, robot: RobotParams, options: SimulationOptions, fps: float) -> None:
        self.robot, self.options, self.fps = robot, options, fps
        self._viewer: Any = None
        self._threads: set[threading.Thread] = set()
        self._conditions: DescentConditions | None = None

    def replay(self, result: LandingResult) -> None:
        import mujoco.viewer

        model = landing_model(result.conditions, self.robot, self.options)
        if self._viewer is None or not self._viewer.is_running() or self._conditions != result.conditions:
            self.close()
            self._data = mujoco.MjData(model)
            before = set(threading.enumerate())
            self._viewer = mujoco.viewer.launch_passive(model, self._data)
            self._threads = set(threading.enumerate()) - before
            self._viewer.opt.geomgroup[:4] = 1  # the body box and feet (group 3) too
            self._model = model
            self._conditions = result.conditions
        start = time.perf_counter()
        for k in frame_indices(result.t, self.fps):
            if not self._viewer.is_running():
                break
            self._data.qpos[:] = result.qpos[k]
            mujoco.mj_fwdPosition(self._model, self._data)
            self._viewer.sync()
            delay = (result.t[k] - result.t[0]) - (time.perf_counter() - start)
            if delay > 0:
                time.sleep(delay)

    def is_running(self) -> bool:
        return self._viewer is not None and self._viewer.is_running()

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
            # The viewer's thread tears its window down after close() returns; one still doing so when
            # the interpreter exits crashes it (segmentation fault), so wait for it.
            for thread in self._threads:
                thread.join(timeout=5.0)
            self._threads = set()
