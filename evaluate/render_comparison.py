"""Render the baseline and a tuned parameter set landing the same descent, side by side, as one GIF.

    fllwr evaluate render-comparison --params runs/sweeps/slope/best.json --out docs

The descent is the parameter file's own (a sweep's ``best.json`` records its conditions and options);
both sets land it (:func:`fllwr_gym.simulate_landing`), are replayed headless on
``landing_model(conditions)`` from the same camera, and each frame is labelled with its set's outcome
(failure reason, or safe with its margins). Writes ``OUT/landing_comparison.gif`` and, at the tuned set's
lowest body height, ``OUT/landing_comparison_frame.png``. Frames are drawn at ``--quality still`` (the
spotlight's shadow, 4× multisampling: a figure for the README); ``--quality video`` draws the GIF as the
env's videos are, ~13× faster a frame (``fllwr_gym.envs.rendering.RenderQuality``). Exits with status 3
and says so when no OpenGL context can be made (headless: MUJOCO_GL=egl or osmesa).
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
from fllwr_gym.fllwr.params import BASELINE_PARAMS
from fllwr_gym.fllwr.simulation.options import SimulationOptions
from fllwr_gym.fllwr.simulation.simulate import LandingResult, simulate_landing
from fllwr_gym.param_sets import load_conditions, load_options, load_params

from .render_landing import NO_GL

LABEL_HEIGHT = 22
"""Height of the label strip above each half of a frame [pixels]."""


@dataclass(frozen=True)
class Args:
    params: Path = field(  # noqa: RUF009
        Path("runs/sweeps/slope/best.json"), "parameter-set file (its conditions are landed)", path="input"
    )
    out: Path = field(Path("runs/render"), "output folder", path="output")  # noqa: RUF009
    width: int = field(320, "pixels of each half", low=1)
    height: int = field(240, "pixels", low=1)
    fps: float = field(20.0, "frames per simulated second", positive=True)
    duration: float = field(1.2, "s simulated after touchdown", positive=True)
    camera: str = field("side", "camera of the model")
    quality: Literal["video", "still"] = field("still", "render quality of the GIF's frames")


def outcome(result: LandingResult) -> str:
    """One line: the failure reason, or safe with the torque and height margins."""
    m = result.metrics
    if not m["success"]:
        return f"fails: {m['failure_reason']} (commanded {m['peak_command_torque']:.0f} N m)"
    return f"safe: margins {100 * m['torque_margin']:.1f} % / {100 * m['height_margin']:.1f} %"


def labelled(frame: np.ndarray, text: str, colour: tuple[int, int, int]) -> np.ndarray:
    """``frame`` with a white strip on top holding ``text`` in ``colour`` (Pillow's default font)."""
    from PIL import Image, ImageDraw

    image = Image.new("RGB", (frame.shape[1], frame.shape[0] + LABEL_HEIGHT), "white")
    image.paste(Image.fromarray(np.asarray(frame, dtype=np.uint8)), (0, LABEL_HEIGHT))
    ImageDraw.Draw(image).text((4, 5), text, fill=colour)
    return np.asarray(image)


@cli_main
def main(argv: list[str] | None = None) -> int:
    with user_errors(ValueError, TypeError, OSError):  # bad flag values, a missing or damaged file
        args = parse(Args, argv, plain(__doc__.splitlines()[0]))
        conditions, tuned = load_conditions(args.params), load_params(args.params)
        if conditions is None:
            raise UsageError(f"{args.params} records no conditions: give a sweep's best.json or pareto.json")
        options = dataclasses.replace(
            load_options(args.params) or SimulationOptions(),
            duration_after_touchdown=args.duration,
            early_stop=False,
        )
        FLLWRLandingEnv(width=args.width, height=args.height, camera=args.camera).close()  # size and camera
    results = [simulate_landing(conditions, params, options=options) for params in (BASELINE_PARAMS, tuned)]
    try:
        clips = [
            render_landing_frames(
                result,
                options=options,
                fps=args.fps,
                width=args.width,
                height=args.height,
                camera=args.camera,
                quality=args.quality,
            )
            for result in results
        ]
        lowest = float(results[1].metrics["min_body_height_time"])
        still = [
            render_landing_frames(
                result, options=options, width=args.width, height=args.height, camera=args.camera,
                times=[lowest],
            )[0]
            for result in results
        ]  # fmt: skip
    except Exception as error:  # mujoco raises plain exceptions without a GL context
        print(
            f"no OpenGL context ({type(error).__name__}: {error}); set MUJOCO_GL=egl or osmesa",
            file=sys.stderr,
        )
        return NO_GL
    names = (f"baseline - {outcome(results[0])}", f"tuned - {outcome(results[1])}")
    colours = ((200, 30, 30), (20, 140, 40))
    n = min(len(clip) for clip in clips)
    halves = list(zip(clips, names, colours, strict=True))
    frames = [
        np.concatenate([labelled(c[k], name, col) for c, name, col in halves], axis=1) for k in range(n)
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    gif = save_video(frames, args.out / "landing_comparison.gif", fps=args.fps)
    frame = np.concatenate(
        [labelled(f, name, colour) for f, name, colour in zip(still, names, colours, strict=True)], axis=1
    )
    png = save_frame(frame, args.out / "landing_comparison_frame.png")
    for name in names:
        print(name)
    size = f"{frames[0].shape[1]}x{frames[0].shape[0]}"
    print(f"{gif} ({n} frames at {args.fps:g} frames per simulated second, {size})")
    print(f"{png} (at the tuned set's lowest body height)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
