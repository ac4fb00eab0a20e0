"""Slow touchdowns land: the compression plan adapts to the touchdown speed (only decelerates)."""

from __future__ import annotations

import numpy as np
import pytest

from evaluate.slow_descents import grid_rows
from fllwr_gym.params import BASELINE_PARAMS


@pytest.mark.parametrize(("payload", "slope"), [(0.0, 0.0), (140.0, 0.0), (140.0, 0.15)])
def test_slow_and_fast_descents_do_not_bounce(payload, slope):
    """From 0.05 to 3 m/s no baseline landing bounces; the slow ones plan less than d. (The light robot
    on a 0.15 rad slope still hops after its first foot touches: not the plan, which only decelerates;
    see docs/paper.md.)"""
    rows = grid_rows((0.05, 0.3, 3.0), (payload,), (slope,))
    assert [r["outcome"] for r in rows if r["outcome"] == "bounced"] == []
    slow = [r for r in rows if r["speed"] < 1.0]
    assert all(BASELINE_PARAMS.compression < r["planned_depth"] < 0.0 for r in slow)
    assert all(np.isfinite(r["min_body_height"]) for r in rows)
