"""Rendering without a display: the GL backend fllwr_gym picks, OSMesa, ``check_env`` on a rendering env,
RecordLandingVideo's MP4 (every frame of the landing), and the human viewer under Xvfb.

mujoco picks its GL backend once, at import, and this process imported it already (conftest): each GL
check runs in a child whose environment has no display and no MUJOCO_GL unless the test sets them. A check
skips, saying why, where its library (EGL/OSMesa, moviepy, Xvfb) is missing."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fllwr_gym import _gl

ROOT = Path(__file__).resolve().parents[1]
FAST = {"duration_after_touchdown": 0.5, "early_stop": False}
HEADLESS = _gl.egl_available() or _gl.osmesa_available()


def child_env(**extra: str) -> dict[str, str]:
    environ = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL", "PYOPENGL_PLATFORM")
    }
    return {**environ, **extra}


def run_child(script: str, environ: dict[str, str], timeout: float = 120) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, env=environ, timeout=timeout
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(
    ("environ", "egl", "osmesa", "expected"),
    [
        ({}, True, True, "egl"),
        ({}, False, True, "osmesa"),
        ({}, False, False, None),
        ({"MUJOCO_GL": "glfw"}, True, True, None),
        ({"DISPLAY": ":0"}, True, True, None),
        ({"WAYLAND_DISPLAY": "wayland-0"}, True, True, None),
        ({"PYOPENGL_PLATFORM": "osmesa"}, True, True, "osmesa"),
        ({"PYOPENGL_PLATFORM": "glx"}, True, True, None),
    ],
)
def test_choose_backend(environ: dict, egl: bool, osmesa: bool, expected: str | None) -> None:
    assert _gl.choose_backend(environ, "linux", lambda: egl, lambda: osmesa) == expected
    assert _gl.choose_backend({}, "darwin", lambda: egl, lambda: osmesa) is None


def test_select_sets_both_variables_only_before_mujoco_is_imported() -> None:
    environ: dict[str, str] = {}
    assert _gl.select_headless_backend(environ) is None and environ == {}  # mujoco is imported here
    script = (
        "import json, os, sys\n"
        "import fllwr_gym\n"
        "print(json.dumps([os.environ.get('MUJOCO_GL'), os.environ.get('PYOPENGL_PLATFORM')]))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, env=child_env(), timeout=120
    )
    assert done.returncode == 0, done.stderr[-2000:]
    backend = json.loads(done.stdout.strip().splitlines()[-1])
    expected = "egl" if _gl.egl_available() else "osmesa" if _gl.osmesa_available() else None
    assert backend == [expected, expected]


RENDER_SCRIPT = (
    "import json, warnings\n"
    "import gymnasium as gym, numpy as np\n"
    "import fllwr_gym\n"
    "from gymnasium.utils.env_checker import check_env\n"
    f"env = gym.make('FLLWRLanding-v0', render_mode='rgb_array', width=64, height=48, sim_options={FAST!r})\n"
    "with warnings.catch_warnings(record=True) as caught:\n"
    "    warnings.simplefilter('always')\n"
    "    check_env(env.unwrapped)\n"
    "env.reset(seed=0)\n"
    "frame = env.render()\n"
    "env.close()\n"
    "import mujoco\n"
    "print(json.dumps({'shape': list(frame.shape), 'std': float(np.std(frame)),\n"
    "                  'warnings': [str(w.message) for w in caught if 'spec' not in str(w.message)]}))\n"
)


@pytest.mark.skipif(not HEADLESS, reason="neither EGL nor OSMesa is usable here")
def test_headless_render_and_check_env_without_mujoco_gl() -> None:
    out = run_child(RENDER_SCRIPT, child_env())
    assert out["shape"] == [48, 64, 3] and out["std"] > 5.0
    assert out["warnings"] == []


@pytest.mark.skipif(not _gl.osmesa_available(), reason="no libOSMesa (apt-get install libosmesa6)")
def test_osmesa_renders() -> None:
    out = run_child(RENDER_SCRIPT, child_env(MUJOCO_GL="osmesa"))
    assert out["shape"] == [48, 64, 3] and out["std"] > 5.0


VIDEO_SCRIPT = (
    "import json, sys\n"
    "import gymnasium as gym, numpy as np\n"
    "import fllwr_gym\n"
    "from fllwr_gym.envs.rendering import frame_indices\n"
    "from fllwr_gym.wrappers import RecordLandingVideo\n"
    "import imageio_ffmpeg\n"
    f"env = gym.make('FLLWRLanding-v0', render_mode='rgb_array_list', width=64, height=48,"
    f" sim_options={FAST!r})\n"
    "env = RecordLandingVideo(env, sys.argv[1], episode_trigger=lambda episode: True)\n"
    "env.reset(seed=0, options={'conditions': 'parabolic'})\n"
    "env.step(np.zeros(env.action_space.shape, np.float32))\n"
    "t = env.unwrapped.last_result.t\n"
    "env.close()\n"
    "frames, seconds = imageio_ffmpeg.count_frames_and_secs(sys.argv[1] + '/rl-video-episode-0.mp4')\n"
    "print(json.dumps({'frames': frames, 'seconds': seconds,\n"
    "                  'landing': len(frame_indices(t, 30)), 'simulated': float(t[-1] - t[0])}))\n"
)


@pytest.mark.skipif(not HEADLESS, reason="neither EGL nor OSMesa is usable here")
def test_record_landing_video_writes_every_frame_of_the_landing(tmp_path: Path) -> None:
    pytest.importorskip("moviepy", reason="moviepy is not installed (the video extra)")
    pytest.importorskip("imageio_ffmpeg", reason="imageio-ffmpeg is not installed (the video extra)")
    script = VIDEO_SCRIPT.replace("sys.argv[1]", repr(str(tmp_path)))
    out = run_child(script, child_env())
    # the reset frame, then the landing at 30 frames per simulated second (0.5 s after touchdown: 17)
    assert out["landing"] == 17
    assert out["frames"] == 1 + out["landing"]
    assert out["seconds"] == pytest.approx(out["frames"] / 30, abs=0.05)


HUMAN_SCRIPT = (
    "import json\n"
    "import numpy as np\n"
    "import mujoco.viewer\n"
    "from fllwr_gym.envs.landing import FLLWRLandingEnv\n"
    "syncs = []\n"
    "launch = mujoco.viewer.launch_passive\n"
    "def counting(*args, **kwargs):\n"
    "    handle = launch(*args, **kwargs)\n"
    "    sync = handle.sync\n"
    "    handle.sync = lambda *a, **k: (syncs.append(1), sync(*a, **k))[1]\n"
    "    return handle\n"
    "mujoco.viewer.launch_passive = counting\n"
    "env = FLLWRLandingEnv(render_mode='human', sim_options={'duration_after_touchdown': 0.2,"
    " 'early_stop': False})\n"
    "env.reset(seed=0)\n"
    "env.step(np.zeros(11, np.float32))\n"
    "running = env._viewer.is_running()\n"
    "assert env.render() is None\n"
    "env.close()\n"
    "print(json.dumps({'running': running, 'syncs': len(syncs), 'closed': env._viewer is None}))\n"
)


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb is not installed (apt-get install xvfb)")
def test_human_viewer_runs_under_xvfb() -> None:
    read, write = os.pipe()
    xvfb = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "640x480x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    try:
        with os.fdopen(read) as pipe:
            display = pipe.readline().strip()
        assert display, "Xvfb did not report a display"
        out = run_child(HUMAN_SCRIPT, child_env(DISPLAY=f":{display}"))
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=10)
    assert out["running"] and out["closed"]
    # the landing (0.2 s after touchdown at 30 frames per simulated second) replayed twice: step, render
    assert out["syncs"] >= 2 * 5


@pytest.mark.skipif(not HEADLESS, reason="neither EGL nor OSMesa is usable here")
def test_render_comparison_puts_both_landings_side_by_side(tmp_path: Path) -> None:
    """``fllwr evaluate render-comparison``: one GIF, each frame the two landings of the file's descent
    side by side (twice the width), labelled with each set's outcome."""
    import dataclasses

    from PIL import Image

    from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES
    from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
    from fllwr_gym.param_sets import save_params

    path = save_params(
        tmp_path / "set.json",
        dataclasses.replace(BASELINE_PARAMS, k2=0.5 * BASELINE_PARAMS.k2),
        conditions=PAPER_CASES["vertical"],
        options=SimulationOptions(start="touchdown"),
    )
    done = subprocess.run(
        [sys.executable, "-m", "evaluate.render_comparison", "--params", str(path), "--out", str(tmp_path),
         "--width", "80", "--height", "60", "--duration", "0.3", "--fps", "10"],
        capture_output=True, text=True, cwd=ROOT, env=child_env(), timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    baseline, tuned = done.stdout.splitlines()[:2]
    assert baseline.startswith("baseline - ") and tuned.startswith("tuned - ")
    with Image.open(tmp_path / "landing_comparison.gif") as gif:
        assert gif.size == (160, 60 + 22) and gif.n_frames >= 3


# ---- render quality, the video path, the GIF writer ----------------------------------------------------


def test_render_quality_presets_and_coercion() -> None:
    from fllwr_gym.envs.rendering import STILL_QUALITY, VIDEO_QUALITY, RenderQuality, coerce_quality

    assert not VIDEO_QUALITY.shadows and VIDEO_QUALITY.samples == 0 and not VIDEO_QUALITY.skybox
    assert STILL_QUALITY.shadows and STILL_QUALITY.samples == 4 and STILL_QUALITY.skybox
    assert STILL_QUALITY.slices == 28 and STILL_QUALITY.stacks == 16  # MuJoCo's own
    assert coerce_quality(None, VIDEO_QUALITY) is VIDEO_QUALITY
    assert coerce_quality("still", VIDEO_QUALITY) is STILL_QUALITY
    assert coerce_quality({"shadows": True}, VIDEO_QUALITY) == RenderQuality(shadows=True)
    for bad, match in [
        ("pretty", "'pretty'"),
        ({"shadow": True}, "'shadow'"),
        ({"samples": -1}, "samples"),
        ({"shadow_size": 0}, "shadow_size"),
        ({"slices": 2.5}, "slices"),
        ({"floor_size": float("nan")}, "floor_size"),
        ({"skybox": 1}, "skybox"),
        (3, "render quality"),
    ]:
        with pytest.raises(ValueError, match=match):
            coerce_quality(bad, VIDEO_QUALITY)


def test_env_render_sizes_and_quality_follow_the_mode() -> None:
    """Without width/height, a list (a video) is 320 x 240 at VIDEO_QUALITY and a still 480 x 360 at
    STILL_QUALITY; the user's size and quality are kept. (No frame is drawn: no GL needed.)"""
    from fllwr_gym.envs.landing import FLLWRLandingEnv
    from fllwr_gym.envs.rendering import STILL_QUALITY, VIDEO_QUALITY, RenderQuality

    video = FLLWRLandingEnv(render_mode="rgb_array_list")
    still = FLLWRLandingEnv(render_mode="rgb_array")
    assert (video.width, video.height, video.render_quality) == (320, 240, VIDEO_QUALITY)
    assert (still.width, still.height, still.render_quality) == (480, 360, STILL_QUALITY)
    mine = FLLWRLandingEnv(render_mode="rgb_array_list", width=480, height=360, render_quality={"samples": 4})
    assert (mine.width, mine.height, mine.render_quality) == (480, 360, RenderQuality(samples=4))
    with pytest.raises(ValueError, match="shadow"):
        FLLWRLandingEnv(render_mode="rgb_array", render_quality={"shadow": True})


def test_save_video_gif_holds_every_frame(tmp_path: Path) -> None:
    """The shared palette and the transparent unchanged pixels decode to the frames (no GL needed)."""
    import numpy as np
    from PIL import Image, ImageSequence

    from fllwr_gym.envs.rendering import save_video

    rng = np.random.default_rng(0)
    base = np.zeros((48, 64, 3), np.uint8)
    base[24:] = (100, 100, 96)  # a ground
    frames = []
    for k in range(12):
        frame = base.copy()
        frame[10 + k : 20 + k, 20:40] = (230, 190, 60)  # a body moving down
        frame[40:44, 2 * k : 2 * k + 4] = rng.integers(0, 255, 3)  # a spot of another colour
        frames.append(frame)
    save_video(frames, tmp_path / "clip.gif", fps=20)
    with Image.open(tmp_path / "clip.gif") as gif:
        decoded = [np.asarray(f.convert("RGB"), dtype=int) for f in ImageSequence.Iterator(gif)]
        assert gif.info["duration"] == 50 and gif.info["loop"] == 0
    assert len(decoded) == len(frames)
    for got, want in zip(decoded, frames, strict=True):
        assert got.shape == want.shape and np.abs(got - want).mean() < 2.0


VIDEO_PATH_SCRIPT = (
    "import dataclasses, json\n"
    "import numpy as np\n"
    "import fllwr_gym\n"
    "from fllwr_gym.envs.landing import FLLWRLandingEnv\n"
    "from fllwr_gym.envs.rendering import (LandingReplay, STILL_QUALITY, frame_indices,\n"
    "    render_landing_frames)\n"
    "from fllwr_gym.fllwr.params import PAPER_CASES, RobotParams\n"
    "from fllwr_gym.fllwr.simulation.simulate import SimulationOptions\n"
    "out = {}\n"
    f"env = FLLWRLandingEnv(render_mode='rgb_array_list', sim_options={FAST!r})\n"
    "action = np.zeros(env.action_space.shape, np.float32)\n"
    "env.reset(options={'conditions': 'vertical'})\n"
    "env.step(action)\n"
    "frames = env.render()\n"
    "out['video'] = [len(frames), list(frames[0].shape), len(frame_indices(env.last_result.t, 30))]\n"
    "context = env._renderer._context\n"
    "rocks = dataclasses.replace(PAPER_CASES['vertical'], rock_density=3.0, rock_size=0.15, terrain_seed=1)\n"
    "for conditions in ('parabolic', rocks):\n"
    "    env.reset(options={'conditions': conditions})\n"
    "    env.step(action)\n"
    "    frames = env.render()\n"
    "    out.setdefault('retargeted', []).append([len(frames), float(np.std(frames[-1])),\n"
    "        env._renderer._context is context, env._renderer.model.ngeom])\n"
    "result = env.last_result\n"
    "env.close()\n"
    "still = render_landing_frames(result, times=[0.05, 0.1])\n"
    "out['still'] = [len(still), list(still[0].shape)]\n"
    "options = SimulationOptions(**" + repr(FAST) + ")\n"
    "qpos = result.qpos[len(result.t) // 2]\n"
    "pictures = {}\n"
    "for name, quality in [('video', None), ('still', STILL_QUALITY), ('shadow', {'shadows': True})]:\n"
    "    with LandingReplay(result.conditions, RobotParams(), options, 96, 72, 'side', quality) as replay:\n"
    "        pictures[name] = [replay.frame(qpos), replay.frame(qpos)]\n"
    "    try:\n"
    "        replay.frame(qpos)\n"
    "    except RuntimeError as error:\n"
    "        out['closed'] = str(error)\n"
    "out['same'] = all(bool(np.array_equal(a, b)) for a, b in pictures.values())\n"
    "out['differ'] = [float(np.abs(pictures[n][0].astype(int) - pictures['video'][0]).mean())\n"
    "                 for n in ('still', 'shadow')]\n"
    "print(json.dumps(out))\n"
)


@pytest.mark.skipif(not HEADLESS, reason="neither EGL nor OSMesa is usable here")
def test_video_path_sizes_frames_retarget_and_qualities() -> None:
    """The env's list: 320 x 240 frames, one a 1/30 s of simulated time; another condition (another
    model, rocks: more geoms) keeps the render context; stills default to 480 x 360; the qualities draw
    alike twice and differ from each other; a closed replay refuses to draw."""
    out = run_child(VIDEO_PATH_SCRIPT, child_env())
    count, shape, expected = out["video"]
    assert shape == [240, 320, 3] and count == expected
    (parabolic, rocks) = out["retargeted"]
    assert parabolic[0] >= 3 and parabolic[1] > 5.0 and parabolic[2]
    assert rocks[1] > 5.0 and rocks[2] and rocks[3] > 23  # the rocks' geoms, in the same context
    assert out["still"] == [2, [360, 480, 3]]
    assert out["same"] and min(out["differ"]) > 0.5
    assert "closed" in out["closed"]


@pytest.mark.skipif(not HEADLESS, reason="neither EGL nor OSMesa is usable here")
def test_video_benchmark_prints_the_ratio() -> None:
    """``fllwr evaluate video-benchmark`` runs and prints each path's video against the landing."""
    done = subprocess.run(
        [sys.executable, "-m", "fllwr_gym", "evaluate", "video-benchmark", "--repeats", "1"],
        capture_output=True, text=True, cwd=ROOT, env=child_env(), timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    text = done.stdout
    assert "env rgb_array_list" in text and "before: mujoco.Renderer" in text
    assert "ratio video / landing (env rgb_array_list): " in text
