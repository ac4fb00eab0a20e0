"""The numbers 000 Sec. 5 publishes for its two simulated landings (the text of Fig. 13-14), which
:mod:`evaluate.reproduce_paper` compares against and :mod:`evaluate.calibrate_baseline` fits to."""

from __future__ import annotations

from fllwr_gym.fllwr.params import NOZZLE_CLEARANCE, PAPER_CASES

__all__ = ["PAPER"]

# 000 Sec. 5 (text of Fig. 13-14); None where the paper gives no number. A (low, high) pair is a bound.
PAPER: dict[str, dict[str, object]] = {
    "vertical": {
        "touchdown_time": 1.367,
        "touchdown_velocity": PAPER_CASES["vertical"].vertical_velocity,  # 000 Table 3
        "peak_torque": 155.0,
        "peak_torque_time": 1.578,
        "torque_margin": 0.225,
        "min_body_height": 0.3983,
        "min_body_height_time": 1.708,
        "zero_vz_time": 1.708,
        "height_margin": (0.3983 - NOZZLE_CLEARANCE) / NOZZLE_CLEARANCE,
        "max_roll_deg": (0.0, 2.0),  # "vary in a small range close to zero"; accepted: < 2°
        "max_pitch_deg": (0.0, 2.0),
        "pitch_extreme_deg": None,
        "pitch_level_time": None,
    },
    "parabolic": {
        "touchdown_time": 1.367,
        "touchdown_velocity": PAPER_CASES["parabolic"].vertical_velocity,
        "peak_torque": 167.6,
        "peak_torque_time": 1.635,
        "torque_margin": 0.162,
        "min_body_height": 0.3965,
        "min_body_height_time": 1.684,
        "zero_vz_time": 1.684,
        "height_margin": (0.3965 - NOZZLE_CLEARANCE) / NOZZLE_CLEARANCE,
        "max_roll_deg": (0.0, 2.0),  # "remains in the initial value zero"
        "max_pitch_deg": 7.898,
        "pitch_extreme_deg": -7.898,
        "pitch_level_time": 3.0,  # "quickly stabilized to be zero in about 3 s"
    },
}
