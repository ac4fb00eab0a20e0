"""The calibration's criteria on synthetic figures (no landing simulated), and its search space's order."""

from __future__ import annotations

import numpy as np
import pytest

from evaluate.calibrate_baseline import (
    BANDED,
    CONSTRAINT_NAMES,
    MECHANISM_WORDS,
    SEARCH_SPACE,
    START,
    band_errors,
    choose,
    constraints,
    feasible,
    objectives,
    params_from,
    pareto_front,
    side_hold_front,
    side_hold_table,
    unmet,
)
from fllwr_gym.fllwr.params import BASELINE_PARAMS, IDU_SPEED_LIMIT


def paper_figures() -> dict[str, object]:
    """Figures at the paper's values, every hard constraint met."""
    fig: dict[str, object] = {name: value for name, (value, _, _) in BANDED.items()}
    fig.update(vertical_min_body_height=0.3983, parabolic_min_body_height=0.3965)
    for case in ("vertical", "parabolic"):
        fig.update(
            {
                f"{case}_success": True,
                f"{case}_failure_reason": "",
                f"{case}_peak_joint_speed": 4.0,
                f"{case}_settling_time": 1.0,
                f"{case}_side_deflection_deg": 0.5,
                f"{case}_peak_torque_joint": "leg1_thigh",
            }
        )
    fig.update(parabolic_level_time=2.5, vertical_max_roll_deg=0.1, vertical_max_pitch_deg=0.1)
    return fig


def test_paper_values_meet_every_criterion():
    fig = paper_figures()
    assert feasible(constraints(fig)), unmet(constraints(fig))
    assert objectives(band_errors(fig)) == (0.0, 0.0)
    assert set(constraints(fig)) == set(CONSTRAINT_NAMES)


@pytest.mark.parametrize("name", list(BANDED))
@pytest.mark.parametrize(("scale", "inside"), [(0.9, True), (1.1, False), (-0.9, True), (-1.1, False)])
def test_band_edges(name, scale, inside):
    paper, band, _ = BANDED[name]
    fig = paper_figures()
    fig[name] = paper + scale * band
    errors = band_errors(fig)
    assert errors[name] == pytest.approx(scale)
    assert (abs(errors[name]) <= 1.0) is inside


@pytest.mark.parametrize(
    ("key", "value", "constraint"),
    [
        ("vertical_peak_torque_joint", "leg2_rocker", "vertical_peak_not_thigh"),
        ("parabolic_side_deflection_deg", 1.2, "parabolic_side_hold"),
        ("vertical_peak_joint_speed", 1.01 * IDU_SPEED_LIMIT, "vertical_overspeed"),
        ("parabolic_settling_time", -1.0, "parabolic_not_settled"),
        ("parabolic_success", False, "parabolic_failed"),
        ("vertical_peak_torque_time_after_touchdown", 0.01, "vertical_peak_at_impact"),
        ("parabolic_level_time", 3.2, "parabolic_level_after_3s"),
        ("vertical_max_roll_deg", 2.5, "vertical_roll_over_2deg"),
        ("parabolic_min_body_height", 0.3983, "lowest_height_order"),
    ],
)
def test_each_hard_constraint_flags_its_violation_alone(key, value, constraint):
    fig = paper_figures()
    fig[key] = value
    assert unmet(constraints(fig)) == [constraint]


@pytest.mark.parametrize("seed", range(10))
def test_search_space_keeps_the_gains_in_the_papers_order(seed):
    """Any sample of the search space gives K0 < K2 and B0 < B2 < B3 (000 Sec. 4.4)."""
    rng = np.random.default_rng(seed)
    values = {
        name: float(np.exp(rng.uniform(np.log(lo), np.log(hi))) if log else rng.uniform(lo, hi))
        for name, (lo, hi, log) in SEARCH_SPACE.items()
    }
    params = params_from(values)
    assert params.k0 < params.k2
    assert params.b0 < params.b2 < params.b3


def test_baseline_is_in_the_papers_order():
    assert BASELINE_PARAMS.k0 < BASELINE_PARAMS.k2
    assert BASELINE_PARAMS.b0 < BASELINE_PARAMS.b2 < BASELINE_PARAMS.b3
    assert params_from(START).k0 < params_from(START).k2


def test_pareto_front():
    points = [(1.0, 5.0), (2.0, 2.0), (3.0, 3.0), (0.5, 9.0), (4.0, 1.0)]
    assert [points[i] for i in pareto_front(points)] == [(0.5, 9.0), (1.0, 5.0), (2.0, 2.0), (4.0, 1.0)]


class FakeTrial:
    def __init__(self, number: int, values: tuple[float, float], fig: dict[str, object]):
        self.number, self.values = number, values
        errors = band_errors(fig)
        self.user_attrs = {"constraints": constraints(fig), "band_loss": sum(e * e for e in errors.values())}


def test_choose_prefers_every_constraint_then_falls_back_to_the_mechanism_words():
    good = FakeTrial(0, (2.0, 2.0), paper_figures())
    rocker = paper_figures()
    rocker["vertical_peak_torque_joint"] = "leg1_rocker"
    rocker_trial = FakeTrial(1, (0.5, 0.5), rocker)
    failed = paper_figures()
    failed["parabolic_success"] = False
    failed_trial = FakeTrial(2, (0.1, 0.1), failed)
    assert choose([good, rocker_trial, failed_trial])[0] is good
    best, why = choose([rocker_trial, failed_trial])
    assert best is rocker_trial and "vertical_peak_not_thigh" in why
    assert set(MECHANISM_WORDS) >= {"vertical_peak_not_thigh", "parabolic_side_hold"}
    best, why = choose([failed_trial])
    assert best is failed_trial and "parabolic_failed" in why
    with pytest.raises(SystemExit):
        choose([])


def side_hold_trial(number: int, deflection: float, peak: float, **changes: object) -> FakeTrial:
    fig = {**paper_figures(), **changes}
    fig.update(parabolic_side_deflection_deg=deflection, parabolic_peak_torque=peak)
    trial = FakeTrial(number, (0.0, 0.0), fig)
    trial.user_attrs.update(parabolic_side_deflection_deg=deflection, parabolic_peak_torque=peak)
    trial.params = {"k2": 1000.0 + number, "b3": 100.0}
    return trial


def test_side_hold_front_keeps_the_trade_off_of_the_sets_missing_only_the_side_holds():
    held_loosely = side_hold_trial(0, 2.0, 180.0)  # misses the side hold only
    tighter = side_hold_trial(1, 1.5, 195.0)
    dominated = side_hold_trial(2, 2.5, 190.0)
    rocker = side_hold_trial(3, 0.5, 150.0, vertical_peak_torque_joint="leg1_rocker")  # misses another
    trials = [("a", held_loosely), ("b", tighter), ("a", dominated), ("b", rocker)]
    front = side_hold_front(trials)
    assert [t for _, t in front] == [tighter, held_loosely]
    assert {c for _, t in front for c in unmet(t.user_attrs["constraints"])} == {"parabolic_side_hold"}
    table = side_hold_table(front).splitlines()
    assert len(table) == 4 and table[2].startswith("| 1.500 | 195.0 | 1001 | 100.0 | b, 1 |")
