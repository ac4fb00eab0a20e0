"""Command lines from typed argument dataclasses: every field is a flag, documented by its ``help``.

``field(default, "help text")`` declares a flag; :func:`parse` builds the ``argparse`` parser from the
dataclass's type hints (``bool`` → ``--x/--no-x``, ``X | None``, ``tuple[X, ...]`` → several values,
``Literal[...]`` → choices) and returns the dataclass. The usage line shows what was typed
(:func:`program`: ``fllwr sweep``, ``python -m train.sweep``); each flag's default is shown once (not
where its help already says it); several values get a metavar naming what they are
(``field(..., metavar="FIELD=LOW:HIGH")``, else by type: ``PATH``, ``N``, ``X``, ``NAME``); the
description's reST double backticks are dropped.

Values are checked as they are parsed, before the command does anything: a float flag takes a finite
number (``nan``, ``inf`` and ``1e400`` are refused), an int flag one in ``[low, high]`` (metadata of
:func:`field`; by default ``[0, 2**63 - 1]``: counts, sizes and seeds are not negative, and nothing
larger reaches numpy or torch; :data:`SEED` bounds a seed as numpy's and Optuna's generators take it),
a float flag with ``low``/``high``/``positive`` those bounds too, and a tuple of fixed length
(``tuple[float, float]``) that many values. A path flag with ``path=`` metadata is checked after parsing,
defaults included: ``"input"`` an existing file, ``"input-folder"`` an existing folder, ``"output"`` a
folder that exists or can be created and ``"output-file"`` a file that can be written there, neither of
them a file where a folder belongs or the other way round (probed with a file made and removed at once
in the nearest existing folder: nothing is left behind).

User errors end a command with one line, ``error: ...`` on stderr, and exit status 2 (a bad flag value,
a missing or damaged file, an unreachable storage, a full disk); a bug keeps its traceback.
:func:`cli_main` wraps a command's ``main`` so that a :class:`~fllwr_gym.errors.UserError` raised
anywhere is reported so; :func:`user_errors` around the argument handling reports ``ValueError``,
``TypeError`` and ``OSError`` too (what the dataclasses and files raise for bad input).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import os
import re
import sys
import tempfile
import types
import typing
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal, NoReturn, TypeVar

from fllwr_gym.errors import UsageError, UserError

__all__ = [
    "INT_MAX",
    "SEED",
    "build_parser",
    "check_paths",
    "check_writable",
    "cli_main",
    "field",
    "parse",
    "parse_ranges",
    "plain",
    "program",
    "report",
    "user_errors",
]

T = TypeVar("T")

INT_MAX = 2**63 - 1
"""The largest value an int flag takes by default (an int64: what numpy, torch and MuJoCo take)."""
SEED: dict[str, int] = {"low": 0, "high": 2**32 - 1}
"""``field(..., **SEED)``: the bounds of a seed (numpy's ``RandomState`` and Optuna's samplers)."""
PATH_KINDS = ("input", "input-folder", "output", "output-file")
"""The ``path=`` metadata of a path flag (see the module docstring)."""


def field(default: Any, help: str, **metadata: Any) -> Any:
    """A dataclass field that is also a documented flag (``default`` may be a tuple for several values).
    Metadata: ``metavar``; ``low``, ``high`` (inclusive bounds of a number; an int's default to
    ``[0, INT_MAX]``, ``low=None``: no lower bound), ``positive`` (a number > 0); ``path`` (one of
    :data:`PATH_KINDS`)."""
    if metadata.get("path") not in (None, *PATH_KINDS):
        raise TypeError(f"path= must be one of {PATH_KINDS}, got {metadata['path']!r}")
    return dataclasses.field(default=default, metadata={"help": help, **metadata})


def _number(kind: type, metadata: Mapping[str, Any]) -> Callable[[str], Any]:
    """The argparse ``type`` of an int or float flag: the value, finite and within the field's bounds."""
    low = metadata.get("low", 0 if kind is int else None)
    high = metadata.get("high", INT_MAX if kind is int else None)
    positive = bool(metadata.get("positive"))
    what = "an integer" if kind is int else "a finite number"
    bounds = [
        *([f">= {low}"] if low is not None else []),
        *(["> 0"] if positive else []),
        *([f"<= {'2**63 - 1' if high == INT_MAX else high}"] if high is not None else []),
    ]
    wanted = what + (" " + " and ".join(bounds) if bounds else "")

    def convert(text: str) -> Any:
        try:
            value = kind(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"must be {wanted}, got {text!r}") from None
        if (
            (kind is float and not math.isfinite(value))
            or (low is not None and value < low)
            or (high is not None and value > high)
            or (positive and not value > 0)
        ):
            raise argparse.ArgumentTypeError(f"must be {wanted}, got {text!r}")
        return value

    convert.__name__ = kind.__name__
    return convert


def _unwrap(hint: Any) -> tuple[Any, bool]:
    """(inner type, optional?) of ``X | None``."""
    args = typing.get_args(hint)
    if (typing.get_origin(hint) in (typing.Union, types.UnionType)) and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        if len(rest) != 1:
            raise TypeError(f"unsupported flag type {hint!r}")
        return rest[0], True
    return hint, False


def _scalar(hint: Any, metadata: Mapping[str, Any] | None = None) -> dict[str, Any]:
    if typing.get_origin(hint) is Literal:
        choices = typing.get_args(hint)
        return {"type": type(choices[0]), "choices": choices}
    if hint in (int, float):
        return {"type": _number(hint, metadata or {})}
    if hint in (str, Path):
        return {"type": hint}
    raise TypeError(f"unsupported flag type {hint!r}")


def _path_problem(path: Path, kind: str) -> str:
    """What keeps ``path`` from being used as a path flag of ``kind`` (:data:`PATH_KINDS`), or ''."""
    if kind == "input":
        return "" if path.is_file() else "is a folder, not a file" if path.is_dir() else "does not exist"
    if kind == "input-folder":
        return "" if path.is_dir() else "is a file, not a folder" if path.exists() else "does not exist"
    folder = kind == "output"
    if path.is_dir() and not folder:
        return "is a folder, not a file"
    if path.exists() and not path.is_dir() and folder:
        return "is a file, not a folder"
    ancestor = path if folder else path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        return f"is not writable ({ancestor} is a file, not a folder)"
    try:  # can a file be made there? (made and removed at once: nothing is left behind)
        fd, probe = tempfile.mkstemp(dir=ancestor, prefix=".write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as error:
        return f"is not writable ({ancestor}: {error.strerror or error})"
    return ""


def check_paths(args: Any) -> None:
    """Refuse (one line, exit status 2) the first path flag of ``args`` with ``path=`` metadata that its
    kind does not fit (see the module docstring); defaults are checked too, None is not."""
    for f in dataclasses.fields(args):
        kind = f.metadata.get("path")
        value = getattr(args, f.name)
        if kind is None or value is None:
            continue
        for path in value if isinstance(value, tuple) else (value,):
            problem = _path_problem(Path(path), kind)
            if problem:
                report(f"--{f.name.replace('_', '-')} {path} {problem}")


def parse_ranges(
    items: Sequence[str],
    default: Mapping[str, tuple[float, float]] | None = None,
    flag: str = "--ranges",
) -> dict[str, tuple[float, float]]:
    """``("vertical_velocity=-2.7:-1.5", ...)`` → ``{"vertical_velocity": (-2.7, -1.5)}``: the
    condition distribution of ``--ranges FIELD=LOW:HIGH ...`` (the policy's training distribution, a
    robust sweep's); no items: ``default`` (None: ``{}``). :class:`UsageError` for an item not of that
    form or a field named twice; the field names and bounds are checked by the system that draws them
    (``LandingSystem.condition_space``)."""
    if not items:
        return dict(default or {})
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        match = re.fullmatch(r"\s*([\w.]+)\s*=\s*([^:]+):(.+)", item)
        if match is None:
            raise UsageError(f"{flag} wants FIELD=LOW:HIGH, got {item!r}")
        if match[1] in out:
            raise UsageError(f"{flag} names {match[1]} twice")
        try:
            out[match[1]] = (float(match[2]), float(match[3]))
        except ValueError:
            raise UsageError(f"{flag} wants numbers in FIELD=LOW:HIGH, got {item!r}") from None
    return out


def parse_values(items: Sequence[str], flag: str) -> dict[str, float]:
    """``("slope=0.15", ...)`` → ``{"slope": 0.15}``: the ``FIELD=VALUE ...`` of ``flag`` (a dotted
    field name allowed, ``idu_scale.leg1_rocker=0``); :class:`UsageError` for an item not of that form or
    not a number. The names are checked by whatever the values are given to."""
    values = {}
    for item in items:
        match = re.fullmatch(r"\s*([\w.]+)\s*=\s*(.+)", item)
        if match is None:
            raise UsageError(f"{flag} wants FIELD=VALUE, got {item!r}")
        try:
            values[match[1]] = float(match[2])
        except ValueError:
            raise UsageError(f"{flag} wants a number in FIELD=VALUE, got {item!r}") from None
    return values


def report(error: BaseException | str) -> NoReturn:
    """Print ``error: MESSAGE`` (one line) on stderr and exit with status 2."""
    message = " ".join(str(error).split()) or type(error).__name__
    print(f"error: {message}", file=sys.stderr, flush=True)
    raise SystemExit(2)


@contextmanager
def user_errors(*kinds: type[BaseException]) -> Iterator[None]:
    """Report a :class:`UserError`, or an exception of ``kinds``, as one line with exit status 2."""
    try:
        yield
    except (UserError, *kinds) as error:
        report(error)


F = TypeVar("F", bound=Callable[..., Any])


_MADE_FOLDERS: list[Path] = []
"""The folders :func:`check_writable` created in the running command, outermost first."""


def _remove_empty_made_folders() -> None:
    """Remove the folders :func:`check_writable` made that are still empty, innermost first."""
    for folder in reversed(_MADE_FOLDERS):
        try:
            folder.rmdir()  # only if empty: whatever was written there stays
        except OSError:
            pass
    _MADE_FOLDERS.clear()


def cli_main(main: F) -> F:
    """Decorate a command's ``main``: a :class:`UserError` raised anywhere in it is one line, exit 2; a
    command that ends on an error leaves no empty output folder it made (:func:`check_writable`)."""

    @functools.wraps(main)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        _MADE_FOLDERS.clear()
        try:
            with user_errors():
                return main(*args, **kwargs)
        except BaseException:
            _remove_empty_made_folders()
            raise
        finally:
            _MADE_FOLDERS.clear()

    return typing.cast(F, wrapper)


def check_writable(folder: Path, flag: str = "--out") -> Path:
    """Create ``folder`` and write 64 KiB to a file in it (to disk), or raise :class:`UsageError` naming
    it (run before the work, so that hours of trials are not lost to an export that cannot be written;
    a full disk fails it too)."""
    try:
        if folder.exists() and not folder.is_dir():
            raise UsageError(f"{flag} {folder} is a file, not a folder")
        made = [p for p in (*reversed(folder.parents), folder) if not p.exists()]
        folder.mkdir(parents=True, exist_ok=True)
        _MADE_FOLDERS.extend(made)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".write-test-")
        try:
            os.write(fd, b"\0" * 65536)
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as error:
        raise UsageError(f"{flag} {folder} is not writable ({error.strerror or error})") from None
    return folder


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        report(f"{self.prog}: {message} (see --help)")


_METAVARS = {Path: "PATH", int: "N", float: "X", str: "NAME"}
_MENTIONS_DEFAULT = re.compile(r"\bdefault\b", re.IGNORECASE)


def plain(text: str) -> str:
    """A docstring as help text: without reST's double backticks."""
    return text.replace("``", "")


def program(default: str = "") -> str:
    """The command as typed, for usage lines: ``python -m train.sweep`` when run with ``-m``, else the
    name in ``sys.argv[0]`` (the ``fllwr`` command sets it to ``fllwr sweep``), else (``python -c``)
    ``default``."""
    argv0 = sys.argv[0] if sys.argv else ""
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    if argv0.endswith(".py") and spec is not None and spec.name:
        return "python -m " + spec.name.removesuffix(".__main__")
    name = os.path.basename(argv0)
    return default if name in ("", "-c") else name


def build_parser(
    cls: type, description: str | None = None, prog: str | None = None
) -> argparse.ArgumentParser:
    parser = _Parser(
        prog=prog or program(),
        description=plain(description) if description else description,
        formatter_class=lambda prog: argparse.RawDescriptionHelpFormatter(prog, max_help_position=36),
    )
    hints = typing.get_type_hints(cls, include_extras=False)
    for f in dataclasses.fields(cls):
        if "help" not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name} has no help text")
        flag = "--" + f.name.replace("_", "-")
        hint, _ = _unwrap(hints[f.name])
        default = f.default
        shown = (
            "none"
            if default is None or default == ()
            else " ".join(map(str, default))
            if isinstance(default, tuple)
            else default
        )
        help_text = f.metadata["help"]
        if not _MENTIONS_DEFAULT.search(help_text):
            help_text += f" (default: {shown})"
        if hint is bool:
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=default, help=help_text)
        elif typing.get_origin(hint) is tuple:
            inner, *rest = typing.get_args(hint)
            nargs: int | str = "+" if rest == [Ellipsis] else 1 + len(rest)
            metavar = f.metadata.get("metavar") or _METAVARS.get(inner, "V")
            parser.add_argument(
                flag,
                nargs=nargs,
                default=default,
                help=help_text,
                metavar=metavar,
                **_scalar(inner, f.metadata),
            )
        else:
            parser.add_argument(flag, default=default, help=help_text, **_scalar(hint, f.metadata))
    return parser


def parse(cls: type[T], argv: Sequence[str] | None = None, description: str | None = None) -> T:
    """Parse ``argv`` (default ``sys.argv[1:]``) into ``cls``; several values arrive as tuples."""
    namespace = build_parser(cls, description).parse_args(argv)
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in vars(namespace).items()}
    args = cls(**values)
    check_paths(args)
    return args
