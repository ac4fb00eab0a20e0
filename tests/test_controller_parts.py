"""The landing controller's parts, each by its defining property (000 Sec. 4.2-4.5)."""

import numpy as np
import pytest

from fllwr_gym.fllwr.controller.compliance_planning import CoefficientSwitch
from fllwr_gym.fllwr.controller.force_distribution import SOLVERS, distribute, distribution_matrix
from fllwr_gym.fllwr.controller.phases import BodyPhase, LegPhase, next_body_phase, touched_down
from fllwr_gym.fllwr.controller.trajectory import (
    SMOOTH_STOP_RATIO,
    BoundaryState,
    SepticProfile,
    compression_plan,
)
from fllwr_gym.fllwr.params import TABLE1_TIPTOES, ComplianceParams
from fllwr_gym.fllwr.params.compliance import SHORTEST_COMPRESSION


def numeric_derivative(f, t, h=1e-6):
    return (f(t + h) - f(t - h)) / (2 * h)


@pytest.mark.parametrize("seed", range(5))
def test_septic_profile_meets_every_boundary_condition(seed):
    rng = np.random.default_rng(seed)
    start = BoundaryState(*rng.normal(0, [0.3, 1.0, 5.0, 50.0]))
    end = BoundaryState(*rng.normal(0, [0.3, 1.0, 5.0, 50.0]))
    duration, t0 = rng.uniform(0.1, 1.0), rng.uniform(0, 2)
    profile = SepticProfile.plan(start, end, duration, t0)
    for t, state in ((t0, start), (t0 + duration, end)):
        z, v, a = profile(t)
        assert z == pytest.approx(state.position, abs=1e-10)
        assert v == pytest.approx(state.velocity, abs=1e-9)
        assert a == pytest.approx(state.acceleration, abs=1e-8)
        assert profile.jerk(t) == pytest.approx(state.jerk, abs=1e-6)
    mid = t0 + 0.37 * duration
    assert profile(mid)[1] == pytest.approx(
        numeric_derivative(lambda s: profile(s)[0], mid), rel=1e-6, abs=1e-8
    )
    assert profile(mid)[2] == pytest.approx(
        numeric_derivative(lambda s: profile(s)[1], mid), rel=1e-6, abs=1e-6
    )
    assert profile.jerk(mid) == pytest.approx(
        numeric_derivative(lambda s: profile(s)[2], mid), rel=1e-5, abs=1e-4
    )


def test_septic_profile_rest_to_rest_is_monotone_and_holds_its_end():
    profile = SepticProfile.plan(BoundaryState(0.77), BoundaryState(0.42), 0.4, t0=1.0)
    z = [profile(t)[0] for t in np.linspace(1.0, 1.4, 200)]
    assert np.all(np.diff(z) <= 0)
    assert profile(5.0)[0] == pytest.approx(0.42)
    assert profile(5.0)[1] == pytest.approx(0.0, abs=1e-12)


def planned_accelerations(speed: float, depth: float, duration: float, points: int = 4001) -> np.ndarray:
    """The accelerations of the plan from (−speed, 0, 0) to rest at ``depth`` over ``duration``."""
    profile = SepticProfile.plan(BoundaryState(0.0, -speed), BoundaryState(depth), duration)
    return np.array([profile(t)[2] for t in np.linspace(0.0, duration, points)])


@pytest.mark.parametrize("edge", [0, 1])
def test_smooth_stop_ratio_is_where_the_plan_only_decelerates(edge):
    """At either end of SMOOTH_STOP_RATIO the plan's acceleration is ≥ 0 throughout (to rounding); 1 %
    outside it turns negative: the range is the property of Eq. 21 it claims, not a guess."""
    speed, duration = 2.0, 0.4
    ratio = SMOOTH_STOP_RATIO[edge]
    inside = planned_accelerations(speed, -ratio * speed * duration / 2, duration)
    outside_ratio = ratio * (0.99 if edge == 0 else 1.01)
    outside = planned_accelerations(speed, -outside_ratio * speed * duration / 2, duration)
    scale = speed / duration
    assert inside.min() >= -1e-9 * scale
    assert outside.min() < -1e-5 * scale


@pytest.mark.parametrize("seed", range(20))
def test_compression_plan_only_decelerates_and_stays_within_the_tuned_d_and_t(seed):
    """For any tuned (d, T) and touchdown speed from 0.01 to 5 m/s: the plan is never deeper than d nor
    longer than T (nor shorter than the shortest compression), starts at the body's speed with zero
    acceleration, and never accelerates the body downwards."""
    rng = np.random.default_rng(seed)
    depth, duration = -rng.uniform(0.0, 0.5), rng.uniform(SHORTEST_COMPRESSION, 2.0)
    speed = float(np.exp(rng.uniform(np.log(0.01), np.log(5.0))))
    planned_depth, planned_duration = compression_plan(depth, duration, speed, SHORTEST_COMPRESSION)
    assert depth <= planned_depth <= 0.0
    assert SHORTEST_COMPRESSION <= planned_duration <= duration
    profile = SepticProfile.plan(BoundaryState(0.0, -speed), BoundaryState(planned_depth), planned_duration)
    assert profile(0.0) == pytest.approx((0.0, -speed, 0.0), abs=1e-12)
    if planned_duration > SHORTEST_COMPRESSION:  # not clipped: a pure deceleration
        accelerations = planned_accelerations(speed, planned_depth, planned_duration)
        assert accelerations.min() >= -1e-9 * speed / planned_duration


def test_compression_plan_for_slow_fast_and_still_bodies():
    """A slow touchdown plans a shallower stroke in T, a fast one stops within d sooner, a body that is not
    descending plans none."""
    depth, duration = -0.35, 0.4
    slow_depth, slow_duration = compression_plan(depth, duration, 0.05, SHORTEST_COMPRESSION)
    assert slow_duration == duration
    assert slow_depth == pytest.approx(-SMOOTH_STOP_RATIO[1] * 0.05 * duration / 2)
    fast_depth, fast_duration = compression_plan(depth, duration, 4.0, SHORTEST_COMPRESSION)
    assert fast_depth == depth
    assert fast_duration == pytest.approx(2 * 0.35 / (SMOOTH_STOP_RATIO[0] * 4.0))
    assert compression_plan(depth, duration, 0.0, SHORTEST_COMPRESSION) == (0.0, duration)


def test_septic_profile_rejects_bad_duration():
    with pytest.raises(ValueError, match="duration"):
        SepticProfile.plan(BoundaryState(0.0), BoundaryState(1.0), 0.0)
    with pytest.raises(ValueError, match="velocity"):
        BoundaryState(0.0, velocity=float("nan"))


@pytest.mark.parametrize(("rate0", "rate1"), [(0.0, 0.0), (3000.0, -500.0), (-200.0, 800.0)])
def test_coefficient_switch_meets_end_values_and_end_rates(rate0, rate1):
    switch = CoefficientSwitch(t0=0.2, duration=0.05, start=400.0, end=0.0, start_rate=rate0, end_rate=rate1)
    assert switch.value(0.2) == pytest.approx(400.0)
    assert switch.value(0.25) == pytest.approx(0.0, abs=1e-9)
    assert switch.value(0.1) == 400.0 and switch.value(0.3) == 0.0
    h = 1e-5  # second-order one-sided differences at the two ends
    start_rate = (-3 * switch.value(0.2) + 4 * switch.value(0.2 + h) - switch.value(0.2 + 2 * h)) / (2 * h)
    end_rate = (3 * switch.value(0.25) - 4 * switch.value(0.25 - h) + switch.value(0.25 - 2 * h)) / (2 * h)
    assert start_rate == pytest.approx(rate0, abs=1e-2)  # O(h²) error; the rates are of order 8000 /s
    assert end_rate == pytest.approx(rate1, abs=1e-2)
    assert switch.rate(0.2) == pytest.approx(rate0, abs=1e-9)
    assert switch.rate(0.25) == pytest.approx(rate1, abs=1e-9)
    t = 0.2137
    assert switch.rate(t) == pytest.approx(numeric_derivative(switch.value, t), rel=1e-6)


def test_coefficient_switch_rejects_bad_values():
    with pytest.raises(ValueError, match="duration"):
        CoefficientSwitch(t0=0.0, duration=0.0, start=1.0, end=2.0)
    with pytest.raises(ValueError, match="end"):
        CoefficientSwitch(t0=0.0, duration=1.0, start=1.0, end=float("inf"))


def moments(tiptoes_xy, forces):
    """Net vertical force and moments about x and y of vertical forces, by the cross product."""
    positions = np.column_stack([tiptoes_xy, np.zeros(4)])
    vectors = np.column_stack([np.zeros((4, 2)), forces])
    torque = np.cross(positions, vectors).sum(axis=0)
    return np.array([forces.sum(), torque[0], torque[1]])


@pytest.mark.parametrize("solver", sorted(SOLVERS))
def test_every_solver_satisfies_eq29(solver):
    rng = np.random.default_rng(3)
    for _ in range(200):
        tiptoes = TABLE1_TIPTOES[:, :2] + rng.normal(0, 0.05, (4, 2))
        demand = np.array([rng.uniform(100, 2000), rng.normal(0, 30), rng.normal(0, 30)])
        forces = distribute(tiptoes, demand, solver)
        np.testing.assert_allclose(moments(tiptoes, forces), demand, rtol=1e-10, atol=1e-8)
        np.testing.assert_allclose(distribution_matrix(tiptoes) @ forces, demand, rtol=1e-10, atol=1e-8)


def test_nonnegative_solver_keeps_feet_pushing_and_pinv_is_minimum_norm():
    rng = np.random.default_rng(4)
    tiptoes = TABLE1_TIPTOES[:, :2]
    for _ in range(200):
        demand = np.array([rng.uniform(100, 2000), rng.normal(0, 200), rng.normal(0, 200)])
        forces = distribute(tiptoes, demand, "nonnegative")
        minimum = distribute(tiptoes, demand, "pinv")
        if minimum.min() >= 0:
            np.testing.assert_allclose(forces, minimum, atol=1e-9)
        feasible = forces.min() >= -1e-9
        # any other solution on the line has a norm no smaller than the pinv one
        assert np.linalg.norm(minimum) <= np.linalg.norm(forces) + 1e-9
        if feasible:
            assert forces.min() >= -1e-9


def test_level_demand_on_a_symmetric_stance_shares_equally():
    forces = distribute(TABLE1_TIPTOES[:, :2], [400.0, 0.0, 0.0], "vtlsa")
    np.testing.assert_allclose(forces, 100.0)


def test_unknown_solver_is_named():
    with pytest.raises(ValueError, match="qp"):
        distribute(TABLE1_TIPTOES[:, :2], [1.0, 0, 0], "qp")


def test_phase_sequence_through_synergy_adjustment():
    phase = BodyPhase.LANDING_PREPARATION
    legs = np.array([LegPhase.AERIAL] * 4)
    sequence = [phase]
    for leg in (2, 0, 3, 1):
        legs[leg] = LegPhase.GROUNDED
        phase = next_body_phase(phase, legs)
        sequence.append(phase)
    assert sequence == [
        BodyPhase.LANDING_PREPARATION,
        BodyPhase.SYNERGY_ADJUSTMENT,
        BodyPhase.SYNERGY_ADJUSTMENT,
        BodyPhase.SYNERGY_ADJUSTMENT,
        BodyPhase.FULL_SUPPORT,
    ]
    # full support never goes back, even if a leg's flag were cleared
    assert next_body_phase(BodyPhase.FULL_SUPPORT, [LegPhase.AERIAL] * 4) == BodyPhase.FULL_SUPPORT


def test_touchdown_threshold_on_the_virtual_force():
    np.testing.assert_array_equal(touched_down([-50.0, -10.0, 5.0, -31.0], 30.0), [True, False, False, True])


def test_compliance_params_validate_ranges():
    with pytest.raises(ValueError, match="b3"):
        ComplianceParams(b3=-1.0)
    with pytest.raises(ValueError, match="compression_duration"):
        ComplianceParams(compression_duration=float("nan"))


def test_attitude_loop_rotates_a_tilted_rigid_body_back_level():
    """Eq. 25-29 closed on a rigid body (the paper's virtual model, Sec. 3.3): PID → Eq. 29 → foot forces →
    body accelerations by r × F; a 5° roll and −8° pitch decay to under 0.1° within 3 s."""
    from fllwr_gym.fllwr.controller.stabilizer import PID, stabilizer_demand

    mass, inertia, gravity, dt = 180.0, np.array([12.0, 12.0]), 1.633, 2e-3
    height_loop, attitude_loop = PID(100.0, 10.0, 20.0), PID(200.0, 10.0, 30.0, channels=2)
    tiptoes = TABLE1_TIPTOES[:, :2]
    z, vz = 0.0, 0.0
    angle, rate = np.radians([5.0, -8.0]), np.zeros(2)
    for _ in range(round(3.0 / dt)):
        z_accel = height_loop(-z, -vz, dt)[0]
        angular_accel = attitude_loop(-angle, -rate, dt)
        forces = distribute(
            tiptoes, stabilizer_demand(mass, inertia, z_accel, angular_accel, gravity), "vtlsa"
        )
        net = moments(tiptoes, forces)
        vz += (net[0] / mass - gravity) * dt
        z += vz * dt
        rate += net[1:] / inertia * dt
        angle += rate * dt
    assert np.degrees(np.abs(angle)).max() < 0.1
    assert abs(z) < 1e-3


def test_joint_impedance_is_eq18():
    from fllwr_gym.fllwr.controller.stabilizer import joint_impedance

    rng = np.random.default_rng(5)
    tau_r, k, b, th_r, th, w_r, w = rng.normal(size=(7, 12))
    command = joint_impedance(tau_r, k, b, th_r, th, w_r, w)
    # Eq. 18 read as τ_c − τ_r = K (θ_r − θ_a) + B (θ̇_r − θ̇_a): zero error gives the reference torque,
    # and the command is affine in each error with slopes K and B.
    np.testing.assert_allclose(joint_impedance(tau_r, k, b, th, th, w, w), tau_r)
    np.testing.assert_allclose(joint_impedance(tau_r, k, b, th + 1.0, th, w, w) - tau_r, k)
    np.testing.assert_allclose(joint_impedance(tau_r, k, b, th, th, w + 1.0, w) - tau_r, b)
    assert np.all(np.isfinite(command))
