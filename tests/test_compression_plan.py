"""Slow touchdowns land: the compression plan adapts to the touchdown speed (only decelerates)."""

from __future__ import annotations

import numpy as np
import pytest

from evaluate.slow_descents import grid_rows
from fllwr_gym.fllwr.params import BASELINE_PARAMS


@pytest.mark.parametrize(("payload", "slope"), [(0.0, 0.0), (140.0, 0.0), (140.0, 0.15)])
def test_slow_and_fast_descents_do_not_bounce(payload, slope):
    """From 0.05 to 3 m/s no baseline landing bounces, no plan goes deeper than d, and on flat ground the
    slow ones plan less than d. (On a slope the body falls freely between the first foot's touchdown and
    full support, so a slow descent may reach full support fast enough for the whole d. The light robot on
    a 0.15 rad slope still hops: see the paper results page.)"""
    rows = grid_rows((0.05, 0.3, 3.0), (payload,), (slope,))
    assert [r["outcome"] for r in rows if r["outcome"] == "bounced"] == []
    assert all(BASELINE_PARAMS.compression - 1e-9 <= r["planned_depth"] < 0.0 for r in rows)  # rounding
    if slope == 0.0:
        slow = [r for r in rows if r["speed"] < 1.0]
        assert all(BASELINE_PARAMS.compression < r["planned_depth"] for r in slow)
    assert all(np.isfinite(r["min_body_height"]) for r in rows)
