"""Sweeps, their storage and recovery, the atlas and the parameter-set files (small budgets)."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
import optuna
import pytest
from optuna.trial import TrialState

import fllwr_gym  # noqa: F401 (registers FLLWRLanding-v0)
from fllwr_gym.command_line import build_parser
from fllwr_gym.fllwr.objectives import CONSTRAINT_NAMES, landing_constraints
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES, ComplianceParams
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions, simulate_landing
from fllwr_gym.fllwr.spaces import DEFAULT_TUNED
from fllwr_gym.param_sets import (
    load_conditions,
    load_options,
    load_param_file,
    load_param_sets,
    load_params,
    save_params,
)
from fllwr_gym.tuning import atlas as atlas_mod
from fllwr_gym.tuning import sweep as sweep_mod
from fllwr_gym.tuning.storage import (
    RECOVERED_ATTR,
    WORKER_ATTR,
    open_storage,
    recover_dead_workers,
    worker_identity,
)
from fllwr_gym.tuning.sweep import (
    RunSettings,
    SweepSpec,
    feasible,
    named_constraints,
    open_study,
    optimize,
    trial_metrics,
)
from fllwr_gym.tuning.sweep import spec as spec_mod
from train import atlas as atlas_cli
from train import atlas_robustness, sweep

REPO = Path(__file__).resolve().parents[1]
SHORT = 1.5  # s simulated after touchdown: enough to settle, as a success must (the calm stop ends it sooner)
FAST = ["--duration", str(SHORT), "--no-progress", "--no-plots"]
SPEC = SweepSpec(
    conditions=PAPER_CASES["parabolic"], options=SimulationOptions(duration_after_touchdown=SHORT)
)


def quiet(**kwargs) -> RunSettings:
    return RunSettings(progress=False, **kwargs)


def reproduce(path: Path, index: int, recorded: dict) -> None:
    """The set of a parameter-set file, landed again on the file's conditions and options, gives the
    metrics recorded with it, bit for bit."""
    metrics = simulate_landing(
        load_conditions(path), load_params(path, index), options=load_options(path)
    ).metrics
    assert metrics == recorded


def test_sweep_writes_sets_that_reproduce_their_metrics(tmp_path):
    journal, out = tmp_path / "j.log", tmp_path / "out"
    sweep.main(
        ["--study", "s", "--storage", str(journal), "--out", str(out), "--n-trials", "5", *FAST, "--plots"]
    )
    study = optuna.load_study(study_name="s", storage=open_storage(journal))
    trials = study.trials
    assert len(trials) == 5 and all(t.state == TrialState.COMPLETE for t in trials)
    assert trials[0].params == {name: getattr(BASELINE_PARAMS, name) for name in DEFAULT_TUNED}
    assert trials[0].user_attrs["source"] == "base"
    searched = SimulationOptions(duration_after_touchdown=SHORT, stop_when_decided=True)  # a search's default
    landing = simulate_landing(PAPER_CASES["parabolic"], BASELINE_PARAMS, options=searched).metrics
    full = simulate_landing(PAPER_CASES["parabolic"], BASELINE_PARAMS, duration_after_touchdown=SHORT).metrics
    assert landing_constraints(landing) == landing_constraints(full)  # what the decided stop keeps
    for trial in trials:
        assert set(landing) <= set(trial.user_attrs)  # every metric is a user attribute
        expected = landing_constraints(trial.user_attrs)
        assert named_constraints(trial) == {name: expected[name] for name in CONSTRAINT_NAMES}
        assert feasible(trial) == trial.user_attrs["success"]
        assert trial.values == [trial.user_attrs["torque_margin"], trial.user_attrs["height_margin"]]
    assert trial_metrics(trials[0]) == landing

    best = json.loads((out / "best.json").read_text())
    reproduce(out / "best.json", 0, best["metrics"])
    assert best["metrics"] == trial_metrics(trials[best["source"]["trial"]])
    pareto = json.loads((out / "pareto.json").read_text())
    assert pareto["sets"], "the baseline is feasible on the parabolic case, so the front is not empty"
    for i, entry in enumerate(pareto["sets"]):
        reproduce(out / "pareto.json", i, entry["metrics"])
    assert load_param_file(out / "pareto.json").extras == [
        {"trial": e["extra"]["trial"]} for e in pareto["sets"]
    ]
    for name in ("history_torque_margin", "history_height_margin", "pareto_front"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    ax = sweep_mod.pareto_axes(study)  # margins in %, the base and the chosen best set marked
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("torque margin [%]", "height margin [%]")
    labels = ax.get_legend_handles_labels()[1]
    best_number = sweep_mod.best_trial(study).number
    assert "base set (trial 0)" in labels and f"chosen best set (trial {best_number})" in labels
    base_line = next(line for line in ax.get_lines() if line.get_label() == "base set (trial 0)")
    assert base_line.get_xdata()[0] == pytest.approx(100 * trials[0].user_attrs["torque_margin"])
    plt.close(ax.get_figure())

    with (out / "trials.csv").open(newline="") as f:  # every trial, beside the JSON, without pandas
        rows = list(csv.DictReader(f))
    assert [int(r["number"]) for r in rows] == [t.number for t in trials]
    for row, trial in zip(rows, trials, strict=True):
        assert row["state"] == "COMPLETE" and row["feasible"] == str(feasible(trial))
        assert [float(row["torque_margin"]), float(row["height_margin"])] == trial.values
        assert (
            float(row["param_k0"]) == trial.params["k0"]
            and float(row["peak_torque"]) == trial.user_attrs["peak_torque"]
        )
        assert {n: float(row[f"constraint_{n}"]) for n in CONSTRAINT_NAMES} == named_constraints(trial)
    for document in (best, pareto):  # what made the file: versions and the commit
        run = document["source"]["run"]
        assert run["versions"]["optuna"] == optuna.__version__ and run["versions"]["mujoco"]
        head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True)
        assert run["git"] is None if head.returncode else run["git"]["commit"] == head.stdout.strip()


def _front(points: dict[int, tuple[float, ...]]) -> set[tuple[float, ...]]:
    """The values no other point dominates (all maximised)."""
    return {
        v
        for v in points.values()
        if not any(all(a >= b for a, b in zip(w, v, strict=True)) and w != v for w in points.values())
    }


def test_dashboard_sees_named_objectives_constraints_and_the_feasible_front(tmp_path):
    """What optuna-dashboard reads from the storage (its own serializer where installed): the objectives'
    names, every trial's constraints, hence the feasible Pareto front of pareto.json, which is also
    Optuna's ``best_trials``. Unconstrained, the front would hold a failed landing (checked)."""
    journal, out = tmp_path / "j.log", tmp_path / "out"
    fast = ["--duration", "0.5", "--no-progress", "--no-plots", "--n-startup-trials", "5"]
    sweep.main(["--study", "s", "--storage", str(journal), "--out", str(out), "--n-trials", "14", *fast])
    storage = open_storage(journal)
    study = optuna.load_study(study_name="s", storage=storage)
    assert study.metric_names == ["torque_margin", "height_margin"]
    pareto = {tuple(e["metrics"][n] for n in study.metric_names) for e in load_json(out / "pareto.json")}
    assert pareto == {tuple(t.values) for t in study.best_trials}
    study_id = storage.get_study_id_from_name("s")
    study_attrs = storage.get_study_system_attrs(study_id)
    trials = storage.get_all_trials(study_id)
    try:
        from optuna_dashboard._named_objectives import get_objective_names
        from optuna_dashboard._serializer import serialize_frozen_trial
    except ImportError:  # what its serializer reads: system attributes "study:metric_names", "constraints"
        assert study_attrs["study:metric_names"] == study.metric_names
        serialized = [
            {"number": t.number, "constraints": storage.get_trial_system_attrs(t._trial_id)["constraints"]}
            for t in trials
        ]
    else:
        assert get_objective_names(study_attrs) == study.metric_names
        serialized = [serialize_frozen_trial(study_id, t, study_attrs) for t in trials]
    values = {t.number: tuple(t.values) for t in study.trials}
    assert all(len(s["constraints"]) == len(CONSTRAINT_NAMES) for s in serialized)
    shown = {s["number"]: values[s["number"]] for s in serialized if all(c <= 0 for c in s["constraints"])}
    assert _front(shown) == pareto
    assert _front(values) != pareto  # without constraints a failure is on the front


def load_json(path: Path) -> list[dict]:
    return json.loads(path.read_text())["sets"]


def test_resume_adds_trials_to_the_same_study_and_refuses_another_condition(tmp_path, capsys):
    journal = str(tmp_path / "j.log")
    args = ["--study", "r", "--storage", journal, "--out", str(tmp_path / "o"), *FAST]
    sweep.main([*args, "--n-trials", "3"])
    sweep.main([*args, "--n-trials", "2"])
    storage = open_storage(journal)
    assert [s.study_name for s in optuna.get_all_study_summaries(storage)] == ["r"]
    trials = optuna.load_study(study_name="r", storage=storage).trials
    assert [t.number for t in trials] == [0, 1, 2, 3, 4]
    assert [t.user_attrs.get("source") for t in trials].count("base") == 1
    assert len({tuple(t.params.values()) for t in trials}) == 5  # the resumed run samples new points
    with pytest.raises(SystemExit) as caught:
        sweep.main([*args, "--n-trials", "1", "--vz", "-1.0"])
    assert caught.value.code == 2 and "another sweep (differs in ['conditions'])" in capsys.readouterr().err


def test_same_seed_gives_the_same_study(tmp_path):
    runs = []
    for name in ("a", "b"):
        storage = open_storage(tmp_path / f"{name}.log")
        optimize("s", SPEC, quiet(storage=str(tmp_path / f"{name}.log"), sampler="random", seed=3), 3)
        runs.append([t.params for t in optuna.load_study(study_name="s", storage=storage).trials])
    assert runs[0] == runs[1] and runs[0][1] != runs[0][2]


def test_each_trial_says_where_its_set_came_from(tmp_path, capsys):
    """The base, an enqueued file, TPE's random startup and TPE's model are told apart (the sampler's
    record of each draw), and the sweep prints where its best set came from."""
    enqueued = save_params(tmp_path / "warm.json", dataclasses.replace(BASELINE_PARAMS, k0=400.0))
    journal = tmp_path / "j.log"
    settings = quiet(storage=str(journal), n_startup_trials=3, seed=1)
    study = optimize("s", SPEC, settings, 6, warm_start=[(load_params(enqueued), str(enqueued))])
    origins = [sweep_mod.trial_origin(t) for t in study.trials]
    assert origins[:2] == [
        "the base set, enqueued as the study's first trial",
        f"the enqueued set {enqueued}",
    ]
    assert [t.system_attrs.get(spec_mod.SAMPLED_BY_ATTR) for t in study.trials] == [
        None,
        None,
        "tpe startup",  # TPE models the trials once 3 have finished: trial 3 on
        "tpe",
        "tpe",
        "tpe",
    ]
    assert origins[2].startswith("a random startup trial of TPE") and origins[3].startswith(
        "a multivariate TPE"
    )
    args = ["--study", "s", "--storage", str(journal), "--n-trials", "0", "--out", str(tmp_path / "o"), *FAST]
    sweep.main(args)
    best = sweep_mod.best_trial(optuna.load_study(study_name="s", storage=open_storage(journal)))
    assert f"  best from {sweep_mod.trial_origin(best)}\n" in capsys.readouterr().out


def test_reward_objective_and_cmaes(tmp_path):
    spec = dataclasses.replace(SPEC, objective="reward")
    study = optimize(
        "c", spec, quiet(storage=str(tmp_path / "j.log"), sampler="cmaes", n_startup_trials=1), 3
    )
    assert len(study.trials) == 3 and len(study.directions) == 1
    for trial in study.trials:
        assert trial.value == pytest.approx(sum(trial.user_attrs["reward_terms"].values()), abs=1e-12)
    # the objective is the env's reward: trial 0 (the baseline, action 0 exactly) scores the same in the env
    env = gym.make("FLLWRLanding-v0", sim_options=spec.options)
    env.reset(seed=0, options={"conditions": spec.conditions})
    _, reward, terminated, _, _ = env.step(env.unwrapped.params_to_action(BASELINE_PARAMS))
    assert terminated and reward == study.trials[0].value
    with pytest.raises(ValueError, match="single-objective"):
        optimize("c2", SPEC, quiet(storage=str(tmp_path / "j.log"), sampler="cmaes"), 1)


def test_two_workers_share_one_journal_study(tmp_path):
    journal = str(tmp_path / "j.log")
    study = optimize("w", SPEC, quiet(storage=journal, n_workers=2), 6)
    trials = study.trials
    assert len(trials) == 6 and all(t.state == TrialState.COMPLETE for t in trials)
    pids = {t.user_attrs[WORKER_ATTR]["pid"] for t in trials}
    assert len(pids) == 2 and os.getpid() not in pids


def dead_pid() -> int:
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def test_recovery_fails_only_dead_workers_trials_and_retries_each_once(tmp_path):
    storage = open_storage(tmp_path / "j.log")
    study = optuna.create_study(study_name="x", storage=storage)
    distribution = optuna.distributions.FloatDistribution(0.0, 1.0)
    trials = [study.ask({"x": distribution}) for _ in range(3)]
    trials[0].set_user_attr(WORKER_ATTR, worker_identity())  # this process: alive
    trials[1].set_user_attr(WORKER_ATTR, {**worker_identity(), "pid": dead_pid()})
    # trials[2] names no worker: left alone unless stale_after says otherwise
    other = optuna.load_study(study_name="x", storage=open_storage(tmp_path / "j.log"))
    assert recover_dead_workers(study) == [1]
    assert recover_dead_workers(other) == []  # a second recoverer finds nothing left to do
    states = {t.number: t.state for t in study.get_trials()}
    assert states == {0: TrialState.RUNNING, 1: TrialState.FAIL, 2: TrialState.RUNNING, 3: TrialState.WAITING}
    retry = study.trials[3]
    assert retry.params == study.trials[1].params and retry.system_attrs["failed_trial"] == 1
    assert WORKER_ATTR not in retry.user_attrs and "gone" in study.trials[1].system_attrs[RECOVERED_ATTR]
    assert recover_dead_workers(study, stale_after=0.0) == [2]


def running_worker(storage: str, study: str, min_complete: int, extra: list[str]) -> subprocess.Popen:
    """A ``python -m train.sweep`` worker process, caught inside a trial once it has completed
    ``min_complete`` trials, in a trial that has recorded its worker (a trial takes ~0.1 s, most of it
    inside the trial: the probe polls fast)."""
    command = [
        sys.executable,
        "-m",
        "train.sweep",
        "--study",
        study,
        "--storage",
        storage,
        "--n-trials",
        "500",
    ]
    process = subprocess.Popen(
        [*command, *FAST, *extra], cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    probe = open_storage(storage, **heartbeat(extra))
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            s = optuna.load_study(study_name=study, storage=probe)
        except KeyError:
            time.sleep(0.05)
            continue
        trials = s.get_trials(deepcopy=False)
        complete = sum(t.state == TrialState.COMPLETE for t in trials)
        owned = any(t.state == TrialState.RUNNING and WORKER_ATTR in t.user_attrs for t in trials)
        if complete >= min_complete and owned:  # inside a trial that says whose it is
            return process
        time.sleep(0.005)
    process.kill()
    raise AssertionError("the worker completed no trials in 60 s")


def heartbeat(extra: list[str]) -> dict[str, int]:
    flags = dict(zip(extra[::2], extra[1::2], strict=True))
    keys = {"--heartbeat-interval": "heartbeat_interval", "--grace-period": "grace_period"}
    return {keys[k]: int(v) for k, v in flags.items() if k in keys}


def kill_mid_trial(storage: str, study: str, extra: list[str] = ()) -> tuple[list, optuna.trial.FrozenTrial]:
    """SIGKILL a sweep worker inside a trial; returns the trials completed before, and the killed one."""
    extra = list(extra)
    for _ in range(5):
        process = running_worker(storage, study, 2, extra)
        process.send_signal(signal.SIGKILL)
        process.wait()
        s = optuna.load_study(study_name=study, storage=open_storage(storage, **heartbeat(extra)))
        running = s.get_trials(states=(TrialState.RUNNING,))
        if running:
            return s.get_trials(states=(TrialState.COMPLETE,)), running[0]
    raise AssertionError("never caught the worker inside a trial")


def test_sigkilled_worker_loses_no_trial_and_its_trial_is_retried_on_journal(tmp_path):
    journal = tmp_path / "j.log"
    completed, killed = kill_mid_trial(str(journal), "k")
    assert killed.user_attrs[WORKER_ATTR]["pid"] != os.getpid()
    study = optimize("k", SPEC, quiet(storage=str(journal)), 2)  # a new worker: recovery first
    by_number = {t.number: t for t in study.trials}
    for trial in completed:
        assert (
            by_number[trial.number].state == TrialState.COMPLETE
            and by_number[trial.number].values == trial.values
        )
    assert by_number[killed.number].state == TrialState.FAIL
    retries = [t for t in study.trials if t.system_attrs.get("failed_trial") == killed.number]
    assert len(retries) == 1 and retries[0].state == TrialState.COMPLETE
    assert killed.params.items() <= retries[0].params.items()  # a kill inside suggest leaves fewer params


def test_atlas_warm_starts_from_neighbours_and_tops_up(tmp_path):
    journal = str(tmp_path / "j.log")
    grid = atlas_mod.AtlasGrid(vertical=(-1.5, -2.0), horizontal=(0.0,), payload=(140.0,))
    template = dataclasses.replace(SPEC, conditions=grid.base)
    studies = atlas_mod.run_atlas("t", grid, template, quiet(storage=journal), 10, log=lambda _: None)
    first, second = (studies[grid.study_name("t", c)] for c in grid.cells())
    assert first.trials[0].user_attrs["source"] == "base"
    offered = {source: p for p, source in atlas_mod._warm_sets(first, 5) if p != BASELINE_PARAMS}
    assert offered, "seed 0 finds a feasible non-baseline set in the first cell's 10 trials"
    queued = {t.user_attrs["source"]: t for t in second.trials[: len(offered) + 1]}
    assert queued.pop("base").params == first.trials[0].params
    assert queued.keys() == offered.keys()
    for source, trial in queued.items():
        assert first.trials[int(source.rsplit("#")[1])].params == trial.params
    studies = atlas_mod.run_atlas("t", grid, template, quiet(storage=journal), 11, log=lambda _: None)
    assert [len(s.trials) for s in studies.values()] == [11, 11]
    document = atlas_mod.atlas_document("t", grid, studies, template, journal)
    for cell in document["cells"]:
        assert cell["status"] in ("safe", atlas_mod.NO_SAFE_SET)
        assert (cell["params"] is None) == (cell["status"] == atlas_mod.NO_SAFE_SET)
    safe = [c for c in document["cells"] if c["params"]]
    assert safe, "the baseline lands the −1.5 m/s cell safely"
    conditions = dataclasses.replace(grid.base, vertical_velocity=safe[0]["vertical_velocity"])
    assert atlas_mod.atlas_lookup(document, conditions) == ComplianceParams(**safe[0]["params"])


def test_atlas_and_robustness_commands_write_their_files(tmp_path, capsys):
    out, journal = tmp_path / "atlas", str(tmp_path / "j.log")
    atlas_cli.main(
        ["--vz", "-1.5", "-2.0", "--vx", "0", "--payload", "140", "--n-trials", "2", "--duration", str(SHORT),
         "--storage", journal, "--out", str(out), "--range-points", "3"]
    )  # fmt: skip
    atlas = json.loads((out / "atlas.json").read_text())
    assert [c["vertical_velocity"] for c in atlas["cells"]] == [-1.5, -2.0]
    err = capsys.readouterr().err  # progress per cell by default, plain lines when not on a terminal
    assert "\r" not in err
    for cell in atlas["cells"]:
        assert f"{cell['study']}: 2 trials; {sweep_mod.COMPILE_NOTE}" in err, err
        assert f"{cell['study']}: 2/2 trials, " in err, err
    for name in ("atlas_parameters.png", "atlas_ranges.png"):
        assert (out / name).stat().st_size > 10_000
    ranges = json.loads((out / "atlas_ranges.json").read_text())
    atlas = json.loads((out / "atlas.json").read_text())  # rewritten with the ranges' run info
    for run in (atlas["run"], atlas["ranges"]["run"]):
        assert run["versions"]["fllwr-gym"] and "git" in run
    assert atlas["ranges"]["file"] == "atlas_ranges.json" and isinstance(ranges, list)
    params_file = save_params(tmp_path / "set.json", BASELINE_PARAMS)
    atlas_robustness.main(
        ["--params", str(params_file), "--vz", "-1.0", "-2.1", "-4.5", "--vx", "0", "--duration", str(SHORT),
         "--out", str(tmp_path / "rob")]
    )  # fmt: skip
    robustness_document = json.loads((tmp_path / "rob" / "robustness.json").read_text())
    assert robustness_document["run"]["versions"]["mujoco"]
    rows = robustness_document["rows"]
    for row in rows:
        metrics = simulate_landing(
            dataclasses.replace(PAPER_CASES["vertical"], vertical_velocity=row["vertical_velocity"]),
            BASELINE_PARAMS,
            duration_after_touchdown=SHORT,
        ).metrics
        assert row["safe"] == metrics["success"] and row["torque_margin"] == metrics["torque_margin"]
    assert [r["safe"] for r in rows] == [True, True, False]  # 4.5 m/s is past what the baseline absorbs
    assert all(isinstance(r["safe"], bool) for e in ranges for r in e["rows"])


def test_safe_intervals():
    assert atlas_mod.safe_intervals([-1.0, -3.0, -2.0, -4.0], [True, False, True, True]) == [
        (-4.0, -4.0),
        (-2.0, -1.0),
    ]
    assert atlas_mod.safe_intervals([1.0, 2.0], [False, False]) == []


def test_parameter_set_files(tmp_path):
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps(dataclasses.asdict(BASELINE_PARAMS)))  # what calibrate_baseline writes
    assert load_params(bare) == BASELINE_PARAMS and load_conditions(bare) is None
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"params": {"k0": 1.0, "stiffness": 2.0}}))
    with pytest.raises(ValueError, match="stiffness"):
        load_params(bad)
    path = save_params(tmp_path / "one.json", BASELINE_PARAMS, conditions=PAPER_CASES["parabolic"])
    assert load_param_sets(path) == [BASELINE_PARAMS] and load_conditions(path) == PAPER_CASES["parabolic"]
    with pytest.raises(IndexError):
        load_params(path, 1)


def test_open_study_checks_warm_start_sets_against_the_space(tmp_path):
    storage = open_storage(tmp_path / "j.log")
    outside = dataclasses.replace(BASELINE_PARAMS, k0=1.0)  # below the 10 N·m/rad floor of the space
    with pytest.raises(ValueError, match="k0"):
        open_study("o", SPEC, storage, warm_start=[(outside, "file")])


@pytest.mark.parametrize("module", [sweep, atlas_cli, atlas_robustness])
def test_every_flag_is_documented(module):
    parser = build_parser(module.Args, module.__doc__)
    flags = [a for a in parser._actions if a.option_strings and a.dest != "help"]
    assert len(flags) == len(dataclasses.fields(module.Args))
    assert all(a.help and len(a.help) > 20 for a in flags)


MARGINS = ("torque_margin", "height_margin")


def test_best_set_improves_on_the_base_where_the_front_allows():
    """Of a Pareto set, the pick keeps every margin the base had; only without such a member does it
    fall back to the largest weakest margin."""
    study = open_study("best", SPEC, optuna.storages.InMemoryStorage())

    def add(study: optuna.Study, torque: float, height: float, source: str | None = None) -> None:
        _margin_trial(study, torque, height, True, source)

    add(study, 0.20, 0.55, source="base")
    add(study, 0.30, 0.30)  # largest weakest margin, but gives up height margin
    add(study, 0.22, 0.57)  # improves on both
    add(study, 0.21, 0.60)  # improves on both, smaller weakest margin
    assert sweep_mod.best_trial(study).values == [0.22, 0.57]
    assert sweep_mod.improves_on(sweep_mod.best_trial(study), sweep_mod.base_trial(study), MARGINS)
    worse = open_study("worse", SPEC, optuna.storages.InMemoryStorage())
    add(worse, 0.20, 0.55, source="base")
    add(worse, 0.30, 0.30)
    add(worse, 0.10, 0.70)
    assert sweep_mod.best_trial(worse).values == [0.30, 0.30]  # nothing beats the base: weakest margin


def test_verdict_says_what_the_sweep_did_in_every_case():
    """The summary sentence from margins and feasibility alone: a failed base gets "safe set found" or
    "no safe set found in N trials", never a comparison with margins it did not earn."""
    base = {"torque_margin": 0.20, "height_margin": 0.55}
    verdict = sweep_mod.verdict
    assert verdict(base, False, {"torque_margin": 0.05, "height_margin": 0.2}, 200) == (
        "safe set found where the base fails"
    )
    assert verdict(base, False, None, 120) == "no safe set found in 120 trials (the base fails)"
    assert verdict(None, False, None, 3) == "no safe set found in 3 trials (the base has not run)"
    assert verdict(None, False, base, 3) == "safe set found where the base has not run"
    improved = {"torque_margin": 0.22, "height_margin": 0.55}
    assert verdict(base, True, improved, 200) == "best improves on every margin of the base"
    traded = {"torque_margin": 0.30, "height_margin": 0.30}
    assert verdict(base, True, traded, 200) == "best trades a margin against the base"
    assert verdict(base, True, dict(base), 200, best_is_base=True) == (
        "best is the base: no trial improves on every margin of it"
    )
    assert verdict(base, True, dict(base), 200) == "best equals the base on every margin"
    with pytest.raises(ValueError, match="safe base"):
        verdict(base, True, None, 200)


def _margin_trial(
    study: optuna.Study, torque: float, height: float, safe: bool, source: str | None = None
) -> None:
    space = SPEC.space()
    values = space.values(BASELINE_PARAMS)
    distributions = {
        name: optuna.distributions.FloatDistribution(*space.bounds(name)[:2], log=space.bounds(name)[2])
        for name in values
    }
    attrs = {"torque_margin": torque, "height_margin": height, "reward": 0.0}
    if source:
        attrs["source"] = source
    study.add_trial(
        optuna.trial.create_trial(
            values=[torque, height],
            params=values,
            distributions=distributions,
            user_attrs=attrs,
            system_attrs={"constraints": [-1.0 if safe else 1.0] * len(CONSTRAINT_NAMES)},
        )
    )


def test_study_verdict_reads_the_base_and_best_of_a_study():
    def study(*trials: tuple) -> optuna.Study:
        s = open_study("v", SPEC, optuna.storages.InMemoryStorage())
        for i, (torque, height, safe) in enumerate(trials):
            _margin_trial(s, torque, height, safe, source="base" if i == 0 else None)
        return s

    assert sweep_mod.study_verdict(study((0.0, 0.27, False), (0.08, 0.21, True))) == (
        "safe set found where the base fails"
    )
    assert sweep_mod.study_verdict(study((0.0, 0.27, False), (0.3, 0.1, False))) == (
        "no safe set found in 2 trials (the base fails)"
    )
    assert sweep_mod.study_verdict(study((0.2, 0.55, True), (0.1, 0.4, True))) == (
        "best is the base: no trial improves on every margin of it"
    )
    assert sweep_mod.study_verdict(study((0.2, 0.55, True), (0.25, 0.56, True))) == (
        "best improves on every margin of the base"
    )
    assert sweep_mod.study_verdict(study((0.2, 0.55, True), (0.3, 0.25, True), (0.1, 0.6, True))) == (
        "best trades a margin against the base"
    )


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_prints_plain_lines_to_a_log_and_a_bar_to_a_terminal():
    """Not a terminal: a line per tenth of the run, no carriage returns; a terminal: tqdm's bar."""
    s = open_study("p", SPEC, optuna.storages.InMemoryStorage())
    for i in range(20):
        _margin_trial(s, 0.01 * i, 0.3, safe=i % 4 == 0)
    trials = s.get_trials(states=(TrialState.COMPLETE,))  # not the base open_study queued
    log = io.StringIO()
    progress = sweep_mod.Progress("demo", 20, MARGINS, stream=log)
    for trial in trials:
        progress.add(trial)
    progress.close()
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue()
    assert lines[0] == f"demo: 20 trials; {sweep_mod.COMPILE_NOTE}" and "numba" in lines[0]
    assert len(lines) == 11
    assert lines[1] == "demo: 2/20 trials, 1 feasible, best weakest margin 0.0 %"
    assert lines[-1] == "demo: 20/20 trials, 5 feasible, best weakest margin 16.0 %"
    cut = io.StringIO()
    short = sweep_mod.Progress("cut", 20, MARGINS, stream=cut)
    short.add(trials[1])
    short.close()  # a run cut short still ends with its count
    assert cut.getvalue().splitlines()[-1] == "cut: 1/20 trials, 0 feasible, none safe yet"
    terminal = _Tty()
    bar = sweep_mod.Progress("demo", 20, MARGINS, stream=terminal)
    for trial in trials:
        bar.add(trial)
    bar.close()
    assert "\r" in terminal.getvalue() and "20/20" in terminal.getvalue()
    assert "5 feasible" in terminal.getvalue() and "trials, 5 feasible" not in terminal.getvalue()


def test_sweep_command_logs_progress_and_says_the_base_fails(tmp_path, capsys):
    """The command piped to a file (capsys is no terminal): plain progress lines on stderr; on a slope
    the baseline saturates the IDUs and the summary says so, and the comparison figure is written."""
    out = tmp_path / "out"
    args = ["--study", "d", "--storage", str(tmp_path / "j.log"), "--out", str(out), "--n-trials", "4"]
    sweep.main([*args, "--preset", "vertical", "--slope", "0.15", "--duration", str(SHORT), "--plots"])
    captured = capsys.readouterr()
    assert "\r" not in captured.err
    assert f"d: 4 trials; {sweep_mod.COMPILE_NOTE}" in captured.err and "d: 4/4 trials, " in captured.err
    assert "fails: torque_saturated" in captured.out
    assert "safe set found where the base fails" in captured.out or (
        "no safe set found in 4 trials (the base fails)" in captured.out
    )
    assert "slope 0.15 rad" in captured.out
    assert (out / "landing_comparison.png").stat().st_size > 20_000


def test_landing_traces_are_what_the_failure_was_decided_on():
    """The figure's traces are the metrics' own: their extremes are the landing's peak command torque and
    lowest height, and the failure is marked at the first tick over the limit."""
    from fllwr_gym.fllwr.params import NOZZLE_CLEARANCE
    from fllwr_gym.tuning.comparison import landing_traces

    slope = dataclasses.replace(PAPER_CASES["vertical"], slope=0.15)
    result = simulate_landing(slope, BASELINE_PARAMS, duration_after_touchdown=SHORT)
    traces = landing_traces(result)
    m = result.metrics
    assert traces.reason == m["failure_reason"] == "torque_saturated"
    assert traces.peak_torque.max() == m["peak_command_torque"]
    assert traces.height[traces.t >= 0].min() == m["min_body_height"] > NOZZLE_CLEARANCE
    k = int(np.argmax(traces.peak_torque > 200.0))
    assert traces.failure_time == traces.t[k] > 0.0 and traces.peak_torque[k - 1] <= 200.0
    flat = simulate_landing(PAPER_CASES["vertical"], BASELINE_PARAMS, duration_after_touchdown=SHORT)
    safe = landing_traces(flat)
    assert safe.reason == "" and safe.failure_time is None and safe.peak_torque.max() < 200.0


def test_atlas_parameter_plot_has_units_and_labels_no_safe_set(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    saved: list[Figure] = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *args, **kwargs: saved.append(self))
    cell = {"horizontal_velocity": 0.0, "payload": 140.0}
    atlas = {
        "system": "fllwr",
        "axes": {"vertical_velocity": [-1.5, -2.7], "horizontal_velocity": [0.0], "payload": [140.0]},
        "tuned": ["k0", "transition1_duration"],
        "cells": [
            {**cell, "vertical_velocity": -1.5, "params": {"k0": 1000.0, "transition1_duration": 0.01}},
            {**cell, "vertical_velocity": -2.7, "params": None},
        ],
    }
    atlas_mod.plot_parameters(atlas, tmp_path / "atlas_parameters.png")
    (figure,) = saved
    k0, duration = figure.axes[:2]
    assert (k0.get_ylabel(), duration.get_ylabel()) == ("k0 [N·m/rad]", "transition1_duration [s]")
    assert k0.get_xlabel() == "descent speed |v_z| [m/s]"
    (marker,) = [line for line in k0.get_lines() if line.get_label() == "no safe set found"]
    assert list(marker.get_xdata()) == [2.7] and marker.get_color() == "red"
    assert "no safe set found" in [t.get_text() for t in figure.legends[0].get_texts()]


def test_robustness_lands_the_conditions_the_file_records_unless_preset_is_given(tmp_path, capsys):
    sloped = dataclasses.replace(PAPER_CASES["parabolic"], slope=0.05)
    path = save_params(tmp_path / "best.json", BASELINE_PARAMS, conditions=sloped)  # a slope sweep's set
    grid = ["--vz", "-2.0", "--vx", "0.4", "--duration", "0.3"]
    margins = []
    for flags, landed in (([], sloped), (["--preset", "vertical"], PAPER_CASES["vertical"])):
        out = tmp_path / ("file" if not flags else "preset")
        atlas_robustness.main(["--params", str(path), *grid, "--out", str(out), *flags])
        printed = capsys.readouterr().out
        document = json.loads((out / "robustness.json").read_text())
        assert document["conditions"]["slope"] == landed.slope
        assert f"conditions other than vz, vx, payload: {document['conditions_from']}" in printed
        conditions = dataclasses.replace(landed, vertical_velocity=-2.0, horizontal_velocity=0.4)
        metrics = simulate_landing(conditions, BASELINE_PARAMS, duration_after_touchdown=0.3).metrics
        assert document["rows"][0]["torque_margin"] == metrics["torque_margin"]
        margins.append(metrics["torque_margin"])
    assert margins[0] != margins[1]  # the slope matters: 0 on it, 0.14 on flat ground
    assert (
        "differing from the vertical case in slope 0.05"
        in json.loads((tmp_path / "file" / "robustness.json").read_text())["conditions_from"]
    )
    assert "(--preset)" in document["conditions_from"]


def test_robustness_lands_with_the_options_the_file_records_unless_duration_is_given(tmp_path, capsys):
    recorded = SimulationOptions(duration_after_touchdown=0.4, control_rate=2000.0)
    path = save_params(tmp_path / "best.json", BASELINE_PARAMS, conditions=PAPER_CASES["vertical"],
                       options=recorded)  # fmt: skip
    grid = ["--vz", "-2.0", "--vx", "0"]
    shortened = dataclasses.replace(recorded, duration_after_touchdown=0.3)
    for flags, landed in (([], recorded), (["--duration", "0.3"], shortened)):
        out = tmp_path / ("file" if not flags else "duration")
        atlas_robustness.main(["--params", str(path), *grid, "--out", str(out), *flags])
        printed = capsys.readouterr().out
        document = json.loads((out / "robustness.json").read_text())
        assert document["options"] == dataclasses.asdict(landed)
        assert f"simulation options: {document['options_from']}" in printed
        conditions = dataclasses.replace(PAPER_CASES["vertical"], vertical_velocity=-2.0)
        metrics = simulate_landing(conditions, BASELINE_PARAMS, options=landed).metrics
        assert document["rows"][0]["torque_margin"] == metrics["torque_margin"]
    bare = save_params(tmp_path / "bare.json", BASELINE_PARAMS)
    atlas_robustness.main(["--params", str(bare), *grid, "--out", str(tmp_path / "bare")])
    document = json.loads((tmp_path / "bare" / "robustness.json").read_text())
    assert document["options"] == dataclasses.asdict(SimulationOptions())
    assert "records none" in document["options_from"]


def test_a_trial_costs_at_most_five_durable_journal_writes(tmp_path, monkeypatch):
    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real(fd))[1])
    journal = tmp_path / "j.log"
    study = optimize("d", SPEC, quiet(storage=str(journal), sampler="random", seed=1), 6)
    complete = study.get_trials(states=(TrialState.COMPLETE,))
    assert len(complete) == 6 and all(len(t.params) == len(SPEC.tuned) and t.user_attrs for t in complete)
    assert len(synced) <= 5 * len(complete), f"{len(synced)} fsyncs for {len(complete)} trials"
    reread = optuna.load_study(study_name="d", storage=open_storage(journal))  # every record made it
    assert [(t.params, t.values, t.user_attrs) for t in reread.trials] == [
        (t.params, t.values, t.user_attrs) for t in study.trials
    ]


def test_a_study_resumes_with_the_decided_stop_on_or_off_but_not_with_another_failure_stop(tmp_path, capsys):
    journal, out = tmp_path / "j.log", tmp_path / "out"
    argv = ["--study", "r", "--storage", str(journal), "--out", str(out), *FAST]
    sweep.main([*argv, "--n-trials", "2", "--no-stop-when-decided"])
    sweep.main([*argv, "--n-trials", "2"])  # on by default: the same study, resumed
    trials = optuna.load_study(study_name="r", storage=open_storage(journal)).trials
    assert [t.user_attrs["stop_reason"] != "decided" for t in trials[:2]] == [True, True]
    assert len(trials) == 4 and all(t.state == TrialState.COMPLETE for t in trials)
    with pytest.raises(SystemExit) as stopped:
        sweep.main([*argv, "--n-trials", "1", "--stop-when-failed"])
    assert stopped.value.code == 2 and "stop_when_failed" in capsys.readouterr().err
