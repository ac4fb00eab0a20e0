"""The inliner's shared-memo copy (fllwr_gym._numba_inline): the same IR and machine code, one scope copy."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
from numba.core import compiler, ir

from fllwr_gym import _numba_inline

_PATCH = Path(_numba_inline.__file__)

# Three levels of inline="always" kernels, as the control loop inlines the loop tick, which inlines the
# controller tick and its helpers; printed: the caller's LLVM IR and its value at 2.0.
_NESTED = textwrap.dedent(
    """
    import math, sys
    import numba
    if sys.argv[1] == "patched":
        import importlib.util
        spec = importlib.util.spec_from_file_location("patch", sys.argv[2])
        patch = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(patch)
        assert patch.share_scope_when_inlining()

    @numba.njit(inline="always")
    def leaf(x):
        total = 0.0
        for i in range(4):
            if x > i:
                total += math.sin(x * i)
            else:
                total -= math.cos(x + i)
        return total

    @numba.njit(inline="always")
    def middle(x):
        a = leaf(x)
        b = leaf(x + 1.0) if a > 0.0 else leaf(x - 1.0)
        return a * b + math.atan2(a, b)

    @numba.njit
    def top(x):
        acc = 0.0
        for k in range(3):
            acc += middle(x + k)
        return acc

    print(repr(top(2.0)))
    print(top.inspect_llvm(top.signatures[0]))
    """
)


def _compile(mode: str) -> tuple[str, str]:
    run = subprocess.run(
        [sys.executable, "-c", _NESTED, mode, str(_PATCH)],
        capture_output=True,
        text=True,
        check=True,
        env={"NUMBA_CACHE_DIR": "/nonexistent", "PATH": "/usr/bin:/bin"},
    )
    value, llvm = run.stdout.split("\n", 1)
    return value, re.sub(r"Record(ILi)?\d+", "Record", llvm)


def test_inlined_code_is_the_same_llvm_ir_with_the_shared_copy():
    plain_value, plain_llvm = _compile("plain")
    patched_value, patched_llvm = _compile("patched")
    assert patched_value == plain_value
    assert not re.search(r"call [^(]*@[^(]*(middle|leaf)", patched_llvm)  # inlined, not called
    assert patched_llvm == plain_llvm


def _blocks_of_a_function() -> list[ir.Block]:
    def function(x):
        y = 0
        for i in range(x):
            if i % 2:
                y += i
            else:
                y -= 1
        return y

    blocks = list(compiler.run_frontend(function).blocks.values())
    assert len(blocks) > 3 and len({id(block.scope) for block in blocks}) == 1
    return blocks


def test_blocks_of_one_inlining_share_one_copy_of_their_scope():
    assert _numba_inline.share_scope_when_inlining()  # installed at import; installing again keeps it
    blocks = _blocks_of_a_function()
    _numba_inline._local.memos = {}
    try:
        copies = [_numba_inline._deepcopy(block) for block in blocks]
    finally:
        _numba_inline._local.memos = None
    scopes = {id(block.scope) for block in copies}
    assert len(scopes) == 1 and scopes != {id(blocks[0].scope)}
    assert [len(c.body) for c in copies] == [len(b.body) for b in blocks]
    assert all(c is not b for c, b in zip(copies, blocks, strict=True))
    # outside an inlining (numba's other copies) each block is copied on its own, as numba does
    alone = [_numba_inline._deepcopy(block) for block in blocks]
    assert len({id(block.scope) for block in alone}) == len(blocks)


def test_the_patch_is_installed_in_numbas_inliner():
    from numba.core import inline_closurecall

    assert getattr(inline_closurecall.InlineWorker.inline_ir, "_shares_scope", False)
    assert inline_closurecall.copy.deepcopy is _numba_inline._deepcopy
    assert numba.__version__  # the guard above does nothing where a numba release changed the inliner
