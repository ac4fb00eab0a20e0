"""The MuJoCo model's physics: mass, ground law, free fall, torque limits, stability."""

import math

import mujoco
import numpy as np
import pytest
from conftest import hold_posture_ctrl, settle_standing, stance_data

from fllwr_gym.fllwr.hardware.actuation import idu_torque
from fllwr_gym.fllwr.model import (
    FOOT_CONTACTS_SENSED,
    ModelIndex,
    current_ground,
    load_model,
    set_gravity,
    set_ground,
    set_payload,
    set_terrain,
)
from fllwr_gym.fllwr.model.terrain import Terrain
from fllwr_gym.fllwr.params import (
    IDU_SPEED_LIMIT,
    IDU_TORQUE_LIMIT,
    LUNAR_GRAVITY,
    DescentConditions,
    GroundParams,
    RobotParams,
)

ROBOT = RobotParams()


def foot_normal_forces(model, data):
    """Normal force of each foot-ground contact [N] (0 where a foot is not touching), via mj_contactForce."""
    index = ModelIndex(model)
    forces = np.zeros(4)
    penetration = np.zeros(4)
    wrench = np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        leg = np.flatnonzero(index.foot_geoms == contact.geom1)
        if leg.size == 0:
            leg = np.flatnonzero(index.foot_geoms == contact.geom2)
        if leg.size:
            mujoco.mj_contactForce(model, data, i, wrench)
            forces[leg[0]] += wrench[0]
            penetration[leg[0]] = -contact.dist
    return forces, penetration


@pytest.mark.parametrize("payload", [0.0, 35.0, 140.0, 200.0])
def test_total_mass_is_robot_plus_payload(payload):
    model = load_model(payload=payload)
    assert model.body_mass.sum() == pytest.approx(ROBOT.robot_mass + payload, abs=1e-9)
    assert model.body_subtreemass[ModelIndex(model).base_body] == pytest.approx(
        ROBOT.robot_mass + payload, abs=1e-9
    )


def test_steps_one_second_under_random_torques_without_warnings(model):
    rng = np.random.default_rng(0)
    data, _ = stance_data(model)
    index = ModelIndex(model)
    for _ in range(int(1.0 / model.opt.timestep)):
        data.ctrl[index.actuators.ravel()] = rng.uniform(-IDU_TORQUE_LIMIT, IDU_TORQUE_LIMIT, 12)
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [(i, w.number) for i, w in enumerate(data.warning)]
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))


@pytest.mark.parametrize("payload", [0.0, 140.0])
def test_standing_robot_carries_its_weight_with_kelvin_voigt_penetration(payload):
    model = load_model(payload=payload)
    data, q_ref = stance_data(model)
    weight = settle_standing(model, data, q_ref, seconds=3.0)
    forces, penetration = foot_normal_forces(model, data)
    assert forces.sum() == pytest.approx(weight, rel=0.01)
    np.testing.assert_allclose(penetration, weight / (4 * 12000.0), rtol=0.02)


def impact_samples(model):
    """(measured, Kelvin-Voigt) normal force of every touching foot at every step of a 0.3 m drop."""
    index = ModelIndex(model)
    ground = current_ground(model)
    data, q_ref = stance_data(model, height=0.750 + ROBOT.foot_radius + 0.3)
    velocity = np.zeros(6)
    samples = []
    for _ in range(int(1.5 / model.opt.timestep)):
        hold_posture_ctrl(model, data, q_ref)
        mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)  # contact forces at the post-step state
        forces, penetration = foot_normal_forces(model, data)
        for leg in np.flatnonzero(penetration > 0):
            mujoco.mj_objectVelocity(
                model, data, mujoco.mjtObj.mjOBJ_SITE, index.tiptoe_sites[leg], velocity, 0
            )
            law = max(ground.stiffness * penetration[leg] - ground.damping * velocity[5], 0.0)
            samples.append((forces[leg], law))
    return np.array(samples)


@pytest.mark.parametrize("ground", [GroundParams(), GroundParams(stiffness=30000.0, damping=500.0)])
def test_frictionless_ground_normal_force_is_exactly_kelvin_voigt(ground):
    """Without friction rows (condim 1) the normal force is K_g p + B_g ṗ clipped at 0, every step."""
    model = load_model(ground=ground)
    model.pair_dim[ModelIndex(model).ground_pairs] = 1
    samples = impact_samples(model)
    assert len(samples) > 1000 and samples[:, 1].max() > 300.0
    np.testing.assert_allclose(samples[:, 0], samples[:, 1], rtol=1e-3, atol=0.1)


def test_ground_normal_force_with_friction_is_kelvin_voigt_while_loaded(model):
    """With the elliptic friction cone, the normal force follows the law to 0.1 % while the law gives > 50 N;
    during separation (law clipped near 0) the cone's coupling leaves at most 1 % of the peak force."""
    samples = impact_samples(model)
    loaded = samples[:, 1] > 50.0
    assert loaded.sum() > 500
    np.testing.assert_allclose(samples[loaded, 0], samples[loaded, 1], rtol=1e-3)
    assert np.abs(samples[:, 0] - samples[:, 1]).max() <= 0.01 * samples[:, 1].max()


def test_changing_payload_keeps_the_ground_law():
    model = load_model(payload=140.0)
    set_payload(model, 20.0)
    data, q_ref = stance_data(model)
    weight = settle_standing(model, data, q_ref, seconds=2.0)
    _, penetration = foot_normal_forces(model, data)
    np.testing.assert_allclose(penetration, weight / (4 * 12000.0), rtol=0.02)


@pytest.mark.parametrize("gravity", [LUNAR_GRAVITY, 3.721])
def test_touchdown_time_matches_free_fall(gravity):
    model = load_model()
    set_gravity(model, gravity)
    data, q_ref = stance_data(model, height=2.25)
    gap = 2.25 - 0.750 - ROBOT.foot_radius  # sphere bottoms above the floor at release
    while True:
        hold_posture_ctrl(model, data, q_ref)
        mujoco.mj_step(model, data)
        if data.ncon:
            break
    expected = math.sqrt(2 * gap / gravity)
    assert data.time == pytest.approx(expected, abs=2 * model.opt.timestep)


def test_torque_never_exceeds_the_idu_limit(model):
    data, _ = stance_data(model)
    index = ModelIndex(model)
    rng = np.random.default_rng(1)
    for _ in range(400):
        data.ctrl[index.actuators.ravel()] = rng.choice([-1, 1], 12) * rng.uniform(150, 5000, 12)
        mujoco.mj_step(model, data)
        assert np.abs(data.actuator_force).max() <= IDU_TORQUE_LIMIT
        assert np.abs(data.sensordata[index.joint_torque_sensors]).max() <= IDU_TORQUE_LIMIT
    assert np.abs(data.actuator_force).max() == IDU_TORQUE_LIMIT


def test_idu_cannot_drive_past_its_speed_limit_but_can_brake():
    speed = np.array([0.0, 5.0, 5.3, 5.3, -5.3, -5.3])
    command = np.array([250.0, 100.0, 100.0, -100.0, -100.0, 100.0])
    np.testing.assert_array_equal(
        idu_torque(command, speed, IDU_TORQUE_LIMIT, IDU_SPEED_LIMIT), [200.0, 100.0, 0.0, -100.0, 0.0, 100.0]
    )
    assert IDU_SPEED_LIMIT == pytest.approx(5.236, abs=1e-3)


def test_ground_setter_round_trips(model):
    set_ground(model, GroundParams(stiffness=5000.0, damping=100.0, friction=0.4))
    ground = current_ground(model)
    assert ground.stiffness == pytest.approx(5000.0) and ground.damping == pytest.approx(100.0)
    assert ground.friction == 0.4


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"robot_mass": -1.0}, "robot_mass"),
        ({"thigh_length": 0.0}, "thigh_length"),
        ({"shank_length": float("nan")}, "shank_length"),
        ({"foot_mass": -0.1}, "foot_mass"),
        ({"knee_range": (1.0, 0.5)}, "knee_range"),
        ({"robot_mass": 5.0}, "robot_mass"),
    ],
)
def test_bad_robot_parameters_raise_naming_the_value(kwargs, name):
    with pytest.raises(ValueError, match=name):
        RobotParams(**kwargs)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda m: set_payload(m, -5.0), "payload"),
        (lambda m: set_payload(m, float("nan")), "payload"),
        (lambda m: set_gravity(m, float("inf")), "gravity"),
        (lambda m: set_ground(m, GroundParams(stiffness=-1.0)), "stiffness"),
        (lambda m: set_ground(m, GroundParams(damping=float("nan"))), "damping"),
        (lambda m: load_model(timestep=0.0), "timestep"),
    ],
)
def test_bad_conditions_raise_naming_the_value(model, call, name):
    with pytest.raises(ValueError, match=name):
        call(model)


def test_custom_robot_builds_in_memory():
    robot = RobotParams(shank_length=1.05, robot_mass=45.0)
    model = load_model(robot=robot, payload=10.0)
    assert model.body_mass.sum() == pytest.approx(55.0)
    assert model.body("leg1_foot").pos[0] == pytest.approx(-1.05)


def test_contact_sensors_report_each_foots_normal_force_and_the_body_contact():
    """The ground-truth sensors the loop records equal mj_contactForce on sloped, stepped ground, through
    impact and sliding, and the body sensor counts the body's contacts."""
    rough = DescentConditions(
        slope=0.12, slope_direction=0.7, foot_offsets=(0.05, 0.0, 0.02, 0.0), rock_density=4.0, rock_size=0.2
    )
    terrain = Terrain.from_conditions(rough)
    model = load_model(payload=140.0, rocks=terrain.rocks)
    set_terrain(model, terrain)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("release").id)
    data.qpos[2] = 0.9
    data.qvel[:3] = (0.3, -0.2, -1.5)
    index = ModelIndex(model)
    per_leg = data.sensordata[index.foot_contact_sensors].reshape(4, FOOT_CONTACTS_SENSED, 3)
    loaded_ticks = 0
    body_contacts = 0
    for _ in range(4000):  # 1 s: the limp robot lands, slides down the slope and sits on its body
        mujoco.mj_step(model, data)
        expected, _ = foot_normal_forces(model, data)
        np.testing.assert_allclose(per_leg[:, :, 0].sum(axis=1), expected, rtol=1e-12, atol=1e-9)
        loaded_ticks += int(np.count_nonzero(expected))
        body = sum(index.body_geom in (c.geom1, c.geom2) for c in data.contact)
        assert data.sensordata[index.body_contact_sensor] == body
        body_contacts += body
    assert loaded_ticks > 1000 and body_contacts > 0
