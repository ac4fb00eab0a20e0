"""Contextual BO (fllwr_gym.tuning.contextual, train.contextual_bo): the proposals depend on the enqueued
context (a plain GPSampler's do not), the recommendation follows it, same seed same proposals, and the
script's learning curve."""

from __future__ import annotations

import json

import numpy as np
import optuna
import pytest
from optuna.distributions import FloatDistribution

from fllwr_gym.policy import heldout_conditions, make_env, save_condition_set
from fllwr_gym.tuning.contextual import ContextualGPSampler, fit_model, ucb_beta
from fllwr_gym.tuning.storage import open_storage

SPACE = {
    "c": FloatDistribution(-1.0, 1.0),
    "x": FloatDistribution(-1.0, 1.0),
    "y": FloatDistribution(-1.0, 1.0),
}


def objective(c: float, x: float, y: float) -> float:
    """Best x is the context c: a parameter optimum that moves with the context."""
    return -((x - c) ** 2) - 0.1 * y**2


def history(n: int = 30, seed: int = 0) -> list[optuna.trial.FrozenTrial]:
    rng = np.random.default_rng(seed)
    trials = []
    for c, x, y in rng.uniform(-1.0, 1.0, (n, 3)):
        params = {"c": float(c), "x": float(x), "y": float(y)}
        trials.append(optuna.trial.create_trial(params=params, distributions=SPACE, value=objective(c, x, y)))
    return trials


def propose(sampler: optuna.samplers.BaseSampler, context: float) -> dict[str, float]:
    """The next trial's parameters after ``history()`` with the context enqueued."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", sampler=sampler)
    study.add_trials(history())
    study.enqueue_trial({"c": context})
    trial = study.ask()
    return {name: trial.suggest_float(name, -1.0, 1.0) for name in SPACE}


def test_the_proposal_follows_the_enqueued_context_and_plain_gp_does_not():
    ours = {c: propose(ContextualGPSampler(["c"], seed=1), c) for c in (-0.8, 0.8)}
    plain = {c: propose(optuna.samplers.GPSampler(seed=1), c) for c in (-0.8, 0.8)}
    for c in (-0.8, 0.8):
        assert ours[c]["c"] == c and plain[c]["c"] == c  # the enqueued context is the trial's
    assert ours[-0.8]["x"] < -0.3 and ours[0.8]["x"] > 0.3  # the optimum in x moves with c
    # plain GPSampler optimises its acquisition over c too, then the enqueued c overrides: x ignores c
    assert plain[-0.8]["x"] == plain[0.8]["x"]


def test_recommend_maximises_the_posterior_mean_at_the_context():
    study = optuna.create_study(direction="maximize")
    study.add_trials(history(40))
    model = fit_model(study, ["c"])
    for c in (-0.6, 0.0, 0.6):
        best = model.recommend({"c": c})
        assert set(best) == {"x", "y"}
        assert abs(best["x"] - c) < 0.25
        assert model.recommend({"c": c}) == best  # seeded
    mean_here, _ = model.predict({"c": 0.6}, {"x": 0.6, "y": 0.0})
    mean_there, _ = model.predict({"c": 0.6}, {"x": -0.6, "y": 0.0})
    assert mean_here > mean_there
    with pytest.raises(ValueError, match="missing"):
        model.recommend({"x": 0.0})


def run_study(seed: int, n: int = 14) -> list[dict[str, float]]:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        direction="maximize", sampler=ContextualGPSampler(["c"], seed=seed, n_startup_trials=6)
    )
    rng = np.random.default_rng(0)
    for c in rng.uniform(-1.0, 1.0, n):
        study.enqueue_trial({"c": float(c)})
        trial = study.ask()
        p = {name: trial.suggest_float(name, -1.0, 1.0) for name in SPACE}
        study.tell(trial, objective(**p))
    return [t.params for t in study.trials]


def test_same_seed_same_proposals():
    first = run_study(3)
    assert run_study(3) == first
    assert run_study(4) != first


def test_a_trial_without_its_context_is_refused():
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", sampler=ContextualGPSampler(["c"], seed=0))
    study.add_trials(history(12))
    trial = study.ask()
    with pytest.raises(ValueError, match="enqueue"):
        trial.suggest_float("c", -1.0, 1.0)
    with pytest.raises(ValueError, match="context"):
        ContextualGPSampler([])


def test_ucb_beta_grows_slowly():
    betas = [ucb_beta(t) for t in (1, 10, 100, 1000)]
    assert all(b > 0 for b in betas) and betas == sorted(betas)
    assert betas[-1] < 10.0
    with pytest.raises(ValueError):
        ucb_beta(0)


def test_contextual_bo_script_writes_a_resumable_learning_curve(tmp_path):
    from train import contextual_bo

    heldout = save_condition_set(tmp_path / "heldout.json", heldout_conditions(None, 3, 1))
    out = tmp_path / "cbo"
    argv = ["--heldout", str(heldout), "--out", str(out), "--n-startup-trials", "4", "--eval-every", "4"]
    contextual_bo.main([*argv, "--n-landings", "8"])
    curve = json.loads((out / "curve.json").read_text())
    assert [p["landings"] for p in curve] == [4, 8]
    for point in curve:
        assert tuple(point) == contextual_bo.CURVE_KEYS
        assert point["seed"] == 0 and 0.0 <= point["success_rate"] <= 1.0 and point["wall_s"] > 0
    evaluations = json.loads((out / "evaluations.json").read_text())
    for evaluation in evaluations:  # each held-out set with the GP's p_safe, the verdicts scored
        assert len(evaluation["p_safe"]) == 3 and all(0.0 <= p <= 1.0 for p in evaluation["p_safe"])
        assert evaluation["no_safe_set"]["n"] == 3
    study = optuna.load_study(study_name="cbo/seed0", storage=open_storage(out / "journal.log"))
    trials = study.get_trials()
    assert len(trials) == 8
    env = make_env(contextual_bo.env_kwargs_of(contextual_bo.Args()))
    obs_names, action_names = contextual_bo.param_names(env)
    assert all(trials[0].params[n] == 0.0 for n in action_names)  # trial 0: the baseline
    for n, trial in enumerate(trials):  # each trial's context is the drawn condition's observation
        expected = env.conditions_to_observation(contextual_bo.context_of(env, 0, n))
        assert [trial.params[name] for name in obs_names] == [float(v) for v in expected]
    again = ["--heldout", str(heldout), "--out", str(tmp_path / "again"), "--n-startup-trials", "4"]
    contextual_bo.main([*again, "--eval-every", "8", "--n-landings", "8"])  # same seed, same landings
    copy = optuna.load_study(study_name="cbo/seed0", storage=open_storage(tmp_path / "again" / "journal.log"))
    assert [t.params for t in copy.get_trials()] == [t.params for t in trials]
    assert [t.value for t in copy.get_trials()] == [t.value for t in trials]
    (out / "curve.json").write_text(json.dumps(curve[1:]))  # as if killed before writing its point
    contextual_bo.main([*argv, "--n-landings", "8"])  # no landing to add: writes the missing point
    assert len(study.get_trials()) == 8
    assert json.loads((out / "curve.json").read_text()) == curve
    contextual_bo.main([*argv, "--n-landings", "10"])  # resumes: 2 more landings, the end point
    assert len(study.get_trials()) == 10
    assert [p["landings"] for p in json.loads((out / "curve.json").read_text())] == [4, 8, 10]
    timing = json.loads((out / "timing.json").read_text())
    assert len(timing["0"]["sample_s"]) == 10
