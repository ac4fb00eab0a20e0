"""Sweeps that lose nothing: concurrent sweeps never repeat a point, a killed worker is replaced, the
workers end with their parent, user errors are one line with exit status 2, passwords stay hidden."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState

from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.param_sets import save_params
from fllwr_gym.tuning import storage as storage_mod
from fllwr_gym.tuning.storage import RECOVERED_ATTR, WORKER_ATTR, describe_storage, open_storage
from fllwr_gym.tuning.sweep import (
    SAMPLER_SEED_ATTR,
    RunSettings,
    SweepSpec,
    export,
    open_study,
    optimize,
    trial_seed,
    worker_sampler,
)
from train import atlas_robustness, sweep

REPO = Path(__file__).resolve().parents[1]
SHORT = 1.5  # s after touchdown: enough to settle, as a success must
FAST = ["--duration", str(SHORT), "--no-progress", "--no-plots"]
SPEC = SweepSpec(
    conditions=PAPER_CASES["parabolic"], options=SimulationOptions(duration_after_touchdown=SHORT)
)
optuna.logging.set_verbosity(optuna.logging.ERROR)


def points(study: optuna.Study) -> list[tuple]:
    return [tuple(sorted(t.params.items())) for t in study.trials if t.params]


def test_two_sweeps_on_one_study_never_draw_the_same_point(tmp_path):
    """Two sweeps started on the same history with the same seed (the old seeds: the same stream, so the
    same trials) interleave their trials; every trial has its own stream, recorded with it."""
    journal = str(tmp_path / "j.log")
    settings = RunSettings(storage=journal, sampler="random", seed=0, progress=False)
    open_study("c", SPEC, open_storage(journal))
    sweeps = [
        optuna.load_study(
            study_name="c", storage=open_storage(journal), sampler=worker_sampler(SPEC, settings)
        )
        for _ in range(2)
    ]
    space = SPEC.space()
    for _ in range(6):
        for study in sweeps:
            trial = study.ask()
            for name in space.names:
                low, high, log = space.bounds(name)
                trial.suggest_float(name, low, high, log=log)
            study.tell(trial, (0.0, 0.0))
    study = optuna.load_study(study_name="c", storage=open_storage(journal))
    assert len(study.trials) == 12 and len(set(points(study))) == 12
    for trial in study.trials:
        assert trial.system_attrs[SAMPLER_SEED_ATTR] == trial_seed(0, trial.number)


def test_one_worker_on_a_fresh_study_is_reproducible(tmp_path):
    runs = []
    for name in ("a", "b"):
        journal = str(tmp_path / f"{name}.log")
        optimize(
            "s",
            SPEC,
            RunSettings(storage=journal, sampler="tpe", seed=5, n_startup_trials=2, progress=False),
            4,
        )
        study = optuna.load_study(study_name="s", storage=open_storage(journal))
        runs.append([(t.params, t.values) for t in study.trials])
    assert runs[0] == runs[1] and len({tuple(sorted(p.items())) for p, _ in runs[0]}) == 4


def run_sweep(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "train.sweep", *args, *FAST],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def running_workers(journal: str, study: str, parent: int, count: int, min_complete: int = 0) -> list[int]:
    """Pids of ``count`` worker processes (not ``parent``) caught inside a trial."""
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        try:
            s = optuna.load_study(study_name=study, storage=open_storage(journal))
        except KeyError:
            time.sleep(0.05)
            continue
        trials = s.get_trials(deepcopy=False)
        pids = {
            t.user_attrs[WORKER_ATTR]["pid"]
            for t in trials
            if t.state == TrialState.RUNNING and WORKER_ATTR in t.user_attrs
        } - {parent}
        complete = sum(t.state == TrialState.COMPLETE for t in trials)
        if len(pids) >= count and complete >= min_complete:
            return sorted(pids)[:count]
        time.sleep(0.01)
    raise AssertionError("no worker caught inside a trial in 90 s")


def gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state in ("Z", "X")  # a zombie has finished


def test_a_killed_worker_is_replaced_and_the_sweep_runs_every_trial_and_exports(tmp_path):
    """Was: `sweep workers exited with codes [-9, 0]`, exit 1, trials missing, nothing exported."""
    journal, out = str(tmp_path / "j.log"), tmp_path / "out"
    process = run_sweep(
        ["--study", "k", "--storage", journal, "--out", str(out), "--n-trials", "12", "--n-workers", "2"]
    )
    [victim] = running_workers(journal, "k", process.pid, 1, min_complete=2)
    os.kill(victim, signal.SIGKILL)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 0, err
    assert f"(pid {victim}) was killed by SIGKILL" in err and "remaining trials" in err
    study = optuna.load_study(study_name="k", storage=open_storage(journal))
    ran = [t for t in study.trials if RECOVERED_ATTR not in t.system_attrs]
    assert sum(t.state == TrialState.COMPLETE for t in ran) == 12
    killed = [t for t in study.trials if RECOVERED_ATTR in t.system_attrs]
    assert len(killed) == 1 and killed[0].user_attrs[WORKER_ATTR]["pid"] == victim
    assert any(t.system_attrs.get("failed_trial") == killed[0].number for t in ran)  # retried
    assert (out / "best.json").is_file() and (out / "pareto.json").is_file()


def test_killing_the_parent_stops_its_workers(tmp_path):
    """Was: the workers ran on, orphaned, until their share of trials was done."""
    journal = str(tmp_path / "j.log")
    process = run_sweep(
        [
            "--study",
            "p",
            "--storage",
            journal,
            "--out",
            str(tmp_path / "o"),
            "--n-trials",
            "500",
            "--n-workers",
            "2",
        ]
    )
    workers = running_workers(journal, "p", process.pid, 2)
    process.kill()
    process.communicate()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and not all(gone(pid) for pid in workers):
        time.sleep(0.1)
    assert all(gone(pid) for pid in workers)


def expect_user_error(capsys, main, argv: list[str], *parts: str) -> str:
    with pytest.raises(SystemExit) as caught:
        main(argv)
    err = capsys.readouterr().err
    assert caught.value.code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for part in parts:
        assert part in lines[0], lines[0]
    return lines[0]


def test_user_errors_are_one_line_and_exit_status_2(tmp_path, capsys):
    journal = str(tmp_path / "j.log")
    base = ["--study", "u", "--storage", journal, "--out", str(tmp_path / "o"), *FAST]
    expect_user_error(capsys, sweep.main, [*base, "--n-trials", "x"], "--n-trials", "'x'")
    expect_user_error(capsys, sweep.main, [*base, "--n-workers", "0"], "n_workers must be >= 1")
    expect_user_error(capsys, sweep.main, [*base, "--vz", "-99"], "DescentConditions.vertical_velocity")
    expect_user_error(capsys, sweep.main, [*base, "--duration", "0.001"], "duration_after_touchdown")
    missing = tmp_path / "missing.json"
    expect_user_error(capsys, sweep.main, [*base, "--enqueue", str(missing)], str(missing))
    damaged = tmp_path / "damaged.json"
    damaged.write_text('{"params": {"k0": 1')
    expect_user_error(capsys, sweep.main, [*base, "--enqueue", str(damaged)], str(damaged), "not valid JSON")
    expect_user_error(
        capsys,
        sweep.main,
        [*base, "--storage", "postgresql://me:s3cret@127.0.0.1:1/db"],
        "me:***@127.0.0.1:1/db",
    )
    assert "s3cret" not in capsys.readouterr().err
    expect_user_error(
        capsys, atlas_robustness.main, ["--params", str(missing), "--out", str(tmp_path / "r")], str(missing)
    )
    assert not Path(journal).exists() or not optuna.get_all_study_summaries(open_storage(journal))


def test_a_partial_set_is_refused_by_the_commands_unless_filled_from_the_baseline(tmp_path, capsys):
    """Was: `{}` ran as the uncalibrated ComplianceParams() and exited 0."""
    empty = tmp_path / "empty.json"
    empty.write_text("{}")
    journal = str(tmp_path / "j.log")
    base = ["--study", "f", "--storage", journal, "--out", str(tmp_path / "o"), "--n-trials", "1", *FAST]
    expect_user_error(
        capsys,
        sweep.main,
        [*base, "--enqueue", str(empty)],
        str(empty),
        "partial set",
        "--fill-from-baseline",
    )
    robust = [
        "--params",
        str(empty),
        "--vz",
        "-2.1",
        "--vx",
        "0",
        "--duration",
        str(SHORT),
        "--out",
        str(tmp_path / "r"),
    ]
    expect_user_error(capsys, atlas_robustness.main, robust, str(empty), "partial set")
    atlas_robustness.main([*robust, "--fill-from-baseline"])
    assert json.loads((tmp_path / "r" / "robustness.json").read_text())["rows"]
    partial = save_params(tmp_path / "partial.json", BASELINE_PARAMS)
    document = json.loads(partial.read_text())
    del document["params"]["b0"]
    partial.write_text(json.dumps(document))
    sweep.main([*base, "--enqueue", str(partial), "--fill-from-baseline"])
    study = optuna.load_study(study_name="f", storage=open_storage(journal))
    assert [t.user_attrs["source"] for t in study.trials] == ["base"]  # the filled set is the baseline: once


def test_an_unwritable_out_is_refused_before_the_first_trial(tmp_path, capsys):
    """Was: every trial ran, then the export failed."""
    blocker = tmp_path / "file"
    blocker.write_text("")
    journal = str(tmp_path / "j.log")
    argv = ["--study", "w", "--storage", journal, "--out", str(blocker / "out"), "--n-trials", "2", *FAST]
    expect_user_error(capsys, sweep.main, argv, "--out", str(blocker / "out"), "not writable")
    assert not Path(journal).exists() or not optuna.get_all_study_summaries(open_storage(journal))


def test_a_full_disk_ends_the_sweep_with_one_line_and_keeps_the_completed_trials(
    tmp_path, capsys, monkeypatch
):
    journal = tmp_path / "j.log"
    argv = ["--study", "d", "--storage", str(journal), "--out", str(tmp_path / "o"), *FAST]
    sweep.main([*argv, "--n-trials", "3"])
    before = optuna.load_study(study_name="d", storage=open_storage(journal)).get_trials(
        states=(TrialState.COMPLETE,)
    )
    size = journal.stat().st_size
    write, budget = storage_mod._write_all, [4000]

    def full_disk(fd: int, data: bytes) -> None:
        room = max(budget[0], 0)
        budget[0] -= len(data)
        if len(data) > room:
            write(fd, data[:room])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        write(fd, data)

    monkeypatch.setattr(storage_mod, "_write_all", full_disk)
    expect_user_error(
        capsys, sweep.main, [*argv, "--n-trials", "20"], str(journal), "No space left on device (errno 28)"
    )
    monkeypatch.undo()
    assert size < journal.stat().st_size <= size + 4000
    study = optuna.load_study(study_name="d", storage=open_storage(journal))
    assert [t.values for t in study.get_trials(states=(TrialState.COMPLETE,))][: len(before)] == [
        t.values for t in before
    ]
    assert not list(tmp_path.glob("j.log.torn-*"))  # the cut-back append left no torn record
    sweep.main([*argv, "--n-trials", "1"])  # space freed: the study goes on


def test_storage_urls_are_shown_and_saved_without_passwords(tmp_path):
    url = "postgresql://fllwr:pa55word@db.example:5432/fllwr"
    assert describe_storage(url) == "postgresql://fllwr:***@db.example:5432/fllwr"
    assert describe_storage(None) == "runs/sweeps/journal.log" and describe_storage("a/j.log") == "a/j.log"
    journal = str(tmp_path / "j.log")
    study = optimize("x", SPEC, RunSettings(storage=journal, progress=False), 1)
    written = export(study, tmp_path / "o", storage=url, plots=False)
    for path in written.values():
        text = path.read_text()
        assert "pa55word" not in text
        if path.suffix == ".json":  # the documents name their storage; trials.csv has no header for it
            assert "fllwr:***@db.example" in text
