"""Fuzz of every ``fllwr`` job's command line, generated from its ``Args`` dataclass.

Each job of :data:`fllwr_gym.cli.JOBS` and :data:`~fllwr_gym.cli.EVALUATE_JOBS` runs in this process
through :func:`fllwr_gym.cli.main`, in a fresh working folder that holds the input files its defaults
name, once per bad value of one of its flags, made from the field's type: non-finite and overflowing
floats, negative, zero and 25-digit integers, a value that is not a number, an unknown choice, a path
that does not exist, one under ``/proc`` (cannot be created), a folder where a file belongs, strings
that name nothing. Whatever a job starts once its flags are checked (a landing of either system, a
study's storage, a worker process, a renderer, a physics step) raises a sentinel instead, so a case
costs only its argument checks. The property: the job either refuses (exit status 2 and one line,
``error: ...``, on stderr naming the flag or the value, nothing created) or gets past its checks (the
sentinel) or finishes cleanly (status 0); never a traceback, another status, a hang, or a file outside
the working folder. A value that must be refused (:func:`_must_refuse`) and is not is a failure too.

The CI profile (default) runs a seeded subset of each job's cases (:data:`CI_CASES_PER_JOB`); the long
one runs them all:

    FLLWR_FUZZ_PROFILE=long FLLWR_FUZZ_REPORT=fuzz-cli.json python -m pytest -q tests/test_fuzz_cli.py

The counts (cases, outcomes, per job) are printed at the end of the run (``tests/conftest.py``) and
written to ``FLLWR_FUZZ_REPORT``.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import io
import multiprocessing.process
import os
import random
import shutil
import signal
import traceback
import types
import typing
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import mujoco
import mujoco.renderer
import optuna
import pytest

import fllwr_gym.envs.rendering
import fllwr_gym.fllwr.simulation.simulate
import fllwr_gym.impedance_leg.simulate
import fllwr_gym.parallel
from fllwr_gym import cli
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.param_sets import save_params
from fllwr_gym.policy import save_condition_set
from fllwr_gym.tuning.storage import open_storage

PROFILE = os.environ.get("FLLWR_FUZZ_PROFILE", "ci")
CI_CASES_PER_JOB = 24
"""Cases per job in the CI profile, drawn with a seed of the job's name (the same ones every run)."""
CASE_TIMEOUT = float(os.environ.get("FLLWR_FUZZ_CASE_TIMEOUT", "20"))
"""Seconds a case may run before it counts as a hang (a bad value that got past the checks into a
run the sentinels do not catch)."""
COUNTS: collections.Counter[str] = collections.Counter()
PROBLEMS: list[str] = []

JOB_WORDS: dict[str, list[str]] = {}
for _name, (_module, _) in cli.JOBS.items():
    JOB_WORDS.setdefault(_module, [_name])
for _name, (_module, _) in cli.EVALUATE_JOBS.items():
    JOB_WORDS.setdefault(_module, ["evaluate", _name])


class Validated(BaseException):
    """Raised in place of the first expensive step: the job's flags passed its checks."""


class Hang(BaseException):
    """Raised by the alarm: the case ran past :data:`CASE_TIMEOUT`."""


def _validated(*args: Any, **kwargs: Any) -> Any:
    raise Validated


_EXPENSIVE = [
    (fllwr_gym.fllwr.simulation.simulate, "LoopRun"),  # an FLLWR landing (the env's, a batch's, a sweep's)
    (fllwr_gym.impedance_leg.simulate, "_simulate"),  # an impedance landing
    (fllwr_gym.parallel, "_get_pool"),  # landings on worker processes
    (multiprocessing.process.BaseProcess, "start"),  # any other process (vec envs, sweep workers)
    (optuna.storages.JournalStorage, "__init__"),  # a study's storage (creates the journal)
    (optuna.storages.RDBStorage, "__init__"),
    (mujoco, "mj_step"),  # a simulation stepped by the job itself
    (mujoco.renderer.Renderer, "__init__"),  # an offscreen render context
    (fllwr_gym.envs.rendering, "_gl_context"),  # the GL context a LandingReplay draws in
]


@contextlib.contextmanager
def _sentinels() -> Iterator[None]:
    saved = [(owner, name, getattr(owner, name)) for owner, name in _EXPENSIVE]
    for owner, name, _ in saved:
        setattr(owner, name, _validated)
    try:
        yield
    finally:
        for owner, name, value in saved:
            setattr(owner, name, value)


# --- the bad values of a field, by type ------------------------------------------------------------

PATH_KINDS = {
    "input": "input_file",
    "input-folder": "input_folder",
    "output": "output_folder",
    "output-file": "output_file",
}
"""A path flag's kind from its ``path=`` metadata (``fllwr_gym.command_line.PATH_KINDS``); without one, its
name: :data:`INPUT_FILES`, :data:`INPUT_FOLDERS`, else an output folder."""
INPUT_FILES = {"params", "journal", "heldout", "atlas", "policy"}
INPUT_FOLDERS = {"cbo"}
NAMED = {"faults", "ranges", "tune", "axes", "from_study", "base", "samplers", "extra_curve"}
NAMED |= {"vary", "camera"}
"""String fields whose value names something (a field, a sampler, a camera): one naming nothing is
refused. The envelope's ``params`` names files or 'baseline' (an input too)."""
FREE = {"study", "prefix", "labels", "title"}


@dataclasses.dataclass(frozen=True)
class Case:
    module: str
    flag: str
    values: tuple[str, ...]
    must_refuse: bool

    @property
    def argv(self) -> list[str]:
        return [*JOB_WORDS[self.module], self.flag, *self.values]

    def __str__(self) -> str:
        return " ".join(["fllwr", *self.argv])


def _kind(module: str, f: dataclasses.Field, hint: Any) -> str:
    name = f.name
    inner = typing.get_args(hint)[0] if typing.get_origin(hint) is tuple else hint
    if typing.get_origin(inner) is Literal:
        return "choice"
    if "path" in f.metadata:
        return PATH_KINDS[f.metadata["path"]]
    if inner is Path or (name == "params" and module == "evaluate.envelope"):
        return (
            "input_folder"
            if name in INPUT_FOLDERS
            else "input_file"
            if name in INPUT_FILES
            else "output_folder"
        )
    if inner is str:
        return "storage" if name == "storage" else "named" if name in NAMED else "free"
    return {int: "int", float: "float", bool: "bool"}[inner]


_BAD: dict[str, list[tuple[str, bool]]] = {
    # (value, must it be refused?)
    "float": [("nan", True), ("inf", True), ("-1e400", True), ("1e400", True), ("x", True), ("-1", False)],
    "int": [("-1", True), ("0", False), ("1" * 25, True), ("1.5", True)],
    "choice": [("bogus", True)],
    "input_file": [("missing/none.json", True), ("/proc/nope/x.json", True), (".", True)],
    "input_folder": [("missing", True), ("/proc/nope", True)],
    "output_file": [("/proc/nope/x.json", True), (".", True), ("new/x.json", False)],
    "output_folder": [("/proc/nope/out", True), ("new/out", False)],
    "storage": [("/proc/nope/journal.log", True), ("nope://host/db", False), ("", False)],
    "named": [("bogus", True), ("", True)],
    "free": [("", False), ("x" * 300, False)],
    "bool": [],
}

MAY_ACCEPT: dict[tuple[str, str], str] = {
    ("evaluate.envelope", "from_study"): "a study is looked up in the storage it opens",
    ("evaluate.envelope", "storage"): "read only with --from-study",
}
"""(module, field) whose bad values a job may take past its checks: why."""


def _must_refuse(module: str, f: dataclasses.Field, value: str, flagged: bool) -> bool:
    if (module, f.name) in MAY_ACCEPT or value == f.default:  # e.g. --vary '': the default, nothing varied
        return False
    low = f.metadata.get("low", 0)
    if value == "-1" and (low is None or low <= -1):  # the field declares negative values (an index)
        return False
    return flagged


def _cases() -> list[Case]:
    cases = []
    for module, words in JOB_WORDS.items():
        args = cli.import_job(module).Args
        hints = typing.get_type_hints(args)
        job = []
        for f in dataclasses.fields(args):
            hint = hints[f.name]
            if typing.get_origin(hint) in (typing.Union, types.UnionType):
                hint = next(a for a in typing.get_args(hint) if a is not type(None))
            flag = "--" + f.name.replace("_", "-")
            for value, flagged in _BAD[_kind(module, f, hint)]:
                job.append(Case(module, flag, (value,), _must_refuse(module, f, value, flagged)))
        if PROFILE == "ci" and len(job) > CI_CASES_PER_JOB:
            job = random.Random(" ".join(words)).sample(job, CI_CASES_PER_JOB)
        cases += job
    return cases


CASES = _cases()


# --- running one case ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A working folder with the input files the jobs' defaults name."""
    root = tmp_path_factory.mktemp("fuzz-cli-template")
    parabolic = PAPER_CASES["parabolic"]
    options = SimulationOptions(duration_after_touchdown=0.3)
    for name in ("parabolic", "slope"):
        save_params(
            root / f"runs/sweeps/{name}/best.json", BASELINE_PARAMS, conditions=parabolic, options=options
        )
    for path in ("runs/policy/heldout100.json", "runs/policy/sac/heldout.json"):
        save_condition_set(root / path, [parabolic, PAPER_CASES["vertical"]])
    journal = root / "runs/sweeps/journal.log"
    study = optuna.create_study(study_name="s", storage=open_storage(journal))
    study.optimize(lambda trial: trial.suggest_float("x", 0.0, 1.0), n_trials=2)
    (root / "runs/cbo").mkdir(parents=True)
    shutil.copyfile(journal, root / "runs/cbo/journal.log")
    return root


def _snapshot(root: Path) -> dict[str, tuple[int, int]]:
    return {
        str(path.relative_to(root)): (path.stat().st_size, path.stat().st_mtime_ns)
        for path in root.rglob("*")
        if path.is_file()
    }


@dataclasses.dataclass
class Outcome:
    kind: str  # refused, validated, finished, hang, crashed, exit <status>
    stderr: str
    detail: str = ""


def _run(argv: list[str], cwd: Path) -> Outcome:
    stdout, stderr = io.StringIO(), io.StringIO()
    previous_cwd, previous_alarm = os.getcwd(), signal.getsignal(signal.SIGALRM)

    def alarm(signum: int, frame: Any) -> None:
        raise Hang

    os.chdir(cwd)
    signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, CASE_TIMEOUT)
    detail = ""
    try:
        with _sentinels(), contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            try:
                status = cli.main(argv)
            except SystemExit as stop:
                status = stop.code
            except Validated:
                status = "validated"
            except Hang:
                status = "hang"
            except Exception as error:
                status, detail = "crashed", "".join(traceback.format_exception(error)[-4:])
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous_alarm)
        os.chdir(previous_cwd)
    kind = {0: "finished", None: "finished", 2: "refused"}.get(status, status)  # type: ignore[call-overload]
    return Outcome(kind if isinstance(kind, str) else f"exit {kind}", stderr.getvalue(), detail)


def _names(case: Case, message: str) -> bool:
    """Does the refusal name the flag, its field or the value?"""
    value = case.values[0]
    words = {case.flag, case.flag[2:].replace("-", "_"), case.flag[2:]}
    if value:
        words |= {value, value.rstrip("/")}
    if value in ("-1e400",):
        words |= {"-inf"}
    if value in ("1e400",):
        words |= {"inf"}
    if value == ".":
        words |= {"folder", "directory"}
    return any(word in message for word in words)


def _check(case: Case, outcome: Outcome, created: list[str]) -> str:
    """'' or what is wrong."""
    lines = outcome.stderr.strip().splitlines()
    if outcome.kind == "refused":
        if len(lines) != 1 or not lines[0].startswith("error: ") or "Traceback" in outcome.stderr:
            return f"refused, but stderr is not one 'error:' line: {outcome.stderr!r}"
        if not _names(case, lines[0]):
            return f"refused without naming {case.flag} or {case.values[0]!r}: {lines[0]}"
        if created:
            return f"refused after creating {created}"
        return ""
    if outcome.kind in ("validated", "finished"):
        return f"{outcome.kind}: a bad value got past the checks" if case.must_refuse else ""
    return f"{outcome.kind}: {outcome.detail or outcome.stderr[-600:]}"


REPOSITORY = Path(__file__).resolve().parents[1]


def _outside() -> dict[str, list[str]]:
    folders = [REPOSITORY, *(REPOSITORY / name for name in ("runs", "docs", "models", "assets"))]
    return {str(folder): sorted(os.listdir(folder)) for folder in folders if folder.is_dir()}


@pytest.fixture
def _process_state() -> Iterator[None]:
    """What a job sets for the whole process (torch's threads and determinism, the global random
    generators a model seeds, Optuna's verbosity, warning filters) put back for the tests after this one."""
    import numpy as np
    import torch

    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    generators = random.getstate(), np.random.get_state(), torch.get_rng_state()  # noqa: NPY002 (the global one)
    verbosity = optuna.logging.get_verbosity()
    with warnings.catch_warnings():
        yield
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(deterministic)
    random.setstate(generators[0])
    np.random.set_state(generators[1])  # noqa: NPY002
    torch.set_rng_state(generators[2])
    optuna.logging.set_verbosity(verbosity)


@pytest.mark.usefixtures("_process_state")
def test_every_job_refuses_bad_flags_in_one_line_before_anything_runs(template: Path, tmp_path: Path) -> None:
    before = _outside()
    problems = []
    jobs: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    for i, case in enumerate(CASES):
        cwd = tmp_path / f"case{i}"
        shutil.copytree(template, cwd)
        fixtures = _snapshot(cwd)
        outcome = _run(case.argv, cwd)
        created = sorted(set(_snapshot(cwd).items()) - set(fixtures.items()))
        problem = _check(case, outcome, [name for name, _ in created])
        shutil.rmtree(cwd, ignore_errors=True)
        job = " ".join(JOB_WORDS[case.module])
        jobs[job]["cases"] += 1
        jobs[job][outcome.kind] += 1
        COUNTS["cases"] += 1
        COUNTS[outcome.kind] += 1
        if case.must_refuse:
            COUNTS["must_refuse"] += 1
            COUNTS["must_refuse_refused"] += outcome.kind == "refused"
        if problem:
            COUNTS["problems"] += 1
            problems.append(f"{case}: {problem}")
            PROBLEMS.append(problems[-1])
    for job, counts in sorted(jobs.items()):
        COUNTS.update({f"job {job}: {kind}": n for kind, n in counts.items()})
    assert _outside() == before, "a job wrote outside its working folder"
    summary = ", ".join(f"{k} {v}" for k, v in sorted(COUNTS.items()) if not k.startswith("job "))
    assert not problems, f"{len(problems)} of {len(CASES)} cases ({summary}):\n" + "\n".join(problems)
