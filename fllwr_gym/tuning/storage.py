"""Where studies live, and how a dead worker's trial is failed and retried.

* No ``--storage`` (or a file path): an embedded journal file, :data:`DEFAULT_JOURNAL`
  (``JournalStorage(JournalFileBackend(path))``): no server, safe for several worker processes on one
  machine (the file is locked for each append; a lock left by a killed worker is broken after
  :data:`JOURNAL_LOCK_GRACE` seconds). Keep it on a local disk, not NFS.
* ``postgresql://user:password@host:port/db`` (or any SQLAlchemy URL): ``RDBStorage`` with heartbeats
  (``heartbeat_interval``, ``grace_period``) and ``RetryHeartbeatStaleTrialCallback``: a trial whose
  worker stopped beating for ``grace_period`` seconds is failed by the next worker that starts a trial,
  and a copy of it (same parameters, ``system_attrs["failed_trial"]`` = the failed number) is queued.

The journal storage has no heartbeat: a SIGKILLed worker leaves its trial RUNNING for ever. Every worker
here records who runs a trial (:data:`WORKER_ATTR`: host, pid and the process's start time, so a reused
pid does not pass for the dead worker) as the trial's first user attribute, and
:func:`recover_dead_workers` (run when a worker starts and after each of its trials) fails the RUNNING
trials of this host whose process is gone and queues them again (:func:`retry_trial`), recorded as
``RetryHeartbeatStaleTrialCallback`` records a retry on the RDB storage.
Several workers may recover at once: the storage lets only one of them fail a trial, and only that one
queues the retry.
"""

from __future__ import annotations

import datetime
import os
import socket
import warnings
from pathlib import Path

import optuna
from optuna.exceptions import UpdateFinishedTrialError
from optuna.storages import BaseStorage, JournalStorage, RDBStorage, RetryHeartbeatStaleTrialCallback
from optuna.storages.journal import JournalFileBackend, JournalFileSymlinkLock
from optuna.trial import TrialState

__all__ = [
    "DEFAULT_JOURNAL",
    "WORKER_ATTR",
    "describe_storage",
    "has_heartbeat",
    "open_storage",
    "process_alive",
    "recover_dead_workers",
    "retry_trial",
    "worker_identity",
]

DEFAULT_JOURNAL = Path("runs/sweeps/journal.log")
"""The embedded default storage: one journal file for every sweep and atlas study."""
JOURNAL_LOCK_GRACE = 5
"""Seconds after which a journal lock is taken as left by a dead worker and broken (Optuna's default is
30 s; an append holds the lock for milliseconds, and a worker SIGKILLed while appending leaves it)."""
WORKER_ATTR = "worker"
"""User attribute of each trial: ``{"host", "pid", "start"}`` of the process that runs it."""
RECOVERED_ATTR = "recovered"
"""System attribute set on a trial failed by :func:`recover_dead_workers` (why, and by whom)."""


def describe_storage(url: str | Path | None) -> str:
    """The storage a ``--storage`` value names, as a string (journal path or URL)."""
    return str(DEFAULT_JOURNAL if url is None else url)


def _is_url(url: str) -> bool:
    return "://" in url


def open_storage(
    url: str | Path | None = None,
    *,
    heartbeat_interval: int = 10,
    grace_period: int = 30,
    max_retry: int | None = 3,
) -> BaseStorage:
    """The storage named by ``url``: None → :data:`DEFAULT_JOURNAL`; a path → that journal file; an
    SQLAlchemy URL (``postgresql://...``) → ``RDBStorage`` with heartbeats and retries of stale trials
    (``max_retry`` retries of one trial at most; None: no limit)."""
    target = describe_storage(url)
    if not _is_url(target):
        path = Path(target)
        path.parent.mkdir(parents=True, exist_ok=True)
        lock = JournalFileSymlinkLock(str(path), grace_period=JOURNAL_LOCK_GRACE)
        return JournalStorage(JournalFileBackend(str(path), lock_obj=lock))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # heartbeats: "experimental"
        return RDBStorage(
            target,
            engine_kwargs={"pool_pre_ping": True},
            heartbeat_interval=heartbeat_interval,
            grace_period=grace_period,
            heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=max_retry),
        )


def has_heartbeat(storage: BaseStorage) -> bool:
    return optuna.storages._heartbeat.is_heartbeat_enabled(storage)


def _start_ticks(pid: int) -> int | None:
    """The process's start time in clock ticks since boot (Linux ``/proc/PID/stat`` field 22)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat.rsplit(")", 1)[1].split()[19])


def worker_identity(pid: int | None = None) -> dict[str, object]:
    pid = os.getpid() if pid is None else pid
    return {"host": socket.gethostname(), "pid": pid, "start": _start_ticks(pid)}


def process_alive(identity: dict[str, object]) -> bool | None:
    """Is the worker ``identity`` names still running? None where it runs on another host."""
    if identity.get("host") != socket.gethostname():
        return None
    pid = int(identity["pid"])
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # exists, another user's
    start = identity.get("start")
    return start is None or _start_ticks(pid) == start


def recover_dead_workers(
    study: optuna.Study, *, max_retry: int | None = 3, stale_after: float | None = None
) -> list[int]:
    """Fail the RUNNING trials whose worker died and queue each again; returns the failed numbers.

    A trial counts as orphaned when its :data:`WORKER_ATTR` names a process of this host that no longer
    runs, or, with ``stale_after`` [s], when it names no worker or one on another host and started more
    than ``stale_after`` seconds ago. Storages with heartbeats do this themselves: nothing is done there.
    """
    storage = study._storage
    if has_heartbeat(storage):
        return []
    me = worker_identity()
    failed: list[int] = []
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        identity = trial.user_attrs.get(WORKER_ATTR)
        alive = process_alive(identity) if isinstance(identity, dict) else None
        if alive is None:
            start = trial.datetime_start
            age = (datetime.datetime.now(start.tzinfo) - start).total_seconds() if start else 0.0
            if stale_after is None or age < stale_after:
                continue
            why = f"no live worker known; RUNNING for {age:.0f} s > {stale_after} s"
        elif alive:
            continue
        else:
            why = f"worker {identity['host']}:{identity['pid']} is gone"
        try:
            storage.set_trial_system_attr(trial._trial_id, RECOVERED_ATTR, f"{why} (recovered by {me})")
            storage.set_trial_state_values(trial._trial_id, TrialState.FAIL)
        except UpdateFinishedTrialError:
            continue  # another worker recovered it first (or it finished after all)
        failed.append(trial.number)
        retry_trial(study, storage.get_trial(trial._trial_id), max_retry=max_retry)
    return failed


def retry_trial(study: optuna.Study, trial: optuna.trial.FrozenTrial, *, max_retry: int | None = 3) -> bool:
    """Queue a copy of a failed trial (its parameters and user attributes, less the dead worker's
    identity), recorded as ``RetryHeartbeatStaleTrialCallback`` does (``failed_trial``,
    ``retry_history``). Returns False where ``max_retry`` retries of it have been made already."""
    system_attrs = {"failed_trial": trial.number, "retry_history": [], **trial.system_attrs}
    system_attrs.pop(RECOVERED_ATTR, None)
    system_attrs["retry_history"] = [*system_attrs["retry_history"], trial.number]
    if max_retry is not None and len(system_attrs["retry_history"]) > max_retry:
        return False
    study.add_trial(
        optuna.create_trial(
            state=TrialState.WAITING,
            params=trial.params,
            distributions=trial.distributions,
            user_attrs={k: v for k, v in trial.user_attrs.items() if k != WORKER_ATTR},
            system_attrs=system_attrs,
        )
    )
    return True
