"""Output files written whole or not at all: write a temporary file beside the target, flush it to
disk, then rename it over the target. A job killed, or out of disk, while writing leaves the previous
file as it was (and no temporary file), never a truncated one."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["atomic_path", "save_figure", "write_atomic", "write_json_atomic", "write_text_atomic"]


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write the file to; renamed over ``path`` when the block ends
    without an error, removed otherwise: a job killed or out of disk while writing leaves the previous
    file whole, never a truncated one (write, flush to disk, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` through :func:`atomic_path`."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        _write(f, data.encode("utf-8") if isinstance(data, str) else data)
    return Path(path)


def _write(f: Any, data: bytes) -> None:
    f.write(data)


def write_text_atomic(path: str | Path, text: str) -> Path:
    return write_atomic(path, text)


def save_figure(figure: Any, path: str | Path, **kwargs: Any) -> Path:
    """``figure.savefig(path, **kwargs)`` through :func:`atomic_path` (format from the suffix)."""
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format=Path(path).suffix.lstrip(".") or "png", **kwargs)
    return Path(path)


def write_json_atomic(path: str | Path, document: Any) -> Path:
    """Write ``document`` as indented JSON to ``path`` (:func:`write_atomic`)."""
    return write_atomic(path, json.dumps(document, indent=2) + "\n")
