"""One simulated landing of the impedance-controlled lander: conditions + impedance parameters → result.

:func:`simulate_impedance_landing` is pure and deterministic (same inputs, bit-identical outputs); the
env, the search and the reproduction script are thin callers of it.

Flight. Before touchdown the ground force is zero and the filter's state is at rest, so Eq. 13 asks for
q̈ = 0 and Eq. 14 holds the leg rigid; the lander then falls as one rigid body under constant gravity.
That free fall is integrated in closed form down to a foot clearance of ``SimOptions.start_clearance``
(like 001 Sec. 6, whose Gazebo model was dropped from 0.01 m with the matching velocity), and MuJoCo
takes over from there; ``touchdown_time`` is still measured from the release at ``conditions.height``.

Control loop, per physics step: ``mj_step1`` (M and C of the current state), the controller (Eq. 14,
with the ground force measured over the previous step, as a force sensor sampled at the physics rate
would give it), ``mj_step2``. The one-step lag of the force is the only deviation from the ideal law;
``tests/test_impedance_leg.py`` measures it.

Ground law (``SimOptions.ground_law``): "kelvin_voigt", the default, is Eq. 7 as printed: while the
foot penetrates, f = K p + B ṗ even where that is negative (the damper pulls on a foot that rebounds
faster than the ground relaxes); MuJoCo's contact supplies the positive part and the negative part is
applied as an external force. "contact" is MuJoCo's unilateral contact alone (f clipped at 0), which
returns the ground's stored elastic energy to the lander; ``docs/impedance_leg.md`` compares the two.

Metrics (flat dict, all finite floats, bools or str; lengths in m, torques in N·m, forces in N, times in
s): see :data:`METRIC_KEYS`. ``bounce_height`` is the rise of the main mass above its height at touchdown
(≤ 0: never rose above it); when the lander is airborne and climbing at the end of the window, it is the
apex predicted from the ballistic flight of the centre of mass (``foot_bounce`` likewise). ``slip`` is
the largest horizontal displacement of a foot from its touchdown position (the main mass does not move
horizontally, so it is the change of x̃). A diverging or folding landing ends with ``success = False``
and a ``failure_reason``.

Bounds, as the FLLWR's (:mod:`fllwr_gym.fllwr.simulation.options`): a landing takes at most
:data:`~fllwr_gym.mujoco_runtime.MAX_SIMULATED_STEPS` physics steps, since every step is recorded in
arrays allocated up front. ``SimOptions`` refuses a ``window / timestep`` over it; the simulated fall (from
``start_clearance`` to the ground) depends on the conditions, so a landing whose fall plus window would
take more (gravity 1e-9 m/s² released at rest) is refused when it starts, with a ``ValueError`` naming
``height``, ``velocity``, ``gravity`` and their values, before anything is allocated. A refusal and not a
run cut short, since the step count is known up front and a cut-short landing has no touchdown to judge.
The closed-form free fall costs nothing however long, so ``height`` is bounded only where the numbers
stop meaning anything: a touchdown speed of at least ``_MAX_SPEED`` (what the simulation counts as
diverged; ``height = 1e308`` overflowed to a NaN state that MuJoCo warned about and the controller
reported as "singular leg") or a touchdown time too large for the clock to resolve a step (its ulp over a
millionth of ``timestep``) is refused, naming the fields. MuJoCo's warnings are captured as in the
FLLWR's landing (:class:`~fllwr_gym.mujoco_runtime.captured_mujoco_warnings`: nothing printed, no
``MUJOCO_LOG.TXT``) and reported as ``mujoco_warnings`` / ``mujoco_warning_names``
(:func:`~fllwr_gym.mujoco_runtime.warning_metrics`); one that made MuJoCo reset the state (bad qpos,
qvel or qacc) or zero a torque beyond its range (bad ctrl) ends the landing as ``diverged`` with a reason
naming the warning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from fllwr_gym.impedance_leg.controller import ImpedanceController
from fllwr_gym.impedance_leg.model import LanderIndex, build_model, initial_qpos
from fllwr_gym.impedance_leg.params import (
    CASE_A,
    Criteria,
    ImpedanceConditions,
    ImpedanceParams,
    LegParams,
    SimOptions,
    TripodParams,
)
from fllwr_gym.mujoco_runtime import MAX_SIMULATED_STEPS, captured_mujoco_warnings, warning_metrics

__all__ = ["METRIC_KEYS", "ImpedanceLandingResult", "free_fall_start", "simulate_impedance_landing"]

Array = NDArray[np.float64]

METRIC_KEYS = (
    "touchdown_time",
    "touchdown_velocity",
    "body_height_touchdown",
    "peak_torque_hip",
    "peak_torque_knee",
    "peak_torque",
    "peak_torque_time",
    "peak_ground_force",
    "bounce_height",
    "body_rebound",
    "min_body_height",
    "body_compression",
    "final_body_height",
    "foot_bounce",
    "foot_liftoffs",
    "slip",
    "airborne_at_end",
    "settled",
    "soft_landing",
    "torque_ok",
    "success",
    "constraint_torque",
    "constraint_bounce",
    "failure_reason",
    "simulated_time",
    "mujoco_warnings",
    "mujoco_warning_names",
)
"""Keys of ``ImpedanceLandingResult.metrics``."""

_SETTLED_SPEED = 1.0e-3
"""Main-mass speed below which a grounded lander counts as settled at the end of the window [m/s]."""
_MAX_SPEED = 1.0e3
"""Generalised speed beyond which the simulation counts as diverged [m/s or rad/s]."""
_CLOCK_RESOLUTION = 1.0e-6
"""Largest admissible ulp of the simulated clock, as a fraction of the timestep [-]."""
_FAILING_WARNINGS = {
    int(mujoco.mjtWarning.mjWARN_BADQPOS): "MuJoCo reset the state (BADQPOS)",
    int(mujoco.mjtWarning.mjWARN_BADQVEL): "MuJoCo reset the state (BADQVEL)",
    int(mujoco.mjtWarning.mjWARN_BADQACC): "MuJoCo reset the state (BADQACC)",
    int(mujoco.mjtWarning.mjWARN_BADCTRL): "torque beyond MuJoCo's range, which zeroed it (BADCTRL)",
}
"""MuJoCo's warnings that end a landing as diverged: it reset the state (as the FLLWR's
``reset_warnings``) or zeroed a torque, so the rest would not be this controller's landing."""


@dataclass
class ImpedanceLandingResult:
    """Time series (one row per physics step, at the step's start) and the flat metrics dict."""

    t: Array
    body_height: Array  # y_b [m]
    body_velocity: Array  # ẏ_b [m/s]
    qpos: Array  # (T, nq): [y_b, q1, q2, ...]
    qvel: Array  # (T, nv)
    qacc: Array  # (T, nv), the acceleration MuJoCo integrated over the step
    torque: Array  # (T, 2 n_legs) [N·m]
    ground_force: Array  # (T, n_legs) vertical ground reaction on each foot over the step [N]
    friction_force: Array  # (T, n_legs) horizontal ground force in the leg's plane [N]
    generalized_ground_force: Array  # (T, nv) Jᵀ f_ex of all feet over the step [N, N·m]
    filter_x: Array  # (T, n_legs) x̃ [m]
    filter_y: Array  # (T, n_legs) ỹ [m]
    foot_height: Array  # (T, n_legs) y_f, height of the foot point above the ground [m]
    metrics: dict[str, float | bool | str] = field(default_factory=dict)


def free_fall_start(
    conditions: ImpedanceConditions, reach: float, clearance: float
) -> tuple[float, float, float]:
    """(t, y_b, ẏ_b) of the rigid lander's free fall when its foot is ``clearance`` above the ground.

    Raises ``ValueError`` when the foot starts below the ground, or when the lander would reach the
    clearance at ``_MAX_SPEED`` or faster, or not at a finite time (``height``, ``velocity`` or
    ``gravity`` out of any meaningful range, e.g. ``height = 1e308``).
    """
    h0, v0, g = conditions.height, conditions.velocity, conditions.gravity
    if h0 - reach < 0.0:
        raise ValueError(
            f"ImpedanceConditions.height = {h0!r} m puts the foot below the ground (leg reach {reach:.4f} m)"
        )
    drop = h0 - reach - clearance
    if drop <= 0.0:
        t, y, v = 0.0, h0, v0
    else:
        # The root of h0 + v0 t − g t²/2 = reach + clearance, written without cancellation for tiny g.
        t = 2.0 * drop / (-v0 + math.sqrt(v0 * v0 + 2.0 * g * drop))
        t, y, v = t, h0 + v0 * t - 0.5 * g * t * t, v0 - g * t
    if not (math.isfinite(t) and math.isfinite(y) and abs(v) < _MAX_SPEED):
        raise ValueError(
            f"ImpedanceConditions.height = {h0!r} m, velocity = {v0!r} m/s, gravity = {g!r} m/s² reach the "
            f"ground at {abs(v):.6g} m/s after {t:.6g} s: not a finite fall slower than {_MAX_SPEED:g} m/s "
            f"(the speed the simulation counts as diverged)"
        )
    return t, y, v


def _check_inputs(
    conditions: object, params: object, lander: object, options: object, criteria: object
) -> None:
    for name, value, cls in (
        ("conditions", conditions, ImpedanceConditions),
        ("params", params, ImpedanceParams),
        ("options", options, SimOptions),
        ("criteria", criteria, Criteria),
    ):
        if not isinstance(value, cls):
            raise ValueError(f"{name} must be a {cls.__name__}, got {value!r}")
    if not isinstance(lander, LegParams | TripodParams):
        raise ValueError(f"lander must be a LegParams or TripodParams, got {lander!r}")


def simulate_impedance_landing(
    conditions: ImpedanceConditions,
    params: ImpedanceParams | None = None,
    lander: LegParams | TripodParams | None = None,
    options: SimOptions | None = None,
    criteria: Criteria | None = None,
) -> ImpedanceLandingResult:
    """Simulate one landing of the single leg (``lander`` a :class:`LegParams`, the default) or of the
    tripod (a :class:`TripodParams`) under the impedance controller with ``params`` (default: Case A)."""
    params = CASE_A if params is None else params
    lander = LegParams() if lander is None else lander
    options = SimOptions() if options is None else options
    criteria = Criteria() if criteria is None else criteria
    _check_inputs(conditions, params, lander, options, criteria)
    leg = lander.leg if isinstance(lander, TripodParams) else lander
    n_legs = lander.n_legs if isinstance(lander, TripodParams) else 1
    with captured_mujoco_warnings():
        return _simulate(conditions, params, lander, options, criteria, leg, n_legs)


def _simulate(
    conditions: ImpedanceConditions,
    params: ImpedanceParams,
    lander: LegParams | TripodParams,
    options: SimOptions,
    criteria: Criteria,
    leg: LegParams,
    n_legs: int,
) -> ImpedanceLandingResult:
    t0, y0, v0 = free_fall_start(conditions, leg.reach, options.start_clearance)
    dt = options.timestep
    fall_time = 2.0 * options.start_clearance / max(-v0, 1e-9)
    fall_time = min(fall_time, math.sqrt(2.0 * options.start_clearance / conditions.gravity))
    max_steps = math.ceil((fall_time + options.window) / dt) + 2
    _check_bounds(conditions, options, t0, fall_time, max_steps)

    model = build_model(lander, options.timestep, conditions.ground, conditions.gravity)
    data = mujoco.MjData(model)
    index = LanderIndex.of(model)
    controller = ImpedanceController(params, leg, n_legs)
    leg_of_geom = {geom: i for i, geom in enumerate(index.foot_geoms)}
    reference_y = float(controller.reference[1])
    adhesive = options.ground_law == "kelvin_voigt"
    pull = np.zeros(n_legs)

    data.qpos[:] = initial_qpos(lander, y0)
    data.qvel[:] = 0.0
    data.qvel[0] = v0
    data.time = t0
    warnings = data.warning.number

    nv, nu = model.nv, model.nu

    rec_t = np.empty(max_steps)
    rec_qpos = np.empty((max_steps, model.nq))
    rec_qvel = np.empty((max_steps, nv))
    rec_qacc = np.empty((max_steps, nv))
    rec_tau = np.empty((max_steps, nu))
    rec_fy = np.empty((max_steps, n_legs))
    rec_fx = np.empty((max_steps, n_legs))
    rec_q = np.empty((max_steps, nv))
    rec_x = np.empty((max_steps, n_legs))
    rec_y = np.empty((max_steps, n_legs))

    mass = np.zeros((nv, nv))
    ground_force = np.zeros(nv)
    f_y = np.zeros(n_legs)
    f_x = np.zeros(n_legs)
    force6 = np.zeros(6)
    failure = ""
    touchdown_step = -1
    end_step = max_steps
    last_contact_step = -1
    steps = 0
    for k in range(max_steps):
        mujoco.mj_step1(model, data)
        mujoco.mj_fullM(model, data, mass)
        states = controller.leg_states(data.qpos, data.qvel)
        try:
            tau = controller.torques(data.qpos, data.qvel, mass, data.qfrc_bias, ground_force, f_y, states)
        except FloatingPointError as err:
            failure = f"singular leg: {err}"
            break
        except np.linalg.LinAlgError as err:
            failure = f"singular dynamics: {err}"
            break
        if not math.isfinite(float(tau.sum())):
            failure = "diverged: non-finite torque"
            break
        data.ctrl[:] = tau
        if adhesive:
            _apply_ground_pull(data, states, reference_y, conditions, pull)
        rec_t[k] = data.time
        rec_qpos[k] = data.qpos
        rec_qvel[k] = data.qvel
        rec_tau[k] = tau
        for i, state in enumerate(states):
            rec_x[k, i], rec_y[k, i] = state.x, state.y
        mujoco.mj_step2(model, data)
        rec_qacc[k] = data.qacc
        reasons = [reason for w, reason in _FAILING_WARNINGS.items() if warnings[w]]
        if reasons:
            failure = f"diverged: {'; '.join(reasons)}"
            break
        f_y[:] = 0.0
        f_x[:] = 0.0
        for c in range(data.ncon):
            contact = data.contact[c]
            mujoco.mj_contactForce(model, data, c, force6)
            world = contact.frame.reshape(3, 3).T @ force6[:3]
            i = leg_of_geom.get(int(contact.geom1), leg_of_geom.get(int(contact.geom2), -1))
            if i < 0:
                continue
            yaw = 2.0 * math.pi * i / n_legs
            f_y[i] += world[2]
            f_x[i] += world[0] * math.cos(yaw) + world[1] * math.sin(yaw)
        ground_force[:] = data.qfrc_constraint
        if adhesive:
            f_y += pull
            ground_force += data.qfrc_applied
        rec_fy[k] = f_y
        rec_fx[k] = f_x
        rec_q[k] = ground_force
        steps = k + 1
        speed = float(np.abs(data.qvel).max())
        if not speed < _MAX_SPEED:  # also catches NaN
            failure = "diverged: state left the finite range"
            break
        in_contact = bool(f_y.max() > 0.0)
        if in_contact:
            last_contact_step = k
            if touchdown_step < 0:
                touchdown_step = k
                end_step = min(max_steps, k + math.ceil(options.window / dt) + 1)
        if touchdown_step >= 0:
            if rec_qpos[touchdown_step, 0] - data.qpos[0] > options.max_body_drop:
                failure = "collapsed: the main mass sank below the admissible stroke"
                break
            if (k - last_contact_step) * dt > options.flight_cutoff and _com_velocity(model, data) > 0.0:
                break
        if steps >= end_step:
            break
    if touchdown_step < 0 and not failure:
        failure = "no touchdown within the simulated time"

    result = ImpedanceLandingResult(
        t=rec_t[:steps].copy(),
        body_height=rec_qpos[:steps, 0].copy(),
        body_velocity=rec_qvel[:steps, 0].copy(),
        qpos=rec_qpos[:steps].copy(),
        qvel=rec_qvel[:steps].copy(),
        qacc=rec_qacc[:steps].copy(),
        torque=rec_tau[:steps].copy(),
        ground_force=rec_fy[:steps].copy(),
        friction_force=rec_fx[:steps].copy(),
        generalized_ground_force=rec_q[:steps].copy(),
        filter_x=rec_x[:steps].copy(),
        filter_y=rec_y[:steps].copy(),
        foot_height=rec_qpos[:steps, :1] + reference_y + rec_y[:steps],
    )
    result.metrics = _metrics(result, model, data, touchdown_step, failure, conditions, criteria)
    result.metrics.update(warning_metrics(data))
    return result


def _check_bounds(
    conditions: ImpedanceConditions, options: SimOptions, t0: float, fall_time: float, max_steps: int
) -> None:
    """Refuse a landing longer than ``MAX_SIMULATED_STEPS`` steps or one whose clock cannot resolve a step."""
    fields = (
        f"ImpedanceConditions.height = {conditions.height!r} m, velocity = {conditions.velocity!r} m/s, "
        f"gravity = {conditions.gravity!r} m/s²"
    )
    if max_steps > MAX_SIMULATED_STEPS:
        raise ValueError(
            f"the landing would take {max_steps:,} steps ({fall_time:.6g} s simulated fall from "
            f"SimOptions.start_clearance = {options.start_clearance!r} m with {fields}, "
            f"+ SimOptions.window = {options.window!r} s, at SimOptions.timestep = {options.timestep!r} s), "
            f"more than "
            f"MAX_SIMULATED_STEPS = {MAX_SIMULATED_STEPS:,} (the time and memory one landing may take)"
        )
    end = t0 + fall_time + options.window
    if math.ulp(end) > _CLOCK_RESOLUTION * options.timestep:
        raise ValueError(
            f"{fields} touch down after {t0:.6g} s, too late for the clock to resolve "
            f"SimOptions.timestep = {options.timestep!r} s (its ulp {math.ulp(end):.3g} s is over "
            f"{_CLOCK_RESOLUTION:g} of a step)"
        )


def _apply_ground_pull(
    data: mujoco.MjData, states: list, reference_y: float, conditions: ImpedanceConditions, pull: Array
) -> None:
    """Eq. 7 without the clip: while a foot penetrates, apply the negative part of K p + B ṗ (a pull).

    MuJoCo's contact force is never negative, so the pull is applied as ``qfrc_applied`` = Jᵀ f on the
    main-mass and leg coordinates (the foot point's vertical Jacobian is [1, a_21, a_22]).
    """
    data.qfrc_applied[:] = 0.0
    pull[:] = 0.0
    for i, state in enumerate(states):
        y_f = data.qpos[0] + reference_y + state.y
        v_f = data.qvel[0] + state.yd
        force = -conditions.ground_stiffness * y_f - conditions.ground_damping * v_f
        if y_f < 0.0 and force < 0.0:
            pull[i] = force
            data.qfrc_applied[0] += force
            data.qfrc_applied[1 + 2 * i : 3 + 2 * i] += force * state.a[1]


def _com_velocity(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Vertical velocity of the lander's centre of mass [m/s] (from the momentum of all bodies)."""
    mujoco.mj_subtreeVel(model, data)
    return float(data.subtree_linvel[1, 2])


def _metrics(
    result: ImpedanceLandingResult,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    touchdown_step: int,
    failure: str,
    conditions: ImpedanceConditions,
    criteria: Criteria,
) -> dict[str, float | bool | str]:
    steps = len(result.t)
    if touchdown_step < 0 or steps == 0:
        nan_free = {key: 0.0 for key in METRIC_KEYS}
        nan_free.update(
            airborne_at_end=True,
            settled=False,
            soft_landing=False,
            torque_ok=False,
            success=False,
            foot_liftoffs=0.0,
            failure_reason=failure or "no touchdown",
            constraint_torque=1.0,
            constraint_bounce=1.0,
            simulated_time=float(result.t[-1]) if steps else 0.0,
        )
        return nan_free
    td = touchdown_step
    after = slice(td, steps)
    y_b = result.body_height
    y_td = float(y_b[td])
    y_min_index = td + int(np.argmin(y_b[after]))
    tau = np.abs(result.torque[after])
    hip, knee = tau[:, 0::2].max(), tau[:, 1::2].max()
    peak_index = td + int(np.argmax(tau.max(axis=1)))
    contact = result.ground_force[after] > 0.0
    liftoffs = int(np.sum(contact[:-1] & ~contact[1:])) if len(contact) > 1 else 0
    airborne = not bool(np.any(contact[-1]))
    bounce = float(y_b[after].max()) - y_td
    foot_bounce = float(max(0.0, result.foot_height[td + 1 :].max())) if steps > td + 1 else 0.0
    if airborne and not failure:
        mujoco.mj_forward(model, data)
        v_com = _com_velocity(model, data)
        if v_com > 0.0:
            rise = v_com * v_com / (2.0 * conditions.gravity)
            bounce = max(bounce, float(data.qpos[0]) + rise - y_td)
            foot_bounce = max(foot_bounce, float(result.foot_height[-1].max()) + rise)
    slip = float(np.abs(result.filter_x[after] - result.filter_x[td]).max())
    settled = (not airborne) and abs(float(result.body_velocity[-1])) < _SETTLED_SPEED
    peak_torque = float(max(hip, knee))
    finite = {
        "peak_torque_hip": float(hip),
        "peak_torque_knee": float(knee),
        "peak_torque": peak_torque,
        "peak_ground_force": float(result.ground_force[after].max()),
        "bounce_height": bounce,
    }
    if failure:
        # A diverging run's last values may be astronomically large; keep them finite and ordered.
        finite = {
            key: float(min(value, 1.0e9)) if math.isfinite(value) else 1.0e9 for key, value in finite.items()
        }
    soft = (not failure) and finite["bounce_height"] <= criteria.bounce_limit
    torque_ok = (not failure) and finite["peak_torque"] <= criteria.torque_limit
    metrics: dict[str, float | bool | str] = {
        "touchdown_time": float(result.t[td]),
        "touchdown_velocity": float(result.body_velocity[td]),
        "body_height_touchdown": y_td,
        "peak_torque_hip": finite["peak_torque_hip"],
        "peak_torque_knee": finite["peak_torque_knee"],
        "peak_torque": finite["peak_torque"],
        "peak_torque_time": float(result.t[peak_index]),
        "peak_ground_force": finite["peak_ground_force"],
        "bounce_height": finite["bounce_height"],
        "body_rebound": float(y_b[y_min_index:steps].max() - y_b[y_min_index]),
        "min_body_height": float(y_b[y_min_index]),
        "body_compression": y_td - float(y_b[y_min_index]),
        "final_body_height": float(y_b[-1]),
        "foot_bounce": foot_bounce,
        "foot_liftoffs": float(liftoffs),
        "slip": slip,
        "airborne_at_end": airborne,
        "settled": settled,
        "soft_landing": soft,
        "torque_ok": torque_ok,
        "success": soft and torque_ok,
        "constraint_torque": finite["peak_torque"] - criteria.torque_limit,
        "constraint_bounce": finite["bounce_height"] - criteria.bounce_limit,
        "failure_reason": failure,
        "simulated_time": float(result.t[-1] + model.opt.timestep),
    }
    for key, value in metrics.items():
        if isinstance(value, float) and not math.isfinite(value):
            metrics[key] = 1.0e9
    if failure:
        metrics["constraint_torque"] = max(float(metrics["constraint_torque"]), 1.0)
        metrics["constraint_bounce"] = max(float(metrics["constraint_bounce"]), 1.0)
    return metrics
