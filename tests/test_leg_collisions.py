"""The thigh and shank links collide with rocks (a shank beside its foot no longer passes into a rock),
and with nothing else: the feet alone touch the floor and the steps, so a landing on even ground is
the same landing bit for bit."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from fllwr_gym import simulate_landing
from fllwr_gym.fllwr.model import load_model
from fllwr_gym.fllwr.model.mjcf import ROCK_COLLISION_BIT
from fllwr_gym.fllwr.params import LEG_NAMES, PAPER_CASES, TABLE1_TIPTOES
from fllwr_gym.fllwr.simulation.simulate import landing_model

CASE = PAPER_CASES["vertical"]


@dataclass
class _Scene:
    model: mujoco.MjModel
    nominal_body: None = None

    def place(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        pass


def _links(model: mujoco.MjModel) -> list[int]:
    return [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_{link}")
        for leg in LEG_NAMES
        for link in ("thigh", "shank")
    ]


def _without_link_contacts(model: mujoco.MjModel) -> mujoco.MjModel:
    model = copy.deepcopy(model)
    model.geom_contype[_links(model)] = 0
    return model


def test_links_collide_with_rocks_and_nothing_else() -> None:
    model = load_model(rocks=np.array([[1.0, 1.0, 0.0, 0.1]]))
    rock = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "rock0")
    links = _links(model)
    assert all(model.geom_contype[g] == ROCK_COLLISION_BIT for g in links)

    def filtered_in(a: int, b: int) -> bool:  # MuJoCo's contype/conaffinity test
        return bool(
            (model.geom_contype[a] & model.geom_conaffinity[b])
            or (model.geom_contype[b] & model.geom_conaffinity[a])
        )

    for link in links:
        partners = {g for g in range(model.ngeom) if g != link and filtered_in(link, g)}
        assert partners == {rock}, [model.geom(g).name for g in partners]
    paired = {model.pair_geom1[i] for i in range(model.npair)} | {
        model.pair_geom2[i] for i in range(model.npair)
    }
    assert not paired & set(links)  # no explicit pair with the floor or a step either


def test_a_landing_on_even_ground_does_not_see_the_link_contacts() -> None:
    model = landing_model(CASE)
    with_links = simulate_landing(CASE, scenario=_Scene(model))
    without = simulate_landing(CASE, scenario=_Scene(_without_link_contacts(model)))
    np.testing.assert_array_equal(with_links.qpos, without.qpos)


def _link_penetration(result, model: mujoco.MjModel, rock: np.ndarray) -> float:
    """The deepest a link capsule went into the rock over the landing [m]."""
    centre, radius = rock[:3], rock[3]
    data = mujoco.MjData(model)
    deepest = -np.inf
    for qpos in result.qpos[::4]:
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        for g in _links(model):
            axis, half = data.geom_xmat[g].reshape(3, 3)[:, 2], model.geom_size[g, 1]
            along = np.clip(np.dot(centre - data.geom_xpos[g], axis), -half, half)
            gap = np.linalg.norm(centre - data.geom_xpos[g] - along * axis) - radius - model.geom_size[g, 0]
            deepest = max(deepest, -gap)
    return float(deepest)


@pytest.mark.parametrize(("inward", "radius"), [(0.12, 0.09), (0.13, 0.1), (0.15, 0.12)])
def test_a_shank_beside_its_foot_stops_at_a_rock(inward: float, radius: float) -> None:
    """A rock 5 mm clear of the shank at touchdown, inward of the foot: as the leg compresses the shank
    swings into it, and now meets it instead of passing through."""
    foot = TABLE1_TIPTOES[0, :2]
    xy = foot - inward * foot / np.linalg.norm(foot)
    rock = np.array([xy[0], xy[1], 0.0, radius])
    shaped = landing_model(CASE)
    model = load_model(rocks=rock[None])
    model.opt.timestep = shaped.opt.timestep
    model.opt.gravity[:] = shaped.opt.gravity
    depths = {}
    for label, scene in (("links", model), ("none", _without_link_contacts(model))):
        depths[label] = _link_penetration(simulate_landing(CASE, scenario=_Scene(scene)), scene, rock)
    assert depths["none"] > 0.005, depths  # through the rock before
    assert depths["links"] < 0.001, depths  # the contact's own depth now
