"""Many landings of the FLLWR at once: :func:`simulate_landings`, on the one process pool
(:func:`fllwr_gym.parallel.parallel_map`) or on any :class:`concurrent.futures.Executor`.

``simulate_landings(conditions, params, n_workers=2)`` is ``[simulate_landing(c, p) for c, p in ...]``
spread over worker processes: the results come back in the input's order and equal the serial ones bit
for bit (each landing is deterministic and independent of the others; tests). Every batch job of the
package (the robustness runs and the atlas's ranges, the impedance lander's searches, the method
comparison, the sampler comparison, the touchdown grid) goes through :func:`~fllwr_gym.parallel.parallel_map`.

Errors: the inputs are checked in this process before anything runs (``ValueError`` / ``TypeError``
naming the index and the value). A landing that goes wrong (diverges, tips over, violates a limit) is a
failed result, as with :func:`~fllwr_gym.simulate_landing`; a landing that raises all the same (the
checks :func:`~fllwr_gym.simulate_landing` can only make on the landing's model: a release height inside
the ground, a landing longer than ``MAX_SIMULATED_STEPS``) stops the batch, and its error is raised here
with the landing's index, the same with one worker or several.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from concurrent.futures import Executor
from typing import Any, Literal, overload

from fllwr_gym.fllwr.params import BASELINE_PARAMS, ComplianceParams, DescentConditions, RobotParams
from fllwr_gym.fllwr.simulation.simulate import LandingResult, SimulationOptions, simulate_landing
from fllwr_gym.parallel import check_executor, parallel_map

__all__ = ["simulate_landings"]


def _land(
    robot: RobotParams, options: SimulationOptions, metrics_only: bool, job: tuple
) -> LandingResult | dict[str, Any]:
    conditions, params = job
    result = simulate_landing(conditions, params, robot, options)
    return result.metrics if metrics_only else result


def _as_list(name: str, value: Any, kind: type) -> list[Any] | None:
    """``value`` as a list of ``kind``, or None for a single ``kind`` (it goes with every landing)."""
    if isinstance(value, kind):
        return None
    if isinstance(value, str | bytes) or not isinstance(value, Sequence):
        raise TypeError(f"{name} must be a {kind.__name__} or a sequence of them, got {type(value).__name__}")
    for i, item in enumerate(value):
        if not isinstance(item, kind):
            raise TypeError(f"{name}[{i}] must be a {kind.__name__}, got {type(item).__name__}: {item!r}")
    return list(value)


@overload
def simulate_landings(
    conditions: DescentConditions | Sequence[DescentConditions],
    params: ComplianceParams | Sequence[ComplianceParams] | None = ...,
    *,
    robot: RobotParams | None = ...,
    options: SimulationOptions | None = ...,
    n_workers: int | None = ...,
    chunksize: int | None = ...,
    metrics_only: Literal[False] = ...,
    progress: bool | str = ...,
    executor: Executor | None = ...,
    **option_overrides: object,
) -> list[LandingResult]: ...


@overload
def simulate_landings(
    conditions: DescentConditions | Sequence[DescentConditions],
    params: ComplianceParams | Sequence[ComplianceParams] | None = ...,
    *,
    robot: RobotParams | None = ...,
    options: SimulationOptions | None = ...,
    n_workers: int | None = ...,
    chunksize: int | None = ...,
    metrics_only: Literal[True],
    progress: bool | str = ...,
    executor: Executor | None = ...,
    **option_overrides: object,
) -> list[dict[str, Any]]: ...


def simulate_landings(
    conditions: DescentConditions | Sequence[DescentConditions],
    params: ComplianceParams | Sequence[ComplianceParams] | None = None,
    *,
    robot: RobotParams | None = None,
    options: SimulationOptions | None = None,
    n_workers: int | None = None,
    chunksize: int | None = None,
    metrics_only: bool = False,
    progress: bool | str = False,
    executor: Executor | None = None,
    **option_overrides: object,
) -> list[LandingResult] | list[dict[str, Any]]:
    """Simulate many landings: ``[simulate_landing(c, p, robot, options) for c, p in zip(conditions,
    params)]`` on ``n_workers`` processes (None: :func:`~fllwr_gym.parallel.available_cores`; 1: in this
    process), the results in that order and bit-identical to the serial calls.

    ``conditions`` and ``params`` are each one value or a sequence; one value goes with every landing
    (``params=None``: the baseline set), two sequences pair up and must be of one length. ``robot``,
    ``options`` and ``option_overrides`` (``duration_after_touchdown=1.2`` ...) are those of every
    landing, as :func:`~fllwr_gym.simulate_landing` takes them. ``metrics_only``: each result is the
    landing's ``metrics`` dict alone (about 1 kB, where a parabolic landing's time series are about
    7 MB: for sweeps over many conditions). ``chunksize``, ``progress``: as :func:`parallel_map`.
    ``executor``: a :class:`concurrent.futures.Executor` landing the batch instead of the process pool
    (Dask distributed's ``client.get_executor()`` for a cluster of machines, ``mpi4py.futures``), the
    results the same, in the same order (:func:`parallel_map`; ``n_workers`` then sizes the chunks only).

    Checked here before any landing runs: the types of every condition and parameter set (``TypeError``
    naming its index), the lengths, the options (``ValueError`` naming the field). A landing that fails is
    a result with ``metrics["success"] = False``; one that raises stops the batch (module docstring)."""
    check_executor(executor)
    robot = RobotParams() if robot is None else robot
    if not isinstance(robot, RobotParams):
        raise TypeError(f"robot must be a RobotParams, got {type(robot).__name__}")
    if options is not None and not isinstance(options, SimulationOptions):
        raise TypeError(f"options must be a SimulationOptions, got {type(options).__name__}")
    options = dataclasses.replace(options or SimulationOptions(), **option_overrides)
    params = BASELINE_PARAMS if params is None else params
    condition_list = _as_list("conditions", conditions, DescentConditions)
    param_list = _as_list("params", params, ComplianceParams)
    if condition_list is not None and param_list is not None and len(condition_list) != len(param_list):
        raise ValueError(
            f"conditions and params differ in length: {len(condition_list)} != {len(param_list)} "
            "(give one of them as a single value to land it with every one of the other)"
        )
    n = next((len(x) for x in (condition_list, param_list) if x is not None), 1)
    jobs = [
        (
            conditions if condition_list is None else condition_list[i],
            params if param_list is None else param_list[i],
        )
        for i in range(n)
    ]
    land = functools.partial(_land, robot, options, bool(metrics_only))
    return parallel_map(
        land, jobs, n_workers, chunksize=chunksize, progress=progress, what="landing", executor=executor
    )
