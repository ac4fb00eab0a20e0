"""Gymnasium wrappers for one-step landing envs.

:class:`RecordLandingVideo` is ``gymnasium.wrappers.RecordVideo`` that keeps every frame a ``render()``
returns. Gymnasium 1.x's ``RecordVideo`` calls ``render()`` once after each ``reset`` and each ``step``;
given a list (``render_mode="rgb_array_list"``), it records only the list's last frame and hands the rest
back on the next ``render()`` call. An episode of ``FLLWRLanding-v0`` is one step, the whole landing,
so plain ``RecordVideo`` writes two frames per landing (its start and its end pose);
``RecordLandingVideo`` writes the start and then the landing replayed at ``metadata["render_fps"]``
frames per simulated second. (Unlike ``RecordVideo`` it does not keep the captured frames for the next
``render()``, which would hold every landing's frames in memory until someone calls it; a ``render()``
of yours while recording adds its frame to the video, as with ``RecordVideo``.) Needs ``moviepy``
(``pip install "fllwr-gym[video]"``) and an OpenGL context (see :mod:`fllwr_gym._gl`)::

    env = gym.make("FLLWRLanding-v0", render_mode="rgb_array_list")
    env = RecordLandingVideo(env, "runs/videos", episode_trigger=lambda episode: True)
    env.reset(seed=0, options={"conditions": "parabolic"})
    env.step(np.zeros(env.action_space.shape, np.float32))
    env.close()  # runs/videos/rl-video-episode-0.mp4

Cost (CPU, software GL, docs/performance.md): the landing's frames ~1.7× the landing, the MP4 (moviepy
starting ffmpeg) ~2× more, and ``RecordVideo``'s default ``gc_trigger`` a ``gc.collect()`` an episode
(~1.5× the landing in a process holding numba and MuJoCo); ``gc_trigger=None`` leaves the reference cycles
of moviepy's clips to Python's collector.
"""

from __future__ import annotations

import numpy as np
from gymnasium import logger
from gymnasium.wrappers import RecordVideo

__all__ = ["RecordLandingVideo"]


class RecordLandingVideo(RecordVideo):
    """``RecordVideo`` (same arguments) recording every frame of a list that ``render()`` returns."""

    def _capture_frame(self) -> None:
        assert self.recording, "Cannot capture a frame, recording wasn't started."
        rendered = self.env.render()
        frames = rendered if isinstance(rendered, list) else [rendered]
        if not frames:
            logger.warn("render() returned no frame to capture")
            return
        if not all(isinstance(frame, np.ndarray) for frame in frames):
            self.stop_recording()
            logger.warn(
                "Recording stopped: expected render() to return numpy arrays, got "
                f"{sorted({type(frame).__name__ for frame in frames})}"
            )
            return
        self.recorded_frames.extend(frames)
