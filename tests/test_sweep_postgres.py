"""Many-machine storage on a real PostgreSQL: a SIGKILLed worker's trial is failed by heartbeat and
retried; a database restart mid-sweep fails and retries the running trial and the sweep goes on; a
restart while a sweep exports its files or between an atlas's cells is waited for; a trial whose start
was committed but never confirmed gets a heartbeat and is failed by it; a database that stays away ends
the sweep or the atlas with one line.

The shared server comes from ``FLLWR_POSTGRES_URL`` (``.ci/run`` installs and starts one with
``.ci/postgres.sh`` and sets it); without it, the default URL that script creates is tried. The restart
tests start a private cluster of their own (``initdb``/``pg_ctl`` from PATH or
``/usr/lib/postgresql/*/bin``, run as the ``postgres`` user where the tests run as root). The tests
skip, saying why, only where no server answers there or none can be started (or the psycopg driver is
missing). The backoff and the recovery of an interrupted trial are also tested without a server (an
SQLite storage whose connection is made to fail).
"""

from __future__ import annotations

import dataclasses
import glob
import json
import math
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
import threading
import time
import uuid
from pathlib import Path

import optuna
import pytest
import sqlalchemy
from optuna.exceptions import StorageInternalError
from optuna.trial import TrialState
from test_sweep import FAST, SHORT, SPEC, kill_mid_trial, quiet

from fllwr_gym.tuning import atlas as atlas_mod
from fllwr_gym.tuning import storage as storage_mod
from fllwr_gym.tuning.storage import (
    INTERRUPTED,
    RECOVERED_ATTR,
    WORKER_ATTR,
    ReconnectingRDBStorage,
    StorageUnavailableError,
    connection_lost,
    has_heartbeat,
    open_storage,
    retry_with_backoff,
)
from fllwr_gym.tuning.sweep import RunSettings, export, optimize
from fllwr_gym.tuning.sweep import run as run_mod
from train import atlas as atlas_cli
from train import sweep

DEFAULT_URL = "postgresql://fllwr:fllwr@127.0.0.1:5432/fllwr_test"
HEARTBEAT, GRACE = 1, 2  # s


@pytest.fixture(scope="module")
def url() -> str:
    url = os.environ.get("FLLWR_POSTGRES_URL", DEFAULT_URL)
    pytest.importorskip("psycopg", reason="the PostgreSQL driver (pip install 'psycopg[binary]') is missing")
    import sqlalchemy

    try:
        with sqlalchemy.create_engine(url).connect() as connection:
            connection.execute(sqlalchemy.text("SELECT 1"))
    except sqlalchemy.exc.OperationalError as error:
        pytest.skip(f"no PostgreSQL at {url} (bash .ci/postgres.sh starts one): {str(error).splitlines()[0]}")
    return url


def test_sigkilled_worker_trial_is_failed_by_heartbeat_and_retried(url):
    study = f"test-kill-{uuid.uuid4().hex[:8]}"
    beat = ["--heartbeat-interval", str(HEARTBEAT), "--grace-period", str(GRACE)]
    storage = open_storage(url, heartbeat_interval=HEARTBEAT, grace_period=GRACE)
    assert has_heartbeat(storage)
    completed, killed = kill_mid_trial(url, study, beat)
    assert killed.user_attrs[WORKER_ATTR]["pid"] != os.getpid()
    time.sleep(GRACE + 0.5)  # the dead worker's heartbeat goes stale
    settings = quiet(storage=url, heartbeat_interval=HEARTBEAT, grace_period=GRACE)
    result = optimize(
        study, SPEC, settings, 2
    )  # the next trial start fails the stale trial, then runs its retry
    by_number = {t.number: t for t in result.trials}
    for trial in completed:
        assert (
            by_number[trial.number].state == TrialState.COMPLETE
            and by_number[trial.number].values == trial.values
        )
    assert by_number[killed.number].state == TrialState.FAIL
    retries = [t for t in result.trials if t.system_attrs.get("failed_trial") == killed.number]
    assert len(retries) == 1 and retries[0].state == TrialState.COMPLETE
    assert killed.params.items() <= retries[0].params.items()  # a kill inside suggest leaves fewer params
    optuna.delete_study(study_name=study, storage=storage)


def test_two_workers_share_one_postgres_study(url):
    study = f"test-workers-{uuid.uuid4().hex[:8]}"
    result = optimize(study, SPEC, quiet(storage=url, n_workers=2), 4)
    assert len(result.trials) == 4 and all(t.state == TrialState.COMPLETE for t in result.trials)
    assert len({t.user_attrs[WORKER_ATTR]["pid"] for t in result.trials}) == 2
    optuna.delete_study(study_name=study, storage=open_storage(url))


@pytest.mark.parametrize("database", ["postgresql", "sqlite"])
def test_a_trials_attributes_written_at_once_are_those_written_one_by_one(database, request, tmp_path):
    """set_trial_user_attrs (one transaction; on PostgreSQL one upsert) leaves the trial as
    set_trial_user_attr of each item does: the same values, a key written before overwritten, and a
    finished trial refused."""
    where = (
        request.getfixturevalue("url") if database == "postgresql" else f"sqlite:///{tmp_path / 'db.sqlite'}"
    )
    storage = open_storage(where)
    study = optuna.create_study(storage=storage, study_name=f"test-attrs-{uuid.uuid4().hex[:8]}")
    attrs = {"peak_torque": 187.5, "failure_reason": "", "reward_terms": {"a": -0.25}, "success": True}
    one, many = study.ask(), study.ask()
    for key, value in attrs.items():
        storage.set_trial_user_attr(one._trial_id, key, value)
    storage.set_trial_user_attr(many._trial_id, "peak_torque", 0.0)
    storage.set_trial_user_attrs(many._trial_id, attrs)
    assert (
        storage.get_trial(many._trial_id).user_attrs == storage.get_trial(one._trial_id).user_attrs == attrs
    )
    study.tell(many, 1.0)
    with pytest.raises(optuna.exceptions.UpdateFinishedTrialError):
        storage.set_trial_user_attrs(many._trial_id, {"late": 1})
    optuna.delete_study(study_name=study.study_name, storage=storage)


def test_a_sweep_on_postgres_records_what_a_sweep_on_a_journal_records(url, tmp_path):
    """The same seeded sweep on the database and on a journal: the same trials, parameters, values,
    constraints and user attributes but for the worker's."""
    name = f"test-same-{uuid.uuid4().hex[:8]}"
    on_db = optimize(name, SPEC, quiet(storage=url), 4).trials
    on_journal = optimize(name, SPEC, quiet(storage=str(tmp_path / "j.log")), 4).trials

    def record(trial: optuna.trial.FrozenTrial) -> tuple:
        attrs = {k: v for k, v in trial.user_attrs.items() if k != WORKER_ATTR}
        return trial.params, trial.values, trial.system_attrs.get("constraints"), attrs

    assert [record(t) for t in on_db] == [record(t) for t in on_journal]
    optuna.delete_study(study_name=name, storage=open_storage(url))


# --- a lost connection, without a server -------------------------------------------------------------


def lost(message: str = "server closed the connection unexpectedly") -> sqlalchemy.exc.OperationalError:
    return sqlalchemy.exc.OperationalError("SELECT 1", {}, Exception(message))


class Clock:
    """A fake monotonic clock whose ``sleep`` advances it and records the pauses."""

    def __init__(self) -> None:
        self.now, self.pauses = 1000.0, []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.pauses.append(seconds)
        self.now += seconds


def flaky(failures: int, error=lost):
    calls = []

    def operation():
        calls.append(1)
        if len(calls) <= failures:
            raise error()
        return "answered"

    return operation, calls


def test_backoff_doubles_its_pause_up_to_the_longest_and_returns_once_answered():
    clock = Clock()
    operation, calls = flaky(6)
    result = retry_with_backoff(
        operation, timeout=60, what="db", backoff=(0.5, 3.0), sleep=clock.sleep, clock=clock
    )
    assert result == "answered" and len(calls) == 7
    assert clock.pauses == [0.5, 1.0, 2.0, 3.0, 3.0, 3.0]


def test_backoff_gives_up_at_the_timeout_with_one_line_naming_the_storage_and_the_wait():
    clock = Clock()
    operation, calls = flaky(
        10**6, lambda: lost('connection to server at "h", port 5432 failed: refused\nIs it up?')
    )
    with pytest.raises(StorageUnavailableError) as caught:
        retry_with_backoff(
            operation, timeout=20, what="postgresql://u:***@h/db", sleep=clock.sleep, clock=clock
        )
    message = str(caught.value)
    assert "\n" not in message and caught.value.__cause__ is None and caught.value.__suppress_context__
    assert message.startswith("storage postgresql://u:***@h/db did not answer for 20.0 s")
    assert "port 5432 failed: refused" in message and "--storage-timeout 20" in message
    assert clock.pauses[:7] == pytest.approx([0.1, 0.2, 0.4, 0.8, 1.6, 3.2, storage_mod.BACKOFF[1]])
    assert sum(clock.pauses) == pytest.approx(20) and max(clock.pauses) == storage_mod.BACKOFF[1]
    assert len(calls) == len(clock.pauses) + 1  # one last try at the deadline


def test_backoff_raises_any_other_error_at_once():
    clock = Clock()
    operation, calls = flaky(1, lambda: ValueError("not a connection"))
    with pytest.raises(ValueError, match="not a connection"):
        retry_with_backoff(operation, timeout=10, what="db", sleep=clock.sleep, clock=clock)
    assert len(calls) == 1 and clock.pauses == []


def test_a_lost_connection_is_found_through_optunas_chain():
    try:  # what Optuna 5.1 raises on a restart: UnboundLocalError while handling StorageInternalError
        try:
            try:
                raise lost()
            except sqlalchemy.exc.OperationalError as error:
                raise StorageInternalError("An exception is raised during the commit.") from error
        except StorageInternalError:
            raise UnboundLocalError("cannot access local variable 'updated_state'") from None
    except UnboundLocalError as error:
        chained = error
    chained.__suppress_context__ = False
    assert connection_lost(chained)
    assert not connection_lost(ValueError("x")) and not connection_lost(StorageInternalError("full"))
    assert storage_mod.database_error(chained) == "server closed the connection unexpectedly"


@pytest.mark.parametrize("value", [0, -1.0, float("nan"), float("inf"), True, "5"])
def test_storage_timeout_must_be_a_positive_number_of_seconds(value):
    with pytest.raises(ValueError, match="storage_timeout"):
        RunSettings(storage_timeout=value)


def fail_once(monkeypatch, method: str, when, after: bool = False) -> list[int]:
    """Make ``ReconnectingRDBStorage.method`` lose its connection once, on the first call ``when(args)``
    says (before its write, or ``after`` it was committed); returns the trial ids it failed on."""
    original = getattr(ReconnectingRDBStorage, method)
    failed: list[int] = []

    def patched(self, trial_id, *args, **kwargs):
        if failed or not when(*args, **kwargs):
            return original(self, trial_id, *args, **kwargs)
        failed.append(trial_id)
        if after:
            original(self, trial_id, *args, **kwargs)
        raise lost()

    monkeypatch.setattr(ReconnectingRDBStorage, method, patched)
    return failed


@pytest.mark.parametrize(
    ("where", "method", "when", "after"),
    [
        ("inside the trial", "set_trial_user_attrs", lambda attrs: "reward_terms" in attrs, False),
        ("starting the trial", "set_trial_user_attr", lambda key, value: key == WORKER_ATTR, False),
        ("ending the trial", "set_trial_state_values", lambda state, values=None: state.is_finished(), False),
        (
            "after the trial ended",
            "set_trial_state_values",
            lambda state, values=None: state.is_finished(),
            True,
        ),
    ],
)
def test_a_lost_connection_fails_and_retries_the_running_trial_and_the_sweep_goes_on(
    tmp_path, monkeypatch, capsys, where, method, when, after
):
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    study = "lost"
    optimize(study, SPEC, quiet(storage=url), 1)  # trial 0, the base
    failed_on = fail_once(monkeypatch, method, when, after)
    result = optimize(study, SPEC, quiet(storage=url), 3)
    err = capsys.readouterr().err
    assert failed_on and "Traceback" not in err
    assert err.count("\n") == 1 and err.startswith(f"warning: storage {url}: connection lost"), err
    complete = [t for t in result.trials if t.state == TrialState.COMPLETE]
    assert len(complete) == 4  # as asked: no trial lost, none run twice
    assert len({tuple(sorted(t.params.items())) for t in complete}) == 4
    failed = [t for t in result.trials if t.state == TrialState.FAIL]
    if after:  # the trial had completed: it counts, and is not run again
        assert failed == [] and len(result.trials) == 4 and "had finished and counts" in err
        return
    assert len(failed) == 1 and str(failed[0].system_attrs[RECOVERED_ATTR]).startswith(INTERRUPTED), where
    (retry,) = [t for t in result.trials if t.system_attrs.get("failed_trial") == failed[0].number]
    assert retry.state == TrialState.COMPLETE and failed[0].params.items() <= retry.params.items()
    assert f"trial {failed[0].number} is failed and queued again" in err


def test_a_trial_failed_by_another_worker_meanwhile_is_not_run_twice(tmp_path, monkeypatch, capsys):
    """The database was away past the grace period: another worker failed this worker's trial (stale
    heartbeat) and queued it again; this worker goes on without a copy of its own."""
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    optimize("elsewhere", SPEC, quiet(storage=url), 1)
    original = ReconnectingRDBStorage.set_trial_user_attrs
    done: list[int] = []

    def patched(self, trial_id, attrs):
        if "reward_terms" in attrs and not done:
            done.append(trial_id)
            other = optuna.load_study(study_name="elsewhere", storage=open_storage(url))
            self.set_trial_state_values(trial_id, TrialState.FAIL)
            storage_mod.retry_trial(other, other._storage.get_trial(trial_id))
        return original(self, trial_id, attrs)

    monkeypatch.setattr(ReconnectingRDBStorage, "set_trial_user_attrs", patched)
    result = optimize("elsewhere", SPEC, quiet(storage=url), 2)
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1 and "another worker failed" in err, err
    assert sum(t.state == TrialState.COMPLETE for t in result.trials) == 3
    assert [t.number for t in result.trials if t.system_attrs.get("failed_trial") is not None] != []
    assert len([t for t in result.trials if t.state == TrialState.FAIL]) == 1


# --- reads outside the trials: the export and the atlas, without a server ----------------------------

READS = (
    "get_study_id_from_name",
    "get_study_directions",
    "get_study_user_attrs",
    "get_study_system_attrs",
    "get_trial",
    "get_all_trials",
    "_get_trials",
)


def outage(monkeypatch, calls: float) -> list[str]:
    """From now on the next ``calls`` reads of every ``ReconnectingRDBStorage`` lose their connection
    (``math.inf``: the database stays away); returns the names of the reads that failed."""
    failed: list[str] = []
    for name in READS:
        original = getattr(ReconnectingRDBStorage, name)

        def patched(self, *args, _original=original, _name=name, **kwargs):
            if len(failed) < calls:
                failed.append(_name)
                raise lost()
            return _original(self, *args, **kwargs)

        monkeypatch.setattr(ReconnectingRDBStorage, name, patched)
    return failed


def test_the_export_waits_for_a_database_that_went_away(tmp_path, monkeypatch, capsys):
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    study = optimize("export", SPEC, quiet(storage=url), 2)
    before = export(study, tmp_path / "before", url, plots=False)
    failed = outage(monkeypatch, 3)
    after = export(study, tmp_path / "after", url)  # best.json, pareto.json, trials.csv and the plots
    assert len(failed) == 3
    assert set(before) < set(after) and (tmp_path / "after" / "pareto_front.png").stat().st_size > 0
    assert (tmp_path / "after" / "trials.csv").read_text() == (tmp_path / "before" / "trials.csv").read_text()
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert err.startswith(f"warning: storage {url}: connection lost (server closed the connection"), err
    assert "it answered again after" in err


def test_a_database_away_past_the_timeout_during_the_export_ends_the_sweep_with_one_line(
    tmp_path, monkeypatch, capsys
):
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    real = sweep.export

    def export_after_it_went(*args, **kwargs):
        outage(monkeypatch, math.inf)
        return real(*args, **kwargs)

    monkeypatch.setattr(sweep, "export", export_after_it_went)
    argv = ["--study", "s", "--storage", url, "--n-trials", "1", "--storage-timeout", "0.5"]
    with pytest.raises(SystemExit) as caught:
        sweep.main([*argv, "--out", str(tmp_path / "out"), *FAST])
    err = capsys.readouterr().err
    assert caught.value.code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"error: storage {url} did not answer for 0.5 s"), err
    assert "--storage-timeout 0.5" in err and not (tmp_path / "out" / "best.json").exists()


GRID = atlas_mod.AtlasGrid(vertical=(-1.5, -2.0), horizontal=(0.0,), payload=(140.0,))
ATLAS = ["--vz", "-1.5", "-2.0", "--vx", "0", "--payload", "140", "--duration", str(SHORT), "--no-progress"]


def after_first_cell(monkeypatch, then) -> list[int]:
    """Call ``then()`` once, when the atlas's first cell has run; returns [1] once it was called."""
    real, called = atlas_mod.optimize, []

    def cell(*args, **kwargs):
        study = real(*args, **kwargs)
        if not called:
            called.append(1)
            then()
        return study

    monkeypatch.setattr(atlas_mod, "optimize", cell)
    return called


def test_the_atlas_waits_between_cells_for_a_database_that_went_away(tmp_path, monkeypatch, capsys):
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    template = dataclasses.replace(SPEC, conditions=GRID.base)
    failed: list[str] = []
    after_first_cell(monkeypatch, lambda: failed.extend([""]) or outage(monkeypatch, 3))
    lines: list[str] = []
    studies = atlas_mod.run_atlas("t", GRID, template, quiet(storage=url), 2, log=lines.append)
    err = capsys.readouterr().err
    assert failed and "Traceback" not in err and err.count("\n") == 1, err
    assert "connection lost" in err and "it answered again after" in err
    assert [len(s.trials) for s in studies.values()] == [2, 2]
    assert all(t.state == TrialState.COMPLETE for s in studies.values() for t in s.trials)
    document = atlas_mod.atlas_document("t", GRID, studies, template, url)
    assert [c["n_trials"] for c in document["cells"]] == [2, 2]


def test_a_database_away_past_the_timeout_between_cells_ends_the_atlas_with_one_line(
    tmp_path, monkeypatch, capsys
):
    url, out = f"sqlite:///{tmp_path / 'db.sqlite'}", tmp_path / "atlas"
    after_first_cell(monkeypatch, lambda: outage(monkeypatch, math.inf))
    argv = [*ATLAS, "--n-trials", "1", "--storage", url, "--out", str(out), "--range-points", "0"]
    with pytest.raises(SystemExit) as caught:
        atlas_cli.main([*argv, "--storage-timeout", "0.5"])
    err = capsys.readouterr().err
    assert caught.value.code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"error: storage {url} did not answer for 0.5 s") and "--storage-timeout 0.5" in err
    assert not (out / "atlas.json").exists()


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_the_atlas_storage_timeout_is_checked_before_anything_runs(tmp_path, capsys, value):
    out = tmp_path / "atlas"
    with pytest.raises(SystemExit) as caught:
        atlas_cli.main([*ATLAS, "--n-trials", "1", "--out", str(out), "--storage-timeout", value])
    err = capsys.readouterr().err
    assert caught.value.code == 2 and err.count("\n") == 1 and err.startswith("error: "), err
    assert "storage-timeout" in err or "storage_timeout" in err, err  # the flag, or RunSettings' field
    assert not (out / "journal.log").exists()


# --- a start committed but never confirmed ---------------------------------------------------------


def confirmation_lost(monkeypatch, method: str, when) -> list[int]:
    """Make ``RDBStorage.method`` commit and then lose its connection once, on the first call ``when``
    says, before Optuna (or this package's worker) learns of the trial it started; returns [trial id]."""
    original = getattr(optuna.storages.RDBStorage, method)
    lost_on: list[int] = []

    def patched(self, *args, **kwargs):
        result = original(self, *args, **kwargs)
        if not lost_on and when(*args, **kwargs):
            lost_on.append(result._trial_id if method == "_create_new_trial" else args[0])
            raise lost()
        return result

    monkeypatch.setattr(optuna.storages.RDBStorage, method, patched)
    return lost_on


@pytest.mark.parametrize(
    ("which", "method", "when"),
    [
        ("a new trial", "_create_new_trial", lambda study_id, template=None: template is None),
        (
            "a queued trial",
            "set_trial_state_values",
            lambda trial_id, state, values=None: state.name == "RUNNING",
        ),
    ],
)
def test_a_trial_whose_start_was_not_confirmed_is_failed_by_heartbeat_and_run_again(
    tmp_path, monkeypatch, capsys, which, method, when
):
    """The database committed the trial's start but the worker never heard of it (the connection went
    at that moment): no heartbeat thread ever ran for it, and Optuna fails only trials that have a
    heartbeat. It gets one: the heartbeat check fails it once it is stale and queues it again."""
    url, name = f"sqlite:///{tmp_path / 'db.sqlite'}", "unconfirmed"
    settings = quiet(storage=url, heartbeat_interval=1, grace_period=1)
    optimize(name, SPEC, settings, 0)  # the study, its base queued
    lost_on = confirmation_lost(monkeypatch, method, when)
    optimize(name, SPEC, settings, 2)
    monkeypatch.undo()
    err = capsys.readouterr().err
    assert lost_on and "Traceback" not in err and err.count("\n") == 1, err
    assert "had no heartbeat" in err, err
    time.sleep(2.5)  # past the grace period of the heartbeat it was given (SQLite keeps whole seconds)
    result = optimize(name, SPEC, settings, 1)  # the next trial start fails it and queues it again
    by_id = {t._trial_id: t for t in result.trials}
    unconfirmed = by_id[lost_on[0]]
    assert unconfirmed.state == TrialState.FAIL, which
    (retry,) = [t for t in result.trials if t.system_attrs.get("failed_trial") == unconfirmed.number]
    assert retry.state in (TrialState.WAITING, TrialState.COMPLETE)
    assert not [t for t in result.trials if t.state == TrialState.RUNNING]


# --- a private PostgreSQL cluster, restarted and stopped ---------------------------------------------


def _pg_bin(name: str) -> str | None:
    found = shutil.which(name)
    if found:
        return found
    candidates = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"))
    return candidates[-1] if candidates else None


class Cluster:
    """A PostgreSQL cluster in a temporary folder on a free port (trust login; the URL's password is
    there to be masked)."""

    def __init__(self, folder: Path) -> None:
        self.folder, self.data = folder, folder / "data"
        self.pg_ctl, initdb = _pg_bin("pg_ctl"), _pg_bin("initdb")
        if self.pg_ctl is None or initdb is None:
            pytest.skip("no initdb/pg_ctl (PostgreSQL server binaries) to start a private cluster")
        self.user: list[str] = []
        if os.geteuid() == 0:  # PostgreSQL refuses to run as root
            try:
                pwd.getpwnam("postgres")
            except KeyError:
                pytest.skip("running as root, and no postgres user to run a private cluster as")
            shutil.chown(folder, "postgres")
            self.user = ["runuser", "-u", "postgres", "--"]
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            self.port = probe.getsockname()[1]
        try:
            self._run(initdb, "-D", self.data, "-U", "fllwr", "--auth=trust", "--no-sync")
            self.start()
        except subprocess.CalledProcessError as error:
            why = (error.stderr or b"").decode(errors="replace").strip().splitlines()
            pytest.skip(f"a private PostgreSQL cluster cannot be started: {why[-1] if why else error}")
        with sqlalchemy.create_engine(self.url("postgres"), isolation_level="AUTOCOMMIT").connect() as c:
            c.execute(sqlalchemy.text("CREATE DATABASE fllwr_restart"))

    def url(self, db: str = "fllwr_restart") -> str:
        return f"postgresql://fllwr:s3cret-pw@127.0.0.1:{self.port}/{db}"

    def _run(self, *args) -> None:
        subprocess.run([*self.user, *map(str, args)], check=True, capture_output=True, timeout=60)

    def start(self) -> None:
        options = f"-p {self.port} -k {self.folder} -c listen_addresses=127.0.0.1 -c fsync=off"
        self._run(self.pg_ctl, "-D", self.data, "-o", options, "-l", self.folder / "log", "-w", "start")

    def stop(self, mode: str = "fast") -> None:
        self._run(self.pg_ctl, "-D", self.data, "-m", mode, "-w", "stop")

    def running(self) -> bool:
        return (self.data / "postmaster.pid").exists()


@pytest.fixture(scope="module")
def cluster() -> Cluster:
    pytest.importorskip("psycopg", reason="the PostgreSQL driver (pip install 'psycopg[binary]') is missing")
    folder = Path(tempfile.mkdtemp(prefix="fllwr-pg-"))  # not under pytest's folder: postgres reads it
    try:
        cluster = Cluster(folder)
        yield cluster
        if cluster.running():
            cluster.stop("immediate")
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def complete_trials(url: str, study: str) -> int:
    with sqlalchemy.create_engine(url).connect() as c:
        return c.execute(
            sqlalchemy.text(
                "SELECT count(*) FROM trials JOIN studies USING (study_id) "
                "WHERE study_name = :name AND state = 'COMPLETE'"
            ),
            {"name": study},
        ).scalar_one()


def when_complete(url: str, study: str, n: int, then) -> threading.Thread:
    """Call ``then()`` in a thread once study ``study`` has ``n`` COMPLETE trials."""

    def watch():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            try:
                if complete_trials(url, study) >= n:
                    return then()
            except sqlalchemy.exc.ProgrammingError:
                pass  # no tables yet
            time.sleep(0.02)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def test_a_database_restart_mid_sweep_fails_and_retries_the_running_trial(cluster, monkeypatch, capsys):
    """The server goes down mid-sweep and comes back once the worker is waiting for it: the trials
    committed before stay, the interrupted one is failed and queued again, and the sweep finishes the
    trials it was asked for."""
    url, study, asked = cluster.url(), f"restart-{uuid.uuid4().hex[:8]}", 8
    waiting = threading.Event()
    original = run_mod.fail_interrupted_trial

    def noticed(*args, **kwargs):
        waiting.set()
        return original(*args, **kwargs)

    monkeypatch.setattr(run_mod, "fail_interrupted_trial", noticed)
    restarted, before = threading.Event(), []

    def restart():
        s = optuna.load_study(study_name=study, storage=open_storage(url))
        before.extend(s.get_trials(states=(TrialState.COMPLETE,)))
        cluster.stop()
        assert waiting.wait(60), "the sweep never noticed the database was away"
        time.sleep(0.5)  # a try or two fail while it is down
        cluster.start()
        restarted.set()

    thread = when_complete(url, study, 3, restart)
    result = optimize(study, SPEC, quiet(storage=url, heartbeat_interval=1, grace_period=30), asked)
    thread.join(10)
    assert restarted.is_set()
    err = capsys.readouterr().err
    assert "Traceback" not in err and "s3cret-pw" not in err
    assert err.count("\n") == 1 and "postgresql://fllwr:***@127.0.0.1" in err and "sweep goes on" in err, err
    by_number = {t.number: t for t in result.trials}
    for trial in before:  # nothing committed before is lost
        assert by_number[trial.number].state == TrialState.COMPLETE
        assert by_number[trial.number].values == trial.values
    complete = [t for t in result.trials if t.state == TrialState.COMPLETE]
    assert len(complete) == asked and len({tuple(sorted(t.params.items())) for t in complete}) == asked
    (failed,) = [t for t in result.trials if t.state == TrialState.FAIL]
    assert str(failed.system_attrs[RECOVERED_ATTR]).startswith(INTERRUPTED)
    (retry,) = [t for t in result.trials if t.system_attrs.get("failed_trial") == failed.number]
    assert retry.state == TrialState.COMPLETE and failed.params.items() <= retry.params.items()
    assert not [t for t in result.trials if t.state == TrialState.RUNNING]


def test_a_database_that_stays_away_ends_the_sweep_with_one_line(cluster, capsys, tmp_path):
    url, study, timeout = cluster.url(), f"away-{uuid.uuid4().hex[:8]}", 2
    stopped: list[float] = []

    def stop():
        cluster.stop()
        stopped.append(time.monotonic())

    thread = when_complete(url, study, 2, stop)
    argv = ["--study", study, "--storage", url, "--n-trials", "500", "--storage-timeout", str(timeout)]
    try:
        with pytest.raises(SystemExit) as caught:
            sweep.main([*argv, "--out", str(tmp_path / "out"), *FAST])
        ended = time.monotonic()
    finally:
        thread.join(10)
        if not cluster.running():
            cluster.start()
    err = capsys.readouterr().err
    assert caught.value.code == 2 and stopped, err
    assert err.count("\n") == 1 and "Traceback" not in err and "s3cret-pw" not in err, err
    assert err.startswith(
        f"error: storage postgresql://fllwr:***@127.0.0.1:{cluster.port}/fllwr_restart did not answer for 2."
    )
    assert "--storage-timeout 2" in err
    assert ended - stopped[0] < timeout + 10  # the timeout, a landing and a connection attempt
    assert complete_trials(url, study) >= 2  # what was committed before is there


def test_a_database_restart_between_atlas_cells_is_waited_for(cluster, monkeypatch, capsys, tmp_path):
    """The server goes down as the atlas's first cell ends and comes back a second later: the atlas
    reads and opens the next cell through it and writes its file; nothing committed before is lost."""
    url, prefix, out = cluster.url(), f"atlas-{uuid.uuid4().hex[:8]}", tmp_path / "atlas"
    restarted = threading.Event()

    def restart_soon():
        cluster.stop()
        threading.Timer(1.0, lambda: (cluster.start(), restarted.set())).start()

    after_first_cell(monkeypatch, restart_soon)
    argv = [*ATLAS, "--n-trials", "2", "--storage", url, "--prefix", prefix, "--range-points", "0"]
    try:
        atlas_cli.main([*argv, "--out", str(out)])
    finally:
        restarted.wait(30)
        if not cluster.running():
            cluster.start()
    err = capsys.readouterr().err
    assert restarted.is_set() and "Traceback" not in err and "s3cret-pw" not in err, err
    assert err.count("\n") == 1 and "postgresql://fllwr:***@127.0.0.1" in err and "answered again" in err, err
    atlas = json.loads((out / "atlas.json").read_text())
    assert [c["n_trials"] for c in atlas["cells"]] == [2, 2]
