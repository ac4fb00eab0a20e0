"""Keep numba's on-disk caches of the control loop consistent with its sources.

numba (``cache=True``) keys each function's cache on the timestamp of the file that defines it, not on
the files of the functions it calls and inlines. The loop's kernel (``_loop.loop_tick``) inlines the
controller (``controller/_tick.py``) which inlines the kinematics (``controller/_compiled.py``): after an
edit of either, the loop would silently keep running the old code. :func:`drop_stale_numba_caches` runs
at import, hashes the three sources together and drops all their caches when the hash changed.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path

__all__ = ["COMPILED_SOURCES", "drop_stale_numba_caches"]

_PACKAGE = Path(__file__).resolve().parent
COMPILED_SOURCES = (
    _PACKAGE / "controller" / "_compiled.py",
    _PACKAGE / "controller" / "_tick.py",
    _PACKAGE / "_loop.py",
)
_STAMP = "numba-sources.sha256"


def drop_stale_numba_caches(sources: Sequence[Path]) -> None:
    """Delete the numba cache files (``<module>.*.nbi``/``.nbc`` in ``__pycache__``) of ``sources``
    unless their combined hash matches the one recorded beside them; then record it. A read-only
    install (where the sources cannot change) is left as it is."""
    digest = hashlib.sha256()
    for source in sources:
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    stamp = sources[0].parent / "__pycache__" / _STAMP
    try:
        if stamp.exists() and stamp.read_text() == digest.hexdigest():
            return
        for source in sources:
            for pattern in (f"{source.stem}.*.nbi", f"{source.stem}.*.nbc"):
                for cached in (source.parent / "__pycache__").glob(pattern):
                    cached.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        return
