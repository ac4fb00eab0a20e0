"""The control (and physics) rate: 2 kHz and 8 kHz land the paper's cases as 4 kHz does, within the
agreement ``options.CONTROL_RATE_RANGE`` states."""

from __future__ import annotations

import pytest

from fllwr_gym import simulate_landing
from fllwr_gym.fllwr.params import CONTROL_RATE, PAPER_CASES
from fllwr_gym.fllwr.simulation.options import CONTROL_RATE_RANGE, RATE_AGREEMENT


@pytest.mark.parametrize("case", sorted(PAPER_CASES))
def test_two_and_eight_khz_agree_with_four(case: str) -> None:
    torque, height = RATE_AGREEMENT
    reference = simulate_landing(PAPER_CASES[case], control_rate=CONTROL_RATE).metrics
    assert CONTROL_RATE_RANGE[0] <= 2000.0 and CONTROL_RATE == 4000.0
    for rate in (2000.0, 8000.0):
        m = simulate_landing(PAPER_CASES[case], control_rate=rate).metrics
        assert abs(m["peak_torque"] - reference["peak_torque"]) <= torque, rate
        assert abs(m["min_body_height"] - reference["min_body_height"]) <= height, rate
        assert m["success"] == reference["success"], rate
