"""Hypothesis strategies the fuzz modules share."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st


def env_actions(n: int) -> st.SearchStrategy:
    """Actions for an env whose action space is a box of ``n`` values in [-1, 1]: valid ones (float64 and
    float32), values just outside or not finite, and the wrong shape, type or nothing at all."""
    values = st.one_of(
        st.floats(-1.0, 1.0), st.sampled_from([-1.0, 1.0, 0.0, 1.0 + 1e-6, -1.5, 2.0, math.nan, math.inf])
    )
    return st.one_of(
        st.lists(values, min_size=n, max_size=n).map(np.array),
        st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n).map(lambda a: np.array(a, np.float32)),
        st.sampled_from([np.zeros(n - 1), np.zeros((2, n)), ["0"] * n, None, "zeros", [True] * n]),
    )


def reward_weights() -> st.SearchStrategy:
    """Every weight vector ``RewardWeights`` admits: each weight in [0, WEIGHT_MAX], the gap P in
    [GAP_MIN, WEIGHT_MAX], their ends included."""
    from fllwr_gym.fllwr.objectives import GAP_MIN, WEIGHT_MAX, RewardWeights

    def weight(low: float) -> st.SearchStrategy:
        return st.one_of(st.floats(low, WEIGHT_MAX), st.sampled_from([low, WEIGHT_MAX, 1.0, 3.0]))

    return st.builds(
        RewardWeights,
        torque=weight(0.0),
        clearance=weight(0.0),
        bounce=weight(0.0),
        tilt=weight(0.0),
        failure=weight(GAP_MIN),
        weakest=weight(0.0),
    )


def landing_metrics(success: bool) -> st.SearchStrategy:
    """Metrics for ``landing_reward`` with ``success`` as given: values a landing of that outcome
    produces (a success within the ratings, h_min above the clearance, z_b ≤ 5 mm), the extremes, and
    any finite values (metrics that contradict the outcome too)."""
    from fllwr_gym.fllwr.objectives import TIP_OVER_ANGLE
    from fllwr_gym.fllwr.simulation.metrics import BOUNCE_LIMIT

    def one(consistent: st.SearchStrategy, ends: list[float], wide: float) -> st.SearchStrategy:
        return st.one_of(consistent, st.sampled_from(ends), st.floats(-wide, wide))

    if success:
        torque = one(st.floats(0.0, 200.0), [0.0, 200.0], 1e4)
        height = one(st.floats(1e-12, 5.0), [5e-324, 1.0, 5.0], 1e3)
        bounce = one(st.floats(0.0, BOUNCE_LIMIT), [0.0, BOUNCE_LIMIT], 10.0)
        tilt = one(st.floats(0.0, TIP_OVER_ANGLE), [0.0, TIP_OVER_ANGLE], 360.0)
    else:
        torque = one(st.floats(0.0, 1e3), [0.0, 200.0, 400.0], 1e4)
        height = one(st.floats(-1.0, 5.0), [-1.0, 0.0, 1.0, 5.0], 1e3)
        bounce = one(st.floats(0.0, 1.0), [0.0, 10 * BOUNCE_LIMIT], 10.0)
        tilt = one(st.floats(0.0, 90.0), [0.0, 90.0], 360.0)
    return st.fixed_dictionaries(
        {
            "peak_command_torque": torque,
            "height_margin": height,
            "bounce_height": bounce,
            "max_roll_deg": tilt,
            "max_pitch_deg": tilt,
            "peak_joint_speed": st.floats(0.0, 20.0),
            "settle_excess": st.floats(-1.0, 10.0),
            "success": st.just(success),
            "failure_reason": st.just("") if success else st.sampled_from(["torque_saturated", "diverged"]),
        }
    )
