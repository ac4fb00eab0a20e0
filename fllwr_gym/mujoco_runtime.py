"""What every MuJoCo landing of the package shares, whichever lander: the MuJoCo library the bindings
run on (:data:`MUJOCO_LIBRARY`), MuJoCo's warnings kept off stdout while a landing runs and reported in
its metrics (:class:`captured_mujoco_warnings`, :func:`warning_metrics`), MuJoCo's profiler timer off
while it runs (:class:`profiler_timer_off`), and the most physics steps one landing may take
(:data:`MAX_SIMULATED_STEPS`)."""

from __future__ import annotations

import ctypes
import threading
from pathlib import Path

import mujoco

__all__ = [
    "MAX_SIMULATED_STEPS",
    "MJCB_TIME",
    "MUJOCO_LIBRARY",
    "captured_mujoco_warnings",
    "profiler_timer_off",
    "warning_metrics",
]

MAX_SIMULATED_STEPS = 500_000
"""Most physics steps (= recorded rows) one landing may take [-]: the FLLWR's longest admissible landing at
the paper's 4 kHz, a ``MAX_FALL_TIME`` fall plus ``MAX_DURATION_AFTER_TOUCHDOWN``
(:mod:`fllwr_gym.fllwr.simulation.options`), is 480,200 steps.
The record is allocated up front (86 floats a row): 500,000 rows are 344 MB and ~15 s of CPU, the most
one landing may take; faster control rates shorten the simulated time they admit."""


def _mujoco_library() -> ctypes.CDLL | None:
    """The MuJoCo shared library the bindings run on (the same file, so the same process-wide copy), or
    None where it is not found."""
    directory = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        paths = sorted(directory.glob(pattern))
        if paths:
            try:
                library = ctypes.CDLL(str(paths[-1]))
            except OSError:
                return None
            return library
    return None


MUJOCO_LIBRARY = _mujoco_library()
"""The bindings' MuJoCo library (``ctypes.CDLL``), or None where it is not found."""

_WARNING_NAMES = tuple(
    name.removeprefix("mjWARN_")
    for name, value in sorted(mujoco.mjtWarning.__members__.items(), key=lambda item: int(item[1]))
    if name != "mjNWARNING"
)
_capture = threading.local()
_handler_lock = threading.Lock()
_previous_handler: list = []


def _dispatch_warning(message: str) -> None:
    """MuJoCo's warning handler once a landing has run: inside a landing (on this thread) the warning is
    dropped, since ``data.warning`` counts it and the metrics report it; elsewhere it goes where it went
    before (the previous handler, or stdout as MuJoCo prints it)."""
    if getattr(_capture, "depth", 0):
        return
    previous = _previous_handler[0]
    if previous is not None:
        previous(message)
    else:
        print(f"WARNING: {message}\n", flush=True)


class captured_mujoco_warnings:
    """Keep MuJoCo's warnings (``mju_user_warning``, process-wide) off stdout while this thread runs a
    landing; installs :func:`_dispatch_warning` once, chaining whatever handler was there before."""

    def __enter__(self) -> None:
        with _handler_lock:
            if mujoco.get_mju_user_warning() is not _dispatch_warning:
                _previous_handler[:] = [mujoco.get_mju_user_warning()]
                mujoco.set_mju_user_warning(_dispatch_warning)
        _capture.depth = getattr(_capture, "depth", 0) + 1

    def __exit__(self, *exc: object) -> None:
        _capture.depth -= 1


class profiler_timer_off:
    """MuJoCo's profiler timer off while this thread runs a landing, and back on when the process's last
    landing ends. The Python bindings set MuJoCo's ``mjcb_time`` callback (a C global) to a clock, which
    ``mj_step`` reads twice in each of the 16 sections it times (``data.timer``): 32 clock reads, 0.7-0.8
    µs of this model's 12.3-12.4 µs step (``python -m evaluate.benchmark``). Nothing in the physics
    reads the timer, so a landing is the same bit for bit; only the landing's own ``data.timer``
    durations stay 0. While a landing runs, another thread's ``mj_step`` is not timed either. A timer
    someone set meanwhile (``mjcb_time`` no longer the null this put there) is left as it is."""

    _lock = threading.Lock()
    _depth = 0
    _saved: int | None = None

    def __enter__(self) -> None:
        if MJCB_TIME is None:
            return
        cls = type(self)
        with cls._lock:
            if cls._depth == 0:
                cls._saved, MJCB_TIME.value = MJCB_TIME.value, None
            cls._depth += 1

    def __exit__(self, *exc: object) -> None:
        if MJCB_TIME is None:
            return
        cls = type(self)
        with cls._lock:
            cls._depth -= 1
            if cls._depth == 0:
                if MJCB_TIME.value is None:
                    MJCB_TIME.value = cls._saved
                cls._saved = None


MJCB_TIME = ctypes.c_void_p.in_dll(MUJOCO_LIBRARY, "mjcb_time") if MUJOCO_LIBRARY is not None else None
"""MuJoCo's ``mjcb_time`` (the C global) in the library the bindings run on."""


def warning_metrics(data: mujoco.MjData) -> dict[str, float | str]:
    """MuJoCo's warnings of the landing (``data.warning``): how many were raised and which kinds."""
    counts = data.warning.number
    return {
        "mujoco_warnings": float(counts.sum()),
        "mujoco_warning_names": ",".join(name for name, n in zip(_WARNING_NAMES, counts, strict=True) if n),
    }
