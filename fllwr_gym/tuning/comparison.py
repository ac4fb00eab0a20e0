"""The baseline's landing beside a tuned one, over time: what a sweep changed, as one figure.

:func:`landing_traces` reduces a :class:`~fllwr_gym.fllwr.simulation.simulate.LandingResult` to the two
quantities its success criteria bound: the peak IDU torque (the largest ``|command torque|`` of the 12 joints,
each tick, against the IDU limit, 000 Sec. 2.3) and the body origin's height above the ground straight below
it (:class:`~fllwr_gym.fllwr.model.terrain.Terrain`, against
:data:`~fllwr_gym.fllwr.params.NOZZLE_CLEARANCE`), the same quantities ``torque_saturated`` and
``height_violation`` are decided on (:mod:`fllwr_gym.fllwr.simulation.metrics`), and the time of the failure,
where the trace shows it. :func:`plot_landing_comparison` draws the landings side by side, a column each.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fllwr_gym.atomic import save_figure
from fllwr_gym.fllwr.model.terrain import Terrain
from fllwr_gym.fllwr.params import NOZZLE_CLEARANCE, RobotParams
from fllwr_gym.fllwr.simulation.simulate import LandingResult

__all__ = ["LandingTraces", "landing_traces", "plot_landing_comparison"]


@dataclass(frozen=True)
class LandingTraces:
    """One landing's traces, a value per control tick, time from the first touchdown."""

    t: np.ndarray  # s since the first touchdown (the start's time where none was detected)
    peak_torque: np.ndarray  # max over the 12 joints of |command torque| [N·m]
    height: np.ndarray  # body origin above the ground below it [m]
    reason: str  # the landing's failure reason, "" if it succeeded
    failure_time: float | None  # s on ``t`` where the trace first crosses its limit (None: not shown)


def landing_traces(result: LandingResult, torque_limit: float | None = None) -> LandingTraces:
    """The traces of ``result`` (``torque_limit`` default: ``RobotParams().torque_limit``, 200 N·m).
    The failure time is the first tick over the torque limit (``torque_saturated``) or, after
    touchdown, at or below the clearance (``height_violation``); None for other reasons."""
    limit = RobotParams().torque_limit if torque_limit is None else torque_limit
    touchdown = float(result.metrics["touchdown_time"])
    t = result.t - max(touchdown, 0.0)
    peak = np.abs(result.command_torque).reshape(result.t.size, -1).max(axis=1)
    height = Terrain.from_conditions(result.conditions).height_above(result.body_pos)
    reason = str(result.metrics["failure_reason"])
    crossed = {
        "torque_saturated": peak > limit,
        "height_violation": (t >= 0.0) & (height <= NOZZLE_CLEARANCE),
    }.get(reason)
    when = float(t[np.argmax(crossed)]) if crossed is not None and crossed.any() else None
    return LandingTraces(t, peak, height, reason, when)


def plot_landing_comparison(
    landings: Sequence[tuple[str, LandingResult]],
    path: str | Path,
    torque_limit: float | None = None,
    title: str = "",
) -> Path:
    """A column per ``(label, result)``: peak IDU torque against the limit above, body height against the
    nozzle clearance below, shared axes, each failure marked (a line at its time, its reason). PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with plt.style.context("default"):  # not the style another plot left set (optuna's sets ggplot)
        return _plot(plt, landings, Path(path), torque_limit, title)


def _plot(
    plt: Any,
    landings: Sequence[tuple[str, LandingResult]],
    path: Path,
    torque_limit: float | None,
    title: str,
) -> Path:
    limit = RobotParams().torque_limit if torque_limit is None else torque_limit
    figure, axes = plt.subplots(
        2, len(landings), figsize=(5.5 * len(landings), 6.5), sharex=True, sharey="row", squeeze=False
    )
    for column, (label, result) in enumerate(landings):
        traces = landing_traces(result, limit)
        top, bottom = axes[0, column], axes[1, column]
        failed = bool(traces.reason)
        colour = "tab:red" if failed else "tab:green"
        top.plot(traces.t, traces.peak_torque, color=colour, lw=1.4, label="peak |command torque|")
        top.axhline(limit, color="k", ls="--", lw=1.0, label=f"IDU limit {limit:g} N·m")
        bottom.plot(traces.t, traces.height, color=colour, lw=1.4, label="body height above ground")
        bottom.axhline(
            NOZZLE_CLEARANCE, color="k", ls="--", lw=1.0, label=f"clearance {NOZZLE_CLEARANCE:g} m"
        )
        outcome = f"fails: {traces.reason}" if failed else "safe"
        if traces.failure_time is not None:
            outcome += f" at {1e3 * traces.failure_time:.0f} ms"
            if traces.t.size and traces.t[-1] > traces.failure_time:  # why the trace goes on past it
                outcome += (
                    " (run on, command clipped)" if traces.reason == "torque_saturated" else " (run on)"
                )
            for ax in (top, bottom):
                ax.axvline(traces.failure_time, color="tab:red", ls=":", lw=1.2)
            k = int(np.argmin(np.abs(traces.t - traces.failure_time)))
            marked = (
                (top, traces.peak_torque) if traces.reason == "torque_saturated" else (bottom, traces.height)
            )
            marked[0].plot(traces.t[k], marked[1][k], "o", color="tab:red", ms=7, label=traces.reason)
        m = result.metrics
        numbers = (
            f"peak command {traces.peak_torque.max():.1f} N·m, lowest {m['min_body_height']:.3f} m "
            f"(margins {100 * m['torque_margin']:.1f} % / {100 * m['height_margin']:.1f} %)"
        )
        top.set_title(f"{label}: {outcome}\n{numbers}", color=colour, fontsize=10)
        top.set_ylabel("peak IDU command torque [N·m]")
        bottom.set_ylabel("body height above ground [m]")
        bottom.set_xlabel("time since first touchdown [s]")
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
            ax.legend(loc="best", fontsize=8)
    if title:
        figure.suptitle(title, fontsize=11)
    figure.tight_layout()
    save_figure(figure, path, dpi=110)
    plt.close(figure)
    return path
