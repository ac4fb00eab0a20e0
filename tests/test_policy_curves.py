"""train.policy_curves: a tiny comparison (one algorithm, one seed, 20 landings, 3 held-out conditions)
writes one curve row per checkpoint, is not redone when run again, continues a run to a larger budget,
and draws the figure with reference lines and an extra curve family."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from fllwr_gym.errors import UsageError
from train import policy_curves

# Short landings (0.3 s after touchdown) over a narrow distribution keep each landing ~20-40 ms.
RANGES = ("vertical_velocity=-2.6:-1.6", "horizontal_velocity=0:0.4", "payload=80:140")


def tiny(out: Path, **changes) -> policy_curves.Args:
    values = {
        "algos": ("SAC",),
        "seeds": (0,),
        "budget": 20,
        "checkpoint_every": 10,
        "heldout": out / "heldout.json",
        "n_heldout": 3,
        "ranges": RANGES,
        "duration": 1.5,
        "learning_starts": 5,
        "net_arch": (32, 32),
        "out": out,
        **changes,
    }
    return policy_curves.Args(**values)


def test_curves_rows_resume_and_figure(tmp_path, monkeypatch):
    out = tmp_path / "curves"
    reference = tmp_path / "summary.json"
    rows = [
        {"method": m, "success_rate": s, "torque_margin_mean": 0.3, "height_margin_mean": 0.4}
        for m, s in (("atlas-interp", 0.6), ("atlas-nearest", 0.5), ("optimum", 0.9), ("baseline", 0.3))
    ]
    reference.write_text(json.dumps({"n_conditions": 3, "optimum_trials": 30, "summary": rows}))
    extra = tmp_path / "cbo.json"
    extra.write_text(
        json.dumps(
            [
                {
                    "landings": n,
                    "success_rate": 0.5,
                    "torque_margin_mean": 0.2,
                    "height_margin_mean": 0.3,
                    "seed": 0,
                }
                for n in (0, 20)
            ]
        )
    )
    args = tiny(out, reference=reference, extra_curve=(f"cBO={extra}",))
    first = policy_curves.curves(args)

    with (out / "curves.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [(r["algo"], r["seed"], r["landings"]) for r in table] == [
        ("SAC", "0", str(n)) for n in (0, 10, 20)
    ]
    assert [r["model"] for r in table] == ["ckpt_0_steps.zip", "ckpt_10_steps.zip", "model.zip"]
    for r in table:
        assert 0.0 <= float(r["success_rate"]) <= 1.0
        assert -1.0 <= float(r["torque_margin_mean"]) <= 1.0
        assert -1.0 <= float(r["height_margin_mean"]) <= 1.0
        assert int(r["n"]) == 3
    assert len(json.loads((out / "curves.json").read_text())["rows"]) == 3
    config = json.loads((out / "sac-s0" / "config.json").read_text())
    assert config["n_envs"] == 1 and config["env"]["reward_weights"]["clearance"] == 2.0
    assert (out / "policy_curves.png").stat().st_size > 10_000

    # run again: nothing trained, nothing landed again
    model = out / "sac-s0" / "model.zip"
    stamp = model.stat().st_mtime_ns

    def no_landing(*_args, **_kwargs):
        raise AssertionError("a landed checkpoint was landed again")

    monkeypatch.setattr(policy_curves, "land_model", no_landing)
    assert policy_curves.curves(args) == first
    assert model.stat().st_mtime_ns == stamp
    monkeypatch.undo()

    # a larger budget continues the run from its last checkpoint
    policy_curves.curves(tiny(out, budget=30))
    rows = json.loads((out / "curves.json").read_text())["rows"]
    assert [(r["landings"], r["model"]) for r in rows] == [
        (0, "ckpt_0_steps.zip"),
        (10, "ckpt_10_steps.zip"),
        (20, "ckpt_20_steps.zip"),
        (30, "model.zip"),
    ]
    runs = json.loads((out / "sac-s0" / "config.json").read_text())["runs"]
    assert [(r["from_timesteps"], r["to_timesteps"]) for r in runs] == [(0, 20), (20, 30)]

    # other settings in the same folder are refused, not mixed
    with pytest.raises(UsageError, match="other settings"):
        policy_curves.curves(tiny(out, budget=30, clearance_weight=1.0))


def test_bad_arguments_are_refused_before_training(tmp_path):
    with pytest.raises(UsageError, match="multiple of --ppo-n-steps"):
        policy_curves.curves(tiny(tmp_path, algos=("PPO",), budget=150))
    with pytest.raises(UsageError, match="NAME=PATH"):
        policy_curves.curves(tiny(tmp_path, extra_curve=("no-equals-sign",)))
    assert not (tmp_path / "heldout.json").exists()
