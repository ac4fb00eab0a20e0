"""landing_constraints / landing_reward: the documented formulas on hand-made metrics."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fllwr_gym.fllwr.objectives import (
    CONSTRAINT_NAMES,
    GAP_MIN,
    REWARD_TERMS,
    TIP_OVER_ANGLE,
    WEIGHT_MAX,
    RewardWeights,
    landing_constraints,
    landing_reward,
    reward_bounds,
    total_reward,
)
from fllwr_gym.fllwr.params import IDU_SPEED_LIMIT
from fllwr_gym.fllwr.simulation.metrics import BOUNCE_LIMIT
from tests.fuzz_strategies import landing_metrics, reward_weights

PROPERTY = settings(max_examples=400, deadline=None, derandomize=True)


def metrics(**kw: object) -> dict[str, object]:
    base: dict[str, object] = {
        "peak_command_torque": 150.0,
        "height_margin": 0.5,
        "bounce_height": 0.0,
        "max_roll_deg": 2.0,
        "max_pitch_deg": 9.0,
        "peak_joint_speed": 0.5 * IDU_SPEED_LIMIT,
        "settle_excess": -0.5,
        "success": True,
        "failure_reason": "",
    }
    base.update(kw)
    return base


def test_constraints_of_a_safe_landing() -> None:
    c = landing_constraints(metrics())
    assert tuple(c) == CONSTRAINT_NAMES
    assert c == {
        "torque": -0.25,
        "clearance": -0.5,
        "bounce": -1.0,
        "tip_over": 9.0 / 45.0 - 1.0,
        "joint_overspeed": -0.5,
        "settling": 0.0,
        "failure": 0.0,
    }
    assert all(v <= 0 for v in c.values())


def test_constraints_of_violations() -> None:
    c = landing_constraints(
        metrics(
            peak_command_torque=260.0,
            height_margin=-0.1,
            bounce_height=2 * BOUNCE_LIMIT,
            max_roll_deg=50.0,
            peak_joint_speed=2 * IDU_SPEED_LIMIT,
            settle_excess=3.0,
            success=False,
            failure_reason="torque_saturated",
        )
    )
    assert c["joint_overspeed"] == pytest.approx(1.0)
    assert c["settling"] == 0.0  # charged only to a landing that failed as not_settled
    assert (
        landing_constraints(metrics(settle_excess=3.0, success=False, failure_reason="not_settled"))[
            "settling"
        ]
        == 3.0
    )
    assert c["torque"] == pytest.approx(0.3) and c["clearance"] == pytest.approx(0.1)
    assert c["bounce"] == pytest.approx(1.0) and c["tip_over"] == pytest.approx(50.0 / TIP_OVER_ANGLE - 1.0)
    assert c["failure"] == 1.0
    assert landing_constraints(metrics(peak_command_torque=260.0), torque_limit=300.0)[
        "torque"
    ] == pytest.approx(260.0 / 300.0 - 1.0)


def test_reward_terms_and_their_sum() -> None:
    terms = landing_reward(metrics(bounce_height=BOUNCE_LIMIT / 2))
    assert tuple(terms) == REWARD_TERMS
    assert terms["reward_torque"] == 0.25 and terms["reward_clearance"] == 0.5
    assert terms["reward_bounce"] == pytest.approx(-0.1) and terms["reward_tilt"] == pytest.approx(-0.2)
    assert terms["reward_failure"] == 0.0
    assert total_reward(terms) == math.fsum(terms.values())
    assert total_reward(dict(reversed(list(terms.items())))) == total_reward(terms)  # order-free
    w = RewardWeights(torque=2.0, clearance=0.0, bounce=1.0, tilt=0.0, failure=10.0)
    failed = landing_reward(metrics(peak_command_torque=500.0, bounce_height=1.0, success=False), w)
    assert failed == {
        "reward_torque": -2.0,  # margin −1.5 clipped at −1
        "reward_clearance": 0.0,
        "reward_bounce": -10.0,  # capped at ten limits
        "reward_tilt": -0.0,
        "reward_failure": -13.0,  # −(P + S), S = 2 + 0 + 0 + 1 + 0
        "reward_weakest": -0.0,
    }


def test_every_failure_scores_below_every_success_with_default_weights() -> None:
    worst_success = metrics(
        peak_command_torque=200.0, height_margin=1e-9, bounce_height=BOUNCE_LIMIT, max_pitch_deg=44.999
    )
    best_failure = metrics(
        peak_command_torque=0.0,
        height_margin=5.0,
        bounce_height=0.0,
        max_roll_deg=0.0,
        max_pitch_deg=0.0,
        success=False,
    )
    assert total_reward(landing_reward(best_failure)) < total_reward(landing_reward(worst_success))


@pytest.mark.parametrize(
    ("m", "match"),
    [
        ({k: v for k, v in metrics().items() if k != "height_margin"}, "'height_margin'"),
        (metrics(bounce_height=math.nan), "'bounce_height'"),
        (metrics(max_roll_deg="0"), "'max_roll_deg'"),
        (metrics(success=1), "success"),
    ],
)
def test_bad_metrics_raise(m: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        landing_constraints(m)
    with pytest.raises(ValueError, match=match):
        landing_reward(m)


def test_bad_weights_and_limits_raise() -> None:
    with pytest.raises(ValueError, match=r"RewardWeights\.bounce"):
        RewardWeights(bounce=-1.0)
    with pytest.raises(ValueError, match="torque_limit"):
        landing_constraints(metrics(), torque_limit=0.0)
    with pytest.raises(ValueError, match="RewardWeights"):
        landing_reward(metrics(), {"torque": 1.0})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("torque", "height", "weakest"),
    [(150.0, 0.5, 0.25), (20.0, 0.3, 0.3), (500.0, 0.5, -1.0), (0.0, 3.0, 1.0), (100.0, -0.2, -0.2)],
)
def test_weakest_term_is_the_weaker_margin_clipped(torque: float, height: float, weakest: float) -> None:
    m = metrics(peak_command_torque=torque, height_margin=height, success=torque <= 200.0 and height > 0.0)
    assert landing_reward(m)["reward_weakest"] == 0.0  # off by default: the reward is the sum of the others
    terms = landing_reward(m, RewardWeights(weakest=2.0))
    assert terms["reward_weakest"] == pytest.approx(2.0 * weakest)
    assert terms["reward_weakest"] == 2.0 * min(
        terms["reward_torque"], terms["reward_clearance"]
    )  # w_τ = w_h = 1


def test_failures_stay_below_successes_with_the_shipped_policys_weights() -> None:
    """The shipped policy's training weights (clearance 3, P 4): a failure at its best, 4 below a success
    at its worst (a penalty of P alone, 4 < w_τ + w_h + w_b + w_θ = 5.2, would not order them)."""
    w = RewardWeights(clearance=3.0, failure=4.0)
    worst_success = metrics(
        peak_command_torque=200.0,
        height_margin=1e-9,
        bounce_height=BOUNCE_LIMIT,
        max_pitch_deg=TIP_OVER_ANGLE,
    )
    best_failure = metrics(
        peak_command_torque=0.0, height_margin=5.0, max_roll_deg=0.0, max_pitch_deg=0.0, success=False
    )
    failure, success = (
        total_reward(landing_reward(best_failure, w)),
        total_reward(landing_reward(worst_success, w)),
    )
    assert failure == pytest.approx(-5.2, abs=1e-12) and success == pytest.approx(-1.2, abs=1e-8)
    assert success - failure == pytest.approx(4.0, abs=1e-8)  # P
    assert landing_reward(best_failure, w)["reward_failure"] == -9.2  # −(P + S), S = 1 + 3 + 0 + 0.2 + 1


@PROPERTY
@given(w=reward_weights(), success=landing_metrics(True), failure=landing_metrics(False))
def test_every_failure_scores_below_every_success_for_every_admitted_weight(
    w: RewardWeights, success: dict, failure: dict
) -> None:
    good, bad = total_reward(landing_reward(success, w)), total_reward(landing_reward(failure, w))
    bounds = reward_bounds(w)
    assert bounds["success"][0] <= good <= bounds["success"][1]
    assert bounds["failure"][0] <= bad <= bounds["failure"][1]
    assert bad < good
    assert bounds["success"][0] - bounds["failure"][1] >= w.failure * (1 - 1e-9)  # the gap is P


@PROPERTY
@given(w=reward_weights())
def test_the_bounds_are_the_rewards_of_the_extreme_landings(w: RewardWeights) -> None:
    """Each bound of ``reward_bounds`` is attained: the best failure is ``P`` below the worst success."""
    extremes = {
        "worst success": metrics(
            peak_command_torque=200.0,
            height_margin=0.0,  # the infimum: a success keeps h_min > h_c
            bounce_height=BOUNCE_LIMIT,
            max_roll_deg=TIP_OVER_ANGLE,
        ),
        "best success": metrics(
            peak_command_torque=0.0, height_margin=1.0, max_roll_deg=0.0, max_pitch_deg=0.0
        ),
        "worst failure": metrics(
            peak_command_torque=400.0,
            height_margin=-1.0,
            bounce_height=10 * BOUNCE_LIMIT,
            max_roll_deg=TIP_OVER_ANGLE,
            success=False,
            failure_reason="torque_saturated",
        ),
        "best failure": metrics(
            peak_command_torque=0.0,
            height_margin=1.0,
            max_roll_deg=0.0,
            max_pitch_deg=0.0,
            success=False,
            failure_reason="diverged",
        ),
    }
    reward = {name: total_reward(landing_reward(m, w)) for name, m in extremes.items()}
    bounds = reward_bounds(w)
    assert bounds == {
        "success": (reward["worst success"], reward["best success"]),
        "failure": (reward["worst failure"], reward["best failure"]),
    }
    assert landing_reward(extremes["best failure"], w)["reward_failure"] == -w.penalty
    assert w.penalty == math.fsum((w.failure, w.torque, w.clearance, w.weakest, w.bounce, w.tilt))


@PROPERTY
@given(w=reward_weights(), m=st.one_of(landing_metrics(True), landing_metrics(False)), seed=st.randoms())
def test_the_reward_is_the_exact_sum_of_its_terms_in_any_order(w: RewardWeights, m: dict, seed) -> None:
    terms = landing_reward(m, w)
    assert tuple(terms) == REWARD_TERMS and all(math.isfinite(v) for v in terms.values())
    shuffled = list(terms.values())
    seed.shuffle(shuffled)
    assert total_reward(terms) == math.fsum(shuffled) == math.fsum(terms.values())


@pytest.mark.parametrize(
    ("field", "value"),
    [("torque", WEIGHT_MAX * 1.001), ("clearance", -1e-9), ("failure", GAP_MIN / 2), ("failure", 0.0)],
)
def test_weights_outside_the_ordered_range_raise(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"RewardWeights\.{field}"):
        RewardWeights(**{field: value})
