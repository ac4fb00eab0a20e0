"""numba's inlining of ``inline="always"`` kernels without its quadratic copy (a first run ~25 % faster).

numba's ``InlineWorker.inline_ir`` copies the callee's IR before it splices it in, block by block, one
``copy.deepcopy`` per block. Every block refers to the function's one ``Scope``, which holds every
variable of the function, so each block's copy copies the whole scope again: O(blocks × variables)
objects, where one copy of the blocks together needs O(blocks + variables). For the control loop, which
inlines the loop tick, which inlines the controller tick and its helpers, that was 2.5 s of a 12 s first
run (792 blocks, ~1 million objects copied; numba issue #8989, "Spurious deep copies in inlining", open
in numba 0.68). :func:`share_scope_when_inlining` makes the blocks of one copy share one ``deepcopy``
memo, as a single ``deepcopy`` of all of them would: the same IR (the scope copied once, not once per
block), the same typing and lowering, the same machine code. Checked: the compiled loop's assembly is
the same text with and without it (``tests/test_numba_inline.py``), and the landings are bit for bit
those before (``python -m tools.landing_snapshot``).

It wraps ``inline_ir`` (a fresh memo per call, so two copies never share objects) and gives
``numba.core.inline_closurecall`` a ``copy`` whose ``deepcopy`` uses that memo for ``ir.Block``; any other
``deepcopy`` is numba's as before. Where a numba release no longer has either, it does nothing.
"""

from __future__ import annotations

import copy
import threading
import types
from typing import Any

from numba.core import inline_closurecall, ir

__all__ = ["share_scope_when_inlining"]

_local = threading.local()


def _deepcopy(value: Any, memo: dict[int, Any] | None = None) -> Any:
    memos = getattr(_local, "memos", None)
    if memo is None and memos is not None and isinstance(value, ir.Block):
        memo = memos.setdefault(id(value.scope), {})  # the blocks of one function share its scope
    return copy.deepcopy(value, memo)


def share_scope_when_inlining() -> bool:
    """Install the shared-memo copy in numba's inliner (once); whether it is installed."""
    worker = getattr(inline_closurecall, "InlineWorker", None)
    inline_ir = getattr(worker, "inline_ir", None)
    if inline_ir is None or getattr(inline_closurecall, "copy", None) is not copy:
        return getattr(inline_ir, "_shares_scope", False)

    def inline_ir_sharing_scope(self: Any, *args: Any, **kwargs: Any) -> Any:
        saved = getattr(_local, "memos", None)
        _local.memos = {}
        try:
            return inline_ir(self, *args, **kwargs)
        finally:
            _local.memos = saved

    inline_ir_sharing_scope._shares_scope = True  # type: ignore[attr-defined]
    inline_ir_sharing_scope.__doc__ = inline_ir.__doc__
    worker.inline_ir = inline_ir_sharing_scope
    inline_closurecall.copy = types.SimpleNamespace(deepcopy=_deepcopy, copy=copy.copy)
    return True
