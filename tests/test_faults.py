"""Faults and sensor imperfection (:mod:`fllwr_gym.fllwr.params.faults`): the perfect robot lands as before,
each fault has the physical effect it claims (measured on MuJoCo's quantities or the controller's readout),
noise is reproducible, bad values are refused, and faults are condition fields like any other (env, files)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numba
import numpy as np
import pytest

import fllwr_gym.fllwr.simulation.simulate as simulate_module
from fllwr_gym.fllwr.controller.landing_controller import make_state, set_faults
from fllwr_gym.fllwr.forms import conditions_from_dict, conditions_to_dict
from fllwr_gym.fllwr.hardware.actuation import deliverable_torque, faulty_idu_torque
from fllwr_gym.fllwr.hardware.sensors import read_sensors, sensor_noise
from fllwr_gym.fllwr.kinematics import paper_to_mujoco_angles
from fllwr_gym.fllwr.model import ModelIndex, table1_joint_angles
from fllwr_gym.fllwr.params import BASELINE_PARAMS, ENCODER_COUNTS, DescentConditions, RobotParams
from fllwr_gym.fllwr.params.faults import MAX_LATENCY_TICKS, PERFECT, Faults, fault_table
from fllwr_gym.fllwr.simulation.simulate import (
    SimulationOptions,
    controller_config,
    initial_state,
    landing_model,
    nominal_body,
    simulate_landing,
)
from fllwr_gym.fllwr.spaces import condition_values
from fllwr_gym.param_sets import load_conditions, save_params

SHORT = {"duration_after_touchdown": 0.3, "early_stop": False}
SERIES = ("t", "body_pos", "body_vel", "joint_torque", "command_torque", "joint_speed", "qpos")
README = Path(__file__).resolve().parents[1] / "README.md"


def land(faults: Faults = PERFECT, **options: object):
    return simulate_landing(DescentConditions(faults=faults), **{**SHORT, **options})


def same_landing(a, b) -> bool:
    return all(np.array_equal(getattr(a, n), getattr(b, n)) for n in SERIES)


@pytest.fixture(scope="module")
def perfect():
    return land()


# --- the perfect robot ------------------------------------------------------------------------------------


def test_the_default_is_the_perfect_robot(perfect) -> None:
    assert DescentConditions().faults == Faults() == PERFECT and PERFECT.perfect
    assert not (PERFECT.sensors_faulty or PERFECT.idus_faulty)
    assert same_landing(perfect, simulate_landing(DescentConditions(faults=Faults()), **SHORT))


def test_the_degraded_paths_with_nothing_degraded_land_bit_identically(perfect, monkeypatch) -> None:
    """The faulty readout (ring, latency 0) and the faulty IDU (scale 1, exact sensor) with no fault in
    them give the perfect robot's landing bit for bit: the fault paths add nothing of their own."""
    configure = simulate_module.controller_config

    def through_fault_paths(*args, **kwargs):
        config = configure(*args, **kwargs)
        config[0]["sensor_faults"] = config[0]["idu_faults"] = True
        return config

    monkeypatch.setattr(simulate_module, "controller_config", through_fault_paths)
    assert same_landing(perfect, land())


def test_the_faulty_idu_with_no_fault_is_the_envelope() -> None:
    rng = np.random.default_rng(0)
    for command, speed in zip(rng.normal(0, 300, 500), rng.normal(0, 6, 500), strict=True):
        assert faulty_idu_torque(command, speed, 200.0, 5.24, 1.0, 0.0, 0.0) == deliverable_torque(
            command, speed, 200.0, 5.24
        )


# --- the IDUs -----------------------------------------------------------------------------------------------


def test_a_dead_idu_delivers_nothing_all_landing(perfect) -> None:
    result = land(Faults().with_idu(1, "rocker", scale=0.0))
    # joint_torque is MuJoCo's actuatorfrc sensor: the force the actuator put on the rocker tendon
    assert np.all(result.joint_torque[:, 0, 2] == 0.0)
    assert np.abs(result.command_torque[:, 0, 2]).max() > 100.0  # the controller still asked for torque
    assert np.abs(perfect.joint_torque[:, 0, 2]).max() > 100.0
    assert not same_landing(result, perfect)


def test_half_capacity_idus_deliver_at_most_half_the_envelope(perfect) -> None:
    result = land(Faults(idu_scale=np.full((4, 3), 0.5)))
    limit = RobotParams().torque_limit
    assert np.abs(result.joint_torque).max() == pytest.approx(0.5 * limit)  # saturated at half
    assert np.all(np.abs(result.joint_torque) <= 0.5 * limit)
    assert np.abs(perfect.joint_torque).max() > 0.5 * limit


def test_a_torque_sensor_gain_error_divides_the_torque_the_joint_gets() -> None:
    result = land(Faults(torque_sensor_error=0.1))
    command, torque = result.command_torque, result.joint_torque
    unclipped = (np.abs(command) < 150.0) & (torque != 0.0)
    assert unclipped.sum() > 1000
    np.testing.assert_allclose(torque[unclipped], command[unclipped] / 1.1, rtol=1e-12)


def test_torque_sensor_noise_is_the_torques_error() -> None:
    result = land(Faults(torque_sensor_noise=2.0, noise_seed=3))
    command, torque = result.command_torque, result.joint_torque
    unclipped = (np.abs(command) < 150.0) & (torque != 0.0)
    error = (torque - command)[unclipped]
    assert error.std() == pytest.approx(2.0, rel=0.05) and abs(error.mean()) < 0.05


def test_a_locked_idu_holds_its_output_at_the_start_angle(perfect) -> None:
    model = landing_model()
    index = ModelIndex(model)
    start = paper_to_mujoco_angles(table1_joint_angles(RobotParams()))
    thigh = index.leg_qpos[0, 1]
    knee = index.leg_qpos[0, 2]
    locked_thigh = land(Faults().with_idu(1, "thigh", locked=True))
    assert np.abs(locked_thigh.qpos[:, thigh] - start[0, 1]).max() < 1e-3  # MuJoCo's qpos: held
    assert np.abs(perfect.qpos[:, thigh] - start[0, 1]).max() > 0.05  # free, it swings
    locked_rocker = land(Faults().with_idu(1, "rocker", locked=True))
    rocker = locked_rocker.qpos[:, thigh] + locked_rocker.qpos[:, knee]  # the tendon θr = thigh + knee
    assert np.abs(rocker - (start[0, 1] + start[0, 2])).max() < 1e-3
    free = perfect.qpos[:, thigh] + perfect.qpos[:, knee]
    assert np.abs(free - (start[0, 1] + start[0, 2])).max() > 0.05


# --- the payload's centre of mass, the controller's design data -----------------------------------------


def _designs(monkeypatch, conditions: DescentConditions) -> list:
    """The NominalBody each landing gives the controller."""
    bodies = []
    configure = simulate_module.controller_config

    def capture(model, robot, params, body, options):
        bodies.append(body)
        return configure(model, robot, params, body, options)

    monkeypatch.setattr(simulate_module, "controller_config", capture)
    simulate_landing(conditions, duration_after_touchdown=0.1, early_stop=False)
    return bodies


def test_a_payload_offset_moves_mujocos_centre_of_mass_not_the_controllers(monkeypatch) -> None:
    offset = np.array([0.1, -0.05, 0.02])
    conditions = DescentConditions(faults=Faults(payload_com_offset=tuple(offset)))
    model = landing_model(conditions)
    data = mujoco.MjData(model)
    initial_state(model, data, RobotParams(), conditions, SimulationOptions())
    index = ModelIndex(model)
    payload, base = index.payload_body, index.base_body
    rotation = data.xmat[base].reshape(3, 3)
    np.testing.assert_allclose(model.body_ipos[payload], offset)
    np.testing.assert_allclose(rotation.T @ (data.xipos[payload] - data.xpos[payload]), offset, atol=1e-12)
    centred = landing_model(DescentConditions())
    centred_data = mujoco.MjData(centred)
    initial_state(centred, centred_data, RobotParams(), DescentConditions(), SimulationOptions())
    shift = model.body_mass[payload] / model.body_subtreemass[base] * offset
    moved = rotation.T @ (data.subtree_com[base] - centred_data.subtree_com[base])
    np.testing.assert_allclose(moved, shift, atol=1e-12)
    (design,) = _designs(monkeypatch, conditions)
    assert design == nominal_body(centred, centred_data, DescentConditions())


def test_a_velocity_error_misleads_the_controller_not_the_physics(monkeypatch, perfect) -> None:
    (told_right,) = _designs(monkeypatch, DescentConditions())
    (told_wrong,) = _designs(monkeypatch, DescentConditions(faults=Faults(velocity_error=0.3)))
    assert told_wrong.initial_vertical_velocity == told_right.initial_vertical_velocity + 0.3
    monkeypatch.undo()
    result = land(Faults(velocity_error=0.3))
    np.testing.assert_array_equal(result.body_vel[0], perfect.body_vel[0])  # the same start
    assert not same_landing(result, perfect)


# --- the sensors: the controller's readout against the true one --------------------------------------------


@numba.njit
def _read(config, state, sensordata):
    read_sensors(config[0], state[0], sensordata)


def _readouts(faults: Faults, ticks: int = 120, imu_rate: float = 500.0) -> tuple[dict, dict, float]:
    """The readouts, tick by tick, of the perfect sensors and of ``faults`` on the same MuJoCo sensor data
    (the robot tumbling, its legs swinging, no control); and the control period."""
    conditions = DescentConditions()
    options = SimulationOptions(imu_rate=imu_rate)
    model = landing_model(conditions, options=options)
    data = mujoco.MjData(model)
    initial_state(model, data, RobotParams(), conditions, options)
    index = ModelIndex(model)
    rng = np.random.default_rng(5)
    data.qvel[3:6] = (0.8, -0.6, 0.3)
    data.qvel[index.leg_dof.ravel()] = rng.normal(0.0, 1.0, 12)
    mujoco.mj_forward(model, data)
    body = nominal_body(model, data, conditions)
    configs = {}
    for name, f in (("true", PERFECT), ("seen", faults)):
        config = controller_config(model, RobotParams(), BASELINE_PARAMS, body, options)
        set_faults(config, f)
        configs[name] = (config, make_state(config))
    fields = ("joint_angle", "joint_speed", "roll", "pitch", "roll_rate", "pitch_rate", "vertical_accel")
    out: dict = {name: {f: [] for f in fields} for name in configs}
    for _ in range(ticks):
        for name, (config, state) in configs.items():
            _read(config, state, data.sensordata)
            for f in fields:
                out[name][f].append(np.array(state[0][f]))
        mujoco.mj_step(model, data)
    return (
        {f: np.array(v) for f, v in out["true"].items()},
        {f: np.array(v) for f, v in out["seen"].items()},
        model.opt.timestep,
    )


@pytest.mark.parametrize("latency", [0.005, 0.0051, 0.0049, 0.0003])
def test_latency_delays_every_readout_by_whole_ticks(latency: float) -> None:
    true, seen, dt = _readouts(Faults(latency=latency))
    n = round(latency / dt)
    assert n == Faults(latency=latency).latency_ticks(1.0 / dt) and n == (20 if latency > 0.001 else 1)
    for name in true:
        np.testing.assert_array_equal(seen[name][n:], true[name][:-n], err_msg=name)
        np.testing.assert_array_equal(seen[name][:n], np.repeat(true[name][:1], n, axis=0), err_msg=name)
    assert not np.array_equal(true["roll"][:-n], true["roll"][n:])  # the readout does change


def test_encoder_counts_quantise_the_joint_angles() -> None:
    true, seen, _ = _readouts(Faults(encoder_counts=ENCODER_COUNTS))
    step = 2.0 * math.pi / ENCODER_COUNTS
    whole = np.round(seen["joint_angle"] / step) * step
    np.testing.assert_array_equal(seen["joint_angle"], whole)  # whole multiples of 2π / 4096
    assert np.abs(seen["joint_angle"] - true["joint_angle"]).max() <= 0.5 * step
    assert np.abs(seen["joint_angle"] - true["joint_angle"]).max() > 0.3 * step
    np.testing.assert_array_equal(seen["joint_speed"], true["joint_speed"])  # the IDUs' own, exact
    assert seen["roll"].tolist() == true["roll"].tolist()


def test_imu_noise_and_bias_per_sample_held_between_samples() -> None:
    faults = Faults(imu_noise=0.01, imu_bias=(0.02, -0.03), imu_rate_noise=0.1, imu_accel_bias=0.5)
    true, seen, dt = _readouts(faults, ticks=4000)
    period = round(1.0 / (500.0 * dt))
    error = seen["roll"] - true["roll"]
    assert np.all(error[1:period] == error[0])  # held between samples (the true value is held too)
    samples = error[::period]
    assert samples.mean() == pytest.approx(0.02, abs=0.002) and samples.std() == pytest.approx(0.01, rel=0.15)
    assert (seen["pitch"] - true["pitch"])[::period].mean() == pytest.approx(-0.03, abs=0.002)
    assert (seen["roll_rate"] - true["roll_rate"])[::period].std() == pytest.approx(0.1, rel=0.15)
    np.testing.assert_allclose(seen["vertical_accel"] - true["vertical_accel"], 0.5, rtol=1e-9)
    np.testing.assert_array_equal(seen["joint_angle"], true["joint_angle"])


def test_sensor_noise_is_standard_normal_and_a_function_of_its_arguments() -> None:
    draws = np.array([sensor_noise(7, tick, 3) for tick in range(20000)])
    assert abs(draws.mean()) < 0.03 and draws.std() == pytest.approx(1.0, abs=0.03)
    assert abs(np.corrcoef(draws[:-1], draws[1:])[0, 1]) < 0.03
    assert sensor_noise(7, 11, 3) == sensor_noise.py_func(7, 11, 3)  # compiled = plain Python
    assert len({sensor_noise(s, 11, c) for s in range(5) for c in range(5)}) == 25


def test_the_same_seed_lands_bit_identically_other_seeds_differently() -> None:
    noisy = Faults(imu_noise=0.003, imu_rate_noise=0.02, torque_sensor_noise=0.25, encoder_counts=4096)
    first, again = land(noisy), land(noisy)
    assert same_landing(first, again) and first.metrics == again.metrics
    other = land(dataclasses.replace(noisy, noise_seed=1))
    assert not np.array_equal(first.joint_torque, other.joint_torque)


_EVERY_FAULT = """
import json
from fllwr_gym import DescentConditions, Faults, simulate_landing
faults = Faults(latency=0.002, encoder_counts=4096, imu_noise=0.003, imu_rate_noise=0.02,
    imu_accel_noise=0.05, imu_bias=(0.01, 0.0), torque_sensor_noise=0.25, torque_sensor_error=0.02,
    velocity_error=0.1, payload_com_offset=(0.05, 0.0, 0.0), noise_seed=4)
faults = faults.with_idu(2, "rocker", scale=0.6).with_idu(3, "side", locked=True)
result = simulate_landing(DescentConditions(faults=faults), duration_after_touchdown=0.2, early_stop=False)
print(json.dumps({n: getattr(result, n).tolist() for n in ("joint_torque", "command_torque", "qpos")}))
"""


def test_every_fault_run_uncompiled_lands_exactly_as_compiled() -> None:
    """The fault paths (readout ring, quantisation, noise, faulty IDUs) as plain Python under
    ``NUMBA_DISABLE_JIT=1`` give the compiled landing bit for bit, as the rest of the tick does."""
    root = Path(__file__).resolve().parents[1]
    runs = []
    for disable in ("1", "0"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": disable, "PYTHONPATH": str(root)}
        run = subprocess.run(
            [sys.executable, "-c", _EVERY_FAULT],
            cwd=root,
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        runs.append(json.loads(run.stdout))
    assert runs[0] == runs[1]


def test_latency_changes_the_landing(perfect) -> None:
    delayed = land(Faults(latency=0.005))
    assert not same_landing(delayed, perfect)
    assert delayed.metrics["peak_command_torque"] != perfect.metrics["peak_command_torque"]


# --- bad values -----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"latency": -0.001}, "Faults.latency must be >= 0.0 s, got -0.001"),
        ({"idu_scale": np.full((4, 3), 1.5)}, "Faults.idu_scale must be <= 1.0"),
        ({"idu_scale": ((1.0, 1.0, -0.5),) * 4}, "Faults.idu_scale must be >= 0.0"),
        ({"idu_scale": np.ones((3, 3))}, "Faults.idu_scale must be 4 legs × 3 IDUs"),
        ({"idu_scale": [1.0] * 12}, "Faults.idu_scale must be 4 legs × 3 IDUs"),
        ({"locked_joints": ((True, False),) * 4}, "Faults.locked_joints must be 4 legs × 3 IDUs"),
        ({"payload_com_offset": (0.1, 0.0)}, "Faults.payload_com_offset must hold 3 values"),
        ({"payload_com_offset": (0.5, 0.0, 0.0)}, "Faults.payload_com_offset must be <= 0.2 m"),
        ({"imu_noise": -0.1}, "Faults.imu_noise must be >= 0.0 rad"),
        ({"encoder_counts": -4096}, "Faults.encoder_counts must be >= 0"),
        ({"encoder_counts": 4096.5}, "Faults.encoder_counts must be an int"),
        ({"noise_seed": 1.0}, "Faults.noise_seed must be an int"),
        ({"velocity_error": math.nan}, "Faults.velocity_error must be finite"),
    ],
)
def test_bad_values_raise_naming_them(fields: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(".", r"\.")):
        Faults(**fields)


def test_a_latency_beyond_the_ring_is_refused() -> None:
    assert Faults(latency=0.05).latency_ticks(4000.0) == 200
    with pytest.raises(ValueError, match=f"more than the {MAX_LATENCY_TICKS}"):
        simulate_landing(DescentConditions(faults=Faults(latency=0.05)), control_rate=20000.0)


def test_with_idu_names_its_arguments() -> None:
    with pytest.raises(ValueError, match="leg must be 1, 2, 3 or 4"):
        Faults().with_idu(0, "rocker", scale=0.0)
    with pytest.raises(ValueError, match="idu must be one of"):
        Faults().with_idu(1, "knee", scale=0.0)
    assert Faults().with_idu(3, "thigh", scale=0.25).idu_scale[2] == (1.0, 0.25, 1.0)


# --- faults as condition fields: env, files, docs -------------------------------------------------------


def test_the_env_varies_and_observes_fault_fields() -> None:
    from fllwr_gym.envs.landing import FLLWRLandingEnv

    env = FLLWRLandingEnv(
        condition_ranges={
            "vertical_velocity": (-2.5, -1.5),
            "faults.latency": (0.0, 0.004),
            "faults.idu_scale": (0.7, 1.0),
            "faults.imu_bias": (-0.01, 0.01),
            "faults.noise_seed": (0, 50),
        },
        sim_options={"duration_after_touchdown": 0.2, "early_stop": False},
    )
    names = env.observation_names
    assert (
        names[:2] == ("vertical_velocity", "faults.idu_scale.leg1_side") and len(names) == 1 + 12 + 1 + 2 + 1
    )
    assert names[13:] == (
        "faults.latency",
        "faults.imu_bias.roll",
        "faults.imu_bias.pitch",
        "faults.noise_seed",
    )
    obs, info = env.reset(seed=4)
    faults = env.conditions.faults
    assert 0.0 <= faults.latency <= 0.004 and all(0.7 <= s <= 1.0 for row in faults.idu_scale for s in row)
    assert isinstance(faults.noise_seed, int) and info["condition_faults.latency"] == faults.latency
    assert obs[13] == pytest.approx(2.0 * faults.latency / 0.004 - 1.0, abs=1e-6)
    _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert terminated and info["condition_faults.idu_scale.leg2_rocker"] == faults.idu_scale[1][2]
    env.reset(options={"conditions": {"faults.latency": 0.002, "faults": {"encoder_counts": 4096}}})
    assert env.conditions.faults == Faults(latency=0.002, encoder_counts=4096)
    with pytest.raises(ValueError, match=r"condition faults\.latency = 0\.01 lies outside"):
        env.reset(options={"conditions": {"faults.latency": 0.01}})
    with pytest.raises(ValueError, match=r"leaves Faults\.latency's admissible range"):
        FLLWRLandingEnv(condition_ranges={"faults.latency": (0.0, 1.0)})
    with pytest.raises(ValueError, match=r"unknown DescentConditions field 'faults\.locked_joints'"):
        FLLWRLandingEnv(condition_ranges={"faults.locked_joints": (0.0, 1.0)})


def test_faults_round_trip_through_files(tmp_path: Path) -> None:
    faults = Faults(latency=0.004, payload_com_offset=(0.1, 0.0, -0.02), imu_bias=(0.01, 0.0), noise_seed=9)
    conditions = DescentConditions(faults=faults.with_idu(2, "rocker", scale=0.0, locked=True))
    path = save_params(tmp_path / "set.json", BASELINE_PARAMS, conditions=conditions)
    assert load_conditions(path) == conditions
    assert conditions_from_dict(conditions_to_dict(conditions)) == conditions
    assert conditions_from_dict({"faults": {"latency": 0.001}}).faults == Faults(latency=0.001)
    assert conditions_from_dict({"vertical_velocity": -2.0}).faults == PERFECT  # files of before
    with pytest.raises(ValueError, match=r"conditions\.faults: Faults\.latency must be >= 0\.0 s"):
        conditions_from_dict({"faults": {"latency": -1.0}})
    flat = condition_values(conditions)
    assert flat["faults.idu_scale.leg2_rocker"] == 0.0 and flat["faults.locked_joints.leg2_rocker"] == 1.0
    assert flat["faults.payload_com_offset.z"] == -0.02 and flat["faults.latency"] == 0.004


def test_the_docs_quote_the_fault_table() -> None:
    page = README.parent / "docs" / "faults.md"
    assert fault_table() in page.read_text(), (
        "regenerate the Faults table: fllwr_gym.fllwr.params.faults.fault_table()"
    )


def test_policy_env_arguments_carry_faults() -> None:
    from fllwr_gym.policy import env_kwargs_from_json, env_kwargs_to_json
    from train.policy import parse_ranges

    ranges = parse_ranges(("faults.imu_noise=0:0.005", "vertical_velocity=-2.5:-1.5"))
    base = DescentConditions(faults=Faults(latency=0.002).with_idu(4, "side", scale=0.5))
    saved = json.loads(json.dumps(env_kwargs_to_json({"condition_ranges": ranges, "base_conditions": base})))
    back = env_kwargs_from_json(saved)
    assert back["base_conditions"] == base and back["condition_ranges"]["faults.imu_noise"] == (0.0, 0.005)
