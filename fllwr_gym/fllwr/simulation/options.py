"""How a landing is simulated (not what is landed): :class:`SimulationOptions` and the ranges it admits."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from fllwr_gym.fllwr.controller.force_distribution import solver_index
from fllwr_gym.fllwr.controller.phases import detector_index
from fllwr_gym.fllwr.params import CONTROL_RATE, IMU_RATE
from fllwr_gym.mujoco_runtime import MAX_SIMULATED_STEPS
from fllwr_gym.provenance import validate

__all__ = [
    "CONTROL_RATE_RANGE",
    "FALL_MARGIN",
    "MAX_DURATION_AFTER_TOUCHDOWN",
    "MAX_FALL_TIME",
    "MIN_DURATION_AFTER_TOUCHDOWN",
    "MIN_IMU_RATE",
    "RATE_AGREEMENT",
    "START_GAP",
    "SimulationOptions",
    "StartMode",
]

START_GAP = 0.002
"""Touchdown start mode: the lowest foot starts this far above its ground [m] (assumed: ~1 ms of fall)."""
FALL_MARGIN = 0.05
"""Simulated time allowed beyond the predicted fall to the first contact [s] (assumed: covers a start
tilted by roll/pitch, whose lowest foot is found by the same prediction)."""

StartMode = Literal["touchdown", "release"]

CONTROL_RATE_RANGE = (2000.0, 100_000.0)
"""Admissible ``control_rate`` [Hz], also the physics rate. Low end: the paper's parabolic case at
1 kHz saturates the IDUs (200 N·m, against 161.3 N·m at 000 Sec. 2.4's 4 kHz) and at 500 Hz the body
hits the ground, while 2 kHz and 8 kHz agree with 4 kHz within :data:`RATE_AGREEMENT` (measured on the
paper's vertical and parabolic cases, baseline set, on the model of this release: peak torque within
0.75 and 0.69 N·m, lowest body height within 0.33 and 0.38 mm; an earlier model of the legs measured
3.3 N·m and 1.9 mm on the vertical case, so the figures move with the model, the bound holds):
the ground contact and the joint impedance need a step of 0.5 ms or less. High end: 25 times the
paper's loop, i.e. 25 times its time and memory per simulated second, with nothing left to gain."""
RATE_AGREEMENT = (5.0, 0.0025)
"""How far a landing at either end of 2-8 kHz may lie from the paper's 4 kHz: peak torque [N·m] and
lowest body height [m] (assumed: 2.5 % of the 200 N·m IDU limit, 1 % of the 0.2575 m clearance;
``tests/test_control_rate.py`` checks it on the paper's cases)."""
MIN_IMU_RATE = 100.0
"""Lowest admissible ``imu_rate`` [Hz] (000 Sec. 2.4: 500 Hz): the attitude loop holds each IMU sample
until the next; at 100 Hz the paper's parabolic case peaks at 164.1 N·m, at 50 Hz at 169.8 N·m, against
161.3 N·m at 500 Hz (measured)."""
MIN_DURATION_AFTER_TOUCHDOWN = 0.1
"""Shortest admissible ``duration_after_touchdown`` [s]: the compression time scale. The body reaches
its lowest height 0.38 s after touchdown in the paper's vertical case (peak torque at 0.21 s) and 0.14 s
after it at v_z = −6 m/s, the fastest admissible touchdown (measured); a shorter window judges a landing
before its impact is over (``1e-9`` s reported ``success=True`` after 0.25 ms)."""
MAX_DURATION_AFTER_TOUCHDOWN = 60.0
"""Longest admissible ``duration_after_touchdown`` [s] (assumed: 20 times the paper's slowest settling,
the parabolic case's pitch back to 0 in ~3 s, 000 Sec. 5; ``1e9`` s asked for 2.44 PiB of records)."""
MAX_FALL_TIME = 60.0
"""Longest admissible fall from a release to the first contact [s] (assumed: a minute, 44 times the
paper's 1.36 s; the release from 2.25 m at g = 0.001 m/s² falls 54.4 s and is admitted, one from 20 m at
g = 1e-5 m/s², ~1,960 s, is not: such a fall is a mistyped gravity or height, and at 4 kHz it alone
would cost 7.8 million steps)."""


@dataclass(frozen=True)
class SimulationOptions:
    """How a landing is simulated (not what is landed). Rates and durations are real numbers within
    :data:`CONTROL_RATE_RANGE`, imu_rate from :data:`MIN_IMU_RATE` to control_rate, duration_after_touchdown
    from :data:`MIN_DURATION_AFTER_TOUCHDOWN` to :data:`MAX_DURATION_AFTER_TOUCHDOWN`, and
    (duration_after_touchdown + FALL_MARGIN) × control_rate at most :data:`MAX_SIMULATED_STEPS`;
    ``early_stop``, ``stop_when_decided`` and ``stop_when_failed`` are bools (``TypeError`` /
    ``ValueError`` naming the field otherwise).

    ``stop_when_decided`` (off by default, and off for the paper's figures): stop a landing as soon as
    every metric a sweep's constraints and objectives read is decided, safe or failed; its constraint
    values are the full landing's. ``stop_when_failed`` (off by default): stop a landing at once when it
    has failed for good (torque over the limit, nozzle strike, bounce); its feasibility is the full
    landing's, its constraint values only those at the stop (:mod:`fllwr_gym.fllwr.simulation.stopping`). With
    either, the metrics of the rest of the landing (settling and level times, duration, dissipated energy,
    slip) describe only the simulated part."""

    start: StartMode = "touchdown"
    duration_after_touchdown: float = 3.0  # s simulated after the first touchdown at most
    early_stop: bool = True  # stop once settled (or failed)
    stop_when_decided: bool = (
        False  # stop once the sweep's metrics are decided (fllwr_gym.fllwr.simulation.stopping)
    )
    stop_when_failed: bool = False  # stop at once once failed for good (fllwr_gym.fllwr.simulation.stopping)
    solver: str = "vtlsa"  # force distribution: "vtlsa", "pinv" or "nonnegative"
    touchdown_detector: str = "impact"  # "impact" or the paper's "virtual_force" (controller.phases)
    imu_rate: float = IMU_RATE  # Hz
    control_rate: float = CONTROL_RATE  # Hz; also the physics rate (one mj_step per tick)

    def __post_init__(self) -> None:
        if self.start not in ("touchdown", "release"):
            raise ValueError(f"start must be 'touchdown' or 'release', got {self.start!r}")
        detector_index(self.touchdown_detector)
        validate(self)
        try:
            solver_index(self.solver)
        except ValueError as error:
            raise ValueError(f"SimulationOptions.solver: {error}") from None
        for name in ("duration_after_touchdown", "imu_rate", "control_rate"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"SimulationOptions.{name} must be a finite number > 0, got {value!r}")
        low, high = CONTROL_RATE_RANGE
        if not low <= self.control_rate <= high:
            raise ValueError(
                f"SimulationOptions.control_rate must lie in [{low:g}, {high:g}] Hz (the physics step; "
                f"see CONTROL_RATE_RANGE), got {self.control_rate!r}"
            )
        if not MIN_IMU_RATE <= self.imu_rate <= self.control_rate:
            raise ValueError(
                f"SimulationOptions.imu_rate must lie in [{MIN_IMU_RATE:g} Hz, control_rate = "
                f"{self.control_rate:g} Hz], got {self.imu_rate!r}"
            )
        if self.duration_after_touchdown < MIN_DURATION_AFTER_TOUCHDOWN:
            raise ValueError(
                f"SimulationOptions.duration_after_touchdown must be >= {MIN_DURATION_AFTER_TOUCHDOWN} s "
                f"(the compression time scale), got {self.duration_after_touchdown!r}"
            )
        if self.duration_after_touchdown > MAX_DURATION_AFTER_TOUCHDOWN:
            raise ValueError(
                f"SimulationOptions.duration_after_touchdown must be <= {MAX_DURATION_AFTER_TOUCHDOWN:g} s "
                f"(MAX_DURATION_AFTER_TOUCHDOWN), got {self.duration_after_touchdown!r}"
            )
        steps = (self.duration_after_touchdown + FALL_MARGIN) * self.control_rate
        if steps > MAX_SIMULATED_STEPS:
            raise ValueError(
                f"SimulationOptions.duration_after_touchdown = {self.duration_after_touchdown:g} s at "
                f"control_rate = {self.control_rate:g} Hz takes {steps:,.0f} steps, more than "
                f"MAX_SIMULATED_STEPS = {MAX_SIMULATED_STEPS:,} (the time and memory one landing may take); "
                f"shorten the duration or lower the rate"
            )
        ratio = self.control_rate / self.imu_rate
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f"control_rate / imu_rate must be a whole number >= 1, got {ratio!r}")

    @property
    def imu_period(self) -> int:
        """Control ticks between two IMU samples."""
        return round(self.control_rate / self.imu_rate)
