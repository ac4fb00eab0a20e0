"""The numba decorators of the package's kernels, and the guard that keeps their on-disk caches current.

numba (``cache=True``) keys each function's cache on the timestamp of the file that defines it, not on
the files of the functions it calls and inlines. The loop's kernel (``fllwr/simulation/loop.py``,
``loop_tick``) inlines the controller tick (``fllwr/controller/landing_controller.py``), which inlines every
controller part's kernels (in :data:`COMPILED_SOURCES`): after an edit of a part, the loop would silently keep
running the old code (checked: a cached caller in one file kept returning its callee's old result after the
callee's file, in another module, changed). :func:`drop_stale_numba_caches` runs when this module is first
imported, which every kernel module does (for :data:`jit`) before it defines a kernel; it hashes the sources
together and drops all their caches when the hash changed.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import threading
import types
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numba
import numpy as np
from numba.core.registry import CPUDispatcher

from fllwr_gym._numba_inline import share_scope_when_inlining

__all__ = [
    "COMPILED_SOURCES",
    "Kernel",
    "cache_directory",
    "drop_stale_numba_caches",
    "jit",
    "jit_inline",
    "kernels_as_python",
    "power",
    "record_array",
]

_PACKAGE = Path(os.path.abspath(__file__)).parent  # as numba names the kernels' file (cache_directory)
COMPILED_SOURCES = (
    _PACKAGE / "c_entries.py",
    _PACKAGE / "kernels.py",
    _PACKAGE / "_numba_inline.py",
    _PACKAGE / "fllwr" / "kinematics.py",
    _PACKAGE / "fllwr" / "hardware" / "actuation.py",
    _PACKAGE / "fllwr" / "hardware" / "sensors.py",
    _PACKAGE / "fllwr" / "model" / "terrain.py",
    _PACKAGE / "fllwr" / "controller" / "compliance_planning.py",
    _PACKAGE / "fllwr" / "controller" / "force_distribution.py",
    _PACKAGE / "fllwr" / "controller" / "landing_controller.py",
    _PACKAGE / "fllwr" / "controller" / "phases.py",
    _PACKAGE / "fllwr" / "controller" / "stabilizer.py",
    _PACKAGE / "fllwr" / "controller" / "trajectory.py",
    _PACKAGE / "fllwr" / "simulation" / "loop.py",
    _PACKAGE / "fllwr" / "simulation" / "mujoco_c.py",
    _PACKAGE / "fllwr" / "simulation" / "record.py",
    _PACKAGE / "fllwr" / "simulation" / "stopping.py",
)
"""Every file that defines a kernel the control loop calls, or changes how the kernels compile."""
_STAMP = "numba-sources.sha256"

share_scope_when_inlining()  # before any kernel compiles: a first run ~25 % faster (its docstring)

_as_python = threading.local()


class Kernel(CPUDispatcher):
    """A kernel as its compiled callers call it: compiled without numba's CPython wrapper, the code that
    converts Python objects to and from the kernel's arguments. A first landing compiled ~50 kernels for
    the loop, each with a wrapper nothing called (about a third of a small kernel's compile). Called from
    Python, a kernel runs :attr:`from_python`, the same function compiled with the wrapper on its first
    such call; inside :func:`kernels_as_python` it runs as plain Python instead."""

    @property
    def from_python(self) -> CPUDispatcher:
        """This kernel compiled with numba's CPython wrapper (on first use; cached on disk in files of its
        own, named ``<name>_from_python``, as numba's cache index does not tell the two builds apart)."""
        twin = self.__dict__.get("_from_python")
        if twin is None:
            function = self.py_func
            same = types.FunctionType(
                function.__code__, function.__globals__, function.__name__, function.__defaults__,
                function.__closure__,
            )  # fmt: skip
            same.__qualname__ = f"{function.__qualname__}_from_python"
            same.__module__, same.__doc__ = function.__module__, function.__doc__
            options = {
                k: v for k, v in self.targetoptions.items() if k not in ("no_cpython_wrapper", "nopython")
            }
            twin = self.__dict__.setdefault("_from_python", numba.njit(cache=True, **options)(same))
        return twin

    def __call__(self, *args: object, **kwargs: object) -> object:
        if getattr(_as_python, "depth", 0):
            return self.py_func(*args, **kwargs)
        return self.from_python(*args, **kwargs)


@contextlib.contextmanager
def kernels_as_python() -> Iterator[None]:
    """Within it, a kernel called from Python on this thread runs as the plain Python it is written in,
    and so do the kernels it calls: nothing compiles. For the few calls a landing's setup makes (the
    Table 1 joint angles), which compiling would add ~0.5 s to a first run. The kernels compute the same
    bits either way: ``tests/test_compiled.py`` lands a landing both ways, ``tests/test_kernel_dispatch.py``
    compares the setup's kinematics."""
    _as_python.depth = getattr(_as_python, "depth", 0) + 1
    try:
        yield
    finally:
        _as_python.depth -= 1


def _kernel_decorator(**options: object) -> Callable[[Callable], Callable]:
    def decorate(function: Callable) -> Callable:
        if numba.config.DISABLE_JIT:
            return function
        kernel = Kernel(
            function, locals={}, targetoptions={"nopython": True, **options, "no_cpython_wrapper": True}
        )
        kernel.enable_caching()
        return kernel

    return decorate


jit = _kernel_decorator(fastmath=False, nogil=True, no_cfunc_wrapper=True)
"""How every kernel is compiled: cached on disk, IEEE arithmetic (no fastmath), without the GIL, without
the C-callable wrapper numba adds for passing a kernel as a first-class function value (no kernel is
passed so; those wrappers took ~10 % of a first run's compilation) and without the CPython wrapper
(:class:`Kernel`). Under ``NUMBA_DISABLE_JIT=1`` the kernels run as the plain Python they are written in.
numba compiles a kernel once per distinct argument types, and a constant argument (``f(x, 1)``) is typed
as that literal, so the kernels' callers pass an index or flag they share as ``np.int64(...)`` and a
record's nested array as its slice (``s.rotation[0:3]``: a plain array), as the other callers do (each
compile ~0.1-0.3 s)."""
jit_inline = _kernel_decorator(fastmath=False, nogil=True, no_cfunc_wrapper=True, inline="always")
"""How a kernel called from one place in another kernel is compiled: numba inlines its code into the
caller's instead of compiling it on its own (each function compiled on its own costs ~0.1-0.3 s of a
first run, more for the loop's tick and the controller tick, whose callees' code each of them would
optimise, generate and cache again); called from Python, it is a kernel as any other."""


@jit
def power(x: float, n: int) -> float:
    """``x ** n`` for an integer ``n >= 0`` as numba computes it (binary exponentiation: ``x ** 3`` is
    ``x * (x * x)``), so that the kernels run as plain Python compute the same bits (CPython's ``x ** n``
    calls the C library's ``pow``)."""
    result = 1.0
    while n != 0:
        if n & 1:
            result *= x
        n >>= 1
        x *= x
    return result


def record_array(array: np.ndarray) -> np.ndarray:
    """A structured array the kernels take as records: itself when they are compiled, its
    ``np.recarray`` view when they run as plain Python (``NUMBA_DISABLE_JIT=1``), where ``s.field``
    needs a ``np.record`` (numba types both alike, but calls with plain ndarrays cost less)."""
    return array.view(np.recarray) if numba.config.DISABLE_JIT else array


def drop_stale_numba_caches(sources: Sequence[Path]) -> None:
    """Delete the numba cache files (``<module>.*.nbi``/``.nbc``) of ``sources`` unless their combined
    hash matches the one recorded beside them; then record it. The cache files are where numba keeps
    them: ``__pycache__`` beside each source, or under ``NUMBA_CACHE_DIR`` when that is set
    (:func:`cache_directory`). A read-only install (where the sources cannot change) is left as it is."""
    digest = hashlib.sha256()
    for source in sources:
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    stamp = cache_directory(sources[0]) / _STAMP
    try:
        if stamp.exists() and stamp.read_text() == digest.hexdigest():
            return
        for source in sources:
            for pattern in (f"{source.stem}.*.nbi", f"{source.stem}.*.nbc"):
                for cached in cache_directory(source).glob(pattern):
                    cached.unlink(missing_ok=True)
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        return


def cache_directory(source: Path) -> Path:
    """Where numba caches the kernels of ``source``: ``<NUMBA_CACHE_DIR>/<folder>_<sha1 of its path>``
    when ``NUMBA_CACHE_DIR`` is set (numba's own naming), else the ``__pycache__`` beside it."""
    if numba.config.CACHE_DIR:
        from numba.core.caching import _CacheLocator

        try:
            subpath = _CacheLocator.get_suitable_cache_subpath(str(source))
        except Exception:  # pragma: no cover - numba's internals moved
            pass
        else:
            return Path(numba.config.CACHE_DIR) / subpath
    return source.parent / "__pycache__"


drop_stale_numba_caches(COMPILED_SOURCES)
