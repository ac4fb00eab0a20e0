"""The journal file's integrity: checksummed records, a check that refuses damage, a repaired copy, a lock.

Optuna numbers studies and trials by counting the CREATE records it replays, so a record dropped from
the middle of a journal gives every later trial another trial's records. Hence:

* every record this package writes carries a checksum of its own bytes (``"crc32"``, its last key;
  Optuna ignores it), so a changed byte is found;
* :func:`scan` sorts a journal's lines into records, a torn tail (a record cut short by a kill or a full
  disk, the only damage mended in place: nothing follows it) and damage (a line that is no record, a
  record whose checksum or fields are wrong, a copied CREATE_TRIAL line);
* :func:`check` raises :class:`JournalDamagedError` for damage, naming the line and its byte offset,
  and changes nothing;
* :func:`repair_copy` writes a repaired copy beside the journal (``fllwr repair-journal``), keeping each
  trial's numbering: a damaged CREATE record is replaced by a placeholder in the same place, so that
  every intact record still belongs to the trial it was written for; a trial that lost a record and
  is left unfinished is failed; the report says what could not be kept;
* :class:`JournalLock` is Optuna's symlink lock with an absolute target, a stale lock broken after a
  grace period (a dangling link included) and a bounded wait: :class:`JournalLockError` names the lock
  file and how to remove it.
"""

from __future__ import annotations

import dataclasses
import datetime
import errno
import itertools
import json
import os
import re
import time
import uuid
import zlib
from collections import Counter
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from optuna.storages.journal import JournalFileSymlinkLock

from fllwr_gym.errors import UserError

__all__ = [
    "CRC_KEY",
    "JournalDamagedError",
    "JournalLock",
    "JournalLockError",
    "Line",
    "check",
    "encode",
    "repair_copy",
    "scan",
]

CRC_KEY = "crc32"
"""The key of each record's checksum: CRC-32 of the record's JSON without it (the bytes before
``,"crc32":N}`` followed by ``}``)."""
_CRC_TAIL = re.compile(rb',"crc32":(\d{1,10})\}$')
_RECORD_START = b'{"op_code"'
_PRINTABLE = re.compile(rb"[\x20-\x7e]*")
LOCK_WAIT = 120.0
"""Seconds a journal operation waits for the lock before :class:`JournalLockError`."""
EMPTY_AGE = 60.0
"""An existing zero-length journal older than this [s] is refused (a younger one is a journal another
process is creating)."""

_STR, _INT, _DICT, _LIST, _NUM = (str,), (int,), (dict,), (list,), (int, float)
_ANY = (object,)
_OPS: dict[int, tuple[str, dict[str, tuple[type, ...]], dict[str, tuple[type, ...]]]] = {
    0: ("CREATE_STUDY", {"study_name": _STR, "directions": _LIST}, {}),
    1: ("DELETE_STUDY", {"study_id": _INT}, {}),
    2: ("SET_STUDY_USER_ATTR", {"study_id": _INT, "user_attr": _DICT}, {}),
    3: ("SET_STUDY_SYSTEM_ATTR", {"study_id": _INT, "system_attr": _DICT}, {}),
    4: (
        "CREATE_TRIAL",
        {"study_id": _INT, "datetime_start": (str, type(None))},
        {
            "state": _INT,
            "value": (int, float, type(None)),
            "values": (list, type(None)),
            "datetime_complete": (str, type(None)),
            "distributions": _DICT,
            "params": _DICT,
            "user_attrs": _DICT,
            "system_attrs": _DICT,
            "intermediate_values": _DICT,
        },
    ),
    5: (
        "SET_TRIAL_PARAM",
        {"trial_id": _INT, "param_name": _STR, "param_value_internal": _NUM, "distribution": _STR},
        {},
    ),
    6: (
        "SET_TRIAL_STATE_VALUES",
        {"trial_id": _INT, "state": _INT, "values": (list, type(None))},
        {"datetime_start": _STR, "datetime_complete": _STR},
    ),
    7: ("SET_TRIAL_INTERMEDIATE_VALUE", {"trial_id": _INT, "step": _INT, "intermediate_value": _NUM}, {}),
    8: ("SET_TRIAL_USER_ATTR", {"trial_id": _INT, "user_attr": _DICT}, {}),
    9: ("SET_TRIAL_SYSTEM_ATTR", {"trial_id": _INT, "system_attr": _DICT}, {}),
}
"""Optuna's journal operations: (name, required fields, optional fields), ``worker_id`` aside."""
CREATE_STUDY, CREATE_TRIAL, SET_TRIAL_STATE_VALUES, SET_TRIAL_SYSTEM_ATTR = 0, 4, 6, 9
REPAIR_ATTR = "journal_repair"
"""System attribute of a trial whose CREATE record :func:`repair_copy` rebuilt (what was lost)."""


class JournalDamagedError(UserError):
    """A journal with damage that cannot be mended in place without changing what other records mean;
    the file is left as it was. ``offset``: the byte offset of the first damaged line."""

    def __init__(self, message: str, offset: int = 0) -> None:
        super().__init__(message)
        self.offset = offset


class JournalLockError(UserError):
    """The journal's lock stayed taken past :data:`LOCK_WAIT` seconds."""


def encode(log: dict[str, Any]) -> bytes:
    """One record as a journal line (with its newline), its checksum appended."""
    body = json.dumps(log, separators=(",", ":")).encode("utf-8")
    return body[:-1] + b',"%s":%d}\n' % (CRC_KEY.encode(), zlib.crc32(body))


@dataclasses.dataclass
class Line:
    """One line of a journal: ``kind`` is ``record``, ``torn`` (a record cut short, mended by cutting
    it off), ``damaged`` or ``duplicate``; ``record`` the parsed record (checksum removed) of a
    ``record`` or ``duplicate``; ``reason`` why it is not a record."""

    offset: int
    number: int
    raw: bytes
    kind: str
    record: dict[str, Any] | None = None
    reason: str = ""
    fixed: bytes | None = None
    """A damaged line's bytes with one byte set back by its checksum, where exactly one such byte
    makes it an intact record."""
    split: bool = False
    """The first part of a record that a newline cut in two (the next line ends with its checksum)."""
    joined: bytes | None = None
    """Of a ``split`` line: the record it and the next line make, the newline taken out (an added
    one) or set back by the checksum (a byte changed to it), where that is an intact record."""


def _problem(raw: bytes) -> tuple[dict[str, Any] | None, str]:
    """(record, "") for an intact record line (without its newline), else (None, what is wrong)."""
    if not raw:
        return None, "an empty line"
    try:
        record = json.loads(raw, object_pairs_hook=_no_repeated_key)
    except RecursionError:
        return None, "not JSON (nested too deeply)"
    except _RepeatedKeyError as error:
        return None, f"JSON with the key {error.args[0]!r} twice in one object"
    except ValueError:  # JSONDecodeError, UnicodeDecodeError
        return None, "not JSON"
    if not isinstance(record, dict) or "op_code" not in record:
        return None, "JSON but not a journal record (no op_code)"
    op = record["op_code"]
    if type(op) is not int or op not in _OPS:
        return None, f"unknown op_code {op!r}"
    name, required, optional = _OPS[op]
    if CRC_KEY in record:
        match = _CRC_TAIL.search(raw)
        crc = record.pop(CRC_KEY)
        if match is None or int(match[1]) != crc or zlib.crc32(raw[: match.start()] + b"}") != crc:
            return None, f"{name} record whose checksum does not match its bytes"
    if not isinstance(record.get("worker_id"), str):
        return None, f"{name} record without a worker_id"
    for key in required:
        if key not in record:
            return None, f"{name} record without its {key}"
    for key, value in record.items():
        types = required.get(key) or optional.get(key)
        if key in ("op_code", "worker_id"):
            continue
        if types is None:
            return None, f"{name} record with an unknown field {key!r}"
        if not isinstance(value, types) or (types is _INT and isinstance(value, bool)):
            return None, f"{name} record whose {key} is a {type(value).__name__}"
    if op == SET_TRIAL_STATE_VALUES:  # the time Optuna reads for the new state
        needed = "datetime_start" if record["state"] == 0 else "datetime_complete"
        if record["state"] in (0, 1, 2, 3) and not isinstance(record.get(needed), str):
            return None, f"{name} record without its {needed}"
    for key in ("datetime_start", "datetime_complete"):
        if isinstance(record.get(key), str):
            try:
                datetime.datetime.fromisoformat(record[key])
            except ValueError:
                return None, f"{name} record whose {key} is no time"
    attr = record.get("user_attr", record.get("system_attr"))
    if op in (2, 3, 8, 9) and len(attr) != 1:
        return None, f"{name} record with {len(attr)} attributes (1 expected)"
    return record, ""


class _RepeatedKeyError(ValueError):
    pass


def _no_repeated_key(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object as a dict; neither writer writes a key twice (damage can: the last one wins)."""
    out = dict(pairs)
    if len(out) != len(pairs):
        raise _RepeatedKeyError(next(k for k, _ in pairs if sum(1 for j, _ in pairs if j == k) > 1))
    return out


def _complete_prefix(raw: bytes) -> bool:
    """Does ``raw`` start with a whole JSON value (then it is not a record cut short)?"""
    try:
        json.JSONDecoder().raw_decode(raw.decode("utf-8", "replace"))
    except (ValueError, RecursionError):
        return False
    return True


def _torn_prefix(raw: bytes, last: bool = False) -> bool:
    """Could ``raw`` be the start of a record cut short (a kill or a full disk mid-append)? Inside the
    file (``last`` False) only one without a checksum (a line of this package's that reached its
    checksum was written whole and then damaged), of printable ASCII bytes only (both writers write
    JSON with every other character escaped: any other byte is damage)."""
    if last:
        return _RECORD_START.startswith(raw[: len(_RECORD_START)]) and not _complete_prefix(raw)
    return (
        raw.startswith(_RECORD_START)
        and CRC_KEY.encode() not in raw
        and _PRINTABLE.fullmatch(raw) is not None
        and not _complete_prefix(raw)
    )


def scan(data: bytes) -> list[Line]:
    """The lines of a journal's bytes, sorted (see :class:`Line`). A line that is a torn record with a
    complete record appended onto it (what Optuna's own writer does after a tear) counts as a torn line
    and a record, both at their offsets."""
    lines: list[Line] = []
    creates: set[bytes] = set()
    offset = 0
    pieces = data.split(b"\n")
    for number, raw in enumerate(pieces, start=1):
        last = number == len(pieces)
        if last and not raw:
            break
        record, reason = _problem(raw)
        if record is not None:
            kind = "record"
            if record["op_code"] == CREATE_TRIAL:
                if raw in creates:
                    kind, reason = "duplicate", "a copy of an earlier CREATE_TRIAL line"
                creates.add(raw)
            lines.append(Line(offset, number, raw, kind, record, reason))
        elif last and _torn_prefix(raw, last=True):
            lines.append(Line(offset, number, raw, "torn", reason="a record cut short at the end"))
        else:
            start = raw.find(_RECORD_START, 1)
            while start != -1 and _problem(raw[start:])[0] is None:
                start = raw.find(_RECORD_START, start + 1)
            # a record appended onto a torn one is Optuna's own (this package's writer cuts a torn end
            # off before it appends): one with a checksum after bytes that are no record is damage
            if start != -1 and _torn_prefix(raw[:start]) and _CRC_TAIL.search(raw[start:]) is None:
                tail, _ = _problem(raw[start:])
                lines.append(Line(offset, number, raw[:start], "torn", reason="a record cut short"))
                lines.append(Line(offset + start, number, raw[start:], "record", tail))
            else:
                lines.append(Line(offset, number, raw, "damaged", reason=reason, fixed=_corrected(raw)))
        offset += len(raw) + 1
    _find_splits(lines)
    return lines


def _find_splits(lines: list[Line]) -> None:
    """Mark each line that is the first part of a record a newline cut in two: one without a checksum
    followed by a damaged line that ends with one and starts no record. Damage, also where the first
    part reads as a record of Optuna's own writer (which writes no checksum: the newline came after a
    closing brace); ``joined`` where the two parts make an intact record again."""
    for first, second in itertools.pairwise(lines):
        if (
            first.kind in ("record", "damaged")
            and second.kind == "damaged"
            and second.number == first.number + 1
            and _CRC_TAIL.search(first.raw) is None
            and _CRC_TAIL.search(second.raw) is not None
            and not second.raw.startswith(_RECORD_START)
        ):
            if first.kind == "record":
                first.kind, first.record = "damaged", None
                first.reason = (
                    "a record's first part, cut off by a newline (its checksum is on the next line)"
                )
            first.split = True
            for joined in (first.raw + second.raw, _corrected(first.raw + b"\n" + second.raw)):
                if joined is not None and _CRC_TAIL.search(joined) and _problem(joined)[0] is not None:
                    first.joined = joined
                    break


def _crc_table() -> list[int]:
    table = []
    for n in range(256):
        c = n
        for _ in range(8):
            c = (c >> 1) ^ 0xEDB88320 if c & 1 else c >> 1
        table.append(c)
    return table


_CRC_TABLE = _crc_table()
"""zlib's CRC-32 table: the register after one byte ``b`` from 0, and what a change ``b`` to one byte
changes the register by (it is linear)."""
_CRC_INDEX = {entry: b for b, entry in enumerate(_CRC_TABLE)}
_CRC_TOP = {entry >> 24: b for b, entry in enumerate(_CRC_TABLE)}
"""The byte whose table entry has this top byte (each top byte is one entry's): inverts a step."""


def _corrected(raw: bytes) -> bytes | None:
    """``raw`` with one byte changed back so that its checksum matches and it is an intact record;
    None where no such byte, or more than one, exists (or it has no readable checksum)."""
    match = _CRC_TAIL.search(raw)
    if match is None or len(raw) > 1 << 16:
        return None
    body = raw[: match.start()] + b"}"
    crc = int(match[1])
    found: list[bytes] = []
    true = b"%d" % zlib.crc32(body)
    written = match[1]
    if len(true) == len(written) and sum(a != b for a, b in zip(true, written, strict=True)) == 1:
        if _problem(body)[0] is not None:  # one of the checksum's digits changed
            found.append(body[:-1] + b',"%s":%s}' % (CRC_KEY.encode(), true))
    # CRC-32 is linear: changing byte i by d changes the checksum of the body by d's table entry carried
    # through the bytes after it. Carried back from the last byte, the change the written checksum needs
    # names, at each byte, the one value (if any) that gives it: one pass, not 256 checksums a byte.
    change = zlib.crc32(body) ^ crc if crc <= 0xFFFFFFFF else 0
    for i in range(len(body) - 1, -1, -1):
        if i < len(body) - 1 and change:
            d = _CRC_INDEX.get(change)
            if d is not None:
                candidate = raw[:i] + bytes((body[i] ^ d,)) + raw[i + 1 :]
                if _problem(candidate)[0] is not None:
                    found.append(candidate)
        k = _CRC_TOP[change >> 24]  # the change one byte earlier (the step over a zero byte undone)
        change = (((change ^ _CRC_TABLE[k]) << 8) & 0xFFFFFFFF) | k
    return found[-1] if len(found) == 1 else None


def check(path: Path, lines: list[Line]) -> None:
    """Raise :class:`JournalDamagedError` for the first damaged or duplicate line of ``lines`` (from
    :func:`scan` of ``path``)."""
    bad = [line for line in lines if line.kind in ("damaged", "duplicate")]
    if bad:
        first = bad[0]
        more = f" (and {len(bad) - 1} more line(s))" if len(bad) > 1 else ""
        raise JournalDamagedError(
            f"journal {path}: line {first.number} at byte {first.offset} is damaged: {first.reason}{more}; "
            f"nothing was changed. `fllwr repair-journal --journal {path}` writes a repaired copy and a "
            "report of what it could not keep",
            first.offset,
        )


def check_empty(path: Path) -> None:
    """Refuse an existing zero-length journal older than :data:`EMPTY_AGE` seconds: it held studies
    once, or it is not a journal (a new one is created by the first command that uses it)."""
    try:
        stat = path.stat()
    except FileNotFoundError:
        return
    if stat.st_size == 0 and time.time() - stat.st_mtime > EMPTY_AGE:
        raise JournalDamagedError(
            f"journal {path} is empty (0 bytes): it holds no study; restore it from a backup, or remove "
            "it to start a new journal",
            0,
        )


# -- the repaired copy ------------------------------------------------------------------------------

_SALVAGE = {
    "op_code": re.compile(rb'op_code"?:(\d+)'),
    "study_id": re.compile(rb'"study_id":(\d+)'),
    "trial_id": re.compile(rb'"trial_id":(\d+)'),
    "worker_id": re.compile(rb'"worker_id":"([\w.-]+)"'),
    "datetime_start": re.compile(rb'"datetime_start":"([0-9T:.+-]+)"'),
    "study_name": re.compile(rb'"study_name":"((?:[^"\\]|\\.)*)"'),
    "directions": re.compile(rb'"directions":\[([0-9, ]*)\]'),
}


def _salvage(raw: bytes, key: str) -> str | None:
    match = _SALVAGE[key].search(raw)
    return None if match is None else match[1].decode("utf-8", "replace")


def _trial_ref(record: dict[str, Any] | None) -> int | None:
    return record.get("trial_id") if record is not None and record["op_code"] not in (0, 4) else None


@dataclasses.dataclass
class RepairReport:
    """What :func:`repair_copy` did: ``dropped`` (offset, line, why) of lines not kept, ``placeholders``
    (offset, what) of CREATE records rebuilt, ``failed`` trial ids left unfinished and failed,
    ``damaged_trials`` trial ids that lost a record, ``kept`` records kept (``corrected``: (offset,
    line) of those with one changed byte set back by their checksum; ``rejoined``: of those a newline
    cut in two, made whole)."""

    source: Path
    out: Path
    kept: int = 0
    corrected: list[tuple[int, int]] = dataclasses.field(default_factory=list)
    rejoined: list[tuple[int, int]] = dataclasses.field(default_factory=list)
    dropped: list[tuple[int, int, str]] = dataclasses.field(default_factory=list)
    placeholders: list[tuple[int, str]] = dataclasses.field(default_factory=list)
    failed: list[str] = dataclasses.field(default_factory=list)
    damaged_trials: list[str] = dataclasses.field(default_factory=list)
    studies: dict[str, dict[str, int]] = dataclasses.field(default_factory=dict)

    def text(self) -> str:
        rows = [
            f"journal {self.source} repaired into {self.out}",
            f"{self.kept} record(s) kept as written; {len(self.dropped)} line(s) not kept; "
            f"{len(self.placeholders)} CREATE record(s) rebuilt in place",
        ]
        rows += [
            f"  byte {offset} (line {number}): one changed byte set back by its checksum"
            for offset, number in self.corrected
        ]
        rows += [
            f"  byte {offset} (lines {number}-{number + 1}): one record cut in two by a newline, joined "
            "again (its checksum matches)"
            for offset, number in self.rejoined
        ]
        rows += [f"  byte {offset} (line {number}): not kept: {why}" for offset, number, why in self.dropped]
        rows += [f"  byte {offset}: rebuilt: {what}" for offset, what in self.placeholders]
        rows += [f"  {what}: lost a record" for what in self.damaged_trials]
        rows += [f"  {what}: left unfinished by the damage, failed" for what in self.failed]
        rows += ["studies in the copy (trials by state):"]
        rows += [
            f"  {name}: " + ", ".join(f"{count} {state}" for state, count in sorted(counts.items()))
            for name, counts in self.studies.items()
        ]
        return "\n".join(rows) + "\n"


def _references(lines: list[Line], start: int) -> tuple[list[tuple[int, int, str]], int | None]:
    """(trial_id, line index, worker) of the trial records from ``start`` on, and the index of the
    first intact CREATE_TRIAL from ``start`` on (None: none)."""
    refs, next_create = [], None
    for i in range(start, len(lines)):
        record = lines[i].record if lines[i].kind == "record" else None
        if record is None:
            continue
        if record["op_code"] == CREATE_TRIAL and next_create is None:
            next_create = i
        trial = _trial_ref(record)
        if trial is not None:
            refs.append((trial, i, record["worker_id"]))
    return refs, next_create


def _violations(records: Iterable[dict[str, Any]]) -> int:
    """How many of ``records`` a sound journal could not hold: one naming a study or trial not created
    yet, changing a finished trial, starting one that was not waiting, or one of a running trial that
    another worker wrote (a worker writes the records of the trial it runs; another one only fails a
    stale trial, with a system attribute saying why).
    A rebuilt CREATE_TRIAL (``"unknown": True``) may start in any state, run by any worker."""
    names: set[str] = set()
    trials: list[int | None] = []  # state by trial id; None: not known
    owner: list[str | None] = []  # the worker running it, by trial id; None: not known
    bad = 0
    for record in records:
        op = record["op_code"]
        if op == CREATE_STUDY:
            names.add(record["study_name"])
        elif "study_id" in record and record["study_id"] >= len(names):
            bad += 1
        elif op == CREATE_TRIAL:
            unknown = record.get("unknown")
            trials.append(None if unknown else record.get("state", 0))
            owner.append(None if unknown or trials[-1] != 0 else record.get("worker_id"))
        elif isinstance(record.get("trial_id"), int):
            trial, worker = record["trial_id"], record.get("worker_id")
            state = trials[trial] if trial < len(trials) else -1
            if state == -1 or state in (1, 2, 3):  # none, or COMPLETE, PRUNED, FAIL
                bad += 1
                continue
            running = op == SET_TRIAL_STATE_VALUES and record["state"] == 0
            if running and state not in (None, 4):  # RUNNING only from WAITING
                bad += 1
                continue
            if running or (owner[trial] is None and state is None):
                owner[trial] = worker
            elif owner[trial] != worker and not (
                op == SET_TRIAL_SYSTEM_ATTR or (op == SET_TRIAL_STATE_VALUES and record["state"] == 3)
            ):
                bad += 1  # another worker only fails a stale trial (and says why in a system attr)
            if op == SET_TRIAL_STATE_VALUES:
                trials[trial] = record["state"]
    return bad


def _records_of(damaged: list[Line]) -> list[Line]:
    """The damaged lines of a run joined into the records they held, where one record was cut in two:
    the pieces of one line (:func:`_pieces`), and consecutive lines where a changed or added newline
    split a record (the first without the checksum that ends a record, the next without the op code or
    the worker id that start one). Each keeps the offset and line number of its first part."""
    by_line: dict[int, Line] = {}
    for piece in damaged:
        if piece.number in by_line:
            by_line[piece.number].raw += piece.raw
        else:
            by_line[piece.number] = Line(
                piece.offset, piece.number, piece.raw, "damaged", reason=piece.reason
            )
    records: list[Line] = []
    previous: Line | None = None  # the line before, as it was read
    for number, line in by_line.items():
        split = (
            previous is not None
            and number == previous.number + 1
            and b'"crc32"' not in previous.raw
            and not (b'"op_code"' in line.raw and b'"worker_id"' in line.raw)
        )
        previous = dataclasses.replace(line)
        if split:
            records[-1].raw += line.raw
        else:
            records.append(line)
    return records


def _rebuilt_counts(lines: list[Line]) -> dict[int, tuple[int, int]]:
    """How many CREATE_STUDY and CREATE_TRIAL records to rebuild in each run of lines that are not
    records and hold damage (keyed by the index of its first line): the numbers with which the whole
    journal breaks the fewest rules (:func:`_violations`), then that are nearest the op codes read
    in the damaged bytes, then with the fewest trials. Chosen for all runs together (from the counts
    read in the damaged bytes, the best change of one run's counts or move of a record from one run to
    another, until none is better): a run decided alone would count the records that a later damaged
    CREATE record created as missing, and take a trial that is not its own."""
    parts: list[list[dict[str, Any]] | int] = []  # intact records, or the index of a run
    options: dict[int, dict[tuple[int, int], int]] = {}  # run → (studies, trials) → misses
    i = 0
    while i < len(lines):
        if lines[i].kind == "record":
            if not parts or isinstance(parts[-1], int):
                parts.append([])
            parts[-1].append(lines[i].record)
            i += 1
            continue
        run = i
        while i < len(lines) and lines[i].kind != "record":
            i += 1
        damaged = [line for line in lines[run:i] if line.kind == "damaged"]
        if not damaged:
            continue
        held = studies = trials = 0
        for record in _records_of(damaged):
            raw = record.raw
            ops = Counter(m[1] for m in _SALVAGE["op_code"].finditer(raw))
            # changed newlines join records into one damaged line: count what is left of each record
            n = max(1, *(raw.count(key) for key in (b'"op_code"', b'"worker_id"', b'"crc32"')))
            # a CREATE record is read by its op code and worker, or by its first fields; a CREATE_TRIAL
            # whose op code is lost still shows its study_id where a record has no op code to read
            lost = min(
                n - ops.total(), raw.count(b'"study_id"') - sum(ops[op] for op in (b"1", b"2", b"3", b"4"))
            )
            held += n
            # no more CREATE records than the line holds records (damage can write a field name)
            studies += min(n, max(len(_CREATE_AT[0].findall(raw)), raw.count(b'"study_name":"')))
            trials += min(n, max(len(_CREATE_AT[4].findall(raw)), len(_TRIAL_FIELDS.findall(raw)), lost))
        most = held + 1
        options[run] = {
            (n_studies, n_trials): abs(studies - n_studies) + abs(trials - n_trials)
            for n_studies in range(most + 1)
            for n_trials in range(most - n_studies + 1)
        }
        parts.append(run)

    def made(run: int, counts: tuple[int, int]) -> list[dict[str, Any]]:
        studies = [{"op_code": 0, "study_name": f"\0{run}-{k}"} for k in range(counts[0])]
        return studies + [{"op_code": 4, "study_id": 0, "unknown": True}] * counts[1]

    def cost(choice: dict[int, tuple[int, int]]) -> tuple[int, int, int]:
        records = [r for part in parts for r in (made(part, choice[part]) if isinstance(part, int) else part)]
        misses = sum(options[run][counts] for run, counts in choice.items())
        return _violations(records), misses, sum(trials for _, trials in choice.values())

    def moves(choice: dict[int, tuple[int, int]]) -> Iterable[dict[int, tuple[int, int]]]:
        for run, counts in options.items():  # another count in one run
            for option in counts:
                if option != choice[run]:
                    yield {**choice, run: option}
        for a, b in itertools.permutations(options, 2):  # a record moved from one run to another
            for kind in (0, 1):
                one = tuple(n - (k == kind) for k, n in enumerate(choice[a]))
                other = tuple(n + (k == kind) for k, n in enumerate(choice[b]))
                if one in options[a] and other in options[b]:
                    yield {**choice, a: one, b: other}  # type: ignore[dict-item]

    choice = {run: min(counts, key=counts.__getitem__) for run, counts in options.items()}
    best = cost(choice)
    for _ in range(2 * len(options) + 4):  # the best move each time, until none is better
        step = min(((cost(trial), trial) for trial in moves(choice)), default=None, key=lambda m: m[0])
        if step is None or step[0] >= best:
            break
        best, choice = step
    return choice


def repair_copy(path: str | Path, out: str | Path) -> RepairReport:
    """Write a repaired copy of the journal ``path`` to ``out`` (which must not exist); the journal is
    only read. Every intact record is kept, in order, and keeps the trial and study it was written for;
    see the module's description."""
    from optuna.storages.journal._storage import JournalStorageReplayResult
    from optuna.trial import TrialState

    path, out = Path(path), Path(out)
    lines = scan(path.read_bytes())
    report = RepairReport(path, out)
    output: list[bytes] = []
    studies: list[str] = []  # names, by study id
    trial_study: list[int] = []  # study id, by trial id
    touched: dict[int, str] = {}  # trial id → why
    unnamed: list[tuple[int, str | None, int]] = []  # (records before it, worker, offset) of a lost
    # record whose trial cannot be read
    last_start: str | None = None

    so_far: list[dict[str, Any]] = []  # the records of ``output``

    def keep(record: dict[str, Any]) -> None:
        output.append(encode(record))
        so_far.append(record)

    pieces: list[Line] = []
    rest = iter(lines)
    for line in rest:
        if line.joined is not None:  # a record a newline cut in two: one record again
            record = _problem(line.joined)[0]
            pieces.append(Line(line.offset, line.number, line.joined, "record", record))
            report.rejoined.append((line.offset, line.number))
            next(rest)  # its second part
            continue
        if line.kind == "damaged" and line.fixed is not None:
            line.kind, line.raw, line.record = "record", line.fixed, _problem(line.fixed)[0]
            report.corrected.append((line.offset, line.number))
        # the first part of a split record is not cut further: its start may read as a record
        pieces += _pieces(line) if line.kind == "damaged" and not line.split else [line]
    lines = _unique_creates(pieces)
    creates_seen = {line.raw for line in lines if _is_create_trial(line)}
    chosen = _rebuilt_counts(lines)
    i = 0
    while i < len(lines):
        line, record = lines[i], lines[i].record
        if line.kind == "record" and record is not None:
            report.kept += 1
            output.append(line.raw + b"\n")
            so_far.append(record)
            op = record["op_code"]
            if op == CREATE_STUDY and record["study_name"] not in studies:
                studies.append(record["study_name"])
            elif op == CREATE_TRIAL and record["study_id"] < len(studies):
                trial_study.append(record["study_id"])
            if isinstance(record.get("datetime_start"), str):
                last_start = record["datetime_start"]
            i += 1
            continue
        run = i  # the damaged lines up to the next record: which CREATE records did they hold?
        while i < len(lines) and lines[i].kind != "record":
            i += 1
        damaged = [line for line in lines[run:i] if line.kind == "damaged"]
        for line in lines[run:i]:
            report.dropped.append((line.offset, line.number, f"{line.reason}: {line.raw[:60]!r}"))
        if not damaged:
            continue
        raw = b"".join(line.raw for line in damaged)
        # a name followed by the directions, as Optuna writes it, before one read anywhere
        named = _STUDY_NAME.findall(raw) or [m[1] for m in _SALVAGE["study_name"].finditer(raw)]
        names = [name.decode("utf-8", "replace") for name in named]
        names = [n for n in names if n not in studies]
        n_studies, n_trials = chosen[run]
        names += [f"repaired-study-{damaged[0].offset}-{k}" for k in range(n_studies)]
        offset = damaged[0].offset
        for name in names[:n_studies]:
            directions = [int(d) for d in (_salvage(raw, "directions") or "1").split(",") if d.strip()]
            keep({"op_code": 0, "worker_id": "journal-repair", "study_name": name, "directions": directions})
            studies.append(name)
            report.placeholders.append((offset, f"CREATE_STUDY of study {name!r}"))
        # the records the run held (a record split over two lines read whole): those read as CREATE_TRIAL
        # records, then those that may be one, then the others
        held = _records_of(damaged)
        creates = sorted(held, key=lambda d: _create_likeness(d.raw))
        creates += held[-1:] * (n_trials - len(creates))  # more than one in a piece
        used: Counter[int] = Counter()
        # in the order they were written (each trial id is the count of CREATE_TRIAL records before it)
        chosen_creates = sorted(creates[:n_trials], key=lambda d: d.offset)
        for piece in chosen_creates if studies else []:  # no study yet: no trial can be in one
            trial_id = len(trial_study)
            # the n-th record rebuilt from one piece: read from its op code where the piece holds the
            # n-th op code 4 (after the records it is joined to), else after the study_id of the one before
            found = [m.start() for m in _SALVAGE["op_code"].finditer(piece.raw) if m[1] == b"4"]
            cuts = [m.end() for m in _SALVAGE["study_id"].finditer(piece.raw)]
            n, used[piece.offset] = used[piece.offset], used[piece.offset] + 1
            if n < len(found):
                text = piece.raw[found[n] :]
            else:
                text = piece.raw[cuts[n - 1] :] if 0 < n <= len(cuts) else piece.raw
            study = _placeholder_study(lines, i - 1, trial_id, trial_study, text, len(studies))
            refs, _ = _references(lines, i)
            workers = Counter(w for t, _, w in refs if t == trial_id)
            worker = workers.most_common(1)[0][0] if workers else "journal-repair"
            start = _salvage(text, "datetime_start")
            try:
                datetime.datetime.fromisoformat(start or "")
            except ValueError:
                start = last_start
            why = f"its CREATE_TRIAL record (byte {piece.offset}) was damaged and rebuilt"
            # the note makes the placeholder a line of its own: one equal to another CREATE_TRIAL line
            # (the same worker, study and start time) would be refused as a copy of it
            note, copy = why, 1
            while True:
                placeholder = {
                    "op_code": CREATE_TRIAL,
                    "worker_id": worker,
                    "study_id": study,
                    "datetime_start": start,
                    "system_attrs": {REPAIR_ATTR: note},
                }
                if encode(placeholder)[:-1] not in creates_seen:
                    break
                copy += 1
                note = f"{why} ({copy})"
            keep(placeholder)
            creates_seen.add(output[-1][:-1])
            so_far[-1]["unknown"] = True
            trial_study.append(study)
            touched[trial_id] = why
            report.placeholders.append(
                (piece.offset, f"CREATE_TRIAL of trial id {trial_id} (study {studies[study]!r})")
            )
        for piece in held:
            # every trial id read in it (damage can write one more): each of them may have lost it
            ids = list(_SALVAGE["trial_id"].finditer(piece.raw))
            named = [int(m[1]) for m in ids]
            for trial in named:
                if trial < len(trial_study):
                    touched.setdefault(trial, f"a record of it (byte {piece.offset}) was damaged and dropped")
            # an id cut short or run into other bytes may be another trial's, and so may one of a trial
            # that its worker does not run: then the trial is taken as unknown too
            unsure = any(piece.raw[m.end() : m.end() + 1] not in (b",", b"}") for m in ids)
            worker = _salvage(piece.raw, "worker_id")
            running_now = _running(so_far)
            unsure |= worker is not None and any(running_now.get(t) != worker for t in named)
            op = _salvage(piece.raw, "op_code")
            if (not named or unsure) and op not in ("0", "2", "3", "4"):  # a trial's record
                unnamed.append((len(so_far), worker, piece.offset))

    replay = JournalStorageReplayResult("journal-repair-")
    replay.apply_logs(json.loads(row) for row in output)
    for before, worker, offset in unnamed:
        running = _running(so_far[:before])
        if worker in running.values():
            running = {t: w for t, w in running.items() if w == worker}
        for trial_id in running:  # one of them lost it: each is named, those left unfinished failed
            last = " last" if replay._trials[trial_id].state == TrialState.RUNNING else ""
            touched.setdefault(trial_id, f"a record lost at byte {offset} may have been its{last}")
    if report.dropped:
        for trial_id in _moved_on(so_far):
            if replay._trials[trial_id].state == TrialState.RUNNING:
                touched.setdefault(trial_id, "its worker went on to other trials: its last record was lost")
    for trial_id, why in sorted(touched.items()):
        trial = replay._trials.get(trial_id)
        if trial is None:
            continue
        study_name = replay._studies[replay._trial_id_to_study_id[trial_id]].study_name
        name = f"trial {trial.number} of study {study_name!r}"
        report.damaged_trials.append(f"{name} ({why})")
        if trial.state in (TrialState.RUNNING, TrialState.WAITING):
            now = datetime.datetime.now(datetime.UTC).isoformat(timespec="microseconds")
            keep(
                {
                    "op_code": SET_TRIAL_STATE_VALUES,
                    "worker_id": "journal-repair",
                    "trial_id": trial_id,
                    "state": TrialState.FAIL.value,
                    "values": None,
                    "datetime_complete": now,
                }
            )
            report.failed.append(name)
    replay = JournalStorageReplayResult("journal-repair-")
    replay.apply_logs(json.loads(row) for row in output)
    for study_id, study in replay._studies.items():
        states = Counter(replay._trials[t].state.name for t in replay._study_id_to_trial_ids[study_id])
        report.studies[study.study_name] = dict(states)
    data = b"".join(output)
    refused = [line for line in scan(data) if line.kind != "record"]
    if refused:  # never write a copy that the open refuses in its turn
        first = refused[0]
        raise JournalDamagedError(
            f"journal {path}: no repaired copy written: its line {first.number} would be refused "
            f"({first.reason}); the journal is unchanged",
            first.offset,
        )
    _write_new(out, data)
    return report


_OP = re.compile(rb'"op_code"')
_CREATE_AT = {op: re.compile(rb'op_code"?:%d,"worker_id"' % op) for op in (CREATE_STUDY, CREATE_TRIAL)}
_STUDY_NAME = re.compile(rb'"study_name":"((?:[^"\\]|\\.)*)","directions"')
_TRIAL_FIELDS = re.compile(rb'"study_id":\d+,"datetime_start"')
_RECORD_END = re.compile(rb',"crc32":\d{1,10}\}')


def _create_likeness(raw: bytes) -> int:
    """0: ``raw`` reads as a CREATE_TRIAL record, 1: its op code is lost but it names a study, 2: no."""
    op = _salvage(raw, "op_code")
    if op == str(CREATE_TRIAL):
        return 0
    return 1 if op is None and b'"study_id"' in raw else 2


def _is_create_trial(line: Line) -> bool:
    return line.kind == "record" and line.record is not None and line.record["op_code"] == CREATE_TRIAL


def _unique_creates(lines: list[Line]) -> list[Line]:
    """``lines`` with each CREATE_TRIAL record equal to an earlier one marked ``duplicate``, as
    :func:`scan` marks them: a line set back by its checksum or cut out of a joined line can be one."""
    seen: set[bytes] = set()
    for line in lines:
        if _is_create_trial(line):
            if line.raw in seen:
                line.kind, line.reason = "duplicate", "a copy of an earlier CREATE_TRIAL line"
            seen.add(line.raw)
    return lines


def _pieces(line: Line) -> list[Line]:
    """A damaged line cut before each ``"op_code"`` in it (before its ``{``, where one is there) and
    after each checksum that ends a record (a changed newline joins two records): the longest start of
    each piece that is an intact record is kept as one, the rest stays damaged."""
    starts = [m.start() - (line.raw[m.start() - 1 : m.start()] == b"{") for m in _OP.finditer(line.raw)]
    ends = [m.end() for m in _RECORD_END.finditer(line.raw)]
    starts = sorted({0, *starts, *(end for end in ends if end < len(line.raw))})
    out: list[Line] = []
    for start, end in zip(starts, [*starts[1:], len(line.raw)], strict=True):
        raw = line.raw[start:end]
        offset = line.offset + start
        record = None
        for cut in range(len(raw), max(len(raw) - 4, 0), -1):  # the record, then up to 3 bytes of junk
            record = _problem(raw[:cut])[0]
            if record is not None:
                out.append(Line(offset, line.number, raw[:cut], "record", record))
                if cut < len(raw):
                    out.append(Line(offset + cut, line.number, raw[cut:], "damaged", reason=line.reason))
                break
        if record is None:
            out.append(Line(offset, line.number, raw, "damaged", reason=line.reason))
    return out


def _running(records: list[dict[str, Any]]) -> dict[int, str]:
    """The trials running after ``records`` (trial id → the worker running it)."""
    state: list[int] = []
    running: dict[int, str] = {}
    for record in records:
        op = record["op_code"]
        if op == CREATE_TRIAL:
            state.append(record.get("state", 0))
            if state[-1] == 0:
                running[len(state) - 1] = record["worker_id"]
        elif op == SET_TRIAL_STATE_VALUES and record["trial_id"] < len(state):
            trial = record["trial_id"]
            if record["state"] == 0 and state[trial] == 4:
                running[trial] = record["worker_id"]
            elif record["state"] in (1, 2, 3) and state[trial] in (0, 4):
                running.pop(trial, None)
            else:
                continue
            state[trial] = record["state"]
    return running


def _moved_on(records: list[dict[str, Any]]) -> set[int]:
    """The trials whose worker (the ``worker_id`` that created or started it) wrote a record of another
    trial after it: a worker runs one trial at a time, so it had finished."""
    owner: dict[int, str] = {}
    current: dict[str, int] = {}  # worker → the trial it runs
    done: set[int] = set()
    n_trials = 0
    for record in records:
        op, worker = record["op_code"], record["worker_id"]
        if op == CREATE_TRIAL:
            trial, n_trials = n_trials, n_trials + 1
            if record.get("state", 0) != 0:
                continue  # created waiting or finished: not run by this worker (yet)
        elif isinstance(record.get("trial_id"), int):
            trial = record["trial_id"]
            if op == SET_TRIAL_STATE_VALUES and record["state"] != 0 and owner.get(trial) == worker:
                current.pop(worker, None)
                continue
            if not (op == SET_TRIAL_STATE_VALUES and record["state"] == 0) and owner.get(trial) != worker:
                continue
        else:
            continue
        previous = current.get(worker)
        if previous is not None and previous != trial:
            done.add(previous)
        owner[trial], current[worker] = worker, trial
    return done


def _placeholder_study(
    lines: list[Line], i: int, trial_id: int, trial_study: list[int], raw: bytes, n_studies: int
) -> int:
    """The study of a rebuilt CREATE_TRIAL. Its worker is the one that wrote the records naming the
    trial (or as much of the damaged record's as can be read); the study is the one read from the
    damaged record where that worker created trials in it, else the study of the nearest trial that
    worker created (before it, then after), else of the trial before it."""
    refs, _ = _references(lines, i + 1)
    workers = {w for t, _, w in refs if t == trial_id}
    salvaged_worker = _salvage(raw, "worker_id")
    if salvaged_worker:
        workers.add(salvaged_worker)
    nearest: list[int] = []
    for line in [*reversed(lines[: i + 1]), *lines[i + 1 :]]:
        record = line.record if line.kind == "record" else None
        if record is not None and record["op_code"] == CREATE_TRIAL and record["worker_id"] in workers:
            if record["study_id"] < n_studies:
                nearest.append(record["study_id"])
    salvaged = _salvage(raw, "study_id")
    if salvaged is not None and int(salvaged) < n_studies and (not nearest or int(salvaged) in nearest):
        return int(salvaged)
    if nearest:
        return nearest[0]
    return trial_study[-1] if trial_study else n_studies - 1


def _write_new(path: Path, data: bytes) -> None:
    """Write ``data`` to the new file ``path`` (refused where it exists) through a temporary file."""
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "xb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.link(tmp, path)  # fails where ``path`` exists: nothing is overwritten
    finally:
        tmp.unlink(missing_ok=True)


# -- the lock ---------------------------------------------------------------------------------------


class JournalLock(JournalFileSymlinkLock):
    """Optuna's symlink lock on ``path`` (made absolute, so that the link never dangles), that breaks a
    lock older than ``grace_period`` seconds whatever it is (a link, dangling or not, a file), sleeps
    between tries, and gives up after ``wait`` seconds with :class:`JournalLockError`."""

    def __init__(self, path: str | Path, grace_period: int = 5, wait: float | None = None) -> None:
        absolute = os.path.abspath(path)
        super().__init__(absolute, grace_period=grace_period)
        self.wait = LOCK_WAIT if wait is None else wait

    def acquire(self) -> bool:
        begun = time.monotonic()
        sleep = 0.001
        seen: tuple[float, float] | None = None  # (the lock's mtime, when first seen)
        while True:
            try:
                os.symlink(self._lock_target_file, self._lock_file)
                return True
            except FileExistsError:
                pass
            except OSError as error:
                raise JournalLockError(
                    f"journal lock {self._lock_file} cannot be created "
                    f"({os.strerror(error.errno or errno.EIO)})"
                ) from None
            now = time.monotonic()
            try:
                mtime = os.lstat(self._lock_file).st_mtime
            except FileNotFoundError:
                continue  # released between the two calls
            except OSError:
                mtime = 0.0
            if seen is None or seen[0] != mtime:
                seen = (mtime, now)
            stale = now - seen[1] > self.grace_period or time.time() - mtime > self.grace_period
            if stale:
                try:
                    self.release()
                    continue
                except RuntimeError:
                    pass  # another process broke it first, or it cannot be removed
            if now - begun > self.wait:
                raise JournalLockError(
                    f"journal lock {self._lock_file} still taken after {self.wait:.0f} s; if no sweep or "
                    f"atlas is using the journal, remove it (rm {self._lock_file}) and run again"
                )
            time.sleep(sleep)
            sleep = min(2 * sleep, 0.1)
