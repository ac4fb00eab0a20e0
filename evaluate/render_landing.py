"""Render one landing of ``FLLWRLanding-v0`` headless: a PNG at the lowest body height and a GIF of it.

    python -m evaluate.render_landing --case parabolic --out docs

Without a display and without ``MUJOCO_GL``, ``import fllwr_gym`` picks EGL, or OSMesa (Debian's
libosmesa6) where EGL has no device. The landing is the env's: the preset's conditions, the given
action (default 0, the calibrated baseline), replayed from ``LandingResult.qpos`` on
``landing_model(conditions)``. The GIF's frames are drawn at ``--quality video`` (the env's
``rgb_array_list``: no shadow, no anti-aliasing), the PNG as a still (the spotlight's shadow, 4×
multisampling); ``--quality still`` draws the GIF so too, ~13× the CPU time a frame
(``fllwr_gym.envs.rendering.RenderQuality``, docs/performance.md). Exits with status 3 and says so when
no OpenGL context can be made.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from fllwr_gym.command_line import cli_main, field, parse, plain, user_errors
from fllwr_gym.envs.landing import FLLWRLandingEnv
from fllwr_gym.envs.rendering import render_landing_frames, save_frame, save_video
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.params import PAPER_CASES
from fllwr_gym.fllwr.presentation import TerrainFlags, terrain_overrides

NO_GL = 3
"""Exit status when no OpenGL context is available."""


@dataclass(frozen=True)
class Args(TerrainFlags):
    case: Literal[tuple(sorted(PAPER_CASES))] = field("parabolic", "the paper case landed")  # type: ignore[valid-type]
    out: Path = field(Path("runs/render"), "output folder", path="output")  # noqa: RUF009
    width: int = field(320, "pixels", low=1)
    height: int = field(240, "pixels", low=1)
    fps: float = field(20.0, "frames per simulated second", positive=True)
    duration: float = field(1.0, "s simulated after touchdown", positive=True)
    camera: str = field("side", "camera of the model")
    quality: Literal["video", "still"] = field("video", "render quality of the GIF's frames")


@cli_main
def main(argv: list[str] | None = None) -> int:
    args = parse(Args, argv, plain(__doc__.splitlines()[0]))
    if args.foot_offsets is not None and len(args.foot_offsets) != 4:
        raise UsageError(f"--foot-offsets takes 4 values (legs 1-4), got {len(args.foot_offsets)}")
    with user_errors(ValueError, TypeError):  # the terrain, the size and the camera, before any landing
        terrain = terrain_overrides(args)
        conditions = dataclasses.replace(PAPER_CASES[args.case], **terrain)
        options = {"duration_after_touchdown": args.duration, "early_stop": False}
        env = FLLWRLandingEnv(
            render_mode="rgb_array_list",
            sim_options=options,
            width=args.width,
            height=args.height,
            camera=args.camera,
            render_quality=args.quality,
        )
    name = args.case + ("-terrain" if terrain else "")
    env.metadata = {**env.metadata, "render_fps": args.fps}
    env.reset(options={"conditions": conditions})
    _, reward, _, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    try:
        frames = env.render()
    except (
        Exception
    ) as error:  # mujoco raises plain exceptions (FatalError, RuntimeError) without a GL context
        print(
            f"no OpenGL context ({type(error).__name__}: {error}); set MUJOCO_GL=egl or osmesa",
            file=sys.stderr,
        )
        return NO_GL
    result = env.last_result
    assert result is not None and isinstance(frames, list)
    lowest = float(info["min_body_height_time"])
    (frame,) = render_landing_frames(
        result,
        options=env.sim_options,
        width=args.width,
        height=args.height,
        camera=args.camera,
        times=[lowest],
    )
    args.out.mkdir(parents=True, exist_ok=True)
    png = save_frame(frame, args.out / f"landing_{name}.png")
    gif = save_video(frames, args.out / f"landing_{name}.gif", fps=args.fps)
    env.close()
    print(
        f"{name}: reward {reward:.4f}, peak torque {info['peak_torque']:.1f} N·m, lowest body height "
        f"{info['min_body_height']:.4f} m at {lowest:.4f} s, success {info['success']}"
    )
    print(f"{png} ({frame.shape[1]}x{frame.shape[0]}, at the lowest body height)")
    print(f"{gif} ({len(frames)} frames at {args.fps:g} frames per simulated second)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
