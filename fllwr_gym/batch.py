"""Many landings at once: :func:`simulate_landings`, and :func:`parallel_map`, the one process pool under it.

``simulate_landings(conditions, params, n_workers=2)`` is ``[simulate_landing(c, p) for c, p in ...]``
spread over worker processes: the results come back in the input's order and equal the serial ones bit
for bit (each landing is deterministic and independent of the others; tests). Every batch job of the
package (the robustness runs and the atlas's ranges, the impedance lander's searches, the method
comparison, the sampler comparison, the touchdown grid) goes through :func:`parallel_map`.

The pool: ``n_workers`` processes started with the ``spawn`` method (no state inherited from the
caller: threads, open storages, GL contexts), kept for the process's lifetime and reused by the next
call with the same number of workers (:func:`shutdown_pool` ends them earlier). A worker pays its start
once: the spawn, the imports and numba loading the compiled kernels from its on-disk cache at its first
landing (measured by ``python -m evaluate.batch_throughput``: see docs/performance.md, "Landings per
second per core"); with a cold cache (a fresh clone, an edited kernel) each worker compiles them itself
at its first landing.
``n_workers=1`` runs in this process, no pool.

Errors: the inputs are checked in this process before anything runs (``ValueError`` / ``TypeError``
naming the index and the value). A landing that goes wrong (diverges, tips over, violates a limit) is a
failed result, as with :func:`~fllwr_gym.simulate_landing`; a landing that raises all the same (the
checks :func:`~fllwr_gym.simulate_landing` can only make on the landing's model: a release height inside
the ground, a landing longer than ``MAX_SIMULATED_STEPS``) stops the batch, and its error is raised here
with the landing's index, the same with one worker or several.
"""

from __future__ import annotations

import atexit
import dataclasses
import functools
import math
import multiprocessing
import os
import traceback
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Literal, TypeVar, overload

from fllwr_gym.params import BASELINE_PARAMS, ComplianceParams, DescentConditions, RobotParams
from fllwr_gym.simulate import LandingResult, SimulationOptions, simulate_landing

__all__ = ["available_cores", "parallel_map", "shutdown_pool", "simulate_landings"]

T = TypeVar("T")
R = TypeVar("R")

_pool: ProcessPoolExecutor | None = None
_pool_workers = 0


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity), the default ``n_workers``."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def shutdown_pool() -> None:
    """End the worker processes of :func:`parallel_map` (the next parallel call starts new ones)."""
    global _pool, _pool_workers
    if _pool is not None:
        _pool.shutdown(wait=True, cancel_futures=True)
    _pool, _pool_workers = None, 0


atexit.register(shutdown_pool)


def _get_pool(n_workers: int) -> ProcessPoolExecutor:
    global _pool, _pool_workers
    if _pool is None or _pool_workers != n_workers:
        shutdown_pool()
        _pool = ProcessPoolExecutor(n_workers, mp_context=multiprocessing.get_context("spawn"))
        _pool_workers = n_workers
    return _pool


def _run_chunk(fn: Callable[[Any], Any], items: Sequence[Any]) -> tuple[list[Any], tuple | None]:
    """``fn`` of each item, in a worker; stops at the first item that raises: (results so far,
    (its position in the chunk, the exception, its traceback as text))."""
    results = []
    for position, item in enumerate(items):
        try:
            results.append(fn(item))
        except Exception as error:  # re-raised in the caller, naming the item
            return results, (position, error, traceback.format_exc())
    return results, None


def _reraise(error: BaseException, index: int, what: str, remote: str = "") -> None:
    """Raise ``error`` of item ``index``: a ``ValueError`` / ``TypeError`` (bad input) as the same type
    with the index in its message, anything else as itself with a note (and the worker's traceback)."""
    where = f"{what} {index}"
    if type(error) in (ValueError, TypeError):
        raise type(error)(f"{where}: {error}") from error
    error.add_note(f"raised by {where}" + (f"; in the worker process:\n{remote}" if remote else ""))
    raise error


def _check_workers(name: str, value: int | None) -> int | None:
    if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
        raise ValueError(f"{name} must be an int >= 1 or None, got {value!r}")
    return value


def parallel_map(
    fn: Callable[[T], R],
    items: Iterable[T],
    n_workers: int | None = None,
    *,
    chunksize: int | None = None,
    progress: bool | str = False,
    what: str = "item",
) -> list[R]:
    """``[fn(item) for item in items]`` on ``n_workers`` processes (None: :func:`available_cores`; 1, or a
    single item: in this process), in the order of ``items``.

    ``fn`` and the items go to the workers by pickle: ``fn`` a module-level function (or a
    ``functools.partial`` of one). ``chunksize`` items go to a worker at a time (None: about four chunks
    per worker, at most 16 items each: landings differ in length, small chunks balance them).
    ``progress``: a bar on stderr (a str: its label). An exception ``fn`` raises stops the map and is
    raised here naming the item (``what`` and its index): a ``ValueError`` / ``TypeError`` as the same
    type with ``"{what} {index}: "`` before its message, any other with a note. A worker that dies (a
    signal, out of memory) raises ``RuntimeError`` and the pool is started anew at the next call."""
    items = list(items)
    _check_workers("n_workers", n_workers)
    _check_workers("chunksize", chunksize)
    workers = min(available_cores() if n_workers is None else n_workers, max(len(items), 1))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        label = progress if isinstance(progress, str) else ""
        bar = tqdm(total=len(items), desc=label, unit=what, mininterval=2.0)
    try:
        if workers <= 1:
            results = []
            for index, item in enumerate(items):
                try:
                    results.append(fn(item))
                except Exception as error:  # raised again, naming the item
                    _reraise(error, index, what)
                if bar is not None:
                    bar.update()
            return results
        return _pool_map(fn, items, workers, chunksize, bar, what)
    finally:
        if bar is not None:
            bar.close()


def _pool_map(
    fn: Callable[[T], R], items: list[T], workers: int, chunksize: int | None, bar: Any, what: str
) -> list[R]:
    size = chunksize or max(1, min(16, math.ceil(len(items) / (4 * workers))))
    starts = range(0, len(items), size)
    pool = _get_pool(workers)
    pending: dict[Future, int] = {}
    try:
        for start in starts:
            pending[pool.submit(_run_chunk, fn, items[start : start + size])] = start
        parts: dict[int, list[R]] = {}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                start = pending.pop(future)
                results, failure = future.result()
                if failure is not None:
                    position, error, remote = failure
                    _reraise(error, start + position, what, remote)
                parts[start] = results
                if bar is not None:
                    bar.update(len(results))
    except BrokenProcessPool as error:
        shutdown_pool()
        raise RuntimeError(f"a worker process of the pool ended abruptly ({error})") from None
    finally:
        for future in pending:
            future.cancel()
    return [result for start in starts for result in parts[start]]


# --- the FLLWR's landings ------------------------------------------------------------------------------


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
    **option_overrides: object,
) -> list[LandingResult] | list[dict[str, Any]]:
    """Simulate many landings: ``[simulate_landing(c, p, robot, options) for c, p in zip(conditions,
    params)]`` on ``n_workers`` processes (None: :func:`available_cores`; 1: in this process), the results
    in that order and bit-identical to the serial calls.

    ``conditions`` and ``params`` are each one value or a sequence; one value goes with every landing
    (``params=None``: the baseline set), two sequences pair up and must be of one length. ``robot``,
    ``options`` and ``option_overrides`` (``duration_after_touchdown=1.2`` ...) are those of every
    landing, as :func:`~fllwr_gym.simulate_landing` takes them. ``metrics_only``: each result is the
    landing's ``metrics`` dict alone (about 1 kB, where a parabolic landing's time series are about
    7 MB: for sweeps over many conditions). ``chunksize``, ``progress``: as :func:`parallel_map`.

    Checked here before any landing runs: the types of every condition and parameter set (``TypeError``
    naming its index), the lengths, the options (``ValueError`` naming the field). A landing that fails is
    a result with ``metrics["success"] = False``; one that raises stops the batch (module docstring)."""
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
    return parallel_map(land, jobs, n_workers, chunksize=chunksize, progress=progress, what="landing")
