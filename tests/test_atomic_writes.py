"""Output files are written whole or not at all: a full disk at export keeps the previous files."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import optuna
import pytest

from fllwr_gym import atomic
from fllwr_gym.command_line import check_writable
from fllwr_gym.errors import UserError
from fllwr_gym.fllwr.params import PAPER_CASES
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.tuning.sweep import RunSettings, SweepSpec, export, optimize

optuna.logging.set_verbosity(optuna.logging.ERROR)
SPEC = SweepSpec(conditions=PAPER_CASES["parabolic"], options=SimulationOptions(duration_after_touchdown=0.3))


def full_disk(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_write_atomic_keeps_the_old_file_on_a_full_disk(tmp_path, monkeypatch):
    path = tmp_path / "a.json"
    atomic.write_atomic(path, "old\n")

    def half_then_full(f, data):
        f.write(data[: len(data) // 2])
        full_disk()

    monkeypatch.setattr(atomic, "_write", half_then_full)
    with pytest.raises(OSError) as caught:
        atomic.write_atomic(path, "new contents\n")
    assert caught.value.errno == errno.ENOSPC
    assert path.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["a.json"]


@pytest.mark.parametrize("where", ["csv", "json"])
def test_a_full_disk_at_export_keeps_the_previous_files(tmp_path, monkeypatch, where):
    journal, out = tmp_path / "j.log", tmp_path / "out"
    settings = RunSettings(progress=False, storage=str(journal), sampler="random", seed=1)
    study = optimize("s", SPEC, settings, 3)
    export(study, out, str(journal), plots=False)
    before = files(out)
    assert "trials.csv" in before and len(before) >= 2  # and best.json or pareto.json
    study = optimize("s", SPEC, settings, 1)  # one more trial: every file would change
    if where == "csv":
        import csv

        def rows_then_full(self, rows):
            rows = list(rows)
            self.writerow(rows[0])
            full_disk()

        monkeypatch.setattr(csv.DictWriter, "writerows", rows_then_full)
    else:
        monkeypatch.setattr(atomic, "_write", lambda f, data: (f.write(data[:100]), full_disk()))
    with pytest.raises(UserError) as caught:
        export(study, out, str(journal), plots=False)
    message = str(caught.value)
    assert "\n" not in message and "No space left on device" in message and str(out) in message
    after = files(out)
    for name, data in before.items():
        assert after[name] == data, name
    assert set(after) == set(before)  # no temporary file left behind
    monkeypatch.undo()
    export(study, out, str(journal), plots=False)
    assert files(out)["trials.csv"] != before["trials.csv"]


def test_check_writable_fails_on_a_full_disk(tmp_path, monkeypatch):
    monkeypatch.setattr(os, "write", full_disk)
    with pytest.raises(UserError, match="not writable"):
        check_writable(tmp_path / "out")
    monkeypatch.undo()
    (tmp_path / "file").write_text("x")
    with pytest.raises(UserError, match="is a file"):
        check_writable(tmp_path / "file")
