"""Rendering of recorded landings: an offscreen replay of ``LandingResult.qpos`` on its model, MuJoCo's
passive viewer replaying a landing in real time, and PNG / animated-GIF writers.

Frames are drawn at one of two qualities (:class:`RenderQuality`): :data:`VIDEO_QUALITY` for the frames of
a video (no shadow, no anti-aliasing, no sky, coarser capsules), :data:`STILL_QUALITY` for single pictures
(the tracking spotlight's shadow, 4× multisampling, the sky). With the software OpenGL of a machine without
a GPU (Mesa's llvmpipe) a video frame costs ~1.6 ms of CPU at 320 × 240 and a still ~27 ms at
480 × 360, where MuJoCo's settings cost ~90 ms (docs/performance.md; ``fllwr evaluate video-benchmark``).
"""

from __future__ import annotations

import atexit
import dataclasses
import math
import os
import threading
import time
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from fllwr_gym.atomic import atomic_path
from fllwr_gym.fllwr.model import ModelIndex
from fllwr_gym.fllwr.params import DescentConditions, RobotParams
from fllwr_gym.fllwr.simulation.simulate import LandingResult, SimulationOptions, initial_state, landing_model

__all__ = [
    "STILL_QUALITY",
    "STILL_SIZE",
    "VIDEO_QUALITY",
    "VIDEO_SIZE",
    "VIEWS",
    "VIEW_HEIGHT",
    "HumanViewer",
    "LandingReplay",
    "RenderQuality",
    "ReplayRendered",
    "coerce_quality",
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
VIDEO_SIZE = (320, 240)
"""Default (width, height) of a video's frames [pixel]: ``render_mode="rgb_array_list"`` and
:func:`render_landing_frames` at ``fps``. A frame costs ~1.6 ms of CPU in software GL, a landing's 32
frames (30 per simulated second) ~1.7× the landing itself; at 480 × 360 ~2.6 ms a frame, ~2.9×
(docs/performance.md)."""
STILL_SIZE = (480, 360)
"""Default (width, height) of a single picture [pixel]: ``render_mode="rgb_array"`` and
:func:`render_landing_frames` at ``times``."""
FLOOR_GRID_LINES = 100
"""Grid lines of the drawn floor per side (assumed: a vertex every 2 m of a 200 m floor still lights the
tracking spotlight's pool smoothly). MuJoCo draws an infinite plane as a 200 × 200 grid, ~2 ms of a
frame's software GL; a finite floor of :attr:`RenderQuality.floor_size` with this grid looks the same."""


@dataclass(frozen=True)
class RenderQuality:
    """What an offscreen frame draws, and so what it costs (software GL, docs/performance.md). The two
    presets are :data:`VIDEO_QUALITY` (these defaults) and :data:`STILL_QUALITY` (MuJoCo's own settings,
    with a smaller shadow map and the finite floor). Only the look changes: the replayed poses are the same.
    """

    shadows: bool = False
    """Cast the tracking spotlight's shadow (the ``key`` light of the scene): a second pass from the light,
    ~+5 ms a frame at 320 × 240 with a 1024 map, ~+3 ms with a 512 one."""
    shadow_size: int = 1024
    """Side of the shadow map [pixel] (MuJoCo's default 4096 costs ~+40 ms a frame at 480 × 360; the
    spotlight's 35° cone around the robot casts the same shadow with 1024)."""
    samples: int = 0
    """Multisample anti-aliasing [samples per pixel]; 0 is off (MuJoCo's default 4: ~+2 ms a frame at
    320 × 240, ~+7 ms at 480 × 360)."""
    skybox: bool = False
    """Draw the scene's dark gradient sky (off: a black sky; ~+0.3 ms a frame at 320 × 240)."""
    slices: int = 12
    """Segments around a capsule, sphere or cylinder [-], with 4/7 as many along it (MuJoCo's defaults are
    28 and 16; 28 costs ~+0.9 ms a frame at 320 × 240)."""
    floor_size: float = 100.0
    """Half side of the floor drawn for the model's infinite ground plane [m], with
    :data:`FLOOR_GRID_LINES` grid lines; 0 draws MuJoCo's infinite plane (~+2 ms a frame at 320 × 240).
    Assumed: 100 m reaches the horizon of every view."""

    def __post_init__(self) -> None:
        for name in ("shadows", "skybox"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"RenderQuality.{name} must be a bool, got {getattr(self, name)!r}")
        for name, low, high in (("shadow_size", 1, 16384), ("samples", 0, 16), ("slices", 3, 256)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ValueError(f"RenderQuality.{name} must be an int in [{low}, {high}], got {value!r}")
        size = self.floor_size
        if (
            isinstance(size, bool)
            or not isinstance(size, int | float)
            or not (math.isfinite(size) and size >= 0)
        ):
            raise ValueError(f"RenderQuality.floor_size must be a finite number >= 0 [m], got {size!r}")

    @property
    def stacks(self) -> int:
        """Segments along a capsule, sphere or cylinder [-]: 4/7 of :attr:`slices` (28 gives MuJoCo's 16)."""
        return max(2, round(self.slices * 4 / 7))


VIDEO_QUALITY = RenderQuality()
"""The frames of a video: no shadow, no anti-aliasing, no sky, 12 slices, the finite floor."""
STILL_QUALITY = RenderQuality(shadows=True, samples=4, skybox=True, slices=28)
"""Single pictures: the spotlight's shadow (1024 map), 4× multisampling, the sky, MuJoCo's 28 slices."""


def coerce_quality(
    quality: RenderQuality | Mapping[str, Any] | str | None, default: RenderQuality
) -> RenderQuality:
    """A :class:`RenderQuality` from itself, ``"video"`` / ``"still"``, a dict of fields replacing
    ``default``'s, or None (``default``); ``ValueError`` naming what is wrong otherwise."""
    if quality is None:
        return default
    if isinstance(quality, RenderQuality):
        return quality
    if isinstance(quality, str):
        presets = {"video": VIDEO_QUALITY, "still": STILL_QUALITY}
        if quality not in presets:
            raise ValueError(
                f"render quality must be 'video', 'still', a RenderQuality or a dict, got {quality!r}"
            )
        return presets[quality]
    if isinstance(quality, Mapping):
        names = {f.name for f in dataclasses.fields(RenderQuality)}
        unknown = sorted(set(quality) - names)
        if unknown:
            raise ValueError(f"RenderQuality has no field {unknown[0]!r}; fields: {sorted(names)}")
        return dataclasses.replace(default, **quality)
    raise ValueError(f"render quality must be 'video', 'still', a RenderQuality or a dict, got {quality!r}")


def frame_indices(t: NDArray[np.float64], fps: float) -> NDArray[np.intp]:
    """Rows of a landing's time series at 1 / fps intervals of simulated time, first and last included."""
    if not len(t):
        return np.zeros(0, np.intp)
    times = np.arange(t[0], t[-1], 1.0 / fps)
    rows = np.minimum(np.searchsorted(t, times), len(t) - 1)
    return np.unique(np.append(rows, len(t) - 1))


# ---- the GL context ---------------------------------------------------------------------------------
_CONTEXTS = threading.local()
_ALL_CONTEXTS: list[tuple[int, Any]] = []
_CONTEXTS_LOCK = threading.Lock()
_LIVE_REPLAYS: weakref.WeakSet[LandingReplay] = weakref.WeakSet()


def _gl_context() -> Any:
    """This thread's OpenGL context (``mujoco.GLContext`` of the ``MUJOCO_GL`` backend), made on first
    use and kept until the process exits. Every :class:`LandingReplay` of the thread draws in it: each new
    context costs ~100-150 ms of CPU in software GL compiling its texture and shader code on first use,
    a replay in a context that has drawn before ~15 ms. Raises ``RuntimeError`` ("no OpenGL context
    ...") without GL."""
    context = getattr(_CONTEXTS, "context", None)
    if context is not None and _CONTEXTS.pid == os.getpid():
        return context
    try:
        if mujoco.GLContext is None:
            raise ImportError(f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} has no offscreen context")
        context = mujoco.GLContext(64, 64)  # frames are drawn in each replay's own framebuffer object
        context.make_current()
    except Exception as error:  # mujoco raises FatalError / RuntimeError / ImportError without GL
        raise RuntimeError(
            f"no OpenGL context for offscreen rendering ({type(error).__name__}: {error}). Without a "
            "display, set MUJOCO_GL=egl or osmesa before mujoco is imported (import fllwr_gym first "
            "does it); OSMesa needs libOSMesa (Debian: apt-get install libosmesa6)"
        ) from error
    _CONTEXTS.context, _CONTEXTS.pid = context, os.getpid()
    with _CONTEXTS_LOCK:
        _ALL_CONTEXTS.append((os.getpid(), context))
    return context


@atexit.register
def _free_gl_contexts() -> None:
    """At exit: the replays left open freed in their context, then the contexts."""
    for replay in list(_LIVE_REPLAYS):
        try:
            replay.close()
        except Exception:  # a context current in another thread: the process frees it
            pass
    with _CONTEXTS_LOCK:
        contexts = [context for pid, context in _ALL_CONTEXTS if pid == os.getpid()]
        _ALL_CONTEXTS.clear()
    for context in contexts:
        try:
            context.free()
        except Exception:  # the process is ending: a backend already torn down has freed it
            pass


def _same_render_assets(a: mujoco.MjModel, b: mujoco.MjModel) -> bool:
    """Whether a render context made for ``a`` draws ``b``: the same textures, meshes, height fields,
    skins, flexes and visual settings (what ``mjr_makeContext`` uploads or reads)."""
    if a.vis != b.vis or a.stat.extent != b.stat.extent:
        return False
    for name in ("ntex", "nmesh", "nhfield", "nskin", "nflex"):
        if getattr(a, name) != getattr(b, name):
            return False
    arrays = ["tex_type", "tex_width", "tex_height", "tex_nchannel", "tex_adr", "tex_data"]
    if a.nmesh:
        arrays += ["mesh_vert", "mesh_face", "mesh_normal", "mesh_texcoord", "mesh_vertadr", "mesh_faceadr"]
    if a.nhfield:
        arrays += ["hfield_size", "hfield_nrow", "hfield_ncol", "hfield_data"]
    return all(np.array_equal(getattr(a, name), getattr(b, name)) for name in arrays)


class LandingReplay:
    """An offscreen renderer on ``landing_model(conditions)`` that poses it from recorded ``qpos``, drawn
    at ``quality`` (a :class:`RenderQuality`, ``"video"``, ``"still"`` or a dict of fields; default
    :data:`VIDEO_QUALITY`) into a ``width`` × ``height`` [pixel] framebuffer of its own. One render
    context serves every frame, and :meth:`retarget` keeps it for another landing's conditions when their
    model draws alike (the same textures: every condition of the shipped scene); it lives in this
    thread's GL context (:func:`_gl_context`). ``camera``: a view of :data:`VIEWS`, an MJCF camera's name
    or id, or a ``mujoco.MjvCamera``. Use it as a context manager, or call :meth:`close`."""

    def __init__(
        self,
        conditions: DescentConditions,
        robot: RobotParams,
        options: SimulationOptions,
        width: int,
        height: int,
        camera: Any,
        quality: RenderQuality | Mapping[str, Any] | str | None = None,
    ) -> None:
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, int) or not 0 < value <= 8192:
                raise ValueError(f"{name} must be an int in [1, 8192] pixels, got {value!r}")
        self.robot, self.options = robot, options
        self.width, self.height = width, height
        self.quality = coerce_quality(quality, VIDEO_QUALITY)
        self._camera_spec = camera
        self._context: Any = None
        self._gl = _gl_context()
        # The body box and the feet are geom group 3, which MuJoCo hides by default: show the whole robot.
        self.scene_option = mujoco.MjvOption()
        self.scene_option.geomgroup[:4] = 1
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._buffer = np.empty((height, width, 3), np.uint8)
        self.model: mujoco.MjModel | None = None
        self._set_model(conditions)
        _LIVE_REPLAYS.add(self)

    # ---- the model and its render context ------------------------------------------------------------
    def _render_model(self, conditions: DescentConditions) -> mujoco.MjModel:
        """``landing_model(conditions)`` with the quality's visual settings (the poses are the same)."""
        model = landing_model(conditions, self.robot, self.options)
        q = self.quality
        model.vis.global_.offwidth, model.vis.global_.offheight = self.width, self.height
        model.vis.quality.offsamples = q.samples
        model.vis.quality.shadowsize = q.shadow_size if q.shadows else 0
        model.vis.quality.numslices, model.vis.quality.numstacks = q.slices, q.stacks
        if q.floor_size > 0:
            size = model.geom_size
            infinite = (model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE) & (
                (size[:, 0] <= 0) | (size[:, 1] <= 0)
            )
            size[infinite] = (q.floor_size, q.floor_size, 2.0 * q.floor_size / FLOOR_GRID_LINES)
        return model

    def _set_model(self, conditions: DescentConditions) -> None:
        model = self._render_model(conditions)
        self._gl.make_current()
        if self._context is None or self.model is None or not _same_render_assets(model, self.model):
            self._free_context()
            try:
                self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50.value)
            except Exception as error:  # mujoco raises FatalError without a usable framebuffer
                raise RuntimeError(
                    f"no OpenGL context for offscreen rendering ({type(error).__name__}: {error}): "
                    f"a {self.width} x {self.height} framebuffer could not be made"
                ) from error
        self.conditions, self.model = conditions, model
        self.data = mujoco.MjData(model)
        self.scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom))
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.quality.shadows
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = self.quality.skybox
        self.base = ModelIndex(model).base_body
        self.camera = self._make_camera(self._camera_spec)

    def _make_camera(self, camera: Any) -> mujoco.MjvCamera:
        if isinstance(camera, mujoco.MjvCamera):
            return camera
        made = mujoco.MjvCamera()
        if isinstance(camera, str) and camera in VIEWS:
            made.type = mujoco.mjtCamera.mjCAMERA_FREE
            made.azimuth, made.elevation, made.distance = VIEWS[camera]
            return made
        camera_id = camera
        if isinstance(camera, str):
            camera_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if camera_id < 0:
                raise ValueError(f"the camera {camera!r} does not exist")
        if (
            isinstance(camera_id, bool)
            or not isinstance(camera_id, int)
            or not -1 <= camera_id < self.model.ncam
        ):
            raise ValueError(f"camera must be a view of VIEWS, an MJCF camera or an id, got {camera!r}")
        if camera_id == -1:
            made.type = mujoco.mjtCamera.mjCAMERA_FREE
            mujoco.mjv_defaultFreeCamera(self.model, made)
        else:
            made.type = mujoco.mjtCamera.mjCAMERA_FIXED
            made.fixedcamid = camera_id
        return made

    def retarget(self, conditions: DescentConditions) -> None:
        """Replay landings of ``conditions`` from now on, keeping the render context where it can."""
        if conditions != self.conditions:
            self._set_model(conditions)

    # ---- frames ----------------------------------------------------------------------------------------
    def _aim(self) -> None:
        if isinstance(self._camera_spec, str) and self._camera_spec in VIEWS:
            x, y, _ = self.data.xpos[self.base]
            self.camera.lookat[:] = (x, y, VIEW_HEIGHT)

    def initial_qpos(self) -> NDArray[np.float64]:
        """The landing's start (:func:`fllwr_gym.fllwr.simulation.simulate.initial_state`: the state before
        the first tick)."""
        initial_state(self.model, self.data, self.robot, self.conditions, self.options)
        return self.data.qpos.copy()

    def frame(self, qpos: NDArray[np.float64]) -> NDArray[np.uint8]:
        """The model posed at ``qpos``: a new (height, width, 3) uint8 array."""
        if self._context is None:
            raise RuntimeError("this LandingReplay is closed")
        self.data.qpos[:] = qpos
        mujoco.mj_fwdPosition(self.model, self.data)
        self._aim()
        mujoco.mjv_updateScene(
            self.model,
            self.data,
            self.scene_option,
            None,
            self.camera,
            mujoco.mjtCatBit.mjCAT_ALL,
            self.scene,
        )
        self._gl.make_current()
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        mujoco.mjr_render(self._rect, self.scene, self._context)
        mujoco.mjr_readPixels(self._buffer, None, self._rect, self._context)
        return self._buffer[::-1].copy()  # OpenGL's rows run bottom-up

    def frames(self, result: LandingResult, fps: float) -> list[NDArray[np.uint8]]:
        """The landing every 1 / ``fps`` s of simulated time (:func:`frame_indices`)."""
        return [self.frame(result.qpos[k]) for k in frame_indices(result.t, fps)]

    def _free_context(self) -> None:
        if self._context is not None:
            self._gl.make_current()
            self._context.free()
            self._context = None

    def close(self) -> None:
        """Free the render context (the thread's GL context stays for the next replay)."""
        self._free_context()

    def __enter__(self) -> LandingReplay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # at interpreter exit the GL backend may be gone already
            pass


def render_landing_frames(
    result: LandingResult,
    *,
    robot: RobotParams | None = None,
    options: SimulationOptions | None = None,
    fps: float = 30.0,
    width: int | None = None,
    height: int | None = None,
    camera: str = "side",
    times: Sequence[float] | None = None,
    quality: RenderQuality | Mapping[str, Any] | str | None = None,
) -> list[NDArray[np.uint8]]:
    """Frames of a landing replayed on ``landing_model(result.conditions)``: a video, every 1 / ``fps`` s
    of simulated time, or stills at the given ``times`` [s] (nearest recorded tick). ``width`` ×
    ``height`` [pixel] default to :data:`VIDEO_SIZE` for a video and :data:`STILL_SIZE` for stills,
    ``quality`` (:class:`RenderQuality`, ``"video"``, ``"still"`` or a dict of fields) to
    :data:`VIDEO_QUALITY` and :data:`STILL_QUALITY`. Needs an OpenGL context (MUJOCO_GL)."""
    if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    still = times is not None
    default_width, default_height = STILL_SIZE if still else VIDEO_SIZE
    replay = LandingReplay(
        result.conditions,
        robot or RobotParams(),
        options or SimulationOptions(),
        default_width if width is None else width,
        default_height if height is None else height,
        camera,
        coerce_quality(quality, STILL_QUALITY if still else VIDEO_QUALITY),
    )
    with replay:
        if times is None:
            rows = frame_indices(result.t, fps)
        else:
            rows = [int(np.argmin(np.abs(result.t - float(s)))) for s in times]
        return [replay.frame(result.qpos[k]) for k in rows]


def save_frame(frame: NDArray[np.uint8], path: str | Path) -> Path:
    """Write one (H, W, 3) uint8 frame as a PNG (zlib's default level: Pillow's ``optimize`` cost ~7×
    the time, ~70 ms a 480 × 360 frame, for a file ~5 % smaller)."""
    from PIL import Image

    path = Path(path)
    with atomic_path(path) as tmp:
        Image.fromarray(np.asarray(frame, dtype=np.uint8)).save(tmp, format="PNG")
    return path


def save_video(frames: Sequence[NDArray[np.uint8]], path: str | Path, fps: float = 30.0) -> Path:
    """Write frames as an animated GIF (Pillow, a matplotlib dependency; no ffmpeg needed), looping.

    One palette serves every frame (Pillow's fast octree of the first, middle and last frames, 255
    colours, undithered, cut to the colours the frames use), and a pixel that has not changed since the
    previous frame is transparent: ~0.6 ms a 320 × 240 frame. Pillow's own way (a palette a frame, then
    its ``optimize``) cost ~5 ms a frame for a file ~3× larger."""
    from PIL import Image

    if not frames:
        raise ValueError("frames must hold at least one frame")
    if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    path = Path(path)
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)).convert("RGB") for f in frames]
    samples = [images[0], images[len(images) // 2], images[-1]]
    sample = images[0]
    if len({image.width for image in samples}) == 1:
        sample = Image.new("RGB", (samples[0].width, sum(image.height for image in samples)))
        for k, image in enumerate(samples):
            sample.paste(image, (0, sum(s.height for s in samples[:k])))
    palette = sample.quantize(255, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    indexed = [np.asarray(image.quantize(palette=palette, dither=Image.Dither.NONE)) for image in images]
    counts = sum(np.bincount(index.ravel(), minlength=256) for index in indexed)
    used = np.flatnonzero(counts)
    compact = np.zeros(256, np.uint8)
    compact[used] = np.arange(len(used))
    clear = len(used)  # the transparent index, after the colours used (at most 255 of them)
    colours = np.asarray(palette.getpalette()[:768], np.uint8).reshape(-1, 3)[used]
    flat = [*colours.ravel().tolist(), 0, 0, 0]
    paletted, previous = [], None
    for index in indexed:
        index = compact[index]
        unchanged = previous is not None and previous.shape == index.shape
        shown = np.where(index == previous, np.uint8(clear), index) if unchanged else index
        previous = index
        image = Image.fromarray(shown)
        image.putpalette(flat)  # an L image with a palette: P
        paletted.append(image)
    with atomic_path(path) as tmp:
        paletted[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=paletted[1:],
            duration=round(1000.0 / fps),
            loop=0,
            optimize=False,
            transparency=clear,
            disposal=1,
        )
    return path


class ReplayRendered:
    """What the FLLWR envs share in rendering their landings: one :class:`LandingReplay`, made at the
    first render and retargeted to each new condition (the same render context), closed with the env,
    and left out of its pickles (a render context does not pickle), as is every other resource named in
    ``_RENDER_RESOURCES``. The env supplies ``robot``, ``sim_options``, ``width``, ``height``,
    ``camera`` and sets ``_renderer`` to None at its start."""

    _RENDER_RESOURCES: tuple[str, ...] = ("_renderer",)
    _renderer: LandingReplay | None

    def _replay_of(self, conditions: DescentConditions, quality: RenderQuality) -> LandingReplay:
        if self._renderer is None:
            self._renderer = LandingReplay(
                conditions,
                self.robot,  # type: ignore[attr-defined]
                self.sim_options,  # type: ignore[attr-defined]
                self.width,  # type: ignore[attr-defined]
                self.height,  # type: ignore[attr-defined]
                self.camera,  # type: ignore[attr-defined]
                quality,
            )
        else:  # another condition: the same render context (textures, framebuffer), a new model
            self._renderer.retarget(conditions)
        return self._renderer

    def close(self) -> None:
        for name in self._RENDER_RESOURCES:
            resource = getattr(self, name, None)
            if resource is not None:
                resource.close()
                setattr(self, name, None)
        super().close()  # type: ignore[misc]

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for name in self._RENDER_RESOURCES:
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        for name in self._RENDER_RESOURCES:
            setattr(self, name, None)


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
