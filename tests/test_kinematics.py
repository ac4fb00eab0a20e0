"""Eq. 1-15 of seed 000, each checked by its defining property (never by re-typing the equation)."""

import mujoco
import numba
import numpy as np
import pytest

from fllwr_gym.fllwr import kinematics
from fllwr_gym.fllwr.model import ModelIndex, load_model, table1_joint_angles
from fllwr_gym.fllwr.params import TABLE1_TIPTOES, RobotParams

ROBOT = RobotParams()
LEG = ROBOT.leg


def random_postures(rng: np.random.Generator, n: int, knee: int = 1) -> np.ndarray:
    """Joint vectors spread over the whole joint space of one knee branch, away from its singularities."""
    side = rng.uniform(-1.2, 1.2, n)
    thigh = rng.uniform(-np.pi, np.pi, n)
    knee_angle = knee * rng.uniform(0.05, np.pi - 0.05, n)
    return np.stack([side, thigh, thigh - knee_angle], axis=-1)


@pytest.mark.parametrize("knee", [1, -1])
def test_ik_inverts_fk_over_the_workspace(knee):
    q = random_postures(np.random.default_rng(1), 20000, knee)
    p = kinematics.forward_kinematics(q, LEG)
    # The sagittal coordinate's sign decides θs up to π; Eq. (2) keeps |θs| < π/2, so compare tiptoes
    # first and joint angles where that convention holds.
    q_back = kinematics.inverse_kinematics(p, LEG, knee=knee)
    np.testing.assert_allclose(kinematics.forward_kinematics(q_back, LEG), p, atol=1e-12)
    same_branch = np.abs(q[:, 0]) < np.pi / 2 - 1e-6
    wrapped = (q_back - q + np.pi) % (2 * np.pi) - np.pi
    both_signs = np.minimum(np.abs(wrapped), np.abs(np.abs(wrapped) - 2 * np.pi))
    # With |θs| < π/2 and the sagittal coordinate negative or positive, IK returns exactly q.
    upright = same_branch & (
        np.abs(np.sin(q[:, 1]) * LEG.thigh_length - np.sin(q[:, 2]) * LEG.shank_length) > 1e-9
    )
    assert np.max(both_signs[upright]) < 1e-9
    knee_angle = q_back[:, 1] - q_back[:, 2]
    assert np.all(knee * knee_angle > 0)


def _wrap_angle_reference(angle: float) -> float:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def test_wrap_angle_is_the_modulo_bit_for_bit():
    """leg_ik's wrap of θt skips the ``%`` where it changes nothing: the same bits as ``(θ + π) % 2π − π``
    everywhere, compiled and as plain Python, at the interval's edges, signed zeros and non-finite values
    included."""
    pi, tau = np.pi, 2.0 * np.pi
    edges = [0.0, -0.0, pi, -pi, tau, -tau, 3 * pi, -3 * pi, 1e-300, -1e-300, 5e-324, -5e-324, 1e300, -1e300,
             np.inf, -np.inf, np.nan]  # fmt: skip
    for edge in (pi, -pi, tau - pi, 3 * pi, -3 * pi):  # where θ + π meets 0 or 2π
        value = edge
        for _ in range(4):
            value = np.nextafter(value, np.inf)
            edges.append(value)
        value = edge
        for _ in range(4):
            value = np.nextafter(value, -np.inf)
            edges.append(value)
    rng = np.random.default_rng(16)
    angles = np.concatenate(
        [edges, rng.uniform(-4 * pi, 4 * pi, 20000), rng.uniform(-pi, pi, 20000), rng.normal(0, 1e3, 2000)]
    )
    compiled, reference_compiled = kinematics.wrap_angle, numba.njit(_wrap_angle_reference)
    for angle in angles:
        expected = np.float64(_wrap_angle_reference(float(angle))).tobytes()
        assert np.float64(reference_compiled(float(angle))).tobytes() == expected, angle
        assert np.float64(compiled(float(angle))).tobytes() == expected, angle
        assert np.float64(compiled.py_func(float(angle))).tobytes() == expected, angle


def test_ik_rejects_unreachable_and_bad_targets():
    near, far = LEG.reach
    with pytest.raises(ValueError, match="unreachable"):
        kinematics.inverse_kinematics([-(far + 0.01), -0.1, 0.0], LEG)
    with pytest.raises(ValueError, match="unreachable"):
        kinematics.inverse_kinematics([0.0, -(near - 0.01), 0.0], LEG)
    with pytest.raises(ValueError, match="finite"):
        kinematics.inverse_kinematics([np.nan, -0.7, 0.0], LEG)
    with pytest.raises(ValueError, match="axis"):
        kinematics.inverse_kinematics([-0.7, 0.0, 0.0], LEG)
    with pytest.raises(ValueError, match="knee"):
        kinematics.inverse_kinematics([-0.7, -0.7, 0.0], LEG, knee=0)
    with pytest.raises(ValueError, match="length-3"):
        kinematics.inverse_kinematics([-0.7, -0.7], LEG)


def test_unreachable_error_names_the_target():
    target = [-2.5, -0.2, 0.1]
    with pytest.raises(ValueError, match=r"\[-2.5, -0.2, 0.1\]"):
        kinematics.inverse_kinematics(target, LEG)


def test_jacobian_matches_central_differences():
    q = random_postures(np.random.default_rng(2), 200)
    jac = kinematics.jacobian(q, LEG)
    eps = 1e-6
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = eps
        fd = (kinematics.forward_kinematics(q + dq, LEG) - kinematics.forward_kinematics(q - dq, LEG)) / (
            2 * eps
        )
        np.testing.assert_allclose(jac[..., :, j], fd, atol=1e-8)


def test_spring_correction_is_the_energy_gradient():
    q = random_postures(np.random.default_rng(3), 200)
    eps = 1e-6
    h = kinematics.spring_correction(q, LEG)
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = eps
        fd = (kinematics.spring_energy(q + dq, LEG) - kinematics.spring_energy(q - dq, LEG)) / (2 * eps)
        np.testing.assert_allclose(h[..., j], fd, atol=1e-6)
    np.testing.assert_allclose(h[..., 1], -h[..., 2], atol=0)
    assert np.all(h[..., 0] == 0)


def test_joint_torque_and_tiptoe_force_are_inverse():
    rng = np.random.default_rng(4)
    q = random_postures(rng, 500)
    f = rng.normal(0, 300, (500, 3))
    tau = kinematics.joint_torque(q, f, LEG)
    np.testing.assert_allclose(kinematics.tiptoe_force(q, tau, LEG), f, atol=1e-7)


def test_joint_torque_obeys_virtual_work():
    """Eq. (11): F·δP = (τ − H)·δq for any small δq."""
    rng = np.random.default_rng(5)
    q = random_postures(rng, 300)
    f = rng.normal(0, 300, (300, 3))
    tau = kinematics.joint_torque(q, f, LEG)
    dq = rng.normal(0, 1e-7, (300, 3))
    dp = kinematics.forward_kinematics(q + dq, LEG) - kinematics.forward_kinematics(q, LEG)
    lhs = np.sum(f * dp, axis=-1)
    rhs = np.sum((tau - kinematics.spring_correction(q, LEG)) * dq, axis=-1)
    np.testing.assert_allclose(lhs, rhs, atol=1e-9)


def test_tiptoe_force_rejects_singular_posture():
    q = np.array([0.0, 1.0, 1.0])  # knee stretched straight back on itself: B = 0
    with pytest.raises(ValueError, match="singular"):
        kinematics.tiptoe_force(q, [0.0, 1.0, 1.0], LEG)


def test_table1_posture_reaches_table1():
    q = table1_joint_angles(ROBOT)
    p_leg = kinematics.forward_kinematics(q, LEG)
    p_body = kinematics.leg_to_body(p_leg, ROBOT.hip_positions, ROBOT.hip_rotations)
    np.testing.assert_allclose(p_body, TABLE1_TIPTOES, atol=1e-12)
    np.testing.assert_allclose(
        kinematics.body_to_leg(p_body, ROBOT.hip_positions, ROBOT.hip_rotations), p_leg, atol=1e-12
    )
    knee_angle = q[:, 1] - q[:, 2]
    assert np.all((knee_angle > 0) & (knee_angle < np.pi))


def test_body_compresses_far_below_the_clearance_without_leaving_the_workspace():
    """The tiptoes stay at Table 1's x, y while the body sinks from 0.75 m to 0.20 m."""
    for height in np.linspace(0.75, 0.20, 56):
        target = TABLE1_TIPTOES * [1, 1, 0] + [0, 0, -height]
        q = kinematics.inverse_kinematics(
            kinematics.body_to_leg(target, ROBOT.hip_positions, ROBOT.hip_rotations), LEG
        )
        knee_angle = q[:, 1] - q[:, 2]
        low, high = ROBOT.knee_range
        assert np.all((knee_angle > low) & (knee_angle < high)), height
        assert np.all((q[:, 1] > ROBOT.thigh_range[0]) & (q[:, 1] < ROBOT.thigh_range[1])), height


# --- against MuJoCo's own quantities -------------------------------------------------------------------


@pytest.fixture(scope="module")
def model():
    return load_model()


def posed_data(model, q_paper, rng):
    """MjData with the four legs at q_paper and the body at a random pose."""
    data = mujoco.MjData(model)
    index = ModelIndex(model)
    quat = rng.normal(size=4)
    data.qpos[:3] = rng.uniform(-1, 1, 3) + np.array([0.0, 0.0, 2.0])
    data.qpos[3:7] = quat / np.linalg.norm(quat)
    data.qpos[index.leg_qpos] = kinematics.paper_to_mujoco_angles(q_paper)
    mujoco.mj_forward(model, data)
    return data


def test_fk_matches_mujoco_tiptoe_sites(model):
    rng = np.random.default_rng(6)
    index = ModelIndex(model)
    worst = 0.0
    for _ in range(50):
        q = random_postures(rng, 4)
        q[:, 0] = rng.uniform(*ROBOT.side_range, 4)
        data = posed_data(model, q, rng)
        body = index.base_body
        p_world = kinematics.tiptoe_world(
            data.xpos[body],
            data.xmat[body].reshape(3, 3),
            ROBOT.hip_positions,
            ROBOT.hip_rotations,
            kinematics.forward_kinematics(q, LEG),
        )
        worst = max(worst, np.abs(p_world - data.site_xpos[index.tiptoe_sites]).max())
    assert worst <= 1e-9


def test_encoders_read_the_paper_angles(model):
    rng = np.random.default_rng(7)
    q = random_postures(rng, 4)
    q[:, 0] = rng.uniform(*ROBOT.side_range, 4)
    data = posed_data(model, q, rng)
    index = ModelIndex(model)
    np.testing.assert_allclose(data.sensordata[index.joint_angle_sensors].reshape(4, 3), q, atol=1e-12)


def test_jacobian_matches_mujoco_site_jacobian(model):
    """MuJoCo's translational site Jacobian, rotated into the leg frame and mapped through the knee chain."""
    rng = np.random.default_rng(8)
    index = ModelIndex(model)
    q = random_postures(rng, 4)
    q[:, 0] = rng.uniform(*ROBOT.side_range, 4)
    data = posed_data(model, q, rng)
    rot_b = data.xmat[index.base_body].reshape(3, 3)
    # d(θs, θt, knee)/d(θs, θt, θr): knee = θr − θt
    chain = np.array([[1.0, 0, 0], [0, 1, 0], [0, -1, 1]])
    jac = kinematics.jacobian(q, LEG)
    for leg in range(4):
        jacp = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, None, index.tiptoe_sites[leg])
        world_to_leg = (rot_b @ ROBOT.hip_rotations[leg]).T
        mj = world_to_leg @ jacp[:, index.leg_dof[leg]] @ chain
        np.testing.assert_allclose(mj, jac[leg], atol=1e-10)


def test_spring_correction_matches_mujoco_passive_force(model):
    """MuJoCo's spatial-tendon spring: qfrc_passive = −∂E/∂q_mj; H = ∂E/∂q in paper coordinates."""
    rng = np.random.default_rng(9)
    index = ModelIndex(model)
    for _ in range(20):
        q = random_postures(rng, 4)
        q[:, 0] = rng.uniform(*ROBOT.side_range, 4)
        data = posed_data(model, q, rng)
        h = kinematics.spring_correction(q, LEG)
        # ∂E/∂(θs, θt, knee) = chainᵀ applied to ∂E/∂(θs, θt, θr): [h_s, h_t + h_r, h_r]
        expected = -kinematics.paper_to_mujoco_torque(h)
        np.testing.assert_allclose(data.qfrc_passive[index.leg_dof], expected, atol=1e-9)
        np.testing.assert_allclose(
            data.ten_length[[model.tendon(f"leg{i + 1}_spring").id for i in range(4)]],
            kinematics.spring_length(q, LEG),
            atol=1e-12,
        )


def test_static_foot_force_is_held_by_jt_f_plus_h(model):
    """With gravity off and the IDUs commanding τ = Jᵀ F + H, a force −F applied at each tiptoe leaves every
    leg joint with zero generalized acceleration contribution: actuator + passive + external forces cancel."""
    rng = np.random.default_rng(10)
    index = ModelIndex(model)
    q = np.array(table1_joint_angles(ROBOT))
    q += rng.normal(0, 0.1, q.shape)
    data = posed_data(model, q, rng)
    f_tip = rng.normal(0, 80, (4, 3))  # force each tiptoe exerts on its surroundings, leg frame
    tau = kinematics.joint_torque(q, f_tip, LEG)
    assert np.abs(tau).max() < ROBOT.torque_limit  # stay clear of the IDU clip for an exact balance
    data.ctrl[index.actuators.ravel()] = tau.ravel()
    rot_b = data.xmat[index.base_body].reshape(3, 3)
    for leg in range(4):
        f_world = rot_b @ ROBOT.hip_rotations[leg] @ f_tip[leg]
        body = index.foot_bodies[leg]
        mujoco.mj_applyFT(
            model,
            data,
            -f_world,
            np.zeros(3),
            data.site_xpos[index.tiptoe_sites[leg]],
            body,
            data.qfrc_applied,
        )
    mujoco.mj_forward(model, data)
    leg_dofs = index.leg_dof
    balance = data.qfrc_actuator + data.qfrc_passive + data.qfrc_applied
    np.testing.assert_allclose(balance[leg_dofs], 0.0, atol=1e-8)
    np.testing.assert_allclose(data.sensordata[index.joint_torque_sensors].reshape(4, 3), tau, atol=1e-9)


def test_world_tiptoe_frame_conventions():
    """Eq. 15 with an identity body pose is the body-frame tiptoe; a rotation about z turns it."""
    q = table1_joint_angles(ROBOT)
    p_leg = kinematics.forward_kinematics(q, LEG)
    rot = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    p_world = kinematics.tiptoe_world([0, 0, 2.25], rot, ROBOT.hip_positions, ROBOT.hip_rotations, p_leg)
    np.testing.assert_allclose(p_world, TABLE1_TIPTOES @ rot.T + [0, 0, 2.25], atol=1e-12)
