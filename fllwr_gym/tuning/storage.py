"""Where studies live, and how a dead worker's trial is failed and retried.

* No ``--storage`` (or a file path): an embedded journal file, :data:`DEFAULT_JOURNAL`
  (``JournalStorage(JournalFileBackend(path))`` on the path made absolute): no server, safe for several
  worker processes on one machine (the file is locked for each append; a lock left by a killed worker is
  broken after :data:`JOURNAL_LOCK_GRACE` seconds, and a lock that stays taken ends the wait with a
  one-line error naming it). Keep it on a local disk, not NFS.
* ``postgresql://user:password@host:port/db`` (or any SQLAlchemy URL): ``RDBStorage`` with heartbeats
  (``heartbeat_interval``, ``grace_period``) and ``RetryHeartbeatStaleTrialCallback``: a trial whose
  worker stopped beating for ``grace_period`` seconds is failed by the next worker that starts a trial,
  and a copy of it (same parameters, ``system_attrs["failed_trial"]`` = the failed number) is queued.
  A database that stops answering (a restart, a failover) is waited for, trying again with a doubling
  pause (:data:`BACKOFF`, :func:`retry_with_backoff`), for :data:`STORAGE_TIMEOUT` seconds at most
  (``--storage-timeout``); the trial running then is failed and queued again once it answers
  (:func:`fail_interrupted_trial`), and the sweep goes on. Reads outside the trials (a sweep's export,
  an atlas between its cells) wait the same way (:class:`WaitingStorage`). A trial whose start the
  database committed but never confirmed has no heartbeat for Optuna to find stale: it is given one
  (:func:`give_heartbeats`, when a worker starts and after a lost connection) and so is failed and
  queued again once that is ``grace_period`` seconds old. A database away for longer ends the sweep
  (or the atlas) with a one-line :class:`StorageUnavailableError` naming it (password hidden) and the
  wait.

The journal file survives torn writes (:class:`SafeJournalFileBackend`): a record cut short (a worker
killed mid-append, a full disk) is found when the journal is opened and before each append, and
repaired: the cut bytes go to ``JOURNAL.torn-<UTC time>`` next to it, every complete record stays
(:func:`repair_journal`). Any other damage (a changed byte, a line that is no record, a copied
CREATE_TRIAL line, an empty file) is refused with a one-line error naming its byte offset, the file
left as it was: ``fllwr repair-journal`` writes a repaired copy in which every intact trial keeps its
number and values (:mod:`fllwr_gym.tuning.journal`). An append that fails (``OSError``, e.g. errno 28,
no space left) is cut back to the bytes before it and raises :class:`JournalWriteError` with a one-line
message: what was written before stays readable.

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

import abc
import datetime
import logging
import os
import re
import socket
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import optuna
from optuna.exceptions import UpdateFinishedTrialError
from optuna.storages import BaseStorage, JournalStorage, RDBStorage, RetryHeartbeatStaleTrialCallback
from optuna.storages.journal import JournalFileBackend
from optuna.storages.journal._file import BaseJournalFileLock
from optuna.trial import TrialState

from fllwr_gym.errors import UserError
from fllwr_gym.tuning import journal
from fllwr_gym.tuning.journal import JournalDamagedError, JournalLock, JournalLockError

__all__ = [
    "DEFAULT_JOURNAL",
    "WORKER_ATTR",
    "JournalDamagedError",
    "JournalLockError",
    "JournalWriteError",
    "ReconnectingRDBStorage",
    "SafeJournalFileBackend",
    "StorageError",
    "StorageUnavailableError",
    "WaitingStorage",
    "backend_of",
    "connection_lost",
    "database_error",
    "describe_storage",
    "error_chain",
    "fail_interrupted_trial",
    "give_heartbeats",
    "has_heartbeat",
    "mask_password",
    "open_storage",
    "process_alive",
    "recover_dead_workers",
    "repair_journal",
    "retried",
    "retry_trial",
    "retry_with_backoff",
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
"""System attribute set on a trial failed by :func:`recover_dead_workers` or
:func:`fail_interrupted_trial` (why, and by whom)."""
STORAGE_TIMEOUT = 120.0
"""Seconds a sweep or an atlas waits for a database that stopped answering (a restart, a failover)
before it ends with a one-line :class:`StorageUnavailableError` (``--storage-timeout``)."""
BACKOFF = (0.1, 5.0)
"""First and longest pause [s] between tries to reach a database that stopped answering (each pause
twice the one before)."""
CONNECT_TIMEOUT = 10
"""Seconds a PostgreSQL connection attempt may take (libpq's ``connect_timeout``; its default waits for
ever on a host that went away), unless the URL sets it."""
INTERRUPTED = "connection to the storage lost"
"""How :data:`RECOVERED_ATTR` of a trial failed by :func:`fail_interrupted_trial` begins."""


TORN_SUFFIX = ".torn-"
"""A repaired journal's damaged bytes go to ``JOURNAL.torn-<UTC time>`` beside it."""


class StorageError(UserError):
    """A storage that cannot be opened (unreachable server, bad URL, missing driver); the message
    names it, password hidden."""


class StorageUnavailableError(StorageError):
    """A database that stopped answering and did not answer again within the timeout; the message names
    it (password hidden) and how long it was waited for."""


class JournalWriteError(UserError, OSError):
    """An append to the journal failed (a full disk, a read-only file system); the records written
    before it are intact. ``errno`` is the underlying error's."""


@contextmanager
def _locked(lock: BaseJournalFileLock) -> Iterator[None]:
    lock.acquire()
    try:
        yield
    finally:
        lock.release()


def _write_all(fd: int, data: bytes) -> None:
    """Write all of ``data`` to ``fd`` (``os.write`` may write less than asked)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def repair_journal(path: str | Path, *, locked: bool = False) -> Path | None:
    """Mend the journal file ``path`` if a record in it was cut short (a kill or a full disk
    mid-append); returns the file the cut bytes were moved to (``path.torn-<UTC time>``, one fragment a
    line), or None where nothing was torn. :class:`~fllwr_gym.tuning.journal.JournalDamagedError`, the
    file unchanged, for any other damage (see :mod:`fllwr_gym.tuning.journal`).

    Every complete record is kept, in order, including one appended onto a torn line (that is what
    Optuna's own writer does, unaware of the torn bytes; no process could read past them, so no trial
    number counted them). A torn last line is cut off in place; a torn line inside the file rewrites it
    (a new file renamed over the old one). Takes the journal's lock unless ``locked`` (the caller holds
    it)."""
    path = Path(path)
    if not locked:
        with _locked(JournalLock(path, grace_period=JOURNAL_LOCK_GRACE)):
            return repair_journal(path, locked=True)
    journal.check_empty(path)
    data = path.read_bytes() if path.exists() else b""
    lines = journal.scan(data)
    journal.check(path, lines)
    kept = [line.raw for line in lines if line.kind == "record"]
    damaged = [line.raw for line in lines if line.kind == "torn"]
    good = b"".join(line + b"\n" for line in kept)
    if not damaged:
        if data != good:  # a complete last record that lacks only its newline
            with open(path, "ab") as f:
                f.write(b"\n")
                f.flush()
                os.fsync(f.fileno())
        return None
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%dT%H%M%S.%fZ")
    aside = path.with_name(path.name + TORN_SUFFIX + stamp)
    with open(aside, "xb") as f:
        f.write(b"\n".join(damaged) + b"\n")
        f.flush()
        os.fsync(f.fileno())
    if data.startswith(good):  # only the last line was torn
        os.truncate(path, len(good))
    else:
        tmp = path.with_name(path.name + ".repair")
        with open(tmp, "wb") as f:
            f.write(good)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    _fsync_dir(path.parent)
    warnings.warn(
        f"journal {path}: {len(damaged)} torn record(s) repaired, {len(kept)} complete records kept; "
        f"the damaged bytes are in {aside}",
        stacklevel=2,
    )
    return aside


DEFERRED_OPS = frozenset({5, 7, 8, 9})
"""Journal operations appended without an ``fsync`` of their own (``SET_TRIAL_PARAM``,
``SET_TRIAL_INTERMEDIATE_VALUE``, ``SET_TRIAL_USER_ATTR``, ``SET_TRIAL_SYSTEM_ATTR``): a running trial's
details, made durable by the next durable operation (an ``fsync`` flushes the whole file), at the latest
its trial's end (``SET_TRIAL_STATE_VALUES``). A killed process loses none of them (they are in the
operating system's cache); a power cut before the trial ends loses at most that running trial's, which
the journal check then sees as a torn or missing record of a trial still RUNNING."""


class SafeJournalFileBackend(JournalFileBackend):
    """Optuna's ``JournalFileBackend`` on the journal's absolute path, locked by
    :class:`~fllwr_gym.tuning.journal.JournalLock`, that checks the journal when opened and mends a
    torn one then and before each append (:func:`repair_journal`), writes each record with its checksum
    and leaves no torn record itself: an append that fails is cut back to the journal's previous size
    and raises :class:`JournalWriteError`. Only appends holding an operation outside
    :data:`DEFERRED_OPS` are synced to disk (a trial's creation, state and end; the study's records): a
    sweep's trial costs 2-3 durable writes, not one per parameter and metric. ``repaired``: where the
    damage found on opening went (None: there was none)."""

    def __init__(self, file_path: str | Path, lock_obj: BaseJournalFileLock | None = None) -> None:
        path = Path(file_path).resolve()
        lock_obj = lock_obj or JournalLock(path, grace_period=JOURNAL_LOCK_GRACE)
        self._path = path
        with _locked(lock_obj):
            journal.check_empty(path)
            try:
                super().__init__(str(path), lock_obj=lock_obj)  # creates a missing journal
            except OSError as error:
                raise StorageError(f"journal {path} cannot be created: {error.strerror or error}") from None
            self.repaired = repair_journal(path, locked=True)

    def _torn_tail(self) -> bool:
        with open(self._path, "rb") as f:
            if f.seek(0, os.SEEK_END) == 0:
                return False
            f.seek(-1, os.SEEK_END)
            return f.read(1) != b"\n"

    def append_logs(self, logs: list[dict[str, Any]]) -> None:
        data = b"".join(journal.encode(log) for log in logs)
        with _locked(self._lock):
            if self._torn_tail():
                repair_journal(self._path, locked=True)
            try:
                fd = os.open(self._path, os.O_WRONLY | os.O_APPEND)
            except OSError as error:
                raise JournalWriteError(
                    f"journal {self._path} cannot be written: {error.strerror or error}"
                ) from None
            try:
                size = os.fstat(fd).st_size
                try:
                    _write_all(fd, data)
                    if any(log.get("op_code") not in DEFERRED_OPS for log in logs):
                        os.fsync(fd)
                except OSError as error:
                    try:
                        os.ftruncate(fd, size)
                    except OSError:
                        pass  # still torn: the next open or append repairs it
                    reason = os.strerror(error.errno) if error.errno else str(error)
                    failure = JournalWriteError(
                        f"journal {self._path}: {reason} (errno {error.errno}) while appending a "
                        "record; every record before it is kept: free the disk and run again to resume"
                    )
                    failure.errno = error.errno
                    raise failure from error
            finally:
                os.close(fd)


_USERINFO_PASSWORD = re.compile(r"(://[^/?#@:]*:).*(@)")  # to the last @: a password may hold / ? # @
_QUERY_PASSWORD = re.compile(r"([?&;](?:ssl)?pass(?:word|wd)?=)[^&#;]*", re.IGNORECASE)
_DSN_PASSWORD = re.compile(r"(\b(?:ssl)?password\s*=\s*)('(?:[^'\\]|\\.)*'|\S+)", re.IGNORECASE)


def mask_password(text: str) -> str:
    """``text`` with every password a libpq or SQLAlchemy connection string may hold replaced by ``***``:
    ``user:PASSWORD@host`` (several hosts too), ``?password=``/``&sslpassword=`` in the query, and
    ``password=...`` of a ``key=value`` connection string (quoted or not)."""
    text = _USERINFO_PASSWORD.sub(r"\1***\2", text)
    text = _QUERY_PASSWORD.sub(r"\1***", text)
    return _DSN_PASSWORD.sub(r"\1***", text)


def describe_storage(url: str | Path | None) -> str:
    """The storage a ``--storage`` value names, as a string to print or save (journal path or URL, every
    password in it replaced by ``***``, :func:`mask_password`)."""
    target = str(DEFAULT_JOURNAL if url is None else url)
    return mask_password(target)


def _is_url(url: str) -> bool:
    return "://" in url


def error_chain(error: BaseException | None) -> Iterator[BaseException]:
    """``error`` and the errors it was raised from or while handling (``__cause__``, ``__context__``)."""
    seen: set[int] = set()
    todo = [error]
    while todo:
        error = todo.pop(0)
        if error is None or id(error) in seen:
            continue
        seen.add(id(error))
        yield error
        todo += [error.__cause__, error.__context__]


def _is_lost(error: BaseException) -> bool:
    from sqlalchemy import exc

    if isinstance(error, (exc.OperationalError, exc.InterfaceError, exc.DisconnectionError)):
        return True
    if isinstance(error, exc.DBAPIError) and error.connection_invalidated:
        return True
    kind = type(error)  # a driver's own error that SQLAlchemy did not wrap
    return kind.__name__ in ("OperationalError", "InterfaceError") and kind.__module__.startswith("psycopg")


def connection_lost(error: BaseException) -> bool:
    """Whether ``error``, or an error it was raised from or while handling, is a lost or refused database
    connection (SQLAlchemy's ``OperationalError``, ``InterfaceError`` or an invalidated connection; what
    psycopg raises while a server restarts, shuts down or is unreachable). Optuna wraps it in a
    ``StorageInternalError``, and may raise something else while handling that (Optuna 5.1: an
    ``UnboundLocalError``), so the whole chain is looked at."""
    return any(_is_lost(e) for e in error_chain(error))


def database_error(error: BaseException) -> str:
    """The first line of the database's own message in ``error``'s chain (else of ``error``), passwords
    hidden."""
    from sqlalchemy import exc

    found = next((e for e in error_chain(error) if isinstance(e, exc.DBAPIError)), None)
    text = str(found.orig if found is not None and found.orig is not None else error).strip()
    return mask_password(" ".join(text.splitlines()[0].split()) if text else type(error).__name__)


T = TypeVar("T")


def retry_with_backoff(
    operation: Callable[[], T],
    *,
    timeout: float,
    what: str,
    since: float | None = None,
    transient: Callable[[BaseException], bool] = connection_lost,
    backoff: tuple[float, float] = BACKOFF,
    sleep: Callable[[float], None] = time.sleep,
    clock: Callable[[], float] = time.monotonic,
) -> T:
    """``operation()``, called again after each failure that ``transient`` says is a lost connection,
    with pauses of ``backoff[0]``, twice that, ... at most ``backoff[1]`` seconds, until ``timeout``
    seconds after ``since`` (a ``clock()`` time; default: the first call): then
    :class:`StorageUnavailableError`, one line naming ``what`` (the storage), how long it was waited
    for and the database's last error. Any other error is raised at once."""
    start = clock() if since is None else since
    pause = backoff[0]
    while True:
        try:
            return operation()
        except Exception as error:
            if not transient(error):
                raise
            waited = clock() - start
            if waited >= timeout:
                raise StorageUnavailableError(
                    f"storage {what} did not answer for {waited:.1f} s after its connection was lost "
                    f"(last: {database_error(error)}); the trials it holds are kept: run again once it "
                    f"is back (--storage-timeout {timeout:g} is how long a run waits for it)"
                ) from None
            sleep(min(pause, timeout - waited))
            pause = min(2 * pause, backoff[1])


_READS = (
    "get_study_id_from_name",
    "get_study_name_from_id",
    "get_study_directions",
    "get_study_user_attrs",
    "get_study_system_attrs",
    "get_all_studies",
    "get_trial",
    "get_all_trials",
    "get_n_trials",
    "get_best_trial",
    "get_trial_id_from_study_id_trial_number",
    "get_trial_number_from_id",
    "get_trial_param",
    "get_trial_params",
    "get_trial_user_attrs",
    "get_trial_system_attrs",
)
_WRITES = (
    "create_new_study",
    "delete_study",
    "set_study_user_attr",
    "set_study_system_attr",
    "create_new_trial",
    "set_trial_param",
    "set_trial_state_values",
    "set_trial_intermediate_value",
    "set_trial_user_attr",
    "set_trial_system_attr",
    "remove_session",
)


class WaitingStorage(BaseStorage):
    """``storage`` (as ``optuna.load_study`` wraps it: an ``RDBStorage`` behind Optuna's cache) whose
    reads wait for a database that stopped answering: tried again with :func:`retry_with_backoff`
    (:data:`BACKOFF`) for ``timeout`` seconds, then :class:`StorageUnavailableError` naming ``what``;
    a read that waited says so in one line on stderr. Writes are passed on once: one whose commit was
    lost with the connection cannot be told from one that never arrived. What a sweep's results are
    read through (its export and summary) and what an atlas reads its studies through."""

    def __init__(self, storage: BaseStorage, *, timeout: float, what: str) -> None:
        self.storage = optuna.storages.get_storage(storage)
        self.timeout, self.what = timeout, what

    def _read(self, operation: Callable[[], T]) -> T:
        lost: list[BaseException] = []

        def transient(error: BaseException) -> bool:
            if connection_lost(error):
                lost.append(error)
                return True
            return False

        since = time.monotonic()
        result = retry_with_backoff(operation, timeout=self.timeout, what=self.what, transient=transient)
        if lost:
            print(
                f"warning: storage {self.what}: connection lost ({database_error(lost[0])}); it answered "
                f"again after {time.monotonic() - since:.1f} s; the run goes on",
                file=sys.stderr,
                flush=True,
            )
        return result


def _waiting(name: str) -> Callable[..., Any]:
    def read(self: WaitingStorage, *args: Any, **kwargs: Any) -> Any:
        operation = getattr(self.storage, name)
        return self._read(lambda: operation(*args, **kwargs))

    read.__name__, read.__qualname__ = name, f"WaitingStorage.{name}"
    return read


def _passed(name: str) -> Callable[..., Any]:
    def write(self: WaitingStorage, *args: Any, **kwargs: Any) -> Any:
        return getattr(self.storage, name)(*args, **kwargs)

    write.__name__, write.__qualname__ = name, f"WaitingStorage.{name}"
    return write


for _name in _READS:
    setattr(WaitingStorage, _name, _waiting(_name))
for _name in _WRITES:
    setattr(WaitingStorage, _name, _passed(_name))
abc.update_abstractmethods(WaitingStorage)


def _engine_kwargs(url: str) -> dict[str, Any]:
    """SQLAlchemy engine options: a pooled connection that a server restart closed is tested and
    replaced before use (``pool_pre_ping``); PostgreSQL connection attempts give up after
    :data:`CONNECT_TIMEOUT` seconds unless the URL says otherwise."""
    kwargs: dict[str, Any] = {"pool_pre_ping": True}
    if url.startswith("postgresql") and "connect_timeout" not in url:
        kwargs["connect_args"] = {"connect_timeout": CONNECT_TIMEOUT}
    return kwargs


def _not_fallback_noise(record: logging.LogRecord) -> bool:
    """Drop Optuna's warning that a trial query failed and a slower one is tried (a many-line message
    holding the SQL, logged on a lost connection too; the slower query's error is what counts)."""
    return not record.getMessage().startswith("Caught an error from sqlalchemy")


class ReconnectingRDBStorage(RDBStorage):
    """``RDBStorage`` that remembers the trial this process started last (``started``: its id, for
    :func:`fail_interrupted_trial`) and whose heartbeat skips a beat on a lost connection, where
    Optuna's heartbeat thread would end with a traceback (the trial's worker sees the loss itself).
    Optuna's many-line warning on a failed trial query (:func:`_not_fallback_noise`) is not logged."""

    started: int | None = None

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        logging.getLogger(RDBStorage.__module__).addFilter(_not_fallback_noise)  # once: a set
        super().__init__(*args, **kwargs)

    def _create_new_trial(
        self, study_id: int, template_trial: optuna.trial.FrozenTrial | None = None
    ) -> optuna.trial.FrozenTrial:
        trial = super()._create_new_trial(study_id, template_trial)
        if template_trial is None or template_trial.state == TrialState.RUNNING:
            self.started = trial._trial_id
        return trial

    def set_trial_state_values(self, trial_id: int, state: TrialState, values: Any = None) -> bool:
        updated = super().set_trial_state_values(trial_id, state, values)
        if updated and state == TrialState.RUNNING:  # a queued trial taken
            self.started = trial_id
        return updated

    def set_trial_user_attrs(self, trial_id: int, attrs: Mapping[str, Any]) -> None:
        """Every item of ``attrs`` as a user attribute of trial ``trial_id``, in one transaction: a
        trial's metrics are one commit, where ``set_trial_user_attr`` commits each (a round trip to the
        database and a commit apiece); on PostgreSQL one upsert statement for them all. All or none are
        written, as the commit goes."""
        import json

        from optuna.storages._rdb import models
        from optuna.storages._rdb.storage import _create_scoped_session

        write = getattr(self, "_set_trial_attr_without_commit", None)
        if write is None:  # pragma: no cover - another Optuna: one commit each
            for key, value in attrs.items():
                self.set_trial_user_attr(trial_id, key, value)
            return
        with _create_scoped_session(self.scoped_session, True) as session:
            if self.engine.name != "postgresql" or not attrs:
                for key, value in attrs.items():
                    write(session, models.TrialUserAttributeModel, trial_id, key, value)
                return
            from sqlalchemy.dialects import postgresql

            trial = models.TrialModel.find_or_raise_by_id(trial_id, session)
            self.check_trial_is_updatable(trial_id, trial.state)
            rows = [{"trial_id": trial_id, "key": k, "value_json": json.dumps(v)} for k, v in attrs.items()]
            insert = postgresql.insert(models.TrialUserAttributeModel).values(rows)
            session.execute(
                insert.on_conflict_do_update(
                    index_elements=["trial_id", "key"], set_={"value_json": insert.excluded.value_json}
                )
            )

    def record_heartbeat(self, trial_id: int) -> None:
        try:
            super().record_heartbeat(trial_id)
        except Exception as error:
            if not connection_lost(error):
                raise

    def beat_unbeaten(self, study_id: int) -> list[int]:
        """Record a heartbeat now for each RUNNING trial of the study that has none (a lost connection
        errors from here); returns their ids. Every worker here beats from its trial's start on, so a
        trial without a heartbeat is one whose start the database committed but never confirmed to its
        worker, or one whose worker is between its start and its first beat (it beats anyway)."""
        from optuna.storages._rdb import models
        from optuna.storages._rdb.storage import _create_scoped_session

        with _create_scoped_session(self.scoped_session) as session:
            rows = (
                session.query(models.TrialModel.trial_id)
                .filter(models.TrialModel.study_id == study_id)
                .filter(models.TrialModel.state == TrialState.RUNNING)
                .filter(~models.TrialModel.heartbeats.any())
                .all()
            )
        ids = [row[0] for row in rows]
        for trial_id in ids:
            RDBStorage.record_heartbeat(self, trial_id)
        return ids


def backend_of(storage: BaseStorage) -> BaseStorage:
    """The storage behind Optuna's cache (``optuna.load_study`` wraps an ``RDBStorage`` in one), or
    ``storage`` itself."""
    return getattr(storage, "_backend", storage)


def retried(study: optuna.Study, number: int) -> bool:
    """Whether a retry of trial ``number`` is queued (or run) already."""
    return any(
        t.system_attrs.get("retry_history", [])[-1:] == [number] for t in study.get_trials(deepcopy=False)
    )


def give_heartbeats(study: optuna.Study) -> list[int]:
    """Give each RUNNING trial of ``study`` that has no heartbeat record one now
    (:meth:`ReconnectingRDBStorage.beat_unbeaten`); returns their numbers. Optuna fails only a trial
    whose heartbeat went stale: one whose start the database committed while the connection went,
    before its worker heard of it, never had one and would stay RUNNING for ever; now it is failed and
    queued again (``RetryHeartbeatStaleTrialCallback``) by the first trial start ``grace_period``
    seconds later, unless a worker beats it. Nothing is done on other storages."""
    backend = backend_of(study._storage)
    if not isinstance(backend, ReconnectingRDBStorage):
        return []
    return [backend.get_trial(trial_id).number for trial_id in backend.beat_unbeaten(study._study_id)]


def fail_interrupted_trial(
    study: optuna.Study, *, max_retry: int | None = 3
) -> optuna.trial.FrozenTrial | None:
    """After this process lost its database connection inside a trial, once the database answers: the
    trial it started last (:class:`ReconnectingRDBStorage`), as stored now, and, if that is still
    RUNNING, failed first (:data:`RECOVERED_ATTR` = :data:`INTERRUPTED`) and queued again
    (:func:`retry_trial`). A trial that was COMPLETE before the loss stays as it is (its result counts;
    no copy is run); one that another worker failed meanwhile (heartbeat) was queued again by it. Safe
    to call again when the connection drops while it runs. None: this process started no trial."""
    storage = study._storage
    trial_id = getattr(backend_of(storage), "started", None)
    if trial_id is None:
        return None
    trial = storage.get_trial(trial_id)
    if trial.state == TrialState.RUNNING:
        try:
            storage.set_trial_system_attr(
                trial_id, RECOVERED_ATTR, f"{INTERRUPTED} (recovered by {worker_identity()})"
            )
            storage.set_trial_state_values(trial_id, TrialState.FAIL)
        except UpdateFinishedTrialError:
            pass  # another worker failed it first (a stale heartbeat) and queued it again
        trial = storage.get_trial(trial_id)
    ours = str(trial.system_attrs.get(RECOVERED_ATTR, "")).startswith(INTERRUPTED)
    if trial.state == TrialState.FAIL and ours and not retried(study, trial.number):
        retry_trial(study, trial, max_retry=max_retry)
    return trial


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
    target = str(DEFAULT_JOURNAL if url is None else url)
    if not _is_url(target):
        path = Path(target).expanduser().resolve()
        if path.is_dir():
            raise StorageError(
                f"storage {target} is a folder; name a journal file in it ({path / 'journal.log'})"
            )
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise StorageError(
                f"storage {target}: its folder cannot be created ({error.strerror or error})"
            ) from None
        if path.exists() and not os.access(path, os.R_OK | os.W_OK):
            raise StorageError(f"storage {target} is not readable and writable by this user")
        return JournalStorage(SafeJournalFileBackend(path))
    from sqlalchemy.exc import SQLAlchemyError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # heartbeats
            return ReconnectingRDBStorage(
                target,
                engine_kwargs=_engine_kwargs(target),
                heartbeat_interval=heartbeat_interval,
                grace_period=grace_period,
                heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=max_retry),
            )
    except ImportError as error:
        raise StorageError(
            f"storage {describe_storage(target)}: its driver is not installed ({error}); "
            'pip install -e ".[postgres]"'
        ) from error
    except SQLAlchemyError as error:
        first = mask_password(str(getattr(error, "orig", None) or error).strip().splitlines()[0])
        raise StorageError(f"storage {describe_storage(target)} cannot be opened: {first}") from error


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
