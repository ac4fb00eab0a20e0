"""A sweep's design margin: stored with its study, shifting feasibility exactly as the constraints do."""

from __future__ import annotations

import optuna
import pytest

from fllwr_gym.fllwr.objectives import landing_constraints
from fllwr_gym.fllwr.params import PAPER_CASES
from fllwr_gym.fllwr.simulation.options import SimulationOptions
from fllwr_gym.tuning.storage import open_storage
from fllwr_gym.tuning.sweep.spec import SweepSpec, named_constraints
from train import sweep

FAST = ["--duration", "1.5", "--no-progress", "--no-plots", "--preset", "vertical"]


def test_margin_is_stored_and_tightens_feasibility(tmp_path):
    journal = tmp_path / "j.log"
    for name, margin in (("plain", "0"), ("strict", "0.3")):
        sweep.main(["--study", name, "--storage", str(journal), "--out", str(tmp_path / name),
                    "--n-trials", "4", "--margin", margin, *FAST])  # fmt: skip
    storage = open_storage(journal)
    plain = optuna.load_study(study_name="plain", storage=storage).trials
    strict = optuna.load_study(study_name="strict", storage=storage).trials
    assert [t.params for t in plain] == [t.params for t in strict]  # same seed, same sets
    for p, s in zip(plain, strict, strict=True):
        expected = landing_constraints(p.user_attrs, margin=0.3)
        assert named_constraints(s) == expected
    # the baseline lands the vertical case with a torque margin under 30 %: feasible without, not with
    assert all(c <= 0 for c in named_constraints(plain[0]).values())
    assert any(c > 0 for c in named_constraints(strict[0]).values())


def test_margin_round_trips_and_is_refused_where_it_does_not_apply():
    spec = SweepSpec(conditions=PAPER_CASES["vertical"], options=SimulationOptions(), margin=0.1)
    assert SweepSpec.from_attrs(spec.to_attrs()) == spec
    assert "margin" not in SweepSpec().to_attrs()  # studies without one keep their stored form
    assert spec.landing_system.margin == 0.1
    with pytest.raises(ValueError, match="margin"):
        SweepSpec(margin=1.0)
    with pytest.raises(ValueError, match="no design margin"):
        SweepSpec(system="impedance-leg", margin=0.1)
