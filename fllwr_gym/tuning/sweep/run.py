"""Running a sweep: the progress line, worker processes and their recovery, :func:`optimize`."""

from __future__ import annotations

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
from optuna.trial import FrozenTrial, TrialState

from fllwr_gym.errors import UserError
from fllwr_gym.tuning.storage import (
    RECOVERED_ATTR,
    WORKER_ATTR,
    recover_dead_workers,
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


def _worker(
    name: str, spec: SweepSpec, settings: RunSettings, n_trials: int, progress: Progress | None = None
) -> None:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    storage = settings.open_storage()
    study = optuna.load_study(study_name=name, storage=storage, sampler=worker_sampler(spec, settings))

    def recover(study: optuna.Study, _trial: FrozenTrial | None = None) -> None:
        recover_dead_workers(study, max_retry=settings.max_retry, stale_after=settings.stale_after)

    recover(study)
    callbacks: list[Callable[[optuna.Study, FrozenTrial], None]] = [recover]
    if progress is not None:
        callbacks.append(lambda _study, trial: progress.add(trial))
    try:
        study.optimize(
            LandingObjective(spec, settings.landing_workers), n_trials=n_trials, callbacks=callbacks
        )
    except AssertionError as error:
        # Optuna 5.1's _run_trial asserts in a `finally` when the storage refused to end the trial (a
        # full disk), hiding that error: report the storage's error, not the assertion.
        cause = _user_error_in(error)
        if cause is None:
            raise
        raise cause from None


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
) -> optuna.Study:
    """Create or resume study ``name`` and run ``n_trials`` more trials, split over
    ``settings.n_workers`` worker processes (one worker: in this process). Returns the study.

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
    storage = settings.open_storage()
    study = open_study(name, spec, storage, warm_start=warm_start)
    shares = [
        n_trials // settings.n_workers + (i < n_trials % settings.n_workers)
        for i in range(settings.n_workers)
    ]
    margins = spec.landing_system.margin_names
    if settings.n_workers == 1:
        progress = Progress(name, n_trials, margins) if settings.progress else None
        try:
            _worker(name, spec, settings, n_trials, progress)
        finally:
            if progress is not None:
                progress.close()
        return optuna.load_study(study_name=name, storage=storage)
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
    states = (TrialState.COMPLETE, TrialState.FAIL, TrialState.PRUNED)
    before = {t.number for t in storage.get_all_trials(study._study_id, deepcopy=False, states=states)}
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
                left = share - _finished_by(storage, study._study_id, process.pid)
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
                for trial in storage.get_all_trials(study._study_id, deepcopy=False, states=states):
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
    reported = []
    while not errors.empty():
        reported.append(errors.get())
    if reported:
        raise SweepError(reported[0])
    if failures:
        raise RuntimeError("; ".join(failures))
    return optuna.load_study(study_name=name, storage=storage)
