"""MuJoCo's C functions called from numba: the compiled landing loop calls ``mj_step`` (and the parts of
its sequence) by address on the model's and data's own pointers (:func:`call_mujoco`,
:func:`object_acceleration`), views MuJoCo's arrays at their addresses (``view1``, ``view2``,
``strided_view``), and runs inside MuJoCo's ``mjb_apply`` (a batch of one on the calling thread,
``batches``), which catches a MuJoCo error and hands back its message."""

from __future__ import annotations

import ctypes
import functools
import threading

import mujoco
import numba
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

from fllwr_gym.mujoco_runtime import MUJOCO_LIBRARY

__all__ = [
    "AVAILABLE",
    "F8",
    "FUNCTIONS",
    "I4",
    "STEP_FUNCTIONS",
    "address_of",
    "apply",
    "batches",
    "call_mujoco",
    "mujoco_function",
    "object_acceleration",
    "strided_view",
    "view1",
    "view2",
]

STEP_FUNCTIONS = (
    "mj_step",
    "mj_energyPos",
    "mj_energyVel",
    "mj_checkPos",
    "mj_checkVel",
    "mj_forward",
    "mj_checkAcc",
    "mj_Euler",
    "mj_rnePostConstraint",
    "mj_objectAcceleration",
)
"""MuJoCo's C functions the compiled landing loop calls (by address: fields of
:data:`fllwr_gym.fllwr.simulation.loop.LOOP_CALL_DTYPE`)."""
C_FUNCTIONS = (*STEP_FUNCTIONS, "mjb_makeBatch", "mjb_deleteBatch", "mjb_apply")


_MJ = (
    MUJOCO_LIBRARY
    if MUJOCO_LIBRARY is not None and all(hasattr(MUJOCO_LIBRARY, f) for f in C_FUNCTIONS)
    else None
)
"""The library, where it has every function the compiled loop calls (else the loop runs in Python)."""
if _MJ is not None:
    _MJ.mjb_makeBatch.restype = ctypes.c_void_p
    _MJ.mjb_makeBatch.argtypes = [
        ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
    ]  # fmt: skip
    _MJ.mjb_deleteBatch.argtypes = [ctypes.c_void_p]
    _MJ.mjb_apply.restype = ctypes.c_int
    _MJ.mjb_apply.argtypes = [
        ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int,
    ]  # fmt: skip
    _MJ.mjb_error.restype = ctypes.c_char_p
    _MJ.mjb_error.argtypes = [ctypes.c_void_p, ctypes.c_int]


class _BatchConfig(ctypes.Structure):
    _fields_ = [("nthread", ctypes.c_int), ("persistent", ctypes.c_ubyte)]  # mjBatchConfig


def mujoco_function(name: str) -> int:
    """The address of MuJoCo's C function ``name`` (for :func:`call_mujoco`)."""
    return int(ctypes.cast(getattr(_MJ, name), ctypes.c_void_p).value)


@intrinsic
def call_mujoco(typingctx, function, model, data):
    """``function(model, data)`` for a C function ``void f(const mjModel*, mjData*)`` at an address."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        pointer = ir.IntType(8).as_pointer()
        kind = ir.FunctionType(ir.VoidType(), [pointer, pointer])
        callee = builder.inttoptr(args[0], kind.as_pointer())
        builder.call(callee, [builder.inttoptr(args[1], pointer), builder.inttoptr(args[2], pointer)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def object_acceleration(typingctx, function, model, data, site, result):
    """MuJoCo's ``mj_objectAcceleration(model, data, mjOBJ_SITE, site, result, 1)`` at address
    ``function``: the site's angular and linear acceleration in its own frame into the 6 float64 at
    ``result``."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        pointer, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
        double = ir.DoubleType().as_pointer()
        kind = ir.FunctionType(ir.VoidType(), [pointer, pointer, i32, i32, double, i32])
        callee = builder.inttoptr(args[0], kind.as_pointer())
        builder.call(
            callee,
            [
                builder.inttoptr(args[1], pointer),
                builder.inttoptr(args[2], pointer),
                ir.Constant(i32, int(mujoco.mjtObj.mjOBJ_SITE)),
                builder.trunc(args[3], i32),
                builder.inttoptr(args[4], double),
                ir.Constant(i32, 1),
            ],
        )
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def address_of(typingctx, pointer):
    """A ``void*`` as an integer."""
    sig = types.int64(types.voidptr)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], ir.IntType(64))

    return sig, codegen


def _view_intrinsic(ndim: int, strided: bool):
    @intrinsic
    def view(typingctx, address, shape, stride, dtype):
        """A C-ordered array (``strided``: 1-D, ``stride`` bytes apart) of ``dtype`` at ``address``."""
        element = dtype.instance_type
        array = types.Array(element, ndim, "A" if strided else "C")
        sig = array(types.int64, types.UniTuple(types.int64, ndim), types.int64, dtype)

        def codegen(context, builder, signature, args):
            result = context.make_array(array)(context, builder)
            data_type = context.get_data_type(element)
            size = context.get_abi_sizeof(data_type)
            intp = context.get_value_type(types.intp)
            shape = [builder.extract_value(args[1], i) for i in range(ndim)]
            if strided:
                strides = [args[2]]
            else:
                strides, step = [], ir.Constant(intp, size)  # C order
                for extent in reversed(shape):
                    strides.insert(0, step)
                    step = builder.mul(step, extent)
            pointer = builder.inttoptr(args[0], data_type.as_pointer())
            size = ir.Constant(intp, size)
            populate_array(result, data=pointer, shape=shape, strides=strides, itemsize=size, meminfo=None)
            return result._getvalue()

        return sig, codegen

    return view


view1, view2, strided_view = _view_intrinsic(1, False), _view_intrinsic(2, False), _view_intrinsic(1, True)
F8, I4 = numba.float64, numba.int32


class _Batch:
    """An ``mjBatch`` of one simulation of an empty model, run on the calling thread (one per thread,
    :class:`_Batches`): what ``mjb_apply`` needs to run :func:`~fllwr_gym.fllwr.simulation.loop.landing_loop`
    with MuJoCo's error recovery."""

    def __init__(self) -> None:
        self.model = mujoco.MjModel.from_xml_string("<mujoco/>")
        self.delete = _MJ.mjb_deleteBatch  # kept: at exit the module's globals may be gone first
        config = _BatchConfig(nthread=1, persistent=0)
        error = ctypes.create_string_buffer(1000)
        self.pointer = _MJ.mjb_makeBatch(self.model._address, 1, ctypes.byref(config), error, len(error))
        if not self.pointer:
            raise mujoco.FatalError(error.value.decode(errors="replace"))

    def __del__(self) -> None:
        if getattr(self, "pointer", None):
            self.delete(self.pointer)


class _Batches(threading.local):
    """This thread's :class:`_Batch`, made at its first compiled landing."""

    @functools.cached_property
    def batch(self) -> _Batch:
        return _Batch()


batches = _Batches()


def _layout_holds() -> bool:
    """Whether the C layout the compiled loop relies on holds: ``time`` just before ``energy`` in
    mjData, the warning counts 8 bytes apart (else the loop runs in Python)."""
    model = mujoco.MjModel.from_xml_string("<mujoco/>")
    data = mujoco.MjData(model)
    data.time = 1.25
    time_first = ctypes.c_double.from_address(data.energy.ctypes.data - 8).value == 1.25
    return time_first and data.warning.number.strides == (8,)


AVAILABLE = _MJ is not None and _layout_holds()
"""Whether the compiled loop can run here (not with MuJoCo builds without the batch API, or with another
mjData layout: the loop runs in Python then)."""
FUNCTIONS = tuple(mujoco_function(name) for name in STEP_FUNCTIONS) if AVAILABLE else ()
"""The addresses of :data:`STEP_FUNCTIONS`, in order."""


def apply(entry: int, argument: int) -> None:
    """Run the C function at ``entry`` (``void f(const mjModel*, mjData*, int, void*)``) with ``argument``
    inside ``mjb_apply`` on this thread's batch; a MuJoCo error in it raises ``mujoco.FatalError``."""
    batch = batches.batch
    if _MJ.mjb_apply(batch.pointer, None, 0, entry, argument, 0):
        raise mujoco.FatalError(_MJ.mjb_error(batch.pointer, 0).decode(errors="replace"))
