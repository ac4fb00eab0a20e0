"""CPU time of a landing's video against the landing itself, measured in one run (the machine is shared).

    fllwr evaluate video-benchmark --repeats 5
    fllwr evaluate video-benchmark --settings    # and ms a frame of each render setting

The landing is ``simulate_landing`` of the paper's vertical case with the default options (the baseline
parameters, early stop: ~1.03 s simulated, 32 frames at 30 per simulated second). Times are CPU seconds
of this process and its children (``resource.getrusage``: llvmpipe's threads and ffmpeg included), the
median of ``--repeats`` runs, after a warm-up, the paths interleaved. Each path's video is what it adds
to the landing, and the ratio is that against the landing:

- ``rgb_array_list``: ``env.render()`` after ``env.step`` (FLLWRLanding-v0's defaults: 320 × 240 at
  ``VIDEO_QUALITY``), and with the frames written by ``save_video`` (GIF);
- ``RecordLandingVideo``: an episode's ``reset`` + ``step`` less the landing, the MP4 (moviepy, ffmpeg)
  written at the next reset, with Gymnasium's default ``gc_trigger`` (a ``gc.collect()`` an episode) and
  with ``gc_trigger=None``; skipped without moviepy;
- ``render_landing_frames``: a new ``LandingReplay`` a call, in the thread's GL context;
- ``fllwr evaluate render --case vertical``: the whole command (a landing of 1 s after touchdown, its
  GIF and PNG) less that landing;
- before: the frames as drawn before (``mujoco.Renderer`` at 480 × 360 with MuJoCo's settings: 4096 shadow
  map, 4× multisampling, a 1280 × 720 framebuffer, the infinite floor), a GIF with a palette a frame.

The first video of a process pays once for the GL context and llvmpipe's compiles of its texture and
shader code (printed apart). ``--settings`` times each render setting on the landing's frames, ms a frame
(the fastest of the repeats). Exits with status 3 and says so when no OpenGL context can be made.
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import io
import resource
import statistics
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from fllwr_gym.command_line import cli_main, field, parse, plain
from fllwr_gym.envs.landing import FLLWRLandingEnv
from fllwr_gym.envs.rendering import (
    STILL_QUALITY,
    VIDEO_QUALITY,
    VIDEO_SIZE,
    VIEW_HEIGHT,
    VIEWS,
    LandingReplay,
    RenderQuality,
    frame_indices,
    render_landing_frames,
    save_video,
)
from fllwr_gym.fllwr.model import ModelIndex
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES, RobotParams
from fllwr_gym.fllwr.simulation.simulate import (
    LandingResult,
    SimulationOptions,
    landing_model,
    simulate_landing,
)

from .render_landing import NO_GL

TARGET_RATIO = 3.0
"""The target for a landing's video against the landing, CPU time (docs/performance.md)."""
FPS = 30.0
"""Frames per simulated second (the env's ``metadata["render_fps"]``)."""


@dataclass(frozen=True)
class Args:
    repeats: int = field(5, "timed runs of each path", low=1, high=1000)
    settings: bool = field(False, "also time each render setting, ms a frame")


def cpu() -> float:
    """CPU seconds of this process (all its threads) and its waited-for children."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def timed(work: Callable[[], Any]) -> tuple[float, Any]:
    start = cpu()
    out = work()
    return cpu() - start, out


def old_frames(result: LandingResult, width: int = 480, height: int = 360) -> list[np.ndarray]:
    """The landing's frames as drawn before: ``mujoco.Renderer`` on the landing's model, MuJoCo's settings."""
    model = landing_model(result.conditions)
    data = mujoco.MjData(model)
    option = mujoco.MjvOption()
    option.geomgroup[:4] = 1
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.azimuth, camera.elevation, camera.distance = VIEWS["side"]
    base = ModelIndex(model).base_body
    with mujoco.Renderer(model, height, width) as renderer:
        frames = []
        for k in frame_indices(result.t, FPS):
            data.qpos[:] = result.qpos[k]
            mujoco.mj_fwdPosition(model, data)
            x, y, _ = data.xpos[base]
            camera.lookat[:] = (x, y, VIEW_HEIGHT)
            renderer.update_scene(data, camera=camera, scene_option=option)
            frames.append(renderer.render().copy())
    return frames


def old_gif(frames: list[np.ndarray]) -> bytes:
    """The GIF as written before: Pillow's palette for each frame."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=33, loop=0)
    return buffer.getvalue()


def settings_rows() -> list[tuple[str, tuple[int, int], RenderQuality | None]]:
    """(what, (width, height), quality) of the settings table; quality None: the drawing before."""
    mujoco_defaults = RenderQuality(
        shadows=True, shadow_size=4096, samples=4, skybox=True, slices=28, floor_size=0.0
    )
    still, video, size = (480, 360), VIDEO_QUALITY, VIDEO_SIZE
    replace = dataclasses.replace
    return [
        ("before: mujoco.Renderer, MuJoCo's settings, 1280x720 framebuffer", still, None),
        ("MuJoCo's settings, framebuffer of the frame's size", still, mujoco_defaults),
        ("  shadow map 1024 instead of 4096", still, replace(mujoco_defaults, shadow_size=1024)),
        ("  + finite floor: STILL_QUALITY", still, STILL_QUALITY),
        ("  + no shadow", still, replace(STILL_QUALITY, shadows=False)),
        ("  + no multisampling", still, replace(STILL_QUALITY, shadows=False, samples=0)),
        ("  + no sky", still, replace(STILL_QUALITY, shadows=False, samples=0, skybox=False)),
        ("  + 12 slices: VIDEO_QUALITY", still, video),
        ("VIDEO_QUALITY (the video default)", size, video),
        ("  with the shadow (1024 map)", size, replace(video, shadows=True)),
        ("  with the shadow, 512 map", size, replace(video, shadows=True, shadow_size=512)),
        ("  with 4x multisampling", size, replace(video, samples=4)),
        ("  with the sky", size, replace(video, skybox=True)),
        ("  with 28 slices", size, replace(video, slices=28)),
        ("  with the infinite floor", size, replace(video, floor_size=0.0)),
        ("  at 160x120", (160, 120), video),
        ("STILL_QUALITY at 320x240", size, STILL_QUALITY),
    ]


def time_settings(result: LandingResult, repeats: int) -> None:
    rows = frame_indices(result.t, FPS)
    print(f"\nms of CPU a frame, the vertical landing's {len(rows)} frames (fastest of {repeats} runs):")
    for what, (width, height), quality in settings_rows():
        best = float("inf")
        if quality is None:
            for _ in range(min(repeats, 3)):
                seconds, _ = timed(lambda w=width, h=height: old_frames(result, w, h))
                best = min(best, seconds)
        else:
            options = SimulationOptions()
            with LandingReplay(
                result.conditions, RobotParams(), options, width, height, "side", quality
            ) as r:
                r.frame(result.qpos[rows[0]])  # compiles this setting's shaders
                for _ in range(repeats):
                    seconds, _ = timed(lambda r=r: r.frames(result, FPS))
                    best = min(best, seconds)
        print(f"  {what:<64} {width}x{height}  {1e3 * best / len(rows):7.2f}")


@cli_main
def main(argv: list[str] | None = None) -> int:
    args = parse(Args, argv, plain(__doc__.splitlines()[0]))
    case = PAPER_CASES["vertical"]
    result = simulate_landing(case, BASELINE_PARAMS)  # compiles the loop (or loads it) before any timing
    n_frames = len(frame_indices(result.t, FPS))
    try:
        first, _ = timed(lambda: render_landing_frames(result))
    except RuntimeError as error:
        print(error, file=sys.stderr)
        return NO_GL

    env = FLLWRLandingEnv(render_mode="rgb_array_list")
    action = env.params_to_action(BASELINE_PARAMS)
    frames: list[np.ndarray] = []

    def env_video() -> None:
        env.step(action)
        frames[:] = env.render()

    def env_landing() -> None:
        env.step(action)

    folder = Path(tempfile.mkdtemp(prefix="fllwr-video-benchmark-"))
    recorders: dict[str, Any] = {}
    with contextlib.suppress(ImportError):
        import moviepy  # noqa: F401

        from fllwr_gym.wrappers import RecordLandingVideo

        for name, trigger in (("gc", {}), ("no gc", {"gc_trigger": None})):
            recorder = RecordLandingVideo(
                FLLWRLandingEnv(render_mode="rgb_array_list"),
                str(folder / name.replace(" ", "_")),
                episode_trigger=lambda episode: True,
                disable_logger=True,
                **trigger,
            )
            recorder.reset(options={"conditions": case})
            recorder.step(action)
            recorders[name] = recorder

    def record(name: str) -> None:
        recorders[name].reset(options={"conditions": case})  # writes the previous episode's MP4
        recorders[name].step(action)

    from .render_landing import main as render_command

    def command() -> None:
        with contextlib.redirect_stdout(io.StringIO()):
            if render_command(["--case", "vertical", "--out", str(folder / "render")]) != 0:
                raise SystemExit("fllwr evaluate render failed")

    command_landing = dataclasses.replace(SimulationOptions(), duration_after_touchdown=1.0, early_stop=False)
    paths: dict[str, Callable[[], Any]] = {
        "landing": lambda: simulate_landing(case, BASELINE_PARAMS),
        "env landing": env_landing,
        "env video": env_video,
        "gif": lambda: save_video(frames, folder / "landing.gif", fps=FPS),
        "render_landing_frames": lambda: render_landing_frames(result),
        "command landing": lambda: simulate_landing(case, BASELINE_PARAMS, options=command_landing),
        "command": command,
        **{f"record {name}": (lambda name=name: record(name)) for name in recorders},
    }
    for work in paths.values():  # warm-up
        env.reset(options={"conditions": case})
        work()
    times: dict[str, list[float]] = {name: [] for name in paths}
    for repeat in range(args.repeats):
        order = list(paths) if repeat % 2 == 0 else list(reversed(paths))
        for name in order:
            env.reset(options={"conditions": case})
            gc.collect()  # no earlier garbage collected inside a timed run
            times[name].append(timed(paths[name])[0])
    before_frames = min(timed(lambda: old_frames(result))[0] for _ in range(min(args.repeats, 3)))
    old = old_frames(result)
    before_gif = min(timed(lambda: old_gif(old))[0] for _ in range(min(args.repeats, 3)))
    for recorder in recorders.values():
        recorder.close()
    env.close()

    median = {name: statistics.median(values) for name, values in times.items()}
    landing = median["landing"]
    env_video_cost = median["env video"] - median["env landing"]
    print(
        f"landing: simulate_landing, the paper's vertical case, default options: {1e3 * landing:.1f} ms"
        f" of CPU ({result.t[-1] - result.t[0]:.3f} s simulated, {n_frames} frames at {FPS:g} per"
        f" simulated second; median of {args.repeats})"
    )
    print(
        f"first video of this process: {1e3 * first:.0f} ms of CPU, of which"
        f" ~{1e3 * (first - env_video_cost):.0f} ms once (the GL context, llvmpipe compiling its texture and"
        " shader code)"
    )
    print(f"\n{'path':<58} {'video [ms]':>10} {'ms/frame':>9} {'x landing':>10}")
    rows = [
        ("env rgb_array_list (320x240, VIDEO_QUALITY)", env_video_cost, n_frames),
        ("  + save_video (GIF)", env_video_cost + median["gif"], n_frames),
        ("render_landing_frames (a new LandingReplay a call)", median["render_landing_frames"], n_frames),
    ]
    for name in recorders:
        what = "gymnasium's gc_trigger" if name == "gc" else "gc_trigger=None"
        rows.append((f"RecordLandingVideo, MP4, {what}", median[f"record {name}"] - median["env landing"], 0))
    command_cost = median["command"] - median["command landing"]
    rows.append(("fllwr evaluate render --case vertical (GIF + PNG)", command_cost, 0))
    rows.append(("before: mujoco.Renderer 480x360, MuJoCo's settings", before_frames, n_frames))
    rows.append(("before: + GIF with a palette a frame", before_frames + before_gif, n_frames))
    for what, seconds, count in rows:
        per_frame = f"{1e3 * seconds / count:9.2f}" if count else f"{'':>9}"
        reference = median["command landing"] if what.startswith("fllwr evaluate render") else landing
        print(f"{what:<58} {1e3 * seconds:10.1f} {per_frame} {seconds / reference:10.2f}")
    if not recorders:
        print("(RecordLandingVideo skipped: moviepy is not installed, pip install 'fllwr-gym[video]')")
    ratio = env_video_cost / landing
    verdict = "met" if ratio <= TARGET_RATIO else "not met"
    print(
        f"\nratio video / landing (env rgb_array_list): {ratio:.2f} (target <= {TARGET_RATIO:g}: {verdict})"
    )
    if args.settings:
        time_settings(result, args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
