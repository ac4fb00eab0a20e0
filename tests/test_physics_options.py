"""The physics-options study (tools/physics_options.py) compares like with like: its scenario path with
MuJoCo's default options is the ordinary landing bit for bit, and a changed option reaches the physics."""

from __future__ import annotations

import dataclasses

import mujoco

from fllwr_gym.fllwr.params import PAPER_CASES
from fllwr_gym.fllwr.simulation.simulate import simulate_landing
from tools.physics_options import VARIANTS, _scenario, compare

SHORT = 0.3  # s after touchdown


def _metrics(conditions, start, apply=None):
    options = {"start": start, "duration_after_touchdown": SHORT}
    if apply is None:
        return simulate_landing(conditions, **options).metrics
    return simulate_landing(conditions, scenario=_scenario(conditions, apply), **options).metrics


def test_the_default_variant_is_the_ordinary_landing():
    for start in ("touchdown", "release"):
        conditions = dataclasses.replace(PAPER_CASES["parabolic"], slope=0.05)
        assert _metrics(conditions, start, VARIANTS["default"]) == _metrics(conditions, start)


def test_a_changed_option_reaches_the_physics():
    conditions = PAPER_CASES["vertical"]
    scenario = _scenario(conditions, VARIANTS["cone pyramidal"])
    assert scenario.model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    default = _metrics(conditions, "touchdown")
    pyramidal = _metrics(conditions, "touchdown", VARIANTS["cone pyramidal"])
    assert pyramidal["peak_torque"] != default["peak_torque"]
    keys = ("peak_torque", "min_body_height", "success")
    rows = [{k: m[k] for k in keys} for m in (default, pyramidal)]
    diff = compare(rows[:1], rows[1:])
    assert (
        diff["peak_torque"] == abs(rows[1]["peak_torque"] - rows[0]["peak_torque"]) / rows[0]["peak_torque"]
    )


def test_land_all_times_every_variant_on_every_landing_in_rotated_order(monkeypatch):
    """Each landing is landed ``repeats`` times with each variant, the variants' order rotated from one
    run of the set to the next; a variant that does the default's work lands the same rows."""
    from tools import physics_options

    cases = [(name, PAPER_CASES[name], None, "touchdown") for name in ("vertical", "parabolic")]
    monkeypatch.setattr(physics_options, "fllwr_landings", lambda random, seed: iter(cases))
    order = []

    def short_landing(conditions, params, *, start, scenario):
        order.append(next(name for name, s in scenarios.items() if s is scenario))
        return simulate_landing(
            conditions, params, start=start, scenario=scenario, duration_after_touchdown=SHORT
        )

    scenarios: dict = {}
    real_scenario = physics_options._scenario

    def remembered(conditions, apply):
        scenario = real_scenario(conditions, apply)
        scenarios[next(name for name, a in VARIANTS.items() if a is apply)] = scenario
        return scenario

    monkeypatch.setattr(physics_options, "_scenario", remembered)
    monkeypatch.setattr(physics_options, "simulate_landing", short_landing)
    variants = ["default", "iterations 5", "cone pyramidal"]
    rows, costs = physics_options.land_all(0, 0, variants, repeats=2)
    assert order == [
        "default", "iterations 5", "cone pyramidal", "iterations 5", "cone pyramidal", "default",
        "iterations 5", "cone pyramidal", "default", "cone pyramidal", "default", "iterations 5",
    ]  # fmt: skip
    assert rows["iterations 5"] == rows["default"] and rows["cone pyramidal"] != rows["default"]
    assert [row["name"] for row in rows["default"]] == ["vertical", "parabolic"]
    assert set(costs) == set(variants) and all(cost > 0.0 for cost in costs.values())
