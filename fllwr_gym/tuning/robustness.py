"""The robustness of one parameter set: it lands over a list of conditions, and the ranges of descent
speed it lands safely (001 Fig. 3's "velocity that provides a soft landing is [-1.25, -0.55]")."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np

from fllwr_gym.fllwr.params import ComplianceParams, DescentConditions
from fllwr_gym.fllwr.simulation.metrics import flagged_runs
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.parallel import parallel_map
from fllwr_gym.registry import get_system
from fllwr_gym.tuning.atlas_grid import Grid

__all__ = ["range_velocities", "robustness", "safe_intervals"]


def _row(system_name: str, conditions: Any, landing: Any) -> dict[str, Any]:
    system = get_system(system_name)
    metrics = landing.metrics
    return {
        **system.tuning.axis_values(conditions),
        "safe": landing.safe,
        "failure_reason": metrics["failure_reason"],
        **{k: metrics[k] for k in system.tuning.summary_metrics},
    }


@functools.lru_cache(maxsize=4)
def _lander(system_name: str, options: Any) -> Any:
    return get_system(system_name).tuning.lander(options)


def _land_row(system_name: str, params: Any, options: Any, conditions: Any) -> dict[str, Any]:
    return _row(system_name, conditions, _lander(system_name, options)(conditions, params))


def robustness(
    params: ComplianceParams | Any,
    conditions: Sequence[DescentConditions | Any],
    options: SimulationOptions | Any | None = None,
    n_workers: int = 1,
    system: str = "fllwr",
    *,
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """Land ``params`` in each of ``conditions`` (``n_workers`` processes of
    :func:`~fllwr_gym.parallel.parallel_map`, in order; ``executor``: through that
    :class:`concurrent.futures.Executor` instead, a Dask cluster's for one); one row per landing: the
    condition (the system's axes), ``safe`` (every constraint ≤ 0) and the summary metrics. ``system``:
    :data:`~fllwr_gym.registry.SYSTEM_NAMES` (an impedance set lands through its env)."""
    options = get_system(system).default_options() if options is None else options
    land = functools.partial(_land_row, system, params, options)
    return parallel_map(land, conditions, n_workers, what="landing", executor=executor)


def safe_intervals(values: Sequence[float], safe: Sequence[bool]) -> list[tuple[float, float]]:
    """Runs of consecutive safe values, as (lowest, highest) of each run, over the sorted ``values``
    (:func:`~fllwr_gym.fllwr.simulation.metrics.flagged_runs` on the sorted values, every neighbour
    contiguous)."""
    order = np.argsort(values)
    return flagged_runs([float(values[i]) for i in order], [bool(safe[i]) for i in order], step=math.inf)


def check_range_figure(points: int, span: float) -> None:
    """Refuse a ranges figure of ``points`` < 0 velocities (0: no figure) or a ``span`` that is not a
    finite number >= 0 [m/s] (checked before an atlas runs)."""
    if not isinstance(points, int) or isinstance(points, bool) or points < 0:
        raise ValueError(f"--range-points must be an integer >= 0 (0: no figure), got {points!r}")
    if not (isinstance(span, int | float) and math.isfinite(span) and span >= 0):
        raise ValueError(f"--range-span must be a finite number >= 0 [m/s], got {span!r}")


def range_velocities(grid: Grid, points: int, span: float) -> tuple[float, ...]:
    """``points`` descent velocities from the grid's fastest − ``span`` to its slowest + ``span``
    (within the system's admissible velocities, :meth:`~fllwr_gym.tuning.part.TuningPart.velocity_limits`)."""
    velocities = next(iter(grid.axis_values().values()))
    lowest, highest = get_system(grid.system).tuning.velocity_limits()
    low = max(min(velocities) - span, lowest)
    high = min(max(velocities) + span, highest)
    return tuple(float(v) for v in np.round(np.linspace(low, high, points), 6))
