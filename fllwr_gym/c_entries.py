"""Kernels compiled only for the landings that use them: C functions of (controller config, state).

The compiled loop inlines the controller's default parts; an optional part (a force-distribution solver
other than VTLSA, the virtual-force touchdown detector: numba's BLAS/LAPACK wrappers and array
expressions, about half of a first run's compilation when they were inlined too) is a C function
``void f(int64 config, int64 state)`` of the two records' addresses, compiled on its first use (from
numba's on-disk cache when it is there, announced on stderr otherwise) and called through its address
(:func:`call_entry`), which :func:`fllwr_gym.fllwr.controller.landing_controller.make_config` puts in the
configuration. The faulty sensors and IDUs
(:func:`fllwr_gym.fllwr.controller.landing_controller.prepare_fault_entries`) and the loop's outcome-decided
stops (``fllwr_gym.fllwr.simulation.loop._decided_entry``) are C functions of other signatures, called through
:func:`call_c`, compiled on the first landing that has faults or stops when decided. Under
``NUMBA_DISABLE_JIT=1`` nothing is compiled (:func:`entry_address` is 0) and the parts are called as Python;
the same kernels either way, so the same landing bit for bit.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable

import numba
from llvmlite import ir
from numba import types
from numba.core import sigutils
from numba.core.ccallback import CFunc
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

__all__ = [
    "ENTRY_SIGNATURE",
    "array_at",
    "call_c",
    "call_entry",
    "entry_address",
    "record_address",
    "record_at",
]

ENTRY_SIGNATURE = types.void(types.int64, types.int64)
"""An optional part's C signature: the addresses of the controller's config and state records."""


@intrinsic
def record_address(typingctx, record):
    """The address of a record (numba passes records by reference: a record is its data's pointer)."""
    if not isinstance(record, types.Record):
        return None
    sig = types.int64(record)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def record_at(typingctx, address, record_type):
    """The record of numba type ``record_type`` (a global holding a ``types.Record``) at ``address``."""
    record = record_type.instance_type
    sig = record(types.int64, record_type)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(record))

    return sig, codegen


@intrinsic
def call_entry(typingctx, function, config, state):
    """``function(config, state)`` for the C function of :data:`ENTRY_SIGNATURE` at address ``function``."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        kind = ir.FunctionType(ir.VoidType(), [i64, i64])
        builder.call(builder.inttoptr(args[0], kind.as_pointer()), [args[1], args[2]])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def call_c(typingctx, function, restype, arguments):
    """``function(*arguments)`` for a C function at address ``function`` returning ``restype`` (a numba
    type, ``types.void`` for none) of the tuple ``arguments`` (int64 and float64 values)."""
    if not isinstance(restype, types.NumberClass) or not isinstance(arguments, types.BaseTuple):
        return None
    result = restype.instance_type
    sig = result(types.int64, restype, arguments)

    def codegen(context, builder, signature, args):
        values = [builder.extract_value(args[2], i) for i in range(len(arguments))]
        kind = ir.FunctionType(context.get_value_type(result), [context.get_value_type(t) for t in arguments])
        return builder.call(builder.inttoptr(args[0], kind.as_pointer()), values)

    return sig, codegen


@intrinsic
def array_at(typingctx, address, size):
    """The 1-D float64 array of ``size`` elements at ``address`` (not owned: it lives as long as its
    owner keeps it)."""
    array = types.Array(types.float64, 1, "C")
    sig = array(types.int64, types.int64)

    def codegen(context, builder, signature, args):
        result = context.make_array(array)(context, builder)
        element = context.get_data_type(types.float64)
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(element))
        populate_array(
            result,
            data=builder.inttoptr(args[0], element.as_pointer()),
            shape=[args[1]],
            strides=[itemsize],
            itemsize=itemsize,
            meminfo=None,
        )
        return result._getvalue()

    return sig, codegen


_compiled: dict[Callable, CFunc] = {}
_lock = threading.Lock()


def entry_address(function: Callable, what: str, seconds: float, signature=ENTRY_SIGNATURE) -> int:
    """The address of ``function`` compiled as a C function of ``signature`` (once per
    process; numba's on-disk cache when it holds it, otherwise compiled now and announced on stderr as
    ``what``, taking about ``seconds``); 0 under ``NUMBA_DISABLE_JIT=1``."""
    if numba.config.DISABLE_JIT:
        return 0
    compiled = _compiled.get(function)
    if compiled is None:
        with _lock:
            compiled = _compiled.get(function)
            if compiled is None:
                compiled = CFunc(function, sigutils.normalize_signature(signature), {}, {"nogil": True})
                compiled.enable_caching()
                if not is_cached(compiled):
                    print(
                        f"fllwr_gym: compiling {what} (first use in this environment, ~{seconds:g} s)...",
                        file=sys.stderr,
                        flush=True,
                    )
                compiled.compile()
                _compiled[function] = compiled  # keeps its code alive
    return compiled.address


def is_cached(function: CFunc) -> bool:
    """Whether numba's cache holds the C function ``function``'s compiled code for this environment."""
    cache = function._cache
    try:
        key = cache._index_key(function._sig, function._targetdescr.target_context.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # numba's internals moved: say nothing rather than fail a landing
        return True
