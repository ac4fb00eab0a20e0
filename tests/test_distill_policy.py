"""train.distill_policy: a contextual-BO study's recommendations behaviour-cloned into a SAC actor that
load_policy takes, its learning-curve points, and the same policy from the same study and seed."""

from __future__ import annotations

import json

import numpy as np
import optuna
import pytest
import torch

from fllwr_gym.policy import heldout_conditions, load_policy, make_env, save_condition_set
from fllwr_gym.tuning.storage import open_storage

SMALL = ["--n-conditions", "6", "--epochs", "300", "--net-arch", "32", "32", "--ascent-steps", "40"]
SMALL += ["--ascent-conditions", "16", "--ascent-learning-rate", "1e-3"]


@pytest.fixture(scope="module")
def study_folder(tmp_path_factory):
    from train import contextual_bo

    root = tmp_path_factory.mktemp("distill")
    heldout = save_condition_set(root / "heldout.json", heldout_conditions(None, 3, 1))
    argv = ["--heldout", str(heldout), "--out", str(root / "cbo"), "--n-startup-trials", "4"]
    contextual_bo.main([*argv, "--eval-every", "8", "--n-landings", "8", "--clearance-weight", "3"])
    return root


def _distil(root, out, *extra):
    from train import distill_policy

    argv = ["--cbo", str(root / "cbo"), "--heldout", str(root / "heldout.json"), "--out", str(out)]
    distill_policy.main([*argv, "--landings", "4", "8", *SMALL, *extra])
    return json.loads((out / "curve.json").read_text()), json.loads((out / "evaluations.json").read_text())


def test_distilled_policies_load_and_write_a_curve(study_folder):
    from train import contextual_bo

    out = study_folder / "distilled"
    curve, evals = _distil(study_folder, out)
    assert [p["landings"] for p in curve] == [4, 8]
    for point in curve:
        assert tuple(point) == contextual_bo.CURVE_KEYS and 0.0 <= point["success_rate"] <= 1.0
    for n in (4, 8):
        policy = load_policy(out / "seed0" / f"n{n}" / "model.zip")
        assert policy.config["distilled"]["landings"] == n
        assert policy.env.reward_weights.clearance == 3.0  # the study's env, not the default's
        assert policy.config["algorithm"] == "SAC" and policy.config["total_timesteps"] == 0
        distilled = policy.config["distilled"]
        assert distilled["posterior_mean_after_ascent"] > distilled["posterior_mean_before_ascent"]
        assert 0.0 <= distilled["cloning_summary"]["success_rate"] <= 1.0
    assert len(evals) == 2
    again, evals_again = _distil(study_folder, out, "--figure", str(study_folder / "curves.png"))
    assert again == curve and len(evals_again) == 2  # every point there: nothing computed again
    assert (study_folder / "curves.png").stat().st_size > 10_000


def test_same_study_and_seed_give_the_same_policy(study_folder):
    _distil(study_folder, study_folder / "one", "--landings", "8")
    _distil(study_folder, study_folder / "two", "--landings", "8")
    a = load_policy(study_folder / "one" / "seed0" / "n8" / "model.zip").model.actor.state_dict()
    b = load_policy(study_folder / "two" / "seed0" / "n8" / "model.zip").model.actor.state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_behaviour_cloning_reproduces_the_targets():
    from stable_baselines3 import SAC

    from train.distill_policy import fit_actor

    env = make_env()
    rng = np.random.default_rng(3)
    observations = rng.uniform(-1.0, 1.0, (8, env.observation_space.shape[0])).astype(np.float32)
    targets = rng.uniform(-0.9, 0.9, (8, env.action_space.shape[0])).astype(np.float32)
    model = SAC("MlpPolicy", env, seed=0, device="cpu", buffer_size=1, policy_kwargs={"net_arch": [64, 64]})
    before = float(np.mean((model.predict(observations, deterministic=True)[0] - targets) ** 2))
    error = fit_actor(model, observations, targets, epochs=1500, learning_rate=1e-3)
    actions = model.predict(observations, deterministic=True)[0]
    assert error < 1e-4 < before
    assert np.max(np.abs(actions - targets)) < 0.02


def test_a_study_that_is_not_contextual_bo_is_refused(tmp_path):
    from train.distill_policy import study_env_kwargs

    study = optuna.create_study(study_name="cbo/seed0", storage=open_storage(tmp_path / "journal.log"))
    with pytest.raises(ValueError, match="records no env"):
        study_env_kwargs(study)


def test_the_batch_posterior_is_the_models_own_and_differentiable(study_folder):
    from fllwr_gym.tuning.contextual import fit_model
    from train import contextual_bo

    storage = open_storage(study_folder / "cbo" / "journal.log")
    study = optuna.load_study(study_name="cbo/seed0", storage=storage)
    env = make_env(contextual_bo.env_kwargs_of(contextual_bo.Args()))
    obs_names, _ = contextual_bo.param_names(env)
    gp = fit_model(study, obs_names)
    rng = np.random.default_rng(5)
    context = torch.tensor(rng.uniform(-1.0, 1.0, (4, len(gp.context))), dtype=torch.float64)
    params = torch.tensor(rng.uniform(-1.0, 1.0, (4, len(gp.param_names))), dtype=torch.float64)
    params.requires_grad_(True)
    mean, var = gp.posterior_of_batch(context, params)
    for i in range(4):
        expected = gp.predict(
            dict(zip(gp.context, context[i].tolist(), strict=True)),
            dict(zip(gp.param_names, params[i].tolist(), strict=True)),
        )
        assert float(mean[i].detach()) == pytest.approx(expected[0], rel=1e-12, abs=1e-12)
        assert float(var[i].detach().sqrt()) == pytest.approx(expected[1], rel=1e-12, abs=1e-12)
    mean.sum().backward()
    assert params.grad is not None and torch.isfinite(params.grad).all() and params.grad.abs().sum() > 0


def test_offline_sac_on_the_studys_landings_runs(study_folder, capsys):
    from tools import cbo_offline_sac

    argv = ["--cbo", str(study_folder / "cbo"), "--heldout", str(study_folder / "heldout.json")]
    cbo_offline_sac.main([*argv, "--landings", "8", "--gradient-steps", "5", "--net-arch", "16"])
    assert "SAC offline on 8 landings of cbo/seed0, 5 gradient steps" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        cbo_offline_sac.main([*argv, "--landings", "9"])  # more than the study has
