"""The compiled kernels of the control loop agree with their numpy references."""

import numpy as np
import pytest

from fllwr_gym import kinematics as K
from fllwr_gym.controller import _compiled as C
from fllwr_gym.controller.force_distribution import distribution_matrix, vtlsa
from fllwr_gym.model import table1_joint_angles
from fllwr_gym.params import TABLE1_TIPTOES, RobotParams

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
