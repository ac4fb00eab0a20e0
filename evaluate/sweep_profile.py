"""Where a sweep's time goes: landing, storage, sampler and the rest, from one profiled run.

    fllwr evaluate sweep-profile                                  # 100 TPE trials, a journal in a tmp folder
    fllwr evaluate sweep-profile --busy-disk                      # the same while another writer syncs
    fllwr evaluate sweep-profile --storage postgresql://u:pw@host/db

Runs one one-worker sweep of the parabolic preset (``fllwr sweep``'s defaults, ``--trials`` trials,
``--sampler``, seed 0) under :mod:`cProfile` and splits its wall time by where each function's own time
was spent: *landing* (the simulation: the package's loop, controller and model code, MuJoCo, numba),
*storage* (Optuna's storages and the package's journal, their file and database calls), *sampler*
(Optuna's samplers) and *other* (the sweep's own bookkeeping, the trial's metrics, the interpreter).
A built-in function (``os.fsync``, a C call) is charged to its callers' categories in proportion to the
time spent under each. Also printed: the journal's durable writes (``fsync`` calls) per trial, and with
``--busy-disk`` a second thread appends 64 KiB and syncs it to a file beside the journal in a loop, the
way another job sharing the disk would. The export after the sweep is not part of it. Then the same
seeded sweep runs twice unprofiled, on the storage (a new study) and on a journal in tmpfs: their
difference per trial is what the storage costs (a database's round trips, a disk's syncs).
"""

from __future__ import annotations

import cProfile
import dataclasses
import os
import pstats
import shutil
import tempfile
import threading
import time
import uuid
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from fllwr_gym.command_line import cli_main, field, parse, user_errors
from fllwr_gym.fllwr.params import PAPER_CASES
from fllwr_gym.tuning.sweep import RunSettings, SweepSpec, optimize

CATEGORIES = ("landing", "storage", "sampler", "other")
MEMORY_FOLDER = "/dev/shm"
"""A tmpfs, where a journal's writes and syncs cost no disk (the comparison is skipped without one)."""
_LANDING = ("fllwr_gym/fllwr/", "fllwr_gym/impedance_leg/", "fllwr_gym/c_entries", "fllwr_gym/kernels",
            "fllwr_gym/_numba", "fllwr_gym/mujoco_runtime", "/mujoco/", "/numba/", "/llvmlite/")  # fmt: skip
_STORAGE = ("/optuna/storages/", "fllwr_gym/tuning/storage", "fllwr_gym/tuning/journal", "/sqlalchemy/",
            "/psycopg/")  # fmt: skip
_SAMPLER = ("/optuna/samplers/", "/optuna/_hypervolume/", "/optuna/search_space/")


@dataclass(frozen=True)
class Args:
    trials: int = field(100, "trials of the profiled sweep", low=1)
    sampler: str = field("tpe", "sampler (fllwr sweep --sampler)")
    storage: str = field("", "storage URL or journal path (default: a journal in a new temporary folder)")
    busy_disk: bool = field(
        False, "another thread appends and syncs 64 KiB blocks beside the journal meanwhile"
    )


def category(filename: str, name: str = "") -> str | None:
    """The category of function ``name`` defined in ``filename``; None for a built-in (``~`` or ``<...>``)
    and for the fsync counter, which are charged to their callers."""
    if filename in ("~", "") or filename.startswith("<") or name == _counted_fsync.__name__:
        return None
    path = filename.replace(os.sep, "/")
    for name, markers in (("landing", _LANDING), ("storage", _STORAGE), ("sampler", _SAMPLER)):
        if any(marker in path for marker in markers):
            return name
    return "other"


def split(stats: pstats.Stats) -> Counter[str]:
    """Own time per category [s]; a built-in's charged to its callers' categories in proportion to the
    time spent under each (a built-in called by a built-in: by that one's callers, once)."""
    table = stats.stats  # type: ignore[attr-defined]
    out: Counter[str] = Counter()

    def charge(function: tuple, seconds: float, depth: int = 0) -> None:
        own = category(function[0], function[2])
        if own is not None:
            out[own] += seconds
            return
        callers = table.get(function, (0, 0, 0.0, 0.0, {}))[4]
        total = sum(edge[2] for edge in callers.values())
        if not callers or total <= 0.0 or depth > 3:
            out["other"] += seconds
            return
        for caller, edge in callers.items():
            charge(caller, seconds * edge[2] / total, depth + 1)

    for function, (_, _, own_time, _, _) in table.items():
        charge(function, own_time)
    return out


_SYNCS: Counter[str] = Counter()
_REAL_FSYNC = os.fsync


def _counted_fsync(fd: int) -> None:
    """``os.fsync``, counted (the profiled thread's only: the busy writer calls the real one)."""
    if threading.current_thread() is threading.main_thread():
        _SYNCS["fsync"] += 1
    _REAL_FSYNC(fd)


def _busy(folder: Path, stop: threading.Event) -> None:
    block = os.urandom(65536)
    with open(folder / "busy.bin", "ab") as f:
        while not stop.is_set():
            f.write(block)
            f.flush()
            _REAL_FSYNC(f.fileno())
            if f.tell() > 64 * 2**20:
                f.truncate(0)


def profiled_sweep(spec: SweepSpec, settings: RunSettings, trials: int) -> tuple[float, Counter[str], float]:
    """(wall time [s], own time per category [s], durable writes a trial) of one profiled sweep."""
    _SYNCS.clear()
    os.fsync = _counted_fsync  # type: ignore[assignment]
    profile = cProfile.Profile()
    start = time.perf_counter()
    try:
        profile.enable()
        optimize(f"profiled-{uuid.uuid4().hex[:8]}", spec, settings, trials)
        profile.disable()
    finally:
        os.fsync = _REAL_FSYNC  # type: ignore[assignment]
    return time.perf_counter() - start, split(pstats.Stats(profile)), _SYNCS["fsync"] / trials


def storage_cost(spec: SweepSpec, settings: RunSettings, trials: int, storage: str) -> tuple[float, float]:
    """Wall times [s] of the same seeded sweep unprofiled on ``storage`` (a journal path or a database
    URL; a new study) and on a journal in tmpfs: the same trials, so the difference is what the storage
    costs beyond a journal's bookkeeping (the profiler slows Python, the storage and the sampler, more
    than the compiled landing)."""
    walls = []
    memory = Path(tempfile.mkdtemp(dir=MEMORY_FOLDER))
    try:
        for where in (storage, str(memory / "j.log")):
            start = time.perf_counter()
            optimize(
                f"unprofiled-{uuid.uuid4().hex[:8]}",
                spec,
                dataclasses.replace(settings, storage=where),
                trials,
            )
            walls.append(time.perf_counter() - start)
    finally:
        shutil.rmtree(memory, ignore_errors=True)
    return walls[0], walls[1]


@cli_main
def main(argv: list[str] | None = None) -> None:
    args = parse(Args, argv, __doc__)
    with user_errors(ValueError):  # --sampler
        RunSettings(sampler=args.sampler, progress=False)
    folder = Path(tempfile.mkdtemp(prefix="fllwr-sweep-profile-"))
    storage = args.storage or str(folder / "journal.log")
    spec = SweepSpec(conditions=PAPER_CASES["parabolic"])
    settings = RunSettings(sampler=args.sampler, seed=0, storage=storage, progress=False)
    optimize(
        f"warmup-{uuid.uuid4().hex[:8]}", spec, settings, 1
    )  # numba's kernels and the model loaded before the profile
    stop = threading.Event()
    writer = threading.Thread(target=_busy, args=(folder, stop), daemon=True)
    if args.busy_disk:
        writer.start()
    try:
        wall, shares, syncs = profiled_sweep(spec, settings, args.trials)
        busy = ", disk busy" if args.busy_disk else ""
        print(f"{args.trials} trials ({args.sampler}, one worker, {storage}{busy}): {wall:.1f} s wall "
              f"profiled, {wall / args.trials * 1000:.1f} ms a trial")  # fmt: skip
        profiled = sum(shares.values())
        for name in CATEGORIES:
            print(f"  {name:8s} {shares[name]:7.2f} s  {100 * shares[name] / profiled:5.1f} %")
        print(f"  storage + sampler: {100 * (shares['storage'] + shares['sampler']) / profiled:.1f} % of "
              f"the profiled time; {syncs:.1f} durable writes (fsync) a trial")  # fmt: skip
        if Path(MEMORY_FOLDER).is_dir():
            where = args.storage or str(folder / "unprofiled.log")
            stored, memory = storage_cost(spec, settings, args.trials, where)
            what = "the database" if "://" in where else "the journal on disk"
            print(f"  unprofiled: {stored:.2f} s on {what}, {memory:.2f} s with a journal on tmpfs: it costs "
                  f"{1000 * (stored - memory) / args.trials:.1f} ms a trial, "
                  f"{100 * (stored - memory) / stored:.1f} % of the sweep")  # fmt: skip
    finally:
        stop.set()
        if args.busy_disk:
            writer.join()
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
