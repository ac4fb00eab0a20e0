"""What produced an output file: package versions and the git commit, for the JSON every job writes.

from fllwr_gym.run_info import run_info
document["run"] = run_info()
"""

from __future__ import annotations

import functools
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["PACKAGES", "git_commit", "package_versions", "run_info"]

PACKAGES = (
    "fllwr-gym",
    "numpy",
    "scipy",
    "numba",
    "mujoco",
    "gymnasium",
    "optuna",
    "stable-baselines3",
    "torch",
)
"""The distributions whose versions decide a result."""

_SOURCE = Path(__file__).resolve().parent.parent


def package_versions(packages: tuple[str, ...] = PACKAGES) -> dict[str, str | None]:
    """``{distribution: version}`` (``None`` where not installed), and the Python version."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in packages:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


@functools.cache
def git_commit(path: Path = _SOURCE) -> dict[str, Any] | None:
    """``{"commit": sha, "dirty": bool}`` of the git checkout holding ``path`` (this package's source),
    or ``None`` outside one (an installed wheel) or without git. Dirty: uncommitted changes to tracked
    files."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(path), *args], capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": dirty}


def run_info() -> dict[str, Any]:
    """``{"versions": package_versions(), "git": git_commit()}``."""
    return {"versions": package_versions(), "git": git_commit()}
