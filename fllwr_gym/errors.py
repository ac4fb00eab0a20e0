"""The errors a command reports as one line (``error: ...``, exit status 2) instead of a traceback."""

from __future__ import annotations

__all__ = ["UsageError", "UserError"]


class UserError(Exception):
    """A problem with what the user asked for or with their machine (a bad flag value, a missing or
    damaged file, a full disk, an unreachable storage), not a bug: its message is one line naming it."""


class UsageError(UserError, ValueError):
    """A flag value that cannot be used (also a ``ValueError``)."""
