"""The one process pool every batch of landings runs on: :func:`parallel_map` (and
:func:`available_cores`, :func:`shutdown_pool`), shared by both landers' batch jobs.

The pool: ``n_workers`` processes started with the ``spawn`` method (no state inherited from the
caller: threads, open storages, GL contexts), kept for the process's lifetime and reused by the next
call with the same number of workers (:func:`shutdown_pool` ends them earlier). A worker pays its start
once: the spawn, the imports and numba loading the compiled kernels from its on-disk cache at its first
landing (measured by ``python -m evaluate.batch_throughput``: see docs/performance.md, "Landings per
second per core"); with a cold cache (a fresh clone, an edited kernel) each worker compiles them itself
at its first landing.
``n_workers=1`` runs in this process, no pool. Being ``spawn``, each worker imports the calling script
again: a script that starts the pool outside ``if __name__ == "__main__":`` gets one ``RuntimeError``
naming its line and the fix, before any worker starts (where the script's code leaves a doubt, the
workers stop at the call and the same error follows).

``executor=``: any :class:`concurrent.futures.Executor` instead of the pool (Dask distributed's
``client.get_executor()``, ``mpi4py.futures.MPIPoolExecutor``, a ``ProcessPoolExecutor`` of the
caller's): the same chunks, callables and ordering, so the results are those of the pool and of a serial
run, bit for bit (tests/test_batch_dask.py, on a Dask ``LocalCluster``); the executor is the caller's to
start and shut down, and its workers need fllwr_gym installed (the same version).
"""

from __future__ import annotations

import ast
import atexit
import linecache
import math
import multiprocessing
import os
import sys
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from types import FrameType
from typing import Any, TypeVar

__all__ = ["available_cores", "check_executor", "parallel_map", "shutdown_pool"]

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
        if _bootstrapping():  # a worker importing a script that starts the pool outside its main guard
            raise SystemExit(f"fllwr_gym: a spawned worker of the batch's pool ran the script: {_GUARD_FIX}")
        error = _main_guard_error(strict=True)
        if error is not None:
            raise RuntimeError(error)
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


def check_executor(executor: Any) -> Executor | None:
    if executor is not None and not callable(getattr(executor, "submit", None)):
        kind = type(executor).__name__
        raise TypeError(f"executor must be a concurrent.futures.Executor or None, got {kind}")
    return executor


def parallel_map(
    fn: Callable[[T], R],
    items: Iterable[T],
    n_workers: int | None = None,
    *,
    chunksize: int | None = None,
    progress: bool | str = False,
    what: str = "item",
    executor: Executor | None = None,
) -> list[R]:
    """``[fn(item) for item in items]`` on ``n_workers`` processes (None: :func:`available_cores`; 1, or a
    single item: in this process), in the order of ``items``.

    ``fn`` and the items go to the workers by pickle: ``fn`` a module-level function (or a
    ``functools.partial`` of one). ``chunksize`` items go to a worker at a time (None: about four chunks
    per worker, at most 16 items each: landings differ in length, small chunks balance them).
    ``progress``: a bar on stderr (a str: its label). An exception ``fn`` raises stops the map and is
    raised here naming the item (``what`` and its index): a ``ValueError`` / ``TypeError`` as the same
    type with ``"{what} {index}: "`` before its message, any other with a note. A worker that dies (a
    signal, out of memory) raises ``RuntimeError`` and the pool is started anew at the next call.

    ``executor``: a :class:`concurrent.futures.Executor` that runs the chunks instead of the pool (every
    item goes through it, one item too); ``n_workers`` then only says how many workers it has, for the
    chunk size (None: its ``_max_workers`` where it has one, as the standard library's pools; else one
    item per chunk). The order, the errors and the results are the same as on the pool; an error of the
    executor's own (a Dask worker lost for good, a broken pool of the caller's) is raised as it is."""
    items = list(items)
    _check_workers("n_workers", n_workers)
    _check_workers("chunksize", chunksize)
    check_executor(executor)
    if executor is not None:
        if not items:
            return []
        width = n_workers or getattr(executor, "_max_workers", None)
        size = chunksize or (max(1, min(16, math.ceil(len(items) / (4 * width)))) if width else 1)
        with _progress_bar(progress, len(items), what) as bar:
            return _map_chunks(executor, fn, items, size, bar, what)
    workers = min(available_cores() if n_workers is None else n_workers, max(len(items), 1))
    with _progress_bar(progress, len(items), what) as bar:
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
        size = chunksize or max(1, min(16, math.ceil(len(items) / (4 * workers))))
        pool = _get_pool(workers)
        try:
            return _map_chunks(pool, fn, items, size, bar, what)
        except BrokenProcessPool as error:
            shutdown_pool()
            reason = _main_guard_error(strict=False)
            if reason is not None:  # the workers ran the script again and ended at its unguarded call
                raise RuntimeError(f"the pool's worker processes could not start: {reason}") from None
            raise RuntimeError(f"a worker process of the pool ended abruptly ({error})") from None


class _progress_bar:
    """A tqdm bar on stderr for ``progress`` (None inside the ``with`` when it is false), closed after."""

    def __init__(self, progress: bool | str, total: int, what: str) -> None:
        self.bar = None
        if progress:
            from tqdm.auto import tqdm

            label = progress if isinstance(progress, str) else ""
            self.bar = tqdm(total=total, desc=label, unit=what, mininterval=2.0)

    def __enter__(self) -> Any:
        return self.bar

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()


def _completed(futures: Sequence[Any]) -> Iterator[Any]:
    """The futures as they complete (in order where they are not :class:`concurrent.futures.Future`)."""
    if all(isinstance(f, Future) for f in futures):
        return as_completed(futures)
    return iter(futures)


def _map_chunks(
    executor: Executor, fn: Callable[[T], R], items: list[T], size: int, bar: Any, what: str
) -> list[R]:
    """``fn`` of every item, in chunks of ``size`` items each a call of :func:`_run_chunk` (a module-level
    function: it pickles for any executor), the results put back in the items' order."""
    starts = range(0, len(items), size)
    pending: dict[Any, int] = {}
    try:
        for start in starts:
            pending[executor.submit(_run_chunk, fn, items[start : start + size])] = start
        parts: dict[int, list[R]] = {}
        for future in _completed(list(pending)):
            start = pending.pop(future)
            results, failure = future.result()
            if failure is not None:
                position, error, remote = failure
                _reraise(error, start + position, what, remote)
            parts[start] = results
            if bar is not None:
                bar.update(len(results))
    finally:
        for future in pending:
            future.cancel()
    return [result for start in starts for result in parts[start]]


# --- the main guard -------------------------------------------------------------------------------------

_GUARD_FIX = (
    "put the script's work under `if __name__ == \"__main__\":` (the batch's worker processes are spawned: "
    "each imports the script again, and would start workers of its own), or pass n_workers=1 "
    "(in this process, no workers)"
)
_CONDITIONAL = (ast.If, ast.Try, ast.While, ast.Match, *((ast.TryStar,) if hasattr(ast, "TryStar") else ()))
_BRANCHING = (ast.IfExp, ast.BoolOp, ast.Lambda)


def _bootstrapping() -> bool:
    """Whether this process is a spawned child still importing its parent's main module."""
    return bool(getattr(multiprocessing.current_process(), "_inheriting", False))


def _rerun_main() -> str | None:
    """The file of ``__main__`` that a ``spawn`` child runs again as ``__mp_main__`` (the rules of
    ``multiprocessing.spawn``), or None (``-c``, stdin, a notebook, a package's ``__main__.py``)."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    name = getattr(getattr(main, "__spec__", None), "name", None)
    if not isinstance(path, str) or (name is not None and (name == "__main__" or name.endswith(".__main__"))):
        return None
    if os.path.splitext(os.path.basename(path))[0] == "ipython":
        return None
    return os.path.abspath(path)


def _statements_at(body: list[ast.stmt], line: int) -> list[ast.stmt]:
    """The statements of ``body`` (nested blocks included) that hold ``line``, outermost first."""
    for stmt in body:
        if stmt.lineno <= line <= (stmt.end_lineno or stmt.lineno):
            inner = [
                *getattr(stmt, "body", []),
                *getattr(stmt, "orelse", []),
                *getattr(stmt, "finalbody", []),
                *(s for handler in getattr(stmt, "handlers", []) for s in handler.body),
                *(s for case in getattr(stmt, "cases", []) for s in case.body),
            ]
            if isinstance(stmt, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                return [stmt]  # a definition runs no body here
            return [stmt, *_statements_at([s for s in inner if isinstance(s, ast.stmt)], line)]
    return []


def _function_body(tree: ast.Module, first_line: int) -> list[ast.stmt] | None:
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            start = min([node.lineno, *(d.lineno for d in node.decorator_list)])
            if start == first_line:
                return node.body
    return None


def _tests_name(node: ast.AST) -> bool:
    """An ``if`` on ``__name__`` (or on the process, ``multiprocessing.current_process().name``)."""
    return isinstance(node, ast.If) and any(
        (isinstance(n, ast.Name) and n.id in ("__name__", "current_process"))
        or (isinstance(n, ast.Attribute) and n.attr == "current_process")
        for n in ast.walk(node.test)
    )


def _main_guard_error(strict: bool) -> str | None:
    """The reason, naming the line, where this call runs in ``__main__`` code that a spawned worker runs
    again: the calls from the script's top level down to this module, each in the script's own file.

    ``strict`` (before the pool starts): only where nothing could keep a worker from reaching the call
    again (no ``if``, ``try``, ``while`` or ``match`` around it, nor a conditional expression, in any of
    the script's frames, and no other module between them), so that no working script is refused.
    Not ``strict`` (after the pool broke): where no ``if`` testing ``__name__`` holds it."""
    path = _rerun_main()
    if path is None:
        return None
    main_globals = vars(sys.modules["__main__"])
    frames: list[FrameType] = []
    frame = sys._getframe(1)
    while frame is not None:
        frames.append(frame)
        if frame.f_code.co_name == "<module>" and frame.f_globals is main_globals:
            break
        frame = frame.f_back
    else:
        return None  # not called from the main module's top level (a thread, a callback)
    frames.reverse()  # the script's top level first
    user = []  # down to the package (robustness -> parallel_map: they run the same in a worker)
    for frame in frames:
        filename = os.path.abspath(frame.f_code.co_filename)
        if filename != path and _in_package(filename):
            break
        user.append(frame)
    try:
        tree = ast.parse("".join(linecache.getlines(path)))
    except (SyntaxError, ValueError):
        return None
    if not tree.body:
        return None  # no source to read (a frozen or deleted script)
    for frame in user:
        if os.path.abspath(frame.f_code.co_filename) != path:
            if strict:
                return None  # another module's frame: its conditions are not looked into
            continue
        if frame.f_code.co_name.startswith("<") and frame.f_code.co_name != "<module>":
            continue  # a comprehension or lambda: part of the statement of the frame above
        if frame.f_code.co_name == "<module>":
            body: list[ast.stmt] | None = tree.body
        else:
            body = _function_body(tree, frame.f_code.co_firstlineno)
        if body is None:
            return None
        chain = _statements_at(body, frame.f_lineno)
        if not chain:
            return None
        if any(_tests_name(stmt) for stmt in chain):
            return None  # under `if __name__ == "__main__":` (or another test of __name__)
        if strict and (
            any(isinstance(stmt, _CONDITIONAL) for stmt in chain)
            or any(isinstance(n, _BRANCHING) for n in ast.walk(chain[-1]))
        ):
            return None
    line = frames[0].f_lineno
    text = linecache.getline(path, line).strip()
    text = text if len(text) <= 60 else text[:57] + "..."
    return f'{path} line {line} ({text}) starts a batch outside `if __name__ == "__main__":`: {_GUARD_FIX}'


def _in_package(filename: str) -> bool:
    package = os.path.dirname(os.path.abspath(__file__))  # this module sits at the package root
    return os.path.abspath(filename).startswith(package + os.sep)
