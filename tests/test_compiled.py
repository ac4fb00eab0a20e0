"""The compiled kernels of the control loop, and the whole compiled controller, agree with their numpy and
Python references."""

import mujoco
import numpy as np
import pytest

from fllwr_gym import kinematics as K
from fllwr_gym._numba_cache import drop_stale_numba_caches
from fllwr_gym.actuation import idu_torque
from fllwr_gym.controller import _compiled as C
from fllwr_gym.controller._tick import make_state, run_tick
from fllwr_gym.controller.force_distribution import SOLVERS, distribution_matrix, vtlsa
from fllwr_gym.controller.landing import LandingController
from fllwr_gym.controller.phases import BodyPhase
from fllwr_gym.model import ModelIndex, table1_joint_angles
from fllwr_gym.params import BASELINE_PARAMS, TABLE1_TIPTOES, DescentConditions, RobotParams
from fllwr_gym.sensors import SensorReadout, roll_pitch_from_quat
from fllwr_gym.simulate import (
    SimulationOptions,
    controller_config,
    initial_state,
    landing_model,
    nominal_body,
)

ROBOT = RobotParams()
LEG = ROBOT.leg
GEOMETRY = C.geometry_array(LEG)


@pytest.fixture
def postures():
    rng = np.random.default_rng(0)
    thigh = rng.uniform(0.5, 2.8, (50, 4))
    return np.stack([rng.uniform(-0.5, 0.5, (50, 4)), thigh, thigh - rng.uniform(0.2, 2.8, (50, 4))], axis=-1)


def test_kinematics_kernels_match_numpy(postures):
    rng = np.random.default_rng(1)
    for q in postures:
        np.testing.assert_allclose(C.fk(q, GEOMETRY), K.forward_kinematics(q, LEG), atol=1e-14)
        np.testing.assert_allclose(C.jacobian(q, GEOMETRY), K.jacobian(q, LEG), atol=1e-14)
        np.testing.assert_allclose(C.spring_h(q, GEOMETRY), K.spring_correction(q, LEG), atol=1e-12)
        f = rng.normal(0, 100, (4, 3))
        np.testing.assert_allclose(C.joint_torque(q, f, GEOMETRY), K.joint_torque(q, f, LEG), atol=1e-11)
        tau = rng.normal(0, 50, (4, 3))
        np.testing.assert_allclose(
            C.tiptoe_force(q, tau, GEOMETRY), K.tiptoe_force(q, tau, LEG), rtol=1e-9, atol=1e-8
        )
        p = K.forward_kinematics(q, LEG)
        q_back, ok = C.ik(p, GEOMETRY, 1)
        assert ok
        np.testing.assert_allclose(q_back, K.inverse_kinematics(p, LEG), atol=1e-12)


def test_ik_kernel_flags_unreachable_targets():
    _, ok = C.ik(np.array([[-3.0, -0.5, 0.0]]), GEOMETRY, 1)
    assert not ok


def test_vtlsa_kernel_matches_numpy():
    rng = np.random.default_rng(2)
    for _ in range(50):
        xy = TABLE1_TIPTOES[:, :2] + rng.normal(0, 0.05, (4, 2))
        demand = np.array([rng.uniform(100, 2000), rng.normal(0, 50), rng.normal(0, 50)])
        np.testing.assert_allclose(
            C.vtlsa(xy, demand), vtlsa(distribution_matrix(xy), demand), rtol=1e-10, atol=1e-9
        )


def test_references_put_the_tiptoes_where_recorded():
    q = table1_joint_angles(ROBOT) + np.random.default_rng(3).normal(0, 0.05, (4, 3))
    p_body = K.leg_to_body(K.forward_kinematics(q, LEG), ROBOT.hip_positions, ROBOT.hip_rotations)
    q_ref, dq_ref, ok = C.references(p_body, -0.05, -0.3, ROBOT.hip_positions, ROBOT.hip_rotations, GEOMETRY)
    assert ok
    lowered = K.leg_to_body(K.forward_kinematics(q_ref, LEG), ROBOT.hip_positions, ROBOT.hip_rotations)
    np.testing.assert_allclose(lowered, p_body + np.array([0.0, 0.0, 0.05]), atol=1e-12)
    # the joint rates move the tiptoes up relative to the body as it sinks at 0.3 m/s
    v_leg = np.einsum("lij,lj->li", K.jacobian(q_ref, LEG), dq_ref)
    v_body = np.einsum("lij,lj->li", ROBOT.hip_rotations, v_leg)
    np.testing.assert_allclose(v_body, np.tile([0.0, 0.0, 0.3], (4, 1)), atol=1e-12)


# --- the whole compiled controller against the Python reference --------------------------------------

WHOLE_LANDING_TICKS = 3200  # 0.8 s at 4 kHz: touchdowns, synergy adjustment, compression, transition 3


@pytest.mark.parametrize("solver", sorted(SOLVERS))
def test_compiled_controller_matches_reference_over_a_landing(solver: str) -> None:
    """Both controllers read the same sensors tick by tick (the reference drives the robot) on uneven,
    tilted ground; every command, phase and touchdown time agrees."""
    conditions = DescentConditions(foot_offsets=(0.06, 0.03, 0.0, 0.01), roll=0.05, pitch=-0.04)
    options = SimulationOptions(solver=solver)
    model = landing_model(conditions, ROBOT, options)
    data = mujoco.MjData(model)
    initial_state(model, data, ROBOT, conditions, options)
    body = nominal_body(model, data, conditions)
    config = controller_config(model, ROBOT, BASELINE_PARAMS, body, options)
    state = make_state(config)
    readout = SensorReadout(model, options.imu_period)
    reference = LandingController(ROBOT, BASELINE_PARAMS, body, model.opt.timestep, solver)
    actuators = ModelIndex(model).actuators.ravel()
    worst = 0.0
    phases_seen = set()
    for _ in range(WHOLE_LANDING_TICKS):
        sensors = readout.read(data)
        expected = reference(data.time, sensors)
        run_tick(config, state, data.time, data.sensordata)
        s = state[0]
        worst = max(worst, float(np.abs(s["command"] - expected).max()))
        np.testing.assert_array_equal(s["leg_phase"], reference.leg_phase)
        assert s["body_phase"] == reference.body_phase
        delivered = idu_torque(expected, sensors.joint_speed, ROBOT.torque_limit, ROBOT.speed_limit)
        np.testing.assert_allclose(s["delivered"], delivered, rtol=0, atol=1e-9)
        phases_seen.add(int(reference.body_phase))
        data.ctrl[actuators] = delivered.ravel()
        mujoco.mj_step(model, data)
    assert phases_seen == {int(p) for p in BodyPhase}
    assert reference.transition3_started and s["transition3_started"]
    np.testing.assert_array_equal(s["touchdown_time"], reference.touchdown_time)
    assert s["full_support_time"] == reference.full_support_time
    assert worst < 1e-9, f"largest command difference {worst:.2e} N·m"


def test_numba_cache_guard_drops_caches_of_changed_sources(tmp_path) -> None:
    package = tmp_path / "pkg"
    (package / "__pycache__").mkdir(parents=True)
    source = package / "kernels.py"
    source.write_text("x = 1\n")
    cached = [package / "__pycache__" / name for name in ("kernels.f-1.py311.nbi", "kernels.f-1.py311.1.nbc")]
    unrelated = package / "__pycache__" / "kernels.cpython-311.pyc"
    for path in (*cached, unrelated):
        path.write_text("")
    drop_stale_numba_caches([source])  # first sight: no stamp yet, caches of unknown origin are dropped
    assert not any(p.exists() for p in cached) and unrelated.exists()
    for path in cached:
        path.write_text("")
    drop_stale_numba_caches([source])  # unchanged sources: the caches stay
    assert all(p.exists() for p in cached)
    source.write_text("x = 2\n")
    drop_stale_numba_caches([source])
    assert not any(p.exists() for p in cached)


def test_roll_pitch_kernel_matches_the_sensor_readout():
    rng = np.random.default_rng(3)
    for _ in range(200):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        stored = np.concatenate([rng.normal(size=3), quat])
        assert C.roll_pitch(stored, 3) == pytest.approx(roll_pitch_from_quat(quat), abs=1e-15)
