"""Landings at the ends of the admitted control rates and ground dampings: the touchdown detector fires
soon after the first contact at every rate (its window is a fixed time, ``TOUCHDOWN_JUMP_WINDOW``) and
on a soft, undamped ground (its speed criteria, ``controller.phases``), and a ground damped up to its
documented bound lands as it does at eight times the rate (its damping is integrated implicitly once a
step is too long for it, ``model.ground_contact_parameters``)."""

from __future__ import annotations

import dataclasses
import functools
import itertools

import mujoco
import numpy as np
import pytest
from conftest import hold_posture_ctrl, stance_data

from fllwr_gym import simulate_landing
from fllwr_gym.envs.landing import DEFAULT_CONDITION_RANGES
from fllwr_gym.fllwr.controller.landing_controller import JUMP_RING, jump_window_ticks
from fllwr_gym.fllwr.model import (
    CONTACT_IMPEDANCE,
    ModelIndex,
    current_ground,
    ground_contact_parameters,
    ground_normal_inverse_inertia,
    load_model,
)
from fllwr_gym.fllwr.params import (
    BASELINE_PARAMS,
    CONTROL_RATE,
    GROUND_DAMPING_IMPLICIT_ABOVE,
    PAPER_CASES,
    TOUCHDOWN_JUMP_WINDOW,
    DescentConditions,
    GroundParams,
    RobotParams,
)
from fllwr_gym.fllwr.simulation.options import (
    CONTROL_RATE_RANGE,
    MIN_DURATION_AFTER_TOUCHDOWN,
    RATE_AGREEMENT,
)
from fllwr_gym.provenance import param_info

VERTICAL = PAPER_CASES["vertical"]
DAMPING_RANGE = (
    param_info(DescentConditions, "ground_damping").low,
    param_info(DescentConditions, "ground_damping").high,
)


@functools.cache
def _short_landing(rate: float):
    return simulate_landing(
        VERTICAL, control_rate=rate, duration_after_touchdown=MIN_DURATION_AFTER_TOUCHDOWN
    )


def test_detector_window_is_a_fixed_time_in_whole_ticks():
    assert jump_window_ticks(1.0 / CONTROL_RATE) == 1  # the paper's 4 kHz: one sample, as calibrated
    assert [jump_window_ticks(1.0 / r) for r in (2000.0, 8000.0, 32000.0, 100_000.0)] == [1, 2, 8, 25]
    assert jump_window_ticks(1.0 / CONTROL_RATE_RANGE[1]) <= JUMP_RING
    with pytest.raises(ValueError, match="window"):
        jump_window_ticks(TOUCHDOWN_JUMP_WINDOW / (JUMP_RING + 1))


@pytest.mark.parametrize("rate", [CONTROL_RATE_RANGE[0], CONTROL_RATE, 32000.0, CONTROL_RATE_RANGE[1]])
def test_touchdown_detected_within_the_window_at_every_rate(rate):
    """Every leg's touchdown is detected after the first contact and at most the window plus one tick
    later (the joint sensors see a step one tick late), and the impact's commanded torque is 4 kHz's."""
    result = _short_landing(rate)
    delay = result.touchdown_detected - result.metrics["touchdown_time"]
    assert np.all(np.isfinite(delay)), result.touchdown_detected
    tick = 1.0 / rate
    assert np.all(delay > 0.0) and np.all(delay <= max(TOUCHDOWN_JUMP_WINDOW, tick) + tick + 1e-12), delay
    reference = _short_landing(CONTROL_RATE).metrics
    torque, _ = RATE_AGREEMENT
    assert abs(result.metrics["peak_command_torque"] - reference["peak_command_torque"]) <= torque


def test_paper_ground_is_explicit_at_every_admitted_rate():
    inverse_inertia = float(ground_normal_inverse_inertia(load_model())[0])
    ground = GroundParams()
    for rate in CONTROL_RATE_RANGE:
        _, solimp = ground_contact_parameters(ground.stiffness, ground.damping, inverse_inertia, 1.0 / rate)
        assert solimp[0] == CONTACT_IMPEDANCE, rate
    assert ground.damping * inverse_inertia / CONTROL_RATE_RANGE[0] <= GROUND_DAMPING_IMPLICIT_ABOVE


@pytest.mark.parametrize("timestep", [1.0 / CONTROL_RATE, 1.0 / CONTROL_RATE_RANGE[0]])
def test_implicit_ground_reads_back(timestep):
    model = load_model(ground=GroundParams(stiffness=3.0e4, damping=DAMPING_RANGE[1]), timestep=timestep)
    assert model.pair_solimp[ModelIndex(model).ground_pairs[0], 0] > 0.9
    model.opt.timestep = 1.0 / CONTROL_RATE_RANGE[1]  # read at the timestep it was set for
    ground = current_ground(model)
    assert ground.stiffness == pytest.approx(3.0e4, rel=1e-12)
    assert ground.damping == pytest.approx(DAMPING_RANGE[1], rel=1e-12)


@pytest.mark.parametrize("condim", [1, 3])
def test_implicit_ground_force_is_kelvin_voigt_at_the_step_end_velocity(condim):
    """On a ground damped past the explicit step's reach, every loaded foot's normal force is
    K_g p + B_g ṗ' with ṗ' the contact's velocity after the step (backward Euler), to 1e-9."""
    ground = GroundParams(damping=1.0e5)
    model = load_model(ground=ground)
    index = ModelIndex(model)
    model.pair_dim[index.ground_pairs] = condim
    data, q_ref = stance_data(model, height=0.750 + RobotParams().foot_radius + 0.3)
    h = model.opt.timestep
    samples = []
    for _ in range(int(1.0 / h)):
        hold_posture_ctrl(model, data, q_ref)
        mujoco.mj_forward(model, data)
        if data.ncon:
            jacobian = np.zeros((data.nefc, model.nv))
            if mujoco.mj_isSparse(model):
                rows = (data.efc_J_rownnz, data.efc_J_rowadr, data.efc_J_colind)
                mujoco.mju_sparse2dense(jacobian, data.efc_J, *rows)
            else:
                jacobian[:] = data.efc_J[: data.nefc * model.nv].reshape(data.nefc, model.nv)
            after = data.qvel + h * data.qacc  # the Euler step's velocity
            for k in range(data.ncon):
                contact = data.contact[k]
                if contact.geom1 in index.foot_geoms or contact.geom2 in index.foot_geoms:
                    row = contact.efc_address
                    law = -ground.stiffness * data.efc_pos[row] - ground.damping * (jacobian[row] @ after)
                    samples.append((data.efc_force[row], law))
        mujoco.mj_step(model, data)
    samples = np.array(samples)
    loaded = samples[:, 1] > 50.0
    assert loaded.sum() > 1000 and samples[:, 0].max() > 5000.0
    np.testing.assert_allclose(samples[loaded, 0], samples[loaded, 1], rtol=1e-9)


@pytest.mark.parametrize("damping", [GroundParams().damping, 2.0e4, DAMPING_RANGE[1]])
def test_damped_grounds_land_as_at_eight_times_the_rate(damping):
    """The paper's ground, one the explicit step diverged on at 4 kHz, and the documented bound: each
    lands at 4 kHz, within the rates' agreement of the same landing at 32 kHz."""
    conditions = dataclasses.replace(VERTICAL, ground_damping=damping)
    coarse = simulate_landing(conditions).metrics
    fine = simulate_landing(conditions, control_rate=32000.0).metrics
    assert coarse["success"] and fine["success"], (coarse["failure_reason"], fine["failure_reason"])
    torque, height = RATE_AGREEMENT
    assert abs(coarse["peak_torque"] - fine["peak_torque"]) <= torque
    assert abs(coarse["min_body_height"] - fine["min_body_height"]) <= height


SOFT_STIFFNESSES = (*DEFAULT_CONDITION_RANGES["ground_stiffness"], GroundParams().stiffness)
"""The ends of the env's K_g range and the paper's K_g [N/m]."""
SOFT_DAMPINGS = (DAMPING_RANGE[0], 300.0)
"""The documented low end of B_g (an undamped ground) and the highest the 0.25 ms jump criterion missed on
the paper's vertical case (it catches 500 N·s/m) [N·s/m]."""
SOFT_DETECTION_BOUND = 3.0e-3
"""Most time from a leg's first contact to its detection on those grounds [s] (measured: 2.5 ms at 2 kHz
on K_g = 6000 N/m, B_g = 0, where the ground's force starts from zero; 0.03-0.5 ms at 300 N·s/m)."""


def _first_contacts(result) -> np.ndarray:
    """Each foot's first tick with a ground force [s] (the ground truth of evaluate.touchdown_grid)."""
    touching = result.foot_force > 0.0
    assert touching.any(axis=0).all()
    return result.t[np.argmax(touching, axis=0)]


@pytest.mark.parametrize("rate", [CONTROL_RATE_RANGE[0], CONTROL_RATE, 32000.0])
def test_soft_undamped_ground_touchdown_is_detected_at_every_rate(rate):
    """The paper's vertical case on K_g 6000/12000/24000 N/m × B_g 0/300 N·s/m × 0/140 kg payload: every
    leg is detected after its first contact and within SOFT_DETECTION_BOUND (by the jump criterion alone,
    0.09-1.6 s late or as the landing ended)."""
    for stiffness, damping, payload in itertools.product(SOFT_STIFFNESSES, SOFT_DAMPINGS, (0.0, 140.0)):
        conditions = dataclasses.replace(
            VERTICAL, ground_stiffness=stiffness, ground_damping=damping, payload=payload
        )
        result = simulate_landing(
            conditions, control_rate=rate, duration_after_touchdown=MIN_DURATION_AFTER_TOUCHDOWN
        )
        delay = result.touchdown_detected - _first_contacts(result)
        where = (stiffness, damping, payload)
        assert np.all(delay > 0.0) and np.all(delay <= SOFT_DETECTION_BOUND), (where, delay)


def test_soft_grounds_land_as_with_a_first_contact_detector():
    """At 4 kHz each of those landings fails or succeeds, for the same reason, as with a detector that
    fires on a tiptoe's first 0.1 mm/s (jump ratio ~0, floor 1e-4 m/s: on flat ground, with all four feet
    landing together, never early): bit-identical at 300 N·s/m (both fire one tick after the contact);
    within 5 N·m and 4 mm at B_g = 0, where the foot needs 1-2 ms to move measurably (measured 4.4 N·m,
    3.2 mm)."""
    first_motion = dataclasses.replace(BASELINE_PARAMS, touchdown_jump_ratio=1e-9, touchdown_jump_floor=1e-4)
    for stiffness, damping, payload in itertools.product(SOFT_STIFFNESSES, SOFT_DAMPINGS, (0.0, 140.0)):
        conditions = dataclasses.replace(
            VERTICAL, ground_stiffness=stiffness, ground_damping=damping, payload=payload
        )
        landed = simulate_landing(conditions).metrics
        reference = simulate_landing(conditions, first_motion).metrics
        where = (stiffness, damping, payload)
        assert landed["failure_reason"] == reference["failure_reason"], (where, landed["failure_reason"])
        torque, height = (0.0, 0.0) if damping > 0.0 else (5.0, 0.004)
        assert abs(landed["peak_torque"] - reference["peak_torque"]) <= torque, where
        assert abs(landed["min_body_height"] - reference["min_body_height"]) <= height, where


def test_legs_landing_after_the_first_on_undamped_ground_are_detected():
    """On steps (feet landing 14-28 ms apart) the later legs are caught by the stopped-foot criterion:
    each after its first contact and within 20 ms of it (measured 11.5-15 ms; the jump criterion alone
    saw them 76-220 ms late)."""
    conditions = dataclasses.replace(VERTICAL, ground_damping=0.0, foot_offsets=(0.06, 0.03, 0.0, 0.01))
    result = simulate_landing(conditions, duration_after_touchdown=MIN_DURATION_AFTER_TOUCHDOWN)
    delay = result.touchdown_detected - _first_contacts(result)
    assert np.all(delay > 0.0) and np.all(delay <= 0.02), delay


def test_a_damping_past_what_mujoco_can_express_is_refused_naming_it():
    with pytest.raises(ValueError, match=r"ground damping 1000000000.0 N·s/m at timestep 0.0005 s"):
        ground_contact_parameters(12000.0, 1.0e9, 0.615, 1.0 / CONTROL_RATE_RANGE[0])
