"""When a landing stops: the early stop of a settled landing, the tip-over, the bounds past which a
landing has diverged (:func:`fllwr_gym.simulate_landing` hands them to the compiled loop's configuration;
:class:`EnergyBound` is checked by the loop every :data:`ENERGY_CHECK_TICKS` ticks, through
:func:`energy_past_bound`), and the outcome-decided stops (:func:`decided_stop`, :class:`DecidedStop`).

**Outcome-decided stops** (both off by default, and off for the paper's figures). A
sweep needs of a landing only the metrics its constraints and objectives read
(:mod:`fllwr_gym.fllwr.objectives`): the peak command torque and the peak delivered torque, the lowest body
height above the ground (nozzle clearance), the highest bounce of a foot, the largest roll or pitch, and
whether it failed. Each is a running extreme over the recorded ticks, and a stopped landing's ticks are
the full landing's first ticks, bit for bit, so every constraint value of a stopped landing is at most
the full landing's. The loop keeps those extremes as it goes and stops:

- ``SimulationOptions.stop_when_decided``: every landing, safe or failed, as ``decided`` once all of
  these held for :attr:`DecidedStop.hold_time` without a break (its constraint values are then the full
  landing's, to the tolerances below, failed landings' included):

  1. *stance*: the controller's phase machine is in full support (all four legs grounded; it never
     goes back) and every foot touches the ground (an airborne foot could still bounce);
  2. *the plan is over*: the compression plan has ended and transitions 2 and 3 are done; from here
     the closed loop is time-invariant (constant references and gains) and converges to its stance;
  3. *calm*: body speed and angular rate under :attr:`DecidedStop.speed` and :attr:`DecidedStop.rate`;
  4. *torque past its peak*: every command and delivered torque now at least
     :attr:`DecidedStop.torque_margin` under its peak so far (the stance's static load stays there);
  5. *tilt past its largest*: the tilt now :attr:`DecidedStop.tilt_margin` under its largest so far,
     or that largest under the margin;
  6. *joints past their peak*: every joint's speed now at most :attr:`DecidedStop.joint_speed_fraction`
     of the peak so far (the joints' speed is a running extreme too, the ``joint_overspeed``
     constraint's);
  7. *settled*: the body's vertical speed within ``metrics.SETTLE_SPEED`` for the last
     ``metrics.SETTLE_HOLD`` and a tick more, so that the stopped landing is settled by the metrics'
     criterion (the hold moves the body by at most SETTLE_SPEED × SETTLE_HOLD, inside the settled
     height band) and the ``settling`` constraint is decided;
  8. *lowest height past*: the lowest clearance still reachable, the body at the lower of its height
     now and its final height (now minus its height above the plan's end, from the controller's own
     height estimate), less the travel of one more hold at its vertical speed, less how far the highest
     foot stands above the lowest over the ground plane (a foot on a rock may slide off it), over the
     highest ground of its path back to where full support began (where the stance pulls it; widened by
     :attr:`DecidedStop.path_radius`: :func:`~fllwr_gym.fllwr.model.terrain.terrain_height_bound`), lies
     :attr:`DecidedStop.clearance_margin` above the lowest so far; or, where the landing's lowest point
     is its rest (a slow touchdown lowered by the compression plan), within
     :attr:`DecidedStop.clearance_tolerance` of the lowest so far and that far above the nozzle
     clearance, so that its sign cannot change.

- ``SimulationOptions.stop_when_failed`` (a flag of its own): a landing that has failed for good, at
  once, as a command over the IDU limit (``torque_saturated``), the body at or below the nozzle
  clearance (``height_violation``) or a foot risen more than ``BOUNCE_LIMIT`` above where it touched
  down (``bounced``) (as a divergence, a body contact and a tip-over already stop it). Its ``failure``
  constraint, so its feasibility, is the full landing's, but its other constraint values are those at
  the stop, lower bounds of the full landing's: a sampler that ranks infeasible trials by their
  violations (TPE, NSGA-II) sees smaller ones (a stiff set that saturates 5 ms after touchdown shows its
  torque violation alone, not the bounce and the nozzle strike that follow).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fllwr_gym.fllwr.controller.phases import BodyPhase
from fllwr_gym.fllwr.model.terrain import above_plane, perch, terrain_height, terrain_height_bound
from fllwr_gym.fllwr.params import DescentConditions, RobotParams
from fllwr_gym.kernels import jit, jit_inline, kernels_as_python
from fllwr_gym.provenance import param, param_info, validate

__all__ = [
    "CALM_ANGLE",
    "CALM_RATE",
    "CALM_SPEED",
    "DECIDED_CONFIG_FIELDS",
    "DECIDED_METRICS",
    "DECIDED_STATE_FIELDS",
    "DECIDED_STOP",
    "DECIDED_STOPS",
    "DIVERGENCE_ENERGY_TOLERANCE",
    "DIVERGENCE_FORCE_FACTOR",
    "ENERGY_CHECK_TICKS",
    "MAX_BODY_PENETRATION",
    "MAX_BODY_SPEED",
    "MAX_CONTACT_SPEED",
    "MIN_SETTLE_TIME",
    "PENETRATION_FACTOR",
    "SETTLE_TIME",
    "TIP_OVER_ANGLE",
    "DecidedStop",
    "EnergyBound",
    "decided_stop",
    "energy_past_bound",
    "fill_decided_config",
    "foot_penetration_bound",
    "start_decided_state",
]

TIP_OVER_ANGLE = math.radians(45.0)
"""Roll or pitch beyond which a landing has tipped over [rad] (assumed: far past any recoverable attitude;
the paper's worst case is 7.9°)."""
CALM_SPEED = 0.01
"""Body speed under which a landed robot counts as at rest, for the early stop [m/s] (assumed)."""
CALM_ANGLE = math.radians(0.5)
"""Roll and pitch under which it counts as level, for the early stop [rad] (000 Sec. 5 calls the body
back to level when the pitch returns under ~0.5°; assumed)."""
CALM_RATE = 0.01
"""Body angular rate under which it counts as at rest, for the early stop [rad/s] (assumed)."""
SETTLE_TIME = 0.2
"""How long it must stay calm before the early stop [s] (assumed)."""
MIN_SETTLE_TIME = 0.5
"""No early stop sooner than this after the first contact [s] (assumed: past the compression's peak)."""


def _max_contact_speed() -> float:
    def bound(name: str, side: str) -> float:
        return abs(getattr(param_info(DescentConditions, name), side))

    drift = bound("horizontal_velocity", "high") ** 2 + bound("lateral_velocity", "high") ** 2
    touchdown = bound("vertical_velocity", "low")
    release = math.sqrt(2.0 * bound("gravity", "high") * bound("release_height", "high"))
    return math.sqrt(max(touchdown, release) ** 2 + drift)


MAX_CONTACT_SPEED = _max_contact_speed()
"""Fastest admissible body speed at the first contact [m/s], from DescentConditions' ranges: the free
fall of the highest release (20 m) at the highest gravity (30 m/s²), 34.6 m/s, with the largest drift
(2 m/s each way): 34.8 m/s. (The touchdown mode's fastest is 6.6 m/s.)"""
MAX_BODY_SPEED = 3.0 * MAX_CONTACT_SPEED
"""Body speed past which a landing has diverged [m/s]: three times :data:`MAX_CONTACT_SPEED` (104 m/s).
After the first contact gravity adds at most the fall of the body to the ground, ~1 m (4.4 m/s more at
30 m/s²), and the IDUs, pushing off the 40 kg robot without payload at full torque, a few m/s; blown-up
contacts have reached 4,900-123,000 m/s within milliseconds."""
MAX_BODY_PENETRATION = 0.0
"""Depth of the body origin below the ground plane past which a landing has diverged [m]: the body's
bottom lies 0.0575 m below its origin (000 Sec. 6) and the landing stops as ``body_hit_ground`` when it
touches, so an origin below the plane has gone through the ground within one step (blown-up landings
have ended with the body down to −43.5 m). Steps and rocks stand above the plane."""
PENETRATION_FACTOR = 2.0
"""A tiptoe (the foot sphere's centre) deeper below the ground plane than this many times the depth at
which the ground's spring alone stops the whole lander on that one foot has diverged [-]:
``½ K_g p² = ½ m v² + m g p`` (v the body speed at the first contact, m the whole mass; the ground's
damping and the other feet only make it shallower), so ``p = m g / K_g + √((m g / K_g)² + m v² / K_g)``:
0.57 m in the paper's vertical case, whose feet sink 6 mm (measured). The factor covers IDU work
pressing a foot in."""
DIVERGENCE_FORCE_FACTOR = 2.0
"""A foot's ground force past this many times the Kelvin-Voigt law ``K_g p + B_g v`` at the penetration
and speed bounds (:data:`PENETRATION_FACTOR`, :data:`MAX_BODY_SPEED`) plus the lander's weight ``m g``
has diverged [-]: the ground law cannot produce more while the state lies within those bounds (the
factor covers a foot swung faster than the body). 430 kN in the paper's vertical case; blown-up
contacts have reached 3e8-8e9 N."""
DIVERGENCE_ENERGY_TOLERANCE = 0.01
"""Mechanical energy (kinetic + potential + spring) gained beyond the start's plus the most the IDUs
could have put in (12 IDUs × torque limit × speed limit × time: above the speed limit an IDU cannot
motor, :mod:`fllwr_gym.fllwr.hardware.actuation`) that marks a landing as diverged, as a fraction of the
start's energy plus 1 J [-] (assumed: the ground and friction only take energy out, and MuJoCo's integrator
loses energy; checked every :data:`ENERGY_CHECK_TICKS` ticks and on the final state, from MuJoCo's
energy)."""


@dataclass(frozen=True)
class EnergyBound:
    """The most mechanical energy a landing can hold: its start's, plus the most the IDUs could have put
    in since (:data:`DIVERGENCE_ENERGY_TOLERANCE`)."""

    start: float  # J
    robot: RobotParams

    @property
    def idu_power(self) -> float:
        """The most power the 12 IDUs can put in [W]."""
        return 12.0 * self.robot.torque_limit * self.robot.speed_limit

    @property
    def slack(self) -> float:
        """:data:`DIVERGENCE_ENERGY_TOLERANCE` of the start's energy plus 1 J [J]."""
        return DIVERGENCE_ENERGY_TOLERANCE * (abs(self.start) + 1.0)

    def exceeded(self, energy: float, time: float) -> bool:
        with kernels_as_python():  # the compiled loop has its own check; nothing to compile for Python
            return energy_past_bound(energy, time, self.start, self.idu_power, self.slack)


@jit
def energy_past_bound(energy: float, time: float, start: float, idu_power: float, slack: float) -> bool:
    """Whether ``energy`` at ``time`` lies past an :class:`EnergyBound` (also the compiled loop's check)."""
    return energy - start > idu_power * time + slack


ENERGY_CHECK_TICKS = 40
"""Control ticks between two checks of the energy bound during a landing (10 ms at 4 kHz; assumed: the
speed bound, checked every tick, catches a blow-up first; MuJoCo's energy costs about 2 µs to compute)."""


def foot_penetration_bound(mass: float, gravity: float, stiffness: float, contact_speed: float) -> float:
    """The deepest a tiptoe may go below the ground plane before the landing counts as diverged [m]
    (:data:`PENETRATION_FACTOR`)."""
    static = mass * gravity / stiffness
    return PENETRATION_FACTOR * (static + math.sqrt(static**2 + mass * contact_speed**2 / stiffness))


# ---- The outcome-decided stop (SimulationOptions.stop_when_decided; module docstring) ----------------


@dataclass(frozen=True)
class DecidedStop:
    """The thresholds of the outcome-decided stop (module docstring); :data:`DECIDED_STOP` holds the ones
    every landing uses."""

    hold_time: float = param(
        0.1,
        unit="s",
        source="assumed (400 ticks at 4 kHz: a turning point of the rebound, where the body is "
        "momentarily still, passes in a few tens of ms; every other condition must hold through it too)",
        doc="how long every condition must hold without a break before the stop",
        positive=True,
    )
    speed: float = param(
        0.05,
        unit="m/s",
        source="assumed (a fortieth of the paper's 2.1 m/s touchdown; the impact is over, what remains "
        "is the stance's slow settling, whose remaining travel the clearance condition bounds)",
        doc="body speed under which the body counts as calm",
        positive=True,
    )
    rate: float = param(
        0.05,
        unit="rad/s",
        source="assumed (2.9 °/s; the paper's parabolic landing pitches back at under 1 °/s once "
        "its compression is over)",
        doc="body angular rate (each axis) under which the body counts as calm",
        positive=True,
    )
    torque_margin: float = param(
        20.0,
        unit="N·m",
        source="assumed (a tenth of the 200 N·m IDU limit; once calm, the torques are the stance's "
        "static load, which rises as the body sinks to its final height: by 7.1 N·m, 38.6 to 45.7 N·m, "
        "after the paper's vertical landing stops: measured)",
        doc="how far every command and delivered torque must lie under its peak so far",
        positive=True,
    )
    clearance_margin: float = param(
        0.005,
        unit="m",
        source="assumed (covers the stance's overshoot of its final height and the feet sinking into "
        "the ground; BOUNCE_LIMIT's 5 mm)",
        doc="how far the lowest clearance still reachable must lie above the lowest so far for the "
        "lowest so far to be the landing's",
        positive=True,
    )
    clearance_tolerance: float = param(
        0.0005,
        unit="m",
        source="assumed (0.19 % of the clearance constraint's 0.2575 m; the controller's estimate of the "
        "remaining descent met the one simulated to 8 s within 0.2 mm from 1.2 s after a "
        "1 m/s touchdown on: measured)",
        doc="how far the clearance may still sink below the lowest so far where the landing's lowest "
        "point is its rest (a slow touchdown that the compression plan lowers to its lowest)",
        positive=True,
    )
    tilt_margin: float = param(
        math.radians(0.5),
        unit="rad",
        source="assumed (the level tolerance of 000 Sec. 5, 0.5°: the attitude loop's overshoot of "
        "level; 1.1 % of the 45° tip-over angle the tip_over constraint divides by)",
        doc="how far the tilt now must lie under its largest so far (or that largest under it)",
        positive=True,
    )
    joint_speed_fraction: float = param(
        0.5,
        unit="-",
        source="assumed (calm joints turn at a few hundredths of a rad/s against a peak of several "
        "rad/s in the impact; a fraction, so that a slow landing's small peak does not keep it going)",
        doc="the fraction of its peak so far under which every joint's speed must lie now",
        low=0.0,
        high=1.0,
    )
    path_radius: float = param(
        0.02,
        unit="m",
        source="assumed (the stance's place moves with the feet's slip, 14 mm at most seen, "
        "terrain.STEP_HALF_SIZE)",
        doc="how far beside its path to its final place the body's ground is searched for its highest",
        low=0.0,
    )

    def __post_init__(self) -> None:
        validate(self)


DECIDED_STOP = DecidedStop()
"""The thresholds of the outcome-decided stop."""

DECIDED_METRICS = (
    "peak_torque",
    "torque_margin",
    "peak_command_torque",
    "min_body_height",
    "height_margin",
    "bounce_height",
    "max_roll_deg",
    "max_pitch_deg",
    "peak_joint_speed",
    "joint_speed_margin",
    "settled",
    "settle_excess",
    "success",
    "failure_reason",
)
"""The metrics of :func:`fllwr_gym.fllwr.simulation.metrics.landing_metrics` that the decided stop keeps
decided: what the constraints, the reward and the margins objective read (the others describe the simulated
part)."""

DECIDED_STOPS = ("decided", "torque_saturated", "height_violation", "bounced")
"""The stop reasons :func:`decided_stop` returns (1 + index; 0: go on): the metrics decided (the landing
safe or not), or failed for good (the failure reasons of
:func:`fllwr_gym.fllwr.simulation.metrics.landing_metrics`)."""
_GO_ON, _DECIDED, _TORQUE_SATURATED, _HEIGHT_VIOLATION, _BOUNCED = range(5)
_FULL_SUPPORT = int(BodyPhase.FULL_SUPPORT)

STOP_REASONS = (
    "",
    "done",
    "diverged",
    "nonfinite_command",
    "body_hit_ground",
    "tipped_over",
    "unreachable_reference",
    *DECIDED_STOPS,
)
"""Why a loop stops, by the code :func:`~fllwr_gym.fllwr.simulation.loop.loop_tick` returns (:data:`GO_ON`: it
does not); the last ones only with ``stop_when_decided`` / ``stop_when_failed``
(:func:`decided_stop`)."""
GO_ON = STOP_REASONS.index("")
""":func:`~fllwr_gym.fllwr.simulation.loop.loop_tick`'s code for a tick after which the loop goes on."""
FIRST_CONTACT = -1
""":func:`~fllwr_gym.fllwr.simulation.loop.loop_tick`'s code for a tick after which the loop goes on and whose
physics step brought the first contact (a tick that also stops returns its stop reason;
``LOOP_STATE_DTYPE["first_contact"]`` holds the time either way)."""
DECIDED_BASE = STOP_REASONS.index(DECIDED_STOPS[0]) - 1  # + decided_stop's code (1, 2, ...)
DONE, DIVERGED, NONFINITE_COMMAND, BODY_HIT, TIPPED, UNREACHABLE = range(1, DECIDED_BASE + 1)

DIVERGENCE_CHECKS = (
    "",
    "mujoco_reset",
    "nonfinite_state",
    "body_speed",
    "foot_force",
    "penetration",
    "energy",
)
"""Which bound a ``diverged`` landing broke, by ``LOOP_STATE_DTYPE["divergence"]``: MuJoCo reset its
state (a bad qpos/qvel/qacc), a non-finite state, the body speed, a foot force or the penetration bound
of the loop config; ``energy`` is checked by :func:`~fllwr_gym.fllwr.simulation.loop.run_loop` every
``energy_check_ticks`` ticks and by :func:`fllwr_gym.simulate_landing` on the final state."""
_RESET, _NONFINITE_STATE, _SPEED, _FORCE, _PENETRATION, ENERGY = range(1, 7)


@jit
def _all_finite(values: np.ndarray) -> bool:
    for v in values:
        if not math.isfinite(v):
            return False
    return True


@jit_inline
def state_diverged(lc, ls, qpos, qvel, site_xpos, warnings) -> int:
    """:data:`DIVERGED` (its check in ``ls.divergence``) where the physics step just taken broke a bound
    of the loop config: MuJoCo reset the state, a non-finite state, the body speed, the body or a tiptoe
    below the ground plane; else :data:`GO_ON`."""
    for w in lc.reset_warnings:
        if warnings[w] > 0:
            ls.divergence = _RESET
            return DIVERGED
    if not (_all_finite(qpos) and _all_finite(qvel)):
        ls.divergence = _NONFINITE_STATE
        return DIVERGED
    if qvel[0] * qvel[0] + qvel[1] * qvel[1] + qvel[2] * qvel[2] > lc.max_body_speed_squared:
        ls.divergence = _SPEED
        return DIVERGED
    if above_plane(lc, qpos[0], qpos[1], qpos[2]) < -lc.max_body_penetration:
        ls.divergence = _PENETRATION
        return DIVERGED
    for leg in range(4):
        site = lc.tiptoe_sites[leg]
        if (
            above_plane(lc, site_xpos[site, 0], site_xpos[site, 1], site_xpos[site, 2])
            < -lc.max_foot_penetration
        ):
            ls.divergence = _PENETRATION
            return DIVERGED
    return GO_ON


@jit_inline
def foot_force_diverged(lc, ls, foot_force) -> int:
    """:data:`DIVERGED` where a foot's contact force (the tick's recorded ``foot_force``, one per leg)
    exceeds the loop config's bound; else :data:`GO_ON`."""
    for leg in range(4):
        if foot_force[leg] > lc.max_foot_force:
            ls.divergence = _FORCE
            return DIVERGED
    return GO_ON


@jit_inline
def failed_for_good(lc, sensordata, roll, pitch) -> int:
    """:data:`BODY_HIT` where the body touches the ground, :data:`TIPPED` past the tip-over angle; else
    :data:`GO_ON`."""
    if sensordata[lc.body_contact_sensor] > 0.0:
        return BODY_HIT
    if max(abs(roll), abs(pitch)) > lc.tip_over_angle:
        return TIPPED
    return GO_ON


@jit_inline
def landing_over(lc, ls, s, time, qvel, roll, pitch) -> int:
    """:data:`DONE` once the window after the first contact has passed, or (``early_stop``) once the
    robot in full support has been calm (body speed, tilt and angular rate under the loop config's
    bounds) for ``settle_ticks`` ticks, no sooner than ``min_settle_time`` after the first contact; else
    :data:`GO_ON`."""
    if not math.isnan(ls.first_contact):
        if time - ls.first_contact > lc.duration_after_touchdown:
            return DONE
        if lc.early_stop and s.body_phase == _FULL_SUPPORT:
            speed = math.sqrt(qvel[0] * qvel[0] + qvel[1] * qvel[1] + qvel[2] * qvel[2])
            rate = max(abs(qvel[3]), abs(qvel[4]), abs(qvel[5]))
            calm = (
                speed < lc.calm_speed and max(abs(roll), abs(pitch)) < lc.calm_angle and rate < lc.calm_rate
            )
            ls.settled_ticks = ls.settled_ticks + 1 if calm else 0
            if ls.settled_ticks >= lc.settle_ticks and time - ls.first_contact > lc.min_settle_time:
                return DONE
    return GO_ON


DECIDED_CONFIG_FIELDS = [
    ("stop_when_decided", np.bool_),
    ("stop_when_failed", np.bool_),
    ("decided_hold_ticks", np.int64),
    ("decided_hold_time", np.float64),
    ("decided_schedule", np.float64),  # [s] after full support, by when the controller's plan is over
    ("decided_speed", np.float64),
    ("decided_rate", np.float64),
    ("decided_torque_margin", np.float64),
    ("decided_clearance_margin", np.float64),
    ("decided_clearance_tolerance", np.float64),
    ("decided_tilt_margin", np.float64),
    ("decided_path_radius", np.float64),
    ("decided_joint_fraction", np.float64),
    ("decided_settle_speed", np.float64),  # [m/s] metrics.SETTLE_SPEED
    ("decided_settle_ticks", np.int64),  # ticks of metrics.SETTLE_HOLD, and one more
    ("leg_dofs", np.int64, (4, 3)),  # the qvel addresses of [side, thigh, knee] per leg
    ("torque_limit", np.float64),  # [N·m] RobotParams.torque_limit
    ("nozzle_clearance", np.float64),  # [m] NOZZLE_CLEARANCE
    ("bounce_limit", np.float64),  # [m] metrics.BOUNCE_LIMIT
]
"""Fields of the loop's configuration (``loop.LOOP_CONFIG_DTYPE``) that :func:`decided_stop` reads."""
DECIDED_STATE_FIELDS = [
    ("peak_command", np.float64),  # running extremes over the recorded ticks (metrics.landing_metrics)
    ("peak_torque", np.float64),
    ("min_clearance", np.float64),  # since the first contact
    ("max_tilt", np.float64),
    ("foot_touch_z", np.float64, (4,)),  # each tiptoe's height at its first contact (NaN before)
    ("full_support_xy", np.float64, (2,)),  # the body origin where full support began (NaN before)
    ("decided_ticks", np.int64),  # consecutive ticks the decided conditions held
    ("peak_joint_speed", np.float64),  # since the first contact [rad/s]
    ("settle_ticks", np.int64),  # consecutive ticks since the first contact with |v_z| <= settle speed
]
"""Fields of the loop's state (``loop.LOOP_STATE_DTYPE``) that :func:`decided_stop` keeps."""


def fill_decided_config(
    c: np.void,
    *,
    when_decided: bool,
    when_failed: bool,
    schedule: float,
    control_rate: float,
    torque_limit: float,
    nozzle_clearance: float,
    bounce_limit: float,
    thresholds: DecidedStop = DECIDED_STOP,
    settle_speed: float = math.inf,
    settle_hold: float = 0.0,
    leg_dofs: np.ndarray | None = None,
) -> None:
    """Fill the :data:`DECIDED_CONFIG_FIELDS` of the loop configuration ``c`` (one record).
    ``settle_speed`` [m/s] and ``settle_hold`` [s]: the metrics' settled criterion
    (``metrics.SETTLE_SPEED``, ``metrics.SETTLE_HOLD``; by default none); ``leg_dofs``: the legs'
    qvel addresses (``ModelIndex.leg_dof``; by default those after the free joint's 6)."""
    c["stop_when_decided"], c["stop_when_failed"] = when_decided, when_failed
    c["decided_hold_ticks"] = max(1, round(thresholds.hold_time * control_rate))
    c["decided_hold_time"] = thresholds.hold_time
    c["decided_schedule"] = schedule
    c["decided_speed"], c["decided_rate"] = thresholds.speed, thresholds.rate
    c["decided_torque_margin"] = thresholds.torque_margin
    c["decided_clearance_margin"] = thresholds.clearance_margin
    c["decided_clearance_tolerance"] = thresholds.clearance_tolerance
    c["decided_tilt_margin"] = thresholds.tilt_margin
    c["decided_path_radius"] = thresholds.path_radius
    c["decided_joint_fraction"] = thresholds.joint_speed_fraction
    c["decided_settle_speed"] = settle_speed
    c["decided_settle_ticks"] = round(settle_hold * control_rate) + 1
    c["leg_dofs"] = np.arange(6, 18).reshape(4, 3) if leg_dofs is None else leg_dofs
    c["torque_limit"], c["nozzle_clearance"], c["bounce_limit"] = torque_limit, nozzle_clearance, bounce_limit


def start_decided_state(s: np.void) -> None:
    """The :data:`DECIDED_STATE_FIELDS` of a loop state (one record) at the start of a landing."""
    s["peak_command"] = s["peak_torque"] = s["max_tilt"] = 0.0
    s["min_clearance"] = math.inf
    s["foot_touch_z"] = math.nan
    s["full_support_xy"] = math.nan
    s["decided_ticks"] = 0
    s["peak_joint_speed"] = 0.0
    s["settle_ticks"] = 0


@jit
def decided_stop(lc, ls, s, time, qpos, qvel, roll, pitch, command, torque, foot_force, foot_pos) -> int:
    """The outcome-decided stops (module docstring) after a recorded tick: 0 to go on, else 1 + the index
    of its reason in :data:`DECIDED_STOPS` (``decided`` with ``lc.stop_when_decided``, the failures with
    ``lc.stop_when_failed``). ``lc``/``ls``: the loop's configuration and state; ``s``: the
    controller's state; ``command`` (4, 3) and ``torque`` (12,): the tick's command and delivered IDU
    torques; ``foot_force`` (4,) and ``foot_pos`` (12,): its feet, as recorded."""
    command_now = 0.0
    for leg in range(4):
        for j in range(3):
            command_now = max(command_now, abs(command[leg, j]))
    torque_now = 0.0
    for i in range(12):
        torque_now = max(torque_now, abs(torque[i]))
    ls.peak_command = max(ls.peak_command, command_now)
    ls.peak_torque = max(ls.peak_torque, torque_now)
    failed = lc.stop_when_failed
    if failed and ls.peak_command > lc.torque_limit:
        return _TORQUE_SATURATED
    if math.isnan(ls.first_contact):
        return _GO_ON
    clearance = qpos[2] - terrain_height(lc, qpos[0], qpos[1])
    ls.min_clearance = min(ls.min_clearance, clearance)
    if failed and ls.min_clearance <= lc.nozzle_clearance:
        return _HEIGHT_VIOLATION
    stance = True
    for leg in range(4):
        z = foot_pos[3 * leg + 2]
        if foot_force[leg] > 0.0:
            if math.isnan(ls.foot_touch_z[leg]):
                ls.foot_touch_z[leg] = z
        else:
            stance = False
            if failed and z - ls.foot_touch_z[leg] > lc.bounce_limit:  # False while NaN: not touched yet
                return _BOUNCED
    joint_now = 0.0
    for leg in range(4):
        side, thigh, knee = qvel[lc.leg_dofs[leg, 0]], qvel[lc.leg_dofs[leg, 1]], qvel[lc.leg_dofs[leg, 2]]
        joint_now = max(joint_now, abs(side), abs(thigh), abs(thigh + knee))  # θs, θt, θr = θt + knee
    ls.peak_joint_speed = max(ls.peak_joint_speed, joint_now)
    ls.settle_ticks = ls.settle_ticks + 1 if abs(qvel[2]) <= lc.decided_settle_speed else 0
    tilt = max(abs(roll), abs(pitch))
    ls.max_tilt = max(ls.max_tilt, tilt)
    if s.body_phase == _FULL_SUPPORT and math.isnan(ls.full_support_xy[0]):
        ls.full_support_xy[0], ls.full_support_xy[1] = qpos[0], qpos[1]
    decided = (
        lc.stop_when_decided
        and stance
        and s.body_phase == _FULL_SUPPORT
        and time - s.full_support_time >= lc.decided_schedule
        and qvel[0] * qvel[0] + qvel[1] * qvel[1] + qvel[2] * qvel[2] <= lc.decided_speed**2
        and max(abs(qvel[3]), abs(qvel[4]), abs(qvel[5])) <= lc.decided_rate
        and command_now <= ls.peak_command - lc.decided_torque_margin
        and torque_now <= ls.peak_torque - lc.decided_torque_margin
        and (tilt <= ls.max_tilt - lc.decided_tilt_margin or ls.max_tilt <= lc.decided_tilt_margin)
        and joint_now <= lc.decided_joint_fraction * ls.peak_joint_speed
        and ls.settle_ticks >= lc.decided_settle_ticks
    )
    if decided:  # the lowest clearance still reachable (module docstring)
        ground = terrain_height_bound(
            lc, qpos[0], qpos[1], ls.full_support_xy[0], ls.full_support_xy[1], lc.decided_path_radius
        )
        final = qpos[2] - (s.height_estimate - s.height_reference)
        travel = abs(qvel[2]) * lc.decided_hold_time  # where it would be after one more hold at its speed
        lowest = min(qpos[2], final) - travel - ground - perch(lc, foot_pos)
        past = lowest - lc.decided_clearance_margin >= ls.min_clearance
        tolerance = lc.decided_clearance_tolerance
        at_rest = lowest >= ls.min_clearance - tolerance and lowest - tolerance > lc.nozzle_clearance
        decided = past or at_rest
    ls.decided_ticks = ls.decided_ticks + 1 if decided else 0
    return _DECIDED if ls.decided_ticks >= lc.decided_hold_ticks else _GO_ON
