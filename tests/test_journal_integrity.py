"""Damage inside a journal never gives one trial another's records: it is refused, the file left as it
was, and ``fllwr repair-journal`` writes a copy in which every intact trial keeps its number and values."""

from __future__ import annotations

import datetime
import json
import os
import subprocess
import sys
import time
import warnings
from functools import cache
from pathlib import Path

import optuna
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from optuna.trial import TrialState

from fllwr_gym.tuning import journal
from fllwr_gym.tuning.journal import JournalDamagedError, JournalLock, JournalLockError, repair_copy
from fllwr_gym.tuning.storage import open_storage

optuna.logging.set_verbosity(optuna.logging.ERROR)
ROOT = Path(__file__).resolve().parents[1]
STUDIES = ("a", "b")


def objective(trial: optuna.Trial) -> float:
    x = trial.suggest_float("x", 0.0, 1.0)
    n = trial.suggest_int("n", 1, 9)
    trial.set_user_attr("twice", 2 * x)
    trial.report(x * n, step=0)
    if trial.number == 2:
        raise optuna.TrialPruned()
    return x * n


@cache
def sound_journal() -> bytes:
    """A journal of two studies whose trials interleave: suggested, enqueued, added complete, pruned."""
    folder = Path(os.environ.get("TMPDIR", "/tmp")) / f"fllwr-journal-{os.getpid()}"
    folder.mkdir(exist_ok=True)
    path = folder / "journal.log"
    path.unlink(missing_ok=True)
    # two sweeps at once, each its own process (worker) as the sweep command runs them
    a = optuna.create_study(
        study_name="a", storage=open_storage(path), sampler=optuna.samplers.RandomSampler(1)
    )
    b = optuna.create_study(
        study_name="b", storage=open_storage(path), sampler=optuna.samplers.RandomSampler(2)
    )
    b.enqueue_trial({"x": 0.5, "n": 3})
    for _ in range(4):
        a.optimize(objective, n_trials=2)
        b.optimize(objective, n_trials=1)
    a.add_trial(
        optuna.create_trial(params={"x": 0.25, "n": 2}, distributions=a.trials[0].distributions, value=0.5)
    )
    data = path.read_bytes()
    path.unlink()
    folder.rmdir()
    return normalised(data)


@cache
def sound_trials() -> dict[tuple[str, int], tuple]:
    """:func:`snapshot` of :func:`sound_journal` (read it only)."""
    folder = Path(os.environ.get("TMPDIR", "/tmp")) / f"fllwr-journal-sound-{os.getpid()}"
    folder.mkdir(exist_ok=True)
    path = write(folder / "journal.log", sound_journal())
    try:
        return snapshot(open_storage(path))
    finally:
        path.unlink()
        folder.rmdir()


def normalised(data: bytes) -> bytes:
    """``data`` with its worker ids and times replaced by fixed ones (same order, same equalities) and
    its checksums written again: the same bytes every run, so that a damaged offset means the same
    byte in every run and on every machine."""
    records = [json.loads(raw) for raw in lines_of(data)]
    workers: dict[str, str] = {}
    times = sorted({r[k] for r in records for k in ("datetime_start", "datetime_complete") if r.get(k)})
    base = datetime.datetime(2026, 1, 2, 3, 4, 5, 123456, tzinfo=datetime.UTC)
    when = {
        t: (base + datetime.timedelta(milliseconds=k)).isoformat(timespec="microseconds")
        for k, t in enumerate(times)
    }
    out = []
    for record in records:
        record.pop(journal.CRC_KEY)
        worker = record["worker_id"]
        record["worker_id"] = workers.setdefault(
            worker, f"{len(workers):08d}-0000-4000-8000-000000000000-1400"
        )
        for key in ("datetime_start", "datetime_complete"):
            if record.get(key):
                record[key] = when[record[key]]
        out.append(journal.encode(record))
    return b"".join(out)


def snapshot(storage: optuna.storages.BaseStorage) -> dict[tuple[str, int], tuple]:
    """(study, number) → (state, params, values, user attrs, intermediate values) of every trial."""
    out = {}
    for summary in optuna.get_all_study_summaries(storage, include_best_trial=False):
        for t in optuna.load_study(study_name=summary.study_name, storage=storage).trials:
            out[summary.study_name, t.number] = (
                t.state,
                t.params,
                t.values,
                t.user_attrs,
                t.intermediate_values,
            )
    return out


def owners(data: bytes) -> list[tuple[int, int, set[tuple[str, int]]]]:
    """(start, end, trials the line belongs to) of each line of a sound journal: a CREATE_TRIAL line and
    every record naming its trial belong to it, a CREATE_STUDY line to every trial of the study."""
    names: list[str] = []
    trial_key: list[tuple[str, int]] = []
    rows: list[tuple[int, int, set[tuple[str, int]]]] = []
    study_rows: dict[str, tuple[int, int]] = {}
    offset = 0
    for raw in lines_of(data):
        record = json.loads(raw)
        span = (offset, offset + len(raw) + 1)
        offset = span[1]
        if record["op_code"] == 0:
            names.append(record["study_name"])
            study_rows[record["study_name"]] = span
        elif record["op_code"] == 4:
            name = names[record["study_id"]]
            trial_key.append((name, sum(1 for k in trial_key if k[0] == name)))
            rows.append((*span, {trial_key[-1]}))
        elif "trial_id" in record:
            rows.append((*span, {trial_key[record["trial_id"]]}))
    for name, span in study_rows.items():
        rows.append((*span, {key for key in trial_key if key[0] == name}))
    return rows


def write(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def refused_untouched(path: Path) -> JournalDamagedError:
    before = path.read_bytes()
    with pytest.raises(JournalDamagedError) as caught:
        open_storage(path)
    message = str(caught.value)
    assert "\n" not in message and f"byte {caught.value.offset}" in message and str(path) in message
    assert "repair-journal" in message
    assert path.read_bytes() == before
    return caught.value


def repaired(path: Path) -> dict[tuple[str, int], tuple]:
    out = path.with_name(path.name + ".repaired")
    repair_copy(path, out)
    return snapshot(open_storage(out))


def lines_of(data: bytes) -> list[bytes]:
    return data.split(b"\n")[:-1]


def trial_line(data: bytes, nth: int) -> int:
    """Index of the ``nth`` CREATE_TRIAL line."""
    creates = [i for i, raw in enumerate(lines_of(data)) if json.loads(raw)["op_code"] == 4]
    return creates[nth]


def replace_line(data: bytes, index: int, raw: bytes | None, extra: bytes | None = None) -> bytes:
    rows = lines_of(data)
    rows[index : index + 1] = [r for r in (raw, extra) if r is not None]
    return b"".join(r + b"\n" for r in rows)


def test_the_sound_journal_has_every_kind_of_trial(tmp_path):
    trials = snapshot(open_storage(write(tmp_path / "j.log", sound_journal())))
    states = {state for state, *_ in trials.values()}
    assert {TrialState.COMPLETE, TrialState.PRUNED} <= states and TrialState.RUNNING not in states
    assert {name for name, _ in trials} == set(STUDIES) and len(trials) >= 12


@pytest.mark.parametrize("nth", [1, 6])
@pytest.mark.parametrize("damage", ["flip", "patch"])
def test_a_damaged_create_trial_is_refused_and_the_copy_keeps_every_trial(tmp_path, nth, damage):
    """One changed byte in (or a 16-byte garbage patch over) a CREATE_TRIAL record: the open refuses,
    and the repaired copy rebuilds the record in place: every trial keeps its number and values, none
    is left RUNNING."""
    data = sound_journal()
    sound = snapshot(open_storage(write(tmp_path / "sound.log", data)))
    index = trial_line(data, nth)
    start = sum(len(r) + 1 for r in lines_of(data)[:index])
    raw = bytearray(lines_of(data)[index])
    if damage == "flip":
        raw[len(raw) // 2] ^= 0x01
    else:
        raw[4:20] = b"\x00garbage\xff#!%$@*&"
    path = write(tmp_path / "j.log", replace_line(data, index, bytes(raw)))
    assert refused_untouched(path).offset == start
    copy = repaired(path)
    assert set(copy) == set(sound)
    assert all(state != TrialState.RUNNING for state, *_ in copy.values())
    differ = [key for key in sound if copy[key] != sound[key]]  # the damaged one, if it lost its values
    assert len(differ) <= 1 and all(copy[key][0] == TrialState.FAIL for key in differ)


@pytest.mark.parametrize(
    "what", ["non-record", "list", "empty-line", "duplicate-create", "duplicate-block", "bad-field"]
)
def test_lines_that_are_no_record_are_refused_and_dropped_by_the_repair(tmp_path, what):
    data = sound_journal()
    sound = snapshot(open_storage(write(tmp_path / "sound.log", data)))
    rows = lines_of(data)
    i = trial_line(data, 3)
    if what == "non-record":
        rows.insert(i, b'{"hello": "world"}')
    elif what == "list":
        rows.insert(i, b"[1, 2]")
    elif what == "empty-line":
        rows.insert(i, b"")
    elif what == "duplicate-create":
        rows.insert(i + 2, rows[i])
    elif what == "duplicate-block":
        rows[i + 6 : i + 6] = rows[i : i + 6]
    else:
        record = json.loads(rows[i])
        record.pop(journal.CRC_KEY)
        record["study_id"] = "0"
        rows[i] = json.dumps(record, separators=(",", ":")).encode()
    path = write(tmp_path / "j.log", b"".join(r + b"\n" for r in rows))
    refused_untouched(path)
    assert repaired(path) == sound


def test_an_old_empty_journal_is_refused_and_a_new_one_is_created(tmp_path):
    path = write(tmp_path / "j.log", b"")
    old = time.time() - 2 * journal.EMPTY_AGE
    os.utime(path, (old, old))
    with pytest.raises(JournalDamagedError, match="empty"):
        open_storage(path)
    os.utime(path, None)  # one another process has just created
    assert not optuna.get_all_study_summaries(open_storage(path))
    fresh = tmp_path / "new" / "j.log"
    optuna.create_study(study_name="s", storage=open_storage(fresh))
    assert fresh.stat().st_size > 0


def test_records_from_optuna_without_a_checksum_are_read(tmp_path):
    """A journal written by Optuna's own writer (no checksums) opens, and takes checksummed records."""
    path = tmp_path / "j.log"
    plain = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(path)))
    optuna.create_study(study_name="s", storage=plain).optimize(objective, n_trials=3)
    study = optuna.load_study(study_name="s", storage=open_storage(path))
    study.optimize(objective, n_trials=2)
    assert len(snapshot(open_storage(path))) == 5


EXAMPLES = int(os.environ.get("FLLWR_JOURNAL_EXAMPLES", "0"))
"""A longer search, run by hand (``FLLWR_JOURNAL_EXAMPLES=1000 pytest ... --hypothesis-seed=N``); unset,
the property test runs the same 60 examples every time (derandomized, no example database)."""


@settings(
    max_examples=EXAMPLES or 60,
    derandomize=not EXAMPLES,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
# offsets in sound_journal(); each failed once
# a rebuilt CREATE_TRIAL (its start time unreadable, the previous one's taken) equal to the line of
# the trial before it: the copy was refused as holding a copied line
@example(damage=[(1834, b"\x00\x00")])
# both CREATE_STUDY lines and the enqueued trial's CREATE_TRIAL joined into one damaged line (both
# newlines overwritten): three records rebuilt there, not two
@example(damage=[(121, b"\x1f\xea\x13\xa1\x9f\x99"), (244, b"\xc7\x9d\xc5\xf7\x96=\x05")])
# both CREATE_STUDY lines damaged beyond a one-byte correction; the first one and the newline after
# the second
@example(damage=[(60, b"\x00\x00"), (180, b"\x00\x00")])
@example(damage=[(60, b"\x00\x00"), (244, b"\x00")])
# a CREATE_TRIAL joined to the record before it (the newline and its op code overwritten) with two
# other trials' records damaged before it: its placeholder belongs in its own place, not the first
@example(damage=[(2128, b"\x93\x0c\xf1\r"), (7914, b"\xdc/\xf0"), (8914, b'1A\xc9\xd1{\xc2\xf4\xa2\xe0;"')])
# a damaged CREATE_TRIAL after a damaged record of another trial: decided one at a time, the first
# took a placeholder that was the second's and every trial between them moved by one
@example(damage=[(14432, 177), (12662, 144), (11747, 14), (1739, 27)])
# the record that completes a trial, its trial id unreadable: the trial is failed, not left RUNNING
@example(damage=[(13599, b"\xf6\xac\x1c\xe2\xc8\xf3\xf9\x93\x1e\xecv/")])
# the CREATE_STUDY of "b" without its checksum key, joined to the next record: not a record cut
# short (a byte no writer writes, a checksummed record after it) but damage; mended in place as a
# tear, it took study "b" away and gave its trials to "a"
@example(damage=[(226, 2), (244, 211)])
# the enqueued trial's CREATE_TRIAL joined to the next CREATE_TRIAL (its end and the next one's
# start overwritten): two records rebuilt from one line, each with its own study
@example(damage=[(512, b"\xe4WB\xb8b+(\t3jK\xf9\x12@\xd2\xe0")])
# a SET_TRIAL_PARAM line with "study_id" written into it (its op code still readable): not a
# CREATE_TRIAL, no trial rebuilt there (the one rebuilt took the next trials' numbers)
@example(damage=[(28253, b'"study_id"')])
# a patch that takes a record's checksum key away and leaves valid JSON naming trial_id twice: read
# as a record of Optuna's own writer (no checksum), it completed no trial
@example(damage=[(4062, b'0000000000-1400","trial_id":11')])
# a checksum written inside the CREATE_STUDY of "a": one record in two pieces, one study rebuilt
@example(damage=[(3441, b"}\n{"), (49, b',"crc32":12}')])
# another trial's id written into the record that completes trial 11, before its own: both may have
# lost the record, neither is left RUNNING
@example(damage=[(14754, b'000000000000-1400","trial_id":8,"st')])
# a field name written over the start of the CREATE_STUDY of "a": one study rebuilt, named "a"
@example(damage=[(0, b'"study_name":')])
# a patch that leaves a finishing SET_TRIAL_STATE_VALUES record without its datetime_complete:
# Optuna's replay of the copy raised KeyError
@example(damage=[(13086, b'":9,"step":0,"intermediate_v'), (1649, b"}\n{")])
@given(
    st.lists(st.tuples(st.integers(0, 10**9), st.integers(0, 255)), min_size=1, max_size=4)
    | st.tuples(st.integers(0, 10**9), st.binary(min_size=2, max_size=16)).map(lambda p: [p])
)
def test_random_damage_never_changes_an_intact_trial(tmp_path, damage):
    """Bytes of a real journal changed at random (single bytes or a patch): the open either mends it
    (a torn end) or refuses it untouched; then every trial whose lines (and its study's creation) are
    intact is found with its own number and values, and no trial is left RUNNING."""
    data = sound_journal()
    sound = snapshot(open_storage(write(tmp_path / "sound.log", data)))
    broken = bytearray(data)
    for where, value in damage:
        start = where % len(data)
        patch = bytes([value]) if isinstance(value, int) else value
        broken[start : start + len(patch)] = patch[: len(data) - start]
    changed = {i for i in range(len(data)) if broken[i] != data[i]}
    intact = set(sound)
    for start, end, keys in owners(data):
        if any(start <= i < end for i in changed):
            intact -= keys
    folder = tmp_path / f"case{len(list(tmp_path.iterdir()))}"
    path = write(folder / "j.log", bytes(broken))
    try:
        found = snapshot(open_storage(path))
    except JournalDamagedError as error:
        assert path.read_bytes() == bytes(broken) and "\n" not in str(error)
        found = repaired(path)
    for key in intact:
        assert found.get(key) == sound[key], key
    assert all(state != TrialState.RUNNING for state, *_ in found.values())


NEWLINES = (b"\n", b"}\n{", b"}\n", b"\n{", b"\r\n", b"\n\n", b'}\n{"op_code":', b",\n", b"\n}", b'"\n"')
"""What the newline fuzzer writes into a journal or inserts: a newline alone or with the brace or quote
of a record's end or start around it."""


def with_damage(data: bytes, damage: list[tuple[str, int, bytes | int]]) -> tuple[bytes, set[int]]:
    """``data`` with each ``(kind, offset, what)`` applied at its offset in ``data`` (modulo its
    length; the last one first, one that overlaps another left out): ``overwrite`` or ``insert`` the
    bytes ``what``, ``delete`` ``what`` bytes. Returns the bytes and the offsets of ``data`` whose line
    changed (an insertion changes the line it lands in, not the one it is put in front of when it ends
    with a newline)."""
    broken, touched = bytearray(data), set()
    applied: list[range] = []
    for kind, start, what in sorted(((k, w % len(data), x) for k, w, x in damage), key=lambda d: -d[1]):
        span = range(start, start + (what if kind == "delete" else len(what)) + 1)
        if any(span.start < other.stop and other.start < span.stop for other in applied):
            continue
        applied.append(span)
        if kind == "overwrite":
            patch = bytes(what)[: len(data) - start]
            broken[start : start + len(patch)] = patch
            touched |= {start + k for k, byte in enumerate(patch) if data[start + k] != byte}
        elif kind == "insert":
            broken[start:start] = what
            if not ((start == 0 or data[start - 1] == 10) and bytes(what).endswith(b"\n")):
                touched.add(start)
        else:
            del broken[start : start + what]
            touched |= set(range(start, min(start + what, len(data))))
    return bytes(broken), touched


def near_a_line_start(data: bytes) -> st.SearchStrategy[int]:
    starts = [0]
    for raw in lines_of(data)[:-1]:
        starts.append(starts[-1] + len(raw) + 1)
    return st.builds(lambda s, d: max(s + d, 0), st.sampled_from(starts), st.integers(-4, 4))


_ONE_NEWLINE_DAMAGE = st.one_of(
    st.tuples(
        st.sampled_from(["overwrite", "insert"]),
        near_a_line_start(sound_journal()) | st.integers(0, 10**9),
        st.sampled_from(NEWLINES),
    ),
    st.tuples(
        st.just("delete"), near_a_line_start(sound_journal()) | st.integers(0, 10**9), st.integers(1, 3)
    ),
)


@settings(
    max_examples=EXAMPLES or 200,
    derandomize=not EXAMPLES,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
# offsets in sound_journal()
# a newline written into the CREATE_STUDY of "a": its two halves are one study (counted as two, the
# second rebuilt one took study id 1 and every trial of "b" with it)
@example(damage=[("overwrite", 31, b"\n{")])
@example(damage=[("insert", 41, b'}\n{"op_code":')])
# the last CREATE_TRIAL split over two lines: its study id, on the second, places the rebuilt trial
@example(damage=[("insert", 14976, b"\n")])
# the newline and the brace between two records deleted: the line is cut before the second record's
# op code, and the first keeps its closing brace (and is kept)
@example(damage=[("delete", 14933, 2)])
# that closing brace deleted too: the rebuilt CREATE_TRIAL is read from its own op code, not from the
# record joined before it (whose worker ran trials of the other study)
@example(damage=[("delete", 14932, 3)])
# a newline inside a record's trial id: the record is lost, and the trial running then is named in
# the report although it completed later
@example(damage=[("insert", 8644, b"\n{")])
# a brace and a newline written inside the last CREATE_TRIAL, after its distributions: its first part
# reads as a record of Optuna's own writer (no checksum), but it is damage (its checksum is on the
# next line), and the trial is rebuilt and named, not kept without its parameters
@example(damage=[("overwrite", 15405, b"}\n")])
# bytes deleted from a trial id ("trial_id":11 read as 1): the trial running then is named too
@example(damage=[("delete", 14257, 3)])
@example(damage=[("delete", 14256, 1)])
# two CREATE_TRIAL lines in a row damaged: rebuilt in the order they were written, each in its study
@example(damage=[("delete", 246, 3), ("delete", 575, 2)])
@given(st.lists(_ONE_NEWLINE_DAMAGE, min_size=1, max_size=3))
def test_newlines_written_into_a_journal_never_change_an_intact_trial(tmp_path, damage):
    """Newlines written into a real journal or between its records (``}\\n{`` and its kin, inserted or
    over other bytes), or deleted with a byte or two around them: the open either takes the journal as
    it is (or mends a torn end) or refuses it untouched; ``repair_copy`` of the same bytes agrees with
    an open that took them; every trial whose lines (and its study's creation) are intact is found with
    its own number and values, none is left RUNNING, and every trial found otherwise is named in the
    repair's report (its study rebuilt, where that was lost)."""
    data, sound = sound_journal(), sound_trials()
    broken, touched = with_damage(data, damage)
    intact = set(sound)
    for start, end, keys in owners(data):
        if any(start <= i < end for i in touched):
            intact -= keys
    folder = tmp_path / f"case{len(list(tmp_path.iterdir()))}"
    path = write(folder / "j.log", broken)
    copy = write(folder / "copy.log", broken)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a torn end mended
            found = snapshot(open_storage(path))
    except JournalDamagedError as error:
        assert path.read_bytes() == broken and "\n" not in str(error)
        out = path.with_name("j.log.repaired")
        text = repair_copy(path, out).text()
        found = snapshot(open_storage(out))
        lost_studies = {name for name, _ in sound} - {name for name, _ in found}
        rebuilt = {name for name, _ in found} - {name for name, _ in sound}
        for (name, number), trial in sound.items():
            if found.get((name, number)) != trial:
                named = f"trial {number} of study {name!r}" in text
                assert named or (name in lost_studies and rebuilt), (name, number)
    else:
        repair_copy(copy, folder / "copy.repaired")
        assert snapshot(open_storage(folder / "copy.repaired")) == found
    for key in intact:
        assert found.get(key) == sound[key], key
    assert all(state != TrialState.RUNNING for state, *_ in found.values())


@pytest.mark.parametrize("nth", [0, 2, 4, -1])
@pytest.mark.parametrize("how", ["insert", "overwrite"])
def test_a_record_a_newline_cut_in_two_is_joined_again(tmp_path, nth, how):
    """One newline added inside a record, or written over one of its bytes: the open refuses, and the
    repaired copy joins the two parts again (its checksum says how): every trial as it was."""
    data, sound = sound_journal(), sound_trials()
    rows = lines_of(data)
    index = nth % len(rows)
    at = sum(len(r) + 1 for r in rows[:index]) + len(rows[index]) // 2
    broken, _ = with_damage(data, [(how, at, b"\n")])
    path = write(tmp_path / "j.log", broken)
    refused_untouched(path)
    out = path.with_name("j.log.repaired")
    report = repair_copy(path, out)
    assert report.rejoined == [(at - len(rows[index]) // 2, index + 1)] and not report.dropped
    assert "joined again" in report.text() and out.read_bytes() == data
    assert snapshot(open_storage(out)) == sound


def test_repair_journal_command_writes_a_copy_and_a_report(tmp_path):
    data = sound_journal()
    index = trial_line(data, 2)
    raw = bytearray(lines_of(data)[index])
    raw[30] ^= 0x20
    path = write(tmp_path / "j.log", replace_line(data, index, bytes(raw)))
    command = [sys.executable, "-m", "fllwr_gym", "repair-journal", "--journal", str(path)]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    out = path.with_name("j.log.repaired")
    report = path.with_name("j.log.repaired.txt")
    assert (
        out.exists() and report.exists() and path.read_bytes() == bytes(replace_line(data, index, bytes(raw)))
    )
    assert "rebuilt" in report.read_text() and str(out) in done.stdout
    again = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and again.stderr.count("\n") == 1 and "exists" in again.stderr
    missing = [sys.executable, "-m", "fllwr_gym", "repair-journal", "--journal", str(tmp_path / "none.log")]
    done = subprocess.run(missing, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "none.log" in done.stderr


# -- the lock -----------------------------------------------------------------------------------------


def test_the_dangling_lock_a_kill_leaves_is_broken(tmp_path, monkeypatch):
    """kill -9 while appending left ``runs/sweeps/journal.log.lock -> runs/sweeps/journal.log``
    (relative to the lock's folder: dangling); Optuna's loop spun on it at full CPU for ever."""
    monkeypatch.chdir(tmp_path)
    folder = Path("runs/sweeps")
    folder.mkdir(parents=True)
    path = folder / "journal.log"
    optuna.create_study(study_name="s", storage=open_storage(path)).optimize(objective, n_trials=1)
    lock = folder / "journal.log.lock"
    os.symlink("runs/sweeps/journal.log", lock)
    old = time.time() - 60
    os.utime(lock, (old, old), follow_symlinks=False)
    assert not lock.exists() and lock.is_symlink()  # dangling
    begun = time.monotonic()
    study = optuna.load_study(study_name="s", storage=open_storage(path))
    study.optimize(objective, n_trials=1)
    assert time.monotonic() - begun < 10 and len(study.trials) == 2 and not lock.is_symlink()


def test_a_new_dangling_lock_is_broken_after_the_grace_period(tmp_path):
    path = tmp_path / "j.log"
    path.touch()
    os.symlink("nowhere/j.log", tmp_path / "j.log.lock")
    lock = JournalLock(path, grace_period=1, wait=20)
    begun = time.monotonic()
    lock.acquire()
    assert 0.9 < time.monotonic() - begun < 10
    assert os.readlink(tmp_path / "j.log.lock") == str(path)  # absolute: never dangles
    lock.release()


def test_a_lock_that_stays_taken_ends_the_wait_with_one_line(tmp_path):
    path = tmp_path / "j.log"
    path.touch()
    (tmp_path / "j.log.lock").mkdir()  # not a link: cannot be broken by removing it
    (tmp_path / "j.log.lock" / "x").touch()
    lock = JournalLock(path, grace_period=1000, wait=0.3)
    begun = time.monotonic()
    with pytest.raises(JournalLockError) as caught:
        lock.acquire()
    message = str(caught.value)
    assert time.monotonic() - begun < 5 and "\n" not in message
    assert f"rm {tmp_path / 'j.log.lock'}" in message
