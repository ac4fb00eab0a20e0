"""MuJoCo models of the impedance-controlled lander (001): the single leg (Sec. 2) and the tripod (Sec. 6).

The MJCF is written in code from :class:`LegParams` / :class:`TripodParams`. The main mass slides on a
vertical slide joint (001 Sec. 2: zero pitch, motion along y only); each leg is a hip and a knee hinge
about the normal of its vertical plane, with the segment CoMs at mid-length (Sec. 2) and ideal torque
motors (no force range: the paper's actuators are ideal torque sources; peak torques are measured).
The generalised coordinates are ``qpos = [y_b, q1, q2 (leg 1), q1, q2 (leg 2), ...]`` in the paper's
angle convention (Eq. 11), because a hinge about +y turns the hanging segment (0, 0, −l) into
(−l sin q, 0, −l cos q).

Ground: the foot is a small sphere centred on the foot point, and the floor plane lies one radius below
z = 0, so the foot point's height is the paper's y_f and its penetration is −y_f. Each foot meets the
floor through an explicit contact pair with ``solref = (−K Â, −B Â)`` and a flat ``solimp`` of impedance
``d = CONTACT_IMPEDANCE``, Â being the pair's ``body_invweight0``; MuJoCo's normal force is then the
Kelvin-Voigt law of Eq. 7, ``K p + B ṗ`` clipped at zero, up to a relative error of order d (the recipe of
``fllwr_gym.fllwr.model``; ``tests/test_impedance_leg.py`` checks it). Friction uses an elliptic cone of
coefficient μ (Eq. 8); its tangential force is viscous, B·v_t, inside the cone (see ``set_ground``).
"""

# ruff: noqa: E501 (MJCF template lines mirror the XML they write, as in fllwr_gym/model.py)
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from fllwr_gym.ground import GroundParams
from fllwr_gym.impedance_leg.params import LegParams, TripodParams

__all__ = ["CONTACT_IMPEDANCE", "LanderIndex", "build_model", "initial_qpos", "lander_xml", "set_ground"]

CONTACT_IMPEDANCE = 1.0e-4
"""Flat solimp impedance d of the foot-ground pairs [-]; assumed (fllwr_gym.fllwr.model's verified value): small
enough that the soft constraint reduces to the Kelvin-Voigt law, large enough to stay well conditioned."""
LINK_RADIUS = 0.03
"""Radius of the segment capsules [m]; assumed, visual only (segments carry no contacts)."""


def _f(*values: float) -> str:
    """Shortest round-trip text of floats, so the MJCF carries the parameters bit for bit."""
    return " ".join(repr(float(v)) for v in values)


def _leg_xml(index: int, leg: LegParams, hip: tuple[float, float, float], yaw: float) -> str:
    l1, l2 = leg.thigh_length, leg.shank_length
    quat = (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))
    i1, i2 = leg.thigh_inertia, leg.shank_inertia
    return f"""
      <body name="leg{index}_thigh" pos="{_f(*hip)}" quat="{_f(*quat)}">
        <joint name="leg{index}_hip" type="hinge" axis="0 1 0"/>
        <inertial pos="{_f(0, 0, -l1 / 2)}" mass="{_f(leg.thigh_mass)}" diaginertia="{_f(i1, i1, i1)}"/>
        <geom name="leg{index}_thigh" type="capsule" fromto="0 0 0 0 0 {_f(-l1)}" size="{_f(LINK_RADIUS)}" rgba="0.75 0.75 0.78 1"/>
        <body name="leg{index}_shank" pos="{_f(0, 0, -l1)}">
          <joint name="leg{index}_knee" type="hinge" axis="0 1 0"/>
          <inertial pos="{_f(0, 0, -l2 / 2)}" mass="{_f(leg.shank_mass)}" diaginertia="{_f(i2, i2, i2)}"/>
          <geom name="leg{index}_shank" type="capsule" fromto="0 0 0 0 0 {_f(-l2)}" size="{_f(LINK_RADIUS)}" rgba="0.75 0.75 0.78 1"/>
          <geom name="leg{index}_foot" type="sphere" pos="{_f(0, 0, -l2)}" size="{_f(leg.foot_radius)}" rgba="0.15 0.15 0.15 1"/>
          <site name="leg{index}_foot" pos="{_f(0, 0, -l2)}" size="0.01"/>
        </body>
      </body>"""


def lander_xml(lander: LegParams | TripodParams, timestep: float = 1.0e-3) -> str:
    """MJCF of the single-leg model (a :class:`LegParams`) or of the tripod (a :class:`TripodParams`).

    Leg i's plane is turned by ``yaw_i`` about the vertical; its local −x (where the bent leg's foot
    points) is radially outward, and its hip sits ``hip_radius`` out along it.
    """
    if isinstance(lander, TripodParams):
        leg, body_mass, n_legs, radius = lander.leg, lander.body_mass, lander.n_legs, lander.hip_radius
    elif isinstance(lander, LegParams):
        leg, body_mass, n_legs, radius = lander, lander.body_mass, 1, 0.0
    else:
        raise ValueError(f"lander must be LegParams or TripodParams, got {lander!r}")
    if not (math.isfinite(timestep) and timestep > 0.0):
        raise ValueError(f"timestep must be a finite number > 0 s, got {timestep!r}")
    legs, actuators, pairs = [], [], []
    for i in range(n_legs):
        yaw = 2.0 * math.pi * i / n_legs
        hip = (-radius * math.cos(yaw), -radius * math.sin(yaw), 0.0)
        legs.append(_leg_xml(i, leg, hip, yaw))
        actuators.append(f"""
    <motor name="leg{i}_hip" joint="leg{i}_hip"/>
    <motor name="leg{i}_knee" joint="leg{i}_knee"/>""")
        # set_ground overwrites this solref with (−K Â, −B Â) once the compiled model knows Â.
        pairs.append(f"""
    <pair name="leg{i}_ground" geom1="leg{i}_foot" geom2="floor" condim="3" solref="-1 -1" solimp="{_f(*_flat_solimp())}"/>""")
    try:
        body_inertia = 0.4 * body_mass * leg.body_radius**2
    except OverflowError:  # a radius past ~1e154 (the main mass only slides: its inertia is irrelevant)
        body_inertia = math.inf
    return f"""<!-- Impedance-controlled lander of Mitros, Garyfallidis, Papadopoulos (seed 001), {n_legs} leg(s).
     Written by fllwr_gym.impedance_leg.model.lander_xml; qpos = [y_b, (q1, q2) per leg]. -->
<mujoco model="impedance_lander_{n_legs}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(timestep)}" gravity="0 0 -1" cone="elliptic"/>
  <default>
    <geom contype="0" conaffinity="0" density="0"/>
  </default>
  <worldbody>
    <light pos="0 0 15" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" pos="{_f(0, 0, -leg.foot_radius)}" rgba="0.4 0.4 0.4 1"/>
    <body name="main" pos="0 0 0">
      <joint name="body_y" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{_f(body_mass)}" diaginertia="{_f(body_inertia, body_inertia, body_inertia)}"/>
      <geom name="main" type="sphere" size="{_f(leg.body_radius)}" rgba="0.8 0.68 0.3 1"/>{"".join(legs)}
    </body>
  </worldbody>
  <contact>{"".join(pairs)}
  </contact>
  <actuator>{"".join(actuators)}
  </actuator>
</mujoco>
"""


def _flat_solimp() -> tuple[float, float, float, float, float]:
    return (CONTACT_IMPEDANCE, CONTACT_IMPEDANCE, 0.001, 0.5, 2.0)


@dataclass(frozen=True)
class LanderIndex:
    """Addresses into the compiled model, leg-major."""

    n_legs: int
    foot_geoms: tuple[int, ...]
    shank_bodies: tuple[int, ...]
    foot_sites: tuple[int, ...]
    pairs: tuple[int, ...]

    @classmethod
    def of(cls, model: mujoco.MjModel) -> LanderIndex:
        n_legs = model.nu // 2

        def ids(obj: mujoco.mjtObj, fmt: str) -> tuple[int, ...]:
            return tuple(mujoco.mj_name2id(model, obj, fmt.format(i)) for i in range(n_legs))

        return cls(
            n_legs=n_legs,
            foot_geoms=ids(mujoco.mjtObj.mjOBJ_GEOM, "leg{}_foot"),
            shank_bodies=ids(mujoco.mjtObj.mjOBJ_BODY, "leg{}_shank"),
            foot_sites=ids(mujoco.mjtObj.mjOBJ_SITE, "leg{}_foot"),
            pairs=ids(mujoco.mjtObj.mjOBJ_PAIR, "leg{}_ground"),
        )


def set_ground(model: mujoco.MjModel, ground: GroundParams) -> None:
    """Write the Kelvin-Voigt ground (K, B) and friction μ of ``ground`` into the foot pairs, in place.

    solref = (−K Â, −B Â) with Â = ``body_invweight0`` of the shank (+ the world's 0), the approximate
    inverse inertia MuJoCo scales the reference acceleration by; the friction rows share this solref, so
    the tangential force is B·v_t (001 Sec. 2 models friction as a spring-damper; here its spring is
    absent) until it reaches the elliptic cone μ f_n.
    """
    index = LanderIndex.of(model)
    for pair, body in zip(index.pairs, index.shank_bodies, strict=True):
        a_hat = model.body_invweight0[body, 0] + model.body_invweight0[0, 0]
        model.pair_solref[pair] = (-ground.stiffness * a_hat, -ground.damping * a_hat)
        model.pair_friction[pair] = (ground.friction, ground.friction, 0.0, 0.0, 0.0)


@lru_cache(maxsize=8)
def _compiled(xml: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(xml)


_ELEMENT_FIELDS = {
    "main": ("body_mass", "body_radius"),
    "thigh": ("thigh_length", "thigh_mass", "thigh_inertia"),
    "shank": ("shank_length", "shank_mass", "shank_inertia"),
    "foot": ("foot_radius", "shank_length"),
}
"""The ``LegParams`` fields that make each MJCF element (body, geom) of :func:`lander_xml`."""


def _refused(lander: LegParams | TripodParams, error: Exception) -> ValueError:
    """A ``ValueError`` naming the ``LegParams`` fields (and values) of the element MuJoCo refused."""
    leg = lander.leg if isinstance(lander, TripodParams) else lander
    message = " ".join(str(error).split())
    element = re.search(r"Element name '(?:leg\d+_)?(\w+)'", message)
    names = _ELEMENT_FIELDS.get(element[1], ()) if element else ()
    names = names or tuple(f for fields in _ELEMENT_FIELDS.values() for f in fields)
    values = ", ".join(f"LegParams.{name} = {getattr(leg, name)!r}" for name in dict.fromkeys(names))
    return ValueError(f"MuJoCo cannot build the lander with {values}: {message or type(error).__name__}")


def build_model(
    lander: LegParams | TripodParams, timestep: float, ground: GroundParams, gravity: float
) -> mujoco.MjModel:
    """The compiled model with ``ground`` (``ImpedanceConditions.ground``), ``gravity`` and the timestep
    applied.

    Compiled models are cached by their MJCF; every call rewrites all per-landing settings, so a cached
    model never carries one landing's settings into the next.
    """
    if not (math.isfinite(gravity) and gravity >= 0.0):
        raise ValueError(f"gravity must be a finite number >= 0 m/s², got {gravity!r}")
    xml = lander_xml(lander, timestep)  # a lander that is not one, a bad timestep: ValueError naming it
    try:  # masses, inertias, lengths or radii too small or too large for MuJoCo
        model = _compiled(xml)
    except ValueError as error:
        raise _refused(lander, error) from None
    model.opt.timestep = timestep
    model.opt.gravity[:] = (0.0, 0.0, -gravity)
    set_ground(model, ground)
    return model


def initial_qpos(lander: LegParams | TripodParams, body_height: float) -> np.ndarray:
    """qpos with the main mass at ``body_height`` and every leg in the initial posture."""
    leg = lander.leg if isinstance(lander, TripodParams) else lander
    n_legs = lander.n_legs if isinstance(lander, TripodParams) else 1
    return np.array([body_height, *([leg.hip_angle, leg.knee_angle] * n_legs)])
