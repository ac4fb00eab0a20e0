"""The rig scenario (000 Sec. 6, :mod:`fllwr_gym.fllwr.simulation.rig`): Eq. 32, the platform's mechanics
measured from MuJoCo's own state, provenance of every rig value, and the landing's determinism."""

from __future__ import annotations

import copy
import dataclasses
import math

import mujoco
import numpy as np
import pytest

from fllwr_gym.fllwr.model import ModelIndex
from fllwr_gym.fllwr.params import LUNAR_GRAVITY, RobotParams
from fllwr_gym.fllwr.simulation.rig import (
    RIG_CASES,
    RigParams,
    eq32_counterweights,
    place_rig,
    rig_joint_addresses,
    rig_model,
    simulate_rig_landing,
)
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions, initial_state
from fllwr_gym.provenance import param_info

FRICTIONLESS = RigParams(counterweight_friction=0.0, rail_friction=0.0)
STEPS = 2000  # 0.5 s of free fall at 4 kHz


def test_eq32_printed_masses_need_the_180_kg_system() -> None:
    assert eq32_counterweights(40.0, 180.0) == pytest.approx((75.0, 65.0), abs=1e-12)
    assert eq32_counterweights(40.0, 140.0) == pytest.approx((175.0 / 3.0, 125.0 / 3.0), abs=1e-12)
    rig = RigParams()
    assert rig.system_mass == 180.0
    assert rig.lunar_gravity == pytest.approx(rig.earth_gravity / 6.0, rel=1e-14)
    assert rig.lunar_gravity == pytest.approx(LUNAR_GRAVITY, rel=1e-3)


def _falling(rig: RigParams, case: str = "vertical", lock_rotation: bool = False):
    """The rig model (a private copy, legs locked by a huge joint damping, and the body's turning too with
    ``lock_rotation``) and its data at the release."""
    model = copy.deepcopy(rig_model(rig))
    model.dof_damping[ModelIndex(model).leg_dof.ravel()] = 1.0e7
    if lock_rotation:
        model.dof_damping[3:6] = 1.0e7
    data = mujoco.MjData(model)
    initial_state(model, data, RobotParams(), RIG_CASES[case], SimulationOptions(start="release"))
    place_rig(model, data, rig)
    return model, data


def _fit_acceleration(model, data, steps: int, read) -> float:
    t, x = np.empty(steps), np.empty(steps)
    for i in range(steps):
        t[i], x[i] = data.time, read(data)
        mujoco.mj_step(model, data)
    return float(2.0 * np.polyfit(t, x, 2)[0])


def test_free_fall_on_the_rig_is_lunar_gravity() -> None:
    """Eq. 32's purpose: under Earth gravity on every body, the lander falls at (m_b + m_c2 − m_c1) g_e /
    m_t = g_e/6, measured from the robot's free joint in MuJoCo; counterweight 1 rises at the same rate."""
    model, data = _falling(FRICTIONLESS)
    assert model.opt.gravity[2] == -LUNAR_GRAVITY and model.ngravcomp > 0
    cw1 = rig_joint_addresses(model)["rig_cw1"][0]
    z0 = float(data.qpos[2])
    trace = []
    a_body = _fit_acceleration(model, data, STEPS, lambda d: (trace.append(d.qpos[cw1]), d.qpos[2])[1])
    assert a_body == pytest.approx(-FRICTIONLESS.lunar_gravity, rel=1e-6)
    assert z0 - data.qpos[2] > 0.1  # it did fall
    t = np.arange(STEPS) * model.opt.timestep
    assert 2.0 * np.polyfit(t, np.array(trace), 2)[0] == pytest.approx(FRICTIONLESS.lunar_gravity, rel=1e-6)
    # Friction on counterweight 1 slows it by F / m_t.
    rig = dataclasses.replace(FRICTIONLESS, counterweight_friction=18.0)
    model, data = _falling(rig)
    a = _fit_acceleration(model, data, STEPS, lambda d: d.qpos[2])
    assert a == pytest.approx(-(rig.lunar_gravity - 18.0 / rig.system_mass), rel=5e-4)  # soft friction


def test_rope_tension_in_free_fall() -> None:
    model, data = _falling(FRICTIONLESS)
    rope = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, "rig_rope")
    for _ in range(STEPS):
        mujoco.mj_step(model, data)
    tension = -FRICTIONLESS.rope_stiffness * min(0.0, float(data.ten_length[rope]))
    expected = FRICTIONLESS.counterweight1_mass * (FRICTIONLESS.earth_gravity + FRICTIONLESS.lunar_gravity)
    assert tension == pytest.approx(expected, rel=1e-4)


def _force_response(
    rig: RigParams, force: np.ndarray, torque: np.ndarray | None = None, lock_rotation: bool = False
):
    """Accelerations of the robot's origin with and without a force (and torque) on the body, in free fall."""
    accelerations = []
    for applied in (False, True):
        model, data = _falling(rig, lock_rotation=lock_rotation)
        base = ModelIndex(model).base_body
        if applied:
            data.xfrc_applied[base, :3] = force
            if torque is not None:
                data.xfrc_applied[base, 3:] = torque
        a_xyz = []
        t = np.empty(STEPS)
        pos = np.empty((STEPS, 3))
        for i in range(STEPS):
            t[i], pos[i] = data.time, data.qpos[:3]
            mujoco.mj_step(model, data)
        for axis in range(3):
            a_xyz.append(2.0 * np.polyfit(t, pos[:, axis], 2)[0])
        accelerations.append((np.array(a_xyz), data.qpos[3:7].copy()))
    return accelerations


@pytest.mark.parametrize("inertia", [True, False])
def test_moving_masses_from_an_applied_force(inertia: bool) -> None:
    """A force F on the body changes its acceleration by F / m: m_z = m_b + m_c1 + m_c2 = 180 kg with the
    counterweights' inertia (m_b + m_c2 + 0.01 kg without), m_x = m_b + m_c2 + the carriage."""
    rig = dataclasses.replace(FRICTIONLESS, counterweight_inertia=inertia)
    force = np.array([30.0, 0.0, 45.0])
    # The body's turning is damped out: a force at its centre of mass, off the rig's anchor, would turn it.
    (a0, _), (a1, _) = _force_response(rig, force, lock_rotation=True)
    m_z = rig.body_mass + rig.counterweight2_mass + (rig.counterweight1_mass if inertia else 0.01)
    m_x = rig.body_mass + rig.counterweight2_mass + rig.rail_carriage_mass
    assert force[2] / (a1[2] - a0[2]) == pytest.approx(m_z, rel=2e-3)
    assert force[0] / (a1[0] - a0[0]) == pytest.approx(m_x, rel=2e-3)
    # Without its inertia, counterweight 1 still weighs m_c1 g_e: the fall stays lunar.
    assert a0[2] == pytest.approx(
        -rig.lunar_gravity if inertia else -(30.0 * rig.earth_gravity / m_z), rel=1e-3
    )


def test_locked_and_free_dofs() -> None:
    """y is locked (a lateral force moves the body by nothing), R_x, R_y, R_z are free (a torque turns it)."""
    (_, q0), (a1, q1) = _force_response(FRICTIONLESS, np.array([0.0, 200.0, 0.0]), np.array([3.0, 3.0, 3.0]))
    assert abs(a1[1]) < 1e-6
    rotation = 2.0 * np.degrees(np.arccos(min(1.0, abs(float(np.dot(q0, q1))))))
    assert rotation > 1.0


def test_y_stays_locked_and_connect_holds_through_a_landing() -> None:
    result = simulate_rig_landing(
        "parabolic", start="touchdown", duration_after_touchdown=0.6, early_stop=False
    )
    model = rig_model(RigParams())
    addresses = rig_joint_addresses(model)
    assert np.abs(result.body_pos[:, 1]).max() < 1e-6
    qx, qz = addresses["rig_x"][0], addresses["rig_z"][0]
    assert np.abs(result.qpos[:, qx] - result.body_pos[:, 0]).max() < 1e-3
    assert np.abs(result.qpos[:, qz] - result.body_pos[:, 2]).max() < 1e-3
    assert result.body_pos[-1, 0] - result.body_pos[0, 0] > 0.05  # x is free: it drifted forward


def test_every_rig_value_has_unit_and_source() -> None:
    for field in dataclasses.fields(RigParams):
        info = param_info(RigParams, field.name)
        assert info.unit and info.source and info.doc, field.name
        if info.source.startswith("assumed"):
            assert "range" in info.source or field.name == "earth_gravity", field.name
    with pytest.raises(ValueError):
        RigParams(rope_stiffness=-1.0)


def test_rig_cases_are_the_experiments_and_carry_no_measurements() -> None:
    assert set(RIG_CASES) == {"vertical", "parabolic"}
    assert RIG_CASES["parabolic"].horizontal_velocity == 0.4
    import fllwr_gym.fllwr.simulation.rig as rig_module

    source = open(rig_module.__file__).read()
    for measured in ("1.313", "0.3867", "166.6", "179.4", "8.583", "1.893"):
        assert measured not in source


def test_simulate_rig_landing_is_deterministic() -> None:
    kwargs = {"start": "touchdown", "duration_after_touchdown": 0.3, "early_stop": False}
    a = simulate_rig_landing("parabolic", **kwargs)
    b = simulate_rig_landing("parabolic", **kwargs)
    for name in ("t", "body_pos", "body_vel", "rpy", "joint_torque", "foot_force", "qpos"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.metrics == b.metrics
    assert math.isfinite(a.metrics["peak_torque"]) and a.metrics["touchdown_time"] >= 0.0


def test_reproduce_rig_runs_and_writes_its_figures(tmp_path) -> None:
    from evaluate import reproduce_rig

    summary = reproduce_rig.main(["--out", str(tmp_path), "--no-tornado"])
    for name in ("fig18_rig_vertical.png", "fig19_rig_parabolic.png", "summary.json"):
        assert (tmp_path / name).stat().st_size > 1000, name
    predictions = summary["predictions"]
    for case in RIG_CASES:
        for who in ("rig", "flight"):
            values = predictions[case][who]
            assert 1.2 < values["touchdown_time"] < 1.6 and 0.3 < values["min_body_height"] < 0.5, (case, who)
    # The rope goes slack in the impact (counterweight 1 flies): its least tension after touchdown is 0.
    assert predictions["vertical"]["rig"]["min_rope_tension"] == 0.0
