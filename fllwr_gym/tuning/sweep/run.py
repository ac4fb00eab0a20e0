"""Running a sweep: the progress line, worker processes and their recovery, :func:`optimize`."""

from __future__ import annotations

import functools
import multiprocessing
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import optuna
from optuna.exceptions import UpdateFinishedTrialError
from optuna.trial import FrozenTrial, TrialState

from fllwr_gym.errors import UserError
from fllwr_gym.tuning.storage import (
    RECOVERED_ATTR,
    WORKER_ATTR,
    StorageError,
    WaitingStorage,
    connection_lost,
    database_error,
    describe_storage,
    error_chain,
    fail_interrupted_trial,
    give_heartbeats,
    has_heartbeat,
    recover_dead_workers,
    retried,
    retry_with_backoff,
    worker_identity,
)
from fllwr_gym.tuning.sweep.results import feasible, weakest_margin
from fllwr_gym.tuning.sweep.spec import (
    LandingObjective,
    RunSettings,
    SweepError,
    SweepSpec,
    open_study,
    worker_sampler,
)

COMPILE_NOTE = "the first trial waits for numba to compile the control loop (about 10 s once; cached after)"
"""Measured: 18.7 s for trial 0 of a fresh worktree's first sweep on a loaded 2-core machine, 0.2-0.6 s
per trial after."""


class Progress:
    """A sweep's progress on ``stream`` (default: stderr). On a terminal: a tqdm bar with the feasible
    count. Elsewhere (a log file, a pipe): a plain line every ``every`` finished trials (default: a tenth
    of the run) and one at the end, "50/200 trials, 41 feasible, best weakest margin 12.3 %", with no
    carriage returns. Both start with one line naming the run and :data:`COMPILE_NOTE`. ``add`` counts a
    finished trial (feasible: :func:`feasible`; its weakest margin over ``margins``)."""

    def __init__(
        self,
        name: str,
        total: int,
        margins: Sequence[str],
        stream: Any = None,
        every: int | None = None,
    ) -> None:
        self.name, self.total, self.margins = name, total, tuple(margins)
        self.stream = sys.stderr if stream is None else stream
        self.every = every or max(1, total // 10)
        self.done = self.feasible = 0
        self.best: float | None = None
        self._printed = 0
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        print(f"{name}: {total} trials; {COMPILE_NOTE}", file=self.stream, flush=True)
        self._bar = None
        if self.tty:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=total, desc=name, unit="trial", file=self.stream, dynamic_ncols=True)

    def line(self) -> str:
        best = "none safe yet" if self.best is None else f"best weakest margin {100 * self.best:.1f} %"
        return f"{self.done}/{self.total} trials, {self.feasible} feasible, {best}"

    def add(self, trial: FrozenTrial) -> None:
        self.done += 1
        if feasible(trial):
            self.feasible += 1
            margin = weakest_margin(trial, self.margins)
            self.best = margin if self.best is None else max(self.best, margin)
        if self._bar is not None:
            self._bar.set_postfix_str(f"{self.feasible} feasible", refresh=False)
            self._bar.update(1)
        elif self.done % self.every == 0 or self.done == self.total:
            self._emit()

    def _emit(self) -> None:
        print(f"{self.name}: {self.line()}", file=self.stream, flush=True)
        self._printed = self.done

    def close(self) -> None:
        """End the bar, or print the last count if it was not printed (a run cut short)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self._printed != self.done:
            self._emit()


LOST_IN_A_ROW = 10
"""A sweep whose storage connection is lost this many times in a row with no trial finished between
ends with a one-line :class:`~fllwr_gym.tuning.storage.StorageError` (a database that answers but fails
every trial)."""


class _Interrupted(BaseException):
    """Raised out of the objective past Optuna when the storage's connection is lost inside a trial
    (or another worker failed the trial meanwhile): Optuna would try to fail the trial on the lost
    connection and log a traceback; the trial is left RUNNING for :func:`_worker` to fail and queue
    again once the database answers."""


def _failed_elsewhere(error: BaseException) -> bool:
    """Whether ``error`` comes from writing to a trial that another worker failed meanwhile (its
    heartbeat went stale while the database was away; that worker queued it again)."""
    return any(isinstance(e, UpdateFinishedTrialError) for e in error_chain(error))


def _interrupted(error: BaseException) -> bool:
    return connection_lost(error) or _failed_elsewhere(error)


class _Guarded:
    """``objective`` whose lost storage connections (:func:`_interrupted`) end the trial as
    :class:`_Interrupted`."""

    def __init__(self, objective: Callable[[optuna.Trial], Any]) -> None:
        self.objective = objective

    def __call__(self, trial: optuna.Trial) -> Any:
        try:
            return self.objective(trial)
        except Exception as error:
            if _interrupted(error):
                raise _Interrupted from error
            raise


def _worker(
    name: str, spec: SweepSpec, settings: RunSettings, n_trials: int, progress: Progress | None = None
) -> None:
    """Run ``n_trials`` trials of study ``name`` in this process. On a database storage, a lost
    connection (a restart) is waited for (:func:`~fllwr_gym.tuning.storage.retry_with_backoff`, up to
    ``settings.storage_timeout`` seconds), the trial it interrupted is failed and queued again
    (:func:`~fllwr_gym.tuning.storage.fail_interrupted_trial`) and the worker goes on until ``n_trials``
    trials finished (the interrupted one not counted, its copy is). Opening the study waits too (the
    sweep reached the database before it started this worker).

    A trial whose start (its creation, or a queued trial taken) the database committed while the
    connection went is RUNNING, but this worker never heard of it: Optuna started no heartbeat for it
    and fails only trials whose heartbeat went stale, and :func:`fail_interrupted_trial` fails the trial
    the worker knows it started. Such a trial is given a heartbeat
    (:func:`~fllwr_gym.tuning.storage.give_heartbeats`) once the database answers, and when any worker
    starts: the first trial start ``grace_period`` seconds later fails it and queues it again."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    what = describe_storage(settings.storage)

    def load() -> tuple[optuna.storages.BaseStorage, optuna.Study]:
        storage = settings.open_storage()
        study = optuna.load_study(study_name=name, storage=storage, sampler=worker_sampler(spec, settings))
        give_heartbeats(study)  # a start left unconfirmed by a worker that ended before it answered
        return storage, study

    storage, study = retry_with_backoff(load, timeout=settings.storage_timeout, what=what)
    database = has_heartbeat(storage)  # an RDBStorage (open_storage gives them heartbeats)
    finished: set[int] = set()

    def recover(study: optuna.Study, _trial: FrozenTrial | None = None) -> None:
        recover_dead_workers(study, max_retry=settings.max_retry, stale_after=settings.stale_after)

    def count(_study: optuna.Study, trial: FrozenTrial) -> None:
        finished.add(trial._trial_id)
        if progress is not None:
            progress.add(trial)

    recover(study)
    objective: Callable[[optuna.Trial], Any] = LandingObjective(
        spec, settings.landing_workers, settings.landing_executor
    )
    if database:
        objective = _Guarded(objective)
    lost, finished_at_loss = 0, -1
    while len(finished) < n_trials:
        try:
            study.optimize(objective, n_trials=n_trials - len(finished), callbacks=[count, recover])
            break
        except (Exception, _Interrupted) as error:
            if database and _interrupted(error):
                lost = lost + 1 if len(finished) == finished_at_loss else 1
                finished_at_loss = len(finished)
                _resume(study, settings, error, lost, count, finished)
                continue
            # Optuna 5.1's _run_trial asserts in a `finally` when the storage refused to end the trial
            # (a full disk), hiding that error: report the storage's error, not the assertion.
            cause = _user_error_in(error) if isinstance(error, AssertionError) else None
            if cause is None:
                raise
            raise cause from None


def _resume(
    study: optuna.Study,
    settings: RunSettings,
    error: BaseException,
    lost: int,
    count: Callable[[optuna.Study, FrozenTrial], None],
    finished: set[int],
) -> None:
    """After a lost connection: wait for the database, fail and queue again the trial it interrupted
    (one that had completed is counted instead), and say so in one line on stderr."""
    what = describe_storage(settings.storage)
    why = database_error(error)
    if lost > LOST_IN_A_ROW:
        raise StorageError(
            f"storage {what}: {lost} trials in a row were interrupted, none finished between (last: {why})"
        ) from None
    since = time.monotonic()

    def recover() -> tuple[FrozenTrial | None, bool, list[int]]:
        trial = fail_interrupted_trial(study, max_retry=settings.max_retry)
        return trial, trial is not None and retried(study, trial.number), give_heartbeats(study)

    trial, queued, unbeaten = retry_with_backoff(
        recover, timeout=settings.storage_timeout, what=what, since=since
    )
    waited = time.monotonic() - since
    if trial is None or trial._trial_id in finished:
        outcome = "no trial was running"
    elif trial.state == TrialState.FAIL:
        again = "queued again" if queued else f"retried {settings.max_retry} times already"
        outcome = f"its running trial {trial.number} is failed and {again}"
    else:  # its result was committed before the connection went: it counts, and is not run again
        outcome = f"its trial {trial.number} had finished and counts"
        count(study, trial)
    if unbeaten:  # most likely the start this worker tried as the connection went, committed unseen
        numbers = ", ".join(map(str, unbeaten))
        outcome += (
            f"; running trial(s) {numbers} had no heartbeat (a start not confirmed): given one, they are "
            f"failed and queued again after --grace-period {settings.grace_period} s unless a worker "
            "runs them"
        )
    if connection_lost(error):
        cause = f"connection lost ({why}); it answered again after {waited:.1f} s"
    else:
        cause = "another worker failed the running trial (its heartbeat stopped while the database was away)"
    print(
        f"warning: storage {what}: {cause}, {outcome}; the sweep goes on",
        file=sys.stderr,
        flush=True,
    )


def _user_error_in(error: BaseException) -> UserError | None:
    """The :class:`UserError` that ``error`` was raised while handling, if any."""
    seen: set[int] = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, UserError):
            return error
        seen.add(id(error))
        error = error.__context__
    return None


def _finished_by(storage: optuna.storages.BaseStorage, study_id: int, pid: int) -> int:
    """Trials process ``pid`` of this host finished (not those failed for it after it died)."""
    states = (TrialState.COMPLETE, TrialState.FAIL, TrialState.PRUNED)
    me = worker_identity(pid)
    return sum(
        1
        for t in storage.get_all_trials(study_id, deepcopy=False, states=states)
        if isinstance(who := t.user_attrs.get(WORKER_ATTR), dict)
        and (who.get("host"), who.get("pid")) == (me["host"], pid)
        and RECOVERED_ATTR not in t.system_attrs
    )


def _exit_with(parent: int) -> None:
    """End this process (SIGTERM) once process ``parent`` is gone (its pid is no longer our parent's)."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.25)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _worker_process(
    name: str, spec: SweepSpec, settings: RunSettings, n_trials: int, parent: int, errors: Any
) -> None:
    """A worker process: ends with its parent, and reports a :class:`UserError` (a full disk, ...) to
    it as one line, exit status 2."""
    _exit_with(parent)
    try:
        _worker(name, spec, settings, n_trials)
    except UserError as error:
        errors.put(str(error))
        sys.exit(2)


def _why(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


def finished_trials(storage: optuna.storages.BaseStorage, name: str) -> int:
    """How many trials of study ``name`` have finished (complete or failed; 0 if there is no such study):
    what a job that tops a study up to a budget of trials subtracts."""
    try:
        study = optuna.load_study(study_name=name, storage=storage)
    except KeyError:
        return 0
    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL)))


def check_run(
    spec: SweepSpec, settings: RunSettings, n_trials: int, warm_start: Sequence[tuple[Any, str]] = ()
) -> None:
    """Refuse a run before anything is created: ``n_trials`` not an integer >= 0, settings that do
    not fit the spec (:meth:`RunSettings.check`), a warm-start set outside the tuned ranges."""
    if not isinstance(n_trials, int) or isinstance(n_trials, bool) or n_trials < 0:
        raise SweepError(f"--n-trials must be an integer >= 0, got {n_trials!r}")
    settings.check(spec)
    space = spec.space()
    for params, source in warm_start:
        try:
            space.from_values(space.values(params))
        except (ValueError, TypeError) as error:
            raise SweepError(f"warm-start set {source}: {error}") from None


def optimize(
    name: str,
    spec: SweepSpec,
    settings: RunSettings,
    n_trials: int,
    warm_start: Sequence[tuple[Any, str]] = (),
    log: Callable[[str], None] | None = None,
    storage: optuna.storages.BaseStorage | None = None,
) -> optuna.Study:
    """Create or resume study ``name`` and run ``n_trials`` more trials, split over
    ``settings.n_workers`` worker processes (one worker: in this process). Returns the study, whose
    reads wait for a database that stopped answering
    (:class:`~fllwr_gym.tuning.storage.WaitingStorage`, ``settings.storage_timeout`` seconds at most).

    ``storage``: ``settings.storage`` opened already (an atlas opens it once for all its cells); else
    it is opened here, and a database that does not answer then ends the run at once
    (:class:`StorageError`: a wrong URL is not waited for). Once it answered, a lost connection is
    waited for, creating the study included.

    Several workers: a worker killed by a signal is reported through ``log`` (default: stderr) and
    replaced by a new one that runs the trials it had left (its running trial is failed and queued again,
    :func:`~fllwr_gym.tuning.storage.recover_dead_workers`), ``settings.max_retry`` times per worker at
    most; the other workers go on. A worker that ends on a :class:`UserError` (a full disk) ends the
    sweep with that error, once the others are done; one that fails otherwise (a bug) with a
    ``RuntimeError``. Workers end with this process, however it ends."""
    log = log or (lambda line: print(line, file=sys.stderr, flush=True))
    check_run(spec, settings, n_trials, warm_start)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    storage = settings.open_storage() if storage is None else storage
    what = describe_storage(settings.storage)

    def patiently(operation: Callable[[], Any]) -> Any:  # a database restart is waited for
        return retry_with_backoff(operation, timeout=settings.storage_timeout, what=what)

    def result() -> optuna.Study:
        waiting = WaitingStorage(storage, timeout=settings.storage_timeout, what=what)
        return optuna.load_study(study_name=name, storage=waiting)

    study = patiently(lambda: open_study(name, spec, storage, warm_start=warm_start))
    shares = [
        n_trials // settings.n_workers + (i < n_trials % settings.n_workers)
        for i in range(settings.n_workers)
    ]
    margins = spec.landing_system.tuning.margin_names
    if settings.n_workers == 1:
        progress = Progress(name, n_trials, margins) if settings.progress else None
        try:
            _worker(name, spec, settings, n_trials, progress)
        finally:
            if progress is not None:
                progress.close()
        return result()
    context = multiprocessing.get_context("spawn")
    errors = context.SimpleQueue()

    def launch(share: int) -> Any:
        process = context.Process(
            target=_worker_process,
            args=(name, spec, settings, share, os.getpid(), errors),
            daemon=False,
        )
        process.start()
        return process

    running = {i: (launch(share), share) for i, share in enumerate(shares) if share}
    replaced = dict.fromkeys(running, 0)
    failures: list[str] = []
    reported: list[str] = []
    states = (TrialState.COMPLETE, TrialState.FAIL, TrialState.PRUNED)

    def finished() -> list[FrozenTrial]:  # less those failed for a dead worker or a lost connection
        trials = patiently(lambda: storage.get_all_trials(study._study_id, deepcopy=False, states=states))
        return [t for t in trials if RECOVERED_ATTR not in t.system_attrs]

    before = {t.number for t in finished()}
    progress = Progress(f"{name} ({len(running)} workers)", n_trials, margins) if settings.progress else None
    try:
        while running:
            time.sleep(0.2)
            for i, (process, share) in list(running.items()):
                if process.is_alive():
                    continue
                del running[i]
                process.join()
                code = process.exitcode
                if code == 0:
                    continue
                if code == 2 and not errors.empty():  # a UserError, reported as the sweep's error
                    reported.append(errors.get())
                    continue
                left = share - patiently(
                    functools.partial(_finished_by, storage, study._study_id, process.pid)
                )
                if code < 0 and left > 0 and replaced[i] < settings.max_retry:
                    replaced[i] += 1
                    running[i] = (launch(left), left)
                    log(
                        f"warning: sweep worker {i} (pid {process.pid}) {_why(code)}; its running "
                        f"trial is queued again and a new worker (pid {running[i][0].pid}) runs its "
                        f"{left} remaining trials"
                    )
                else:
                    failures.append(f"sweep worker {i} (pid {process.pid}) {_why(code)}")
                    log(f"warning: {failures[-1]}; {left} of its {share} trials not run")
            if progress is not None:
                for trial in finished():
                    if trial.number not in before:
                        before.add(trial.number)
                        progress.add(trial)
    finally:
        for process, _ in running.values():
            process.terminate()
        for process, _ in running.values():
            process.join()
        if progress is not None:
            progress.close()
    while not errors.empty():
        reported.append(errors.get())
    if reported:
        raise SweepError(reported[0])
    if failures:
        raise RuntimeError("; ".join(failures))
    return result()
