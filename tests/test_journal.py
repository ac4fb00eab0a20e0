"""The journal file survives torn records (a worker killed mid-append, a full disk)."""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path

import optuna
import pytest
from optuna.storages import JournalStorage
from optuna.storages.journal import JournalFileBackend
from optuna.trial import TrialState

from fllwr_gym.tuning import storage as storage_mod
from fllwr_gym.tuning.storage import TORN_SUFFIX, JournalWriteError, open_storage, repair_journal

optuna.logging.set_verbosity(optuna.logging.ERROR)


def objective(trial: optuna.Trial) -> float:
    return trial.suggest_float("x", 0.0, 1.0)


def journal_of(path: Path, n_trials: int) -> list[float]:
    """A journal holding study "s" with ``n_trials`` complete trials; returns their values."""
    study = optuna.create_study(study_name="s", storage=open_storage(path))
    study.optimize(objective, n_trials=n_trials)
    return [t.value for t in study.trials]


def values(path: Path) -> list[float]:
    study = optuna.load_study(study_name="s", storage=open_storage(path))
    return [t.value for t in study.get_trials(states=(TrialState.COMPLETE,))]


def asides(path: Path) -> list[Path]:
    return sorted(path.parent.glob(path.name + TORN_SUFFIX + "*"))


def test_torn_last_record_is_moved_aside_and_a_sweep_appends(tmp_path):
    path = tmp_path / "journal.log"
    before = journal_of(path, 3)
    complete = path.read_bytes()
    last = complete.splitlines(keepends=True)[-1]
    torn = last[: len(last) // 2]
    path.write_bytes(complete + torn)  # a worker killed (or out of disk) half way through a record
    with pytest.warns(UserWarning, match="1 torn record"):
        study = optuna.load_study(study_name="s", storage=open_storage(path))
    assert path.read_bytes() == complete
    [aside] = asides(path)
    assert aside.read_bytes() == torn + b"\n"
    assert [t.value for t in study.trials] == before
    study.optimize(objective, n_trials=2)  # appends after the repaired end, not onto the torn bytes
    after = values(path)
    assert after[:3] == before and len(after) == 5
    assert all(json.loads(line) for line in path.read_bytes().splitlines())


def test_records_appended_onto_a_torn_line_are_kept(tmp_path):
    """The bug: the next sweep appended onto the half line, and every later open failed with a
    JSONDecodeError. The record appended onto it is complete and is kept; only the torn bytes go."""
    path = tmp_path / "journal.log"
    before = journal_of(path, 3)
    complete = path.read_bytes()
    torn = b'{"op_code":2,"worker_id":"w","study_id":0,"user_attr":{"lost":1'
    path.write_bytes(complete + torn)
    plain = JournalStorage(JournalFileBackend(str(path)))  # Optuna's own backend, as before the fix
    study_id = plain.get_study_id_from_name("s")
    plain.set_study_user_attr(study_id, "first", 1)  # onto the torn line: silently unreadable
    with pytest.raises(json.JSONDecodeError):
        plain.set_study_user_attr(study_id, "second", 2)  # written, but reading it back fails
    with pytest.raises(json.JSONDecodeError):
        JournalStorage(JournalFileBackend(str(path)))  # and so does every open
    with pytest.warns(UserWarning, match="1 torn record"):
        study = optuna.load_study(study_name="s", storage=open_storage(path))
    assert study.user_attrs == {"first": 1, "second": 2}
    assert [t.value for t in study.trials] == before
    [aside] = asides(path)
    assert aside.read_bytes() == torn + b"\n"
    study.optimize(objective, n_trials=1)
    assert len(values(path)) == 4


@pytest.mark.parametrize("where", ["append", "open"])
def test_a_torn_tail_left_by_another_process_is_repaired_before_the_next_append(tmp_path, where):
    path = tmp_path / "journal.log"
    journal_of(path, 2)
    storage = open_storage(path)  # opened before the tear, as a running worker is
    study = optuna.load_study(study_name="s", storage=storage)
    complete = path.read_bytes()
    with open(path, "ab") as f:
        f.write(b'{"op_code":5,"worker_id"')
    with pytest.warns(UserWarning, match="torn record"):
        if where == "open":  # another worker starts
            study = optuna.load_study(study_name="s", storage=open_storage(path))
        study.optimize(objective, n_trials=1)
    assert path.read_bytes().startswith(complete)
    assert len(values(path)) == 3 and len(asides(path)) == 1


def test_kill_during_a_write_at_any_byte_keeps_every_complete_record(tmp_path):
    """A kill mid-append leaves the journal cut anywhere inside its last record: for every cut, the
    open keeps the records before it and moves exactly the cut bytes aside."""
    source = tmp_path / "full.log"
    journal_of(source, 2)
    complete = source.read_bytes()
    last = complete.splitlines(keepends=True)[-1]
    head = complete[: -len(last)]
    expected = None
    for cut in range(1, len(last) - 1):  # keeps at least one byte, loses at least one besides the newline
        path = tmp_path / f"cut{cut}" / "journal.log"
        path.parent.mkdir()
        path.write_bytes(head + last[:cut])
        with pytest.warns(UserWarning, match="torn record"):
            storage = open_storage(path)
        study = optuna.load_study(study_name="s", storage=storage)
        state = [(t.state, t.value) for t in study.trials]
        expected = state if expected is None else expected
        assert state == expected and path.read_bytes() == head
        [aside] = asides(path)
        assert aside.read_bytes() == last[:cut] + b"\n"
    assert expected is not None and len(expected) == 2
    path = tmp_path / "newline" / "journal.log"  # cut just before the newline: the record is whole
    path.parent.mkdir()
    path.write_bytes(complete[:-1])
    study = optuna.load_study(study_name="s", storage=open_storage(path))
    assert path.read_bytes() == complete and not asides(path)
    assert [(t.state, t.value) for t in study.trials] != expected  # its record counts


def test_a_full_disk_mid_append_leaves_no_torn_record(tmp_path, monkeypatch):
    """ENOSPC after part of a record was written: the append is cut back, raises a one-line
    JournalWriteError (errno 28), and every trial completed before it stays readable."""
    path = tmp_path / "journal.log"
    before = journal_of(path, 3)
    size = path.stat().st_size
    write = storage_mod._write_all

    def full_disk(fd: int, data: bytes) -> None:
        write(fd, data[: len(data) // 2])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(storage_mod, "_write_all", full_disk)
    study = optuna.load_study(study_name="s", storage=open_storage(path))
    with pytest.raises(JournalWriteError) as caught:
        study.optimize(objective, n_trials=1)
    assert caught.value.errno == errno.ENOSPC and isinstance(caught.value, OSError)
    message = str(caught.value)
    assert "\n" not in message and str(path) in message and "No space left on device" in message
    assert path.stat().st_size == size
    monkeypatch.undo()  # space freed
    assert values(path) == before and not asides(path)
    optuna.load_study(study_name="s", storage=open_storage(path)).optimize(objective, n_trials=1)
    assert len(values(path)) == 4


def test_a_full_disk_that_also_refuses_the_cut_back_is_repaired_on_the_next_open(tmp_path, monkeypatch):
    path = tmp_path / "journal.log"
    before = journal_of(path, 2)
    complete = path.read_bytes()
    write = storage_mod._write_all

    def full_disk(fd: int, data: bytes) -> None:
        write(fd, data[:7])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def no_truncate(fd: int, length: int) -> None:
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    monkeypatch.setattr(storage_mod, "_write_all", full_disk)
    monkeypatch.setattr(storage_mod.os, "ftruncate", no_truncate)
    study = optuna.load_study(study_name="s", storage=open_storage(path))
    with pytest.raises(JournalWriteError):
        study.optimize(objective, n_trials=1)
    assert path.read_bytes() != complete  # the 7 bytes stayed
    monkeypatch.undo()
    with pytest.warns(UserWarning, match="torn record"):
        assert values(path) == before
    assert path.read_bytes() == complete


def test_repair_of_a_sound_journal_changes_nothing(tmp_path):
    path = tmp_path / "journal.log"
    journal_of(path, 2)
    complete = path.read_bytes()
    assert repair_journal(path) is None
    assert path.read_bytes() == complete and not asides(path)
