"""Properties of the landing controller on the simulated robot (000 Sec. 4), via :func:`simulate_landing`.

Landings start at touchdown (``start="touchdown"``) and run well under a second after it, except where a
property needs the full timeline; results shared by several tests are module-scoped fixtures.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

import fllwr_gym.fllwr.simulation.simulate as simulate_module
from fllwr_gym.fllwr.controller.force_distribution import SOLVERS
from fllwr_gym.fllwr.controller.phases import BodyPhase
from fllwr_gym.fllwr.params import (
    BASELINE_PARAMS,
    CONTROL_RATE,
    LUNAR_GRAVITY,
    PAPER_RELEASE_HEIGHT,
    DescentConditions,
    RobotParams,
)
from fllwr_gym.fllwr.simulation.metrics import LEVEL_TOLERANCE
from fllwr_gym.fllwr.simulation.options import START_GAP
from fllwr_gym.fllwr.simulation.result import SERIES_NAMES
from fllwr_gym.fllwr.simulation.simulate import LandingResult, simulate_landing

DT = 1.0 / CONTROL_RATE
FAST = {"start": "touchdown", "duration_after_touchdown": 0.8, "early_stop": False}
UNEVEN = DescentConditions(foot_offsets=(0.06, 0.03, 0.0, 0.0))  # leg 1 lands first, then 2, then 3 & 4
TILTED = DescentConditions(roll=0.08, pitch=-0.08)
TOUCHDOWN_LAG = 0.005  # s: a grounded leg must be recognised within a few ms (a 2 ms IMU period)
SERIES = (*SERIES_NAMES, "touchdown_detected")


def first_contact(result: LandingResult) -> np.ndarray:
    """Per leg, the time of the first row with a nonzero ground force on the foot (NaN: never) [s]."""
    out = np.full(4, np.nan)
    for leg in range(4):
        rows = np.flatnonzero(result.foot_force[:, leg] > 0.0)
        if rows.size:
            out[leg] = result.t[rows[0]]
    return out


def float_metrics(result: LandingResult) -> dict[str, float]:
    return {k: v for k, v in result.metrics.items() if isinstance(v, float)}


@pytest.fixture(scope="module")
def flat() -> LandingResult:
    return simulate_landing(DescentConditions(), **FAST)


@pytest.fixture(scope="module")
def uneven() -> LandingResult:
    return simulate_landing(UNEVEN, **FAST)


@pytest.fixture(scope="module")
def tilted() -> LandingResult:
    return simulate_landing(TILTED, start="touchdown", duration_after_touchdown=2.5, early_stop=False)


def test_same_landing_twice_is_bit_identical(flat: LandingResult) -> None:
    again = simulate_landing(DescentConditions(), **FAST)
    for name in SERIES:
        assert np.array_equal(getattr(flat, name), getattr(again, name), equal_nan=True), name
    assert flat.metrics == again.metrics


@pytest.mark.parametrize(
    "case",
    [
        "flat",
        "uneven",
        "tilted",
    ],
)
def test_touchdown_detected_within_a_few_ms_after_contact(case: str, request: pytest.FixtureRequest) -> None:
    result: LandingResult = request.getfixturevalue(case)
    contact = first_contact(result)
    assert np.all(np.isfinite(contact)), f"a foot never touched: {contact}"
    lag = result.touchdown_detected - contact
    # foot_force row k holds the constraint force of the step that ends at t[k], so a detection by the
    # controller call at the start of that step reads one tick "early": allow −DT, not more.
    assert np.all(lag >= -DT - 1e-12), f"detected before contact: lag {lag * 1e3} ms"
    assert np.all(lag <= TOUCHDOWN_LAG), f"detected too late: lag {lag * 1e3} ms"


def test_uneven_terrain_goes_through_synergy_adjustment(uneven: LandingResult) -> None:
    phases = uneven.body_phase
    runs = phases[np.r_[0, np.flatnonzero(np.diff(phases)) + 1]]  # run-length compressed sequence
    assert runs.tolist() == [
        BodyPhase.LANDING_PREPARATION,
        BodyPhase.SYNERGY_ADJUSTMENT,
        BodyPhase.FULL_SUPPORT,
    ]
    synergy = np.count_nonzero(phases == BodyPhase.SYNERGY_ADJUSTMENT) * DT
    assert synergy > 0.005, f"synergy adjustment lasted only {synergy * 1e3:.2f} ms"


def test_delivered_torque_never_exceeds_the_idu_limit_even_when_commanded() -> None:
    aggressive = dataclasses.replace(BASELINE_PARAMS, k0=5000.0, b0=200.0, k2=5000.0, b2=200.0, b3=300.0)
    result = simulate_landing(DescentConditions(), aggressive, **FAST)
    limit = RobotParams().torque_limit
    # Precondition: this set really asks for more than the IDUs can give, or the check would be empty.
    assert np.abs(result.command_torque).max() > 1.5 * limit
    assert np.abs(result.joint_torque).max() <= limit


@pytest.fixture(scope="module")
def both_start_modes() -> tuple[LandingResult, LandingResult]:
    """The same landing started at touchdown and released from rest at the paper's 2.25 m.

    The touchdown start puts the lowest foot START_GAP above the ground; the first recorded row is one
    semi-implicit Euler step later (z1 = z0 + v1 dt), which gives back the body height at which the lowest
    foot just touches, and from it the touchdown speed of a free fall from PAPER_RELEASE_HEIGHT."""
    probe = simulate_landing(DescentConditions(), start="touchdown", duration_after_touchdown=0.1)
    touch_height = probe.body_pos[0, 2] - probe.body_vel[0, 2] * DT - START_GAP
    gap = PAPER_RELEASE_HEIGHT - touch_height
    conditions = DescentConditions(
        vertical_velocity=-math.sqrt(2.0 * LUNAR_GRAVITY * gap), release_height=PAPER_RELEASE_HEIGHT
    )
    kwargs = {"duration_after_touchdown": 0.8, "early_stop": False}
    return (
        simulate_landing(conditions, start="touchdown", **kwargs),
        simulate_landing(conditions, start="release", **kwargs),
    )


@pytest.mark.parametrize("metric", ["peak_torque", "peak_command_torque", "min_body_height", "to_min_height"])
def test_start_modes_give_the_same_landing(
    both_start_modes: tuple[LandingResult, LandingResult], metric: str
) -> None:
    # 1 %: the modes differ only in the IMU's 2 ms sampling phase relative to touchdown, the touchdown
    # falling at a different point within a 0.25 ms tick (0.1 % of the ~0.3 s to the lowest point), the
    # controller's velocity estimate integrated over a 1.35 s fall instead of given, and Euler vs exact
    # free fall (~0.3 mm). Each is well under 1 % of these quantities; a real mode bug is not.
    touchdown, release = both_start_modes
    assert release.metrics["success"] == touchdown.metrics["success"]
    values = []
    for r in (touchdown, release):
        m = r.metrics
        if metric == "to_min_height":
            values.append(m["min_body_height_time"] - m["touchdown_time"])
        else:
            values.append(m[metric])
    assert values[1] == pytest.approx(values[0], rel=0.01)


@pytest.mark.parametrize("solver", sorted(SOLVERS))
def test_every_solver_lands_within_physics(solver: str) -> None:
    result = simulate_landing(
        DescentConditions(), solver=solver, start="touchdown", duration_after_touchdown=0.6
    )
    assert result.metrics["failure_reason"] not in ("diverged", "tipped_over", "body_hit_ground")
    assert all(math.isfinite(v) for v in float_metrics(result).values())
    assert np.abs(result.joint_torque).max() <= RobotParams().torque_limit
    assert result.metrics["min_body_height"] > 0.0
    assert result.metrics["full_support_time"] > 0.0


def test_bad_descent_conditions_raise_naming_the_field() -> None:
    with pytest.raises(ValueError, match="payload"):
        DescentConditions(payload=-1)
    with pytest.raises(ValueError, match="vertical_velocity"):
        DescentConditions(vertical_velocity=math.nan)


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match="params"):
        simulate_landing(params="x")
    with pytest.raises(TypeError, match="no_such_option"):
        simulate_landing(no_such_option=1)
    with pytest.raises(ValueError, match="solver"):
        simulate_landing(solver="nope")
    with pytest.raises(ValueError, match="start"):
        simulate_landing(start="sideways")


def test_diverging_simulation_fails_with_a_reason_and_finite_metrics(explicit_ground: None) -> None:
    # The IDU clip bounds every torque, so no admissible ComplianceParams diverges; a ground of K_g 1e7 N/m,
    # B_g 1e6 N·s/m stepped explicitly at 4 kHz (as it is not: its damping is implicit) does, within ~14 ms.
    conditions = DescentConditions(ground_stiffness=1.0e7, ground_damping=1.0e6)
    result = simulate_landing(conditions, start="touchdown", duration_after_touchdown=0.2)
    assert result.metrics["success"] is False
    assert result.metrics["failure_reason"] == "diverged"
    assert all(math.isfinite(v) for v in float_metrics(result).values()), float_metrics(result)
    assert np.all(np.isfinite(result.body_pos))


def test_nonfinite_commands_fail_with_a_reason_and_finite_metrics(monkeypatch: pytest.MonkeyPatch) -> None:
    configure = simulate_module.controller_config

    def poisoned(*args, **kwargs):  # a NaN gain reaches the commands once full support begins
        config = configure(*args, **kwargs)
        config[0]["kp_height"] = math.nan
        return config

    monkeypatch.setattr(simulate_module, "controller_config", poisoned)
    result = simulate_landing(DescentConditions(), start="touchdown", duration_after_touchdown=0.3)
    assert result.metrics["success"] is False
    assert result.metrics["failure_reason"] == "nonfinite_command"
    # the tick that produced the bad command is not part of the record: every stored row was simulated
    assert np.all(np.isfinite(result.command_torque)) and np.all(np.isfinite(result.body_pos))
    assert result.t.size > 0 and np.all(np.diff(result.t) > 0)
    assert all(math.isfinite(v) for v in float_metrics(result).values()), float_metrics(result)


def test_an_unreachable_reference_fails_with_a_reason(monkeypatch: pytest.MonkeyPatch) -> None:
    # Admissible compressions (-0.5 m <= d <= 0) stay within the legs' reach on admissible terrain, so the
    # plan is pushed out of reach past validation: a plan that raises the body by 1 m (sized for the
    # touchdown speed, 2 |d| / (w T) = 1, so the controller keeps it) asks the legs to stretch beyond
    # their 1.475 m reach.
    params = copy.copy(BASELINE_PARAMS)
    object.__setattr__(params, "compression", 1.0)
    object.__setattr__(params, "compression_duration", 2.0 * 1.0 / 2.09)
    configure = simulate_module.controller_config
    monkeypatch.setattr(
        simulate_module,
        "controller_config",
        lambda model, robot, _, body, options: configure(model, robot, params, body, options),
    )
    result = simulate_landing(DescentConditions(), params, **FAST)
    assert result.metrics["failure_reason"] == "unreachable_reference"
    assert result.metrics["success"] is False
    assert result.t.size > 0 and all(math.isfinite(v) for v in float_metrics(result).values())


def test_tilted_landing_rotates_back_towards_level(tilted: LandingResult) -> None:
    start = np.abs(tilted.rpy[0, :2])
    end = np.abs(tilted.rpy[-1, :2])
    assert tilted.t[-1] > 2.4
    assert np.all(end < start), f"|roll|, |pitch| {np.degrees(start)}° → {np.degrees(end)}°"


def test_tilted_landing_ends_level(tilted: LandingResult) -> None:
    # The paper's parabolic case returns to level within ~3 s (000 Sec. 5); 2.5 s of a 4.6° start is ample.
    assert np.abs(tilted.rpy[-1, :2]).max() < LEVEL_TOLERANCE


def test_landings_share_a_prepared_model_without_changing_it() -> None:
    conditions = DescentConditions(payload=60.0, slope=0.05, foot_offsets=(0.02, 0.0, 0.0, 0.0))
    first = simulate_landing(conditions, **FAST)
    shared = simulate_module._shared_model(
        RobotParams(), simulate_module._model_key(conditions), CONTROL_RATE
    )
    before = {name: getattr(shared, name).copy() for name in ("body_mass", "geom_pos", "pair_solref")}
    mine = simulate_module.landing_model(conditions)
    mine.body_mass[:] = 1.0  # a caller's copy is its own
    again = simulate_landing(conditions, **FAST)
    for name, value in before.items():
        np.testing.assert_array_equal(getattr(shared, name), value, err_msg=name)
    np.testing.assert_array_equal(first.qpos, again.qpos)
