"""The terrain function (fllwr_gym.fllwr.model.terrain) against MuJoCo's own contacts, on every kind of
terrain."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from conftest import hold_posture_ctrl, stance_data

from fllwr_gym.fllwr.model import ModelIndex, load_model, set_terrain
from fllwr_gym.fllwr.model.terrain import (
    MAX_ROCK_COVERAGE,
    ROCK_FIELD_HALF,
    ROCK_SIZE_SPREAD,
    ROCK_SLOTS,
    Terrain,
)
from fllwr_gym.fllwr.params import TABLE1_TIPTOES, DescentConditions, GroundParams, RobotParams
from fllwr_gym.fllwr.simulation.simulate import (
    SimulationOptions,
    initial_state,
    landing_model,
    simulate_landing,
)

ROBOT = RobotParams()
FLAT = DescentConditions(vertical_velocity=-1.5)

TERRAINS = {
    "flat": FLAT,
    "slope 0.1 rad towards +x": dataclasses.replace(FLAT, slope=0.1),
    "slope 0.35 rad towards 2.2 rad": dataclasses.replace(FLAT, slope=0.35, slope_direction=2.2),
    "step under leg 2": dataclasses.replace(FLAT, foot_offsets=(0.0, 0.05, 0.0, 0.0)),
    "step under leg 3": dataclasses.replace(FLAT, foot_offsets=(0.0, 0.0, 0.12, 0.0)),
    "step under leg 4": dataclasses.replace(FLAT, foot_offsets=(0.0, 0.0, 0.0, 0.3)),
    "steps on a slope": dataclasses.replace(
        FLAT, slope=0.2, slope_direction=-0.8, foot_offsets=(0.04, 0.0, 0.1, 0.02)
    ),
    "rocks, seed 3": dataclasses.replace(FLAT, rock_density=8.0, rock_size=0.2, terrain_seed=3),
    "rocks on a slope, seed 11": dataclasses.replace(
        FLAT, slope=0.15, slope_direction=0.4, rock_density=8.0, rock_size=0.25, terrain_seed=11
    ),
    "rocks and steps, seed 5": dataclasses.replace(
        FLAT, foot_offsets=(0.0, 0.08, 0.0, 0.0), rock_density=6.0, rock_size=0.3, terrain_seed=5
    ),
}


def passive_drop(conditions: DescentConditions, start: str = "touchdown", seconds: float = 1.0):
    """Drop the robot (zero IDU torque) from the landing's start; each foot's first MuJoCo contact:
    {leg: (time, position, unit normal pointing out of the ground, penetration, geom name)}."""
    options = SimulationOptions(start=start)
    model = landing_model(conditions, ROBOT, options)
    data = mujoco.MjData(model)
    predicted = initial_state(model, data, ROBOT, conditions, options)
    index = ModelIndex(model)
    first: dict[int, tuple] = {}
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
        mujoco.mj_kinematics(model, data)  # mj_step leaves the kinematics of the step's start
        mujoco.mj_collision(model, data)  # contacts of the state just reached
        for i in range(data.ncon):
            contact = data.contact[i]
            for leg in range(4):
                foot = index.foot_geoms[leg]
                if leg in first or foot not in (contact.geom1, contact.geom2):
                    continue
                other = contact.geom2 if contact.geom1 == foot else contact.geom1
                normal = np.array(contact.frame[:3])
                normal = normal if normal[2] > 0 else -normal
                first[leg] = (data.time, contact.pos.copy(), normal, -contact.dist, model.geom(other).name)
        if len(first) == 4:
            break
    return first, predicted, model


@pytest.mark.parametrize("name", list(TERRAINS))
def test_each_feet_first_contact_lies_on_the_terrain_function(name):
    conditions = TERRAINS[name]
    terrain = Terrain.from_conditions(conditions)
    first, predicted, model = passive_drop(conditions)
    assert len(first) == 4, f"{name}: feet that never touched: {set(range(4)) - set(first)}"
    dt = model.opt.timestep
    # the first state that penetrates is the first step at or after the predicted contact
    assert predicted <= min(t for t, *_ in first.values()) < predicted + dt + 1e-12
    for leg, (_, pos, normal, penetration, geom) in first.items():
        assert penetration < 1.5e-3, (name, leg, penetration)
        # MuJoCo's contact point lies midway through the penetration: the ground's surface is half of it
        # further along the normal.
        surface = pos + 0.5 * penetration * normal
        height, expected_normal = terrain.height_and_normal(surface[:2])
        assert abs(surface[2] - height) < 1e-6, (name, leg, geom, surface, height)
        angle = math.acos(min(1.0, float(normal @ expected_normal)))
        assert angle < 1e-4, (name, leg, geom, normal, expected_normal)


@pytest.mark.parametrize("leg", range(4))
def test_the_step_under_each_leg_has_its_own_contact(leg):
    offsets = [0.0] * 4
    offsets[leg] = 0.05
    conditions = dataclasses.replace(FLAT, foot_offsets=tuple(offsets))
    first, _, _ = passive_drop(conditions)
    assert first[leg][4] == f"leg{leg + 1}_step"
    assert first[leg][1][2] == pytest.approx(0.05, abs=1e-3)
    result = simulate_landing(conditions)
    # the foot never sinks through its step: no deeper into it than the feet of the flat landing sink into
    # the floor (the ground law's compression), give or take 5 mm (the foot on the step lands first)
    flat = simulate_landing(FLAT)
    flat_sink = -(flat.foot_pos[:, :, 2].min() - ROBOT.foot_radius)
    lowest = result.foot_pos[:, leg, 2].min() - ROBOT.foot_radius
    assert 0.0 < flat_sink < 0.05
    assert lowest > 0.05 - flat_sink - 0.005, (lowest, flat_sink)
    assert result.metrics["success"], result.metrics["failure_reason"]


def test_slope_tilts_the_contact_normal_and_the_ground():
    conditions = dataclasses.replace(FLAT, slope=0.3, slope_direction=math.pi / 2)
    first, _, _ = passive_drop(conditions)
    for _, pos, normal, _, geom in first.values():
        assert geom == "floor"
        assert math.degrees(math.acos(normal[2])) == pytest.approx(math.degrees(0.3), abs=1e-6)
        assert normal[1] > 0.0  # the ground falls towards +y, so its normal leans that way
        assert pos[2] == pytest.approx(-math.tan(0.3) * pos[1], abs=1e-3)


def test_rocks_are_seeded_inside_their_field_and_do_not_overlap():
    c = dataclasses.replace(FLAT, rock_density=5.0, rock_size=0.3, terrain_seed=7)
    rocks = Terrain.from_conditions(c).rocks
    again = Terrain.from_conditions(dataclasses.replace(c, slope=0.0)).rocks
    other = Terrain.from_conditions(dataclasses.replace(c, terrain_seed=8)).rocks
    assert 0 < len(rocks) <= ROCK_SLOTS
    np.testing.assert_array_equal(rocks, again)
    assert not np.array_equal(rocks[: min(len(rocks), len(other))], other[: min(len(rocks), len(other))])
    assert np.all(np.abs(rocks[:, :2]) <= ROCK_FIELD_HALF)
    gaps = np.linalg.norm(rocks[:, None, :2] - rocks[None, :, :2], axis=2) - (
        rocks[:, None, 3] + rocks[None, :, 3]
    )
    np.fill_diagonal(gaps, 1.0)
    assert gaps.min() >= 0.0
    assert Terrain.from_conditions(FLAT).rocks.shape == (0, 4)


def _coverage(density: float, size: float) -> float:
    low, high = ROCK_SIZE_SPREAD
    return density * math.pi * (0.5 * size) ** 2 * (high**3 - low**3) / (3.0 * (high - low))


@pytest.mark.parametrize("size", [0.05, 0.1, 0.2, 0.3, 0.4])
def test_every_rock_drawn_is_placed_up_to_the_coverage_limit(size):
    """The field holds the Poisson count it drew, at every admissible density, the densest included;
    past MAX_ROCK_COVERAGE a field is refused with the values named, never thinned silently."""
    area = (2.0 * ROCK_FIELD_HALF) ** 2
    densest = min(10.0, 0.999 * MAX_ROCK_COVERAGE / _coverage(1.0, size))
    for density in (0.5 * densest, densest):
        for seed in range(4):
            c = dataclasses.replace(FLAT, rock_density=density, rock_size=size, terrain_seed=seed)
            drawn = min(int(np.random.default_rng(seed).poisson(density * area)), ROCK_SLOTS)
            assert len(Terrain.from_conditions(c).rocks) == drawn, (size, density, seed)
    if densest < 10.0:
        c = dataclasses.replace(FLAT, rock_density=min(10.0, 1.05 * densest), rock_size=size)
        with pytest.raises(ValueError, match=r"rock_density = .* rock_size = .*MAX_ROCK_COVERAGE"):
            Terrain.from_conditions(c)


def test_rock_contact_keeps_the_kelvin_voigt_law():
    """Feet dropped onto rocks meet one contact each whose normal force is K_g p + B_g ṗ to 0.1 % while
    loaded, as on the floor (tests/test_physics.py), through the elliptic friction cone."""
    ground = GroundParams(stiffness=15000.0, damping=1500.0)
    rocks = np.column_stack([TABLE1_TIPTOES[:, :2], np.zeros(4), np.full(4, 0.1)])
    terrain = Terrain(0.0, 0.0, np.zeros(4), np.zeros((4, 2)), rocks)
    model = load_model(ground=ground, rocks=terrain.rocks)
    set_terrain(model, terrain)
    index = ModelIndex(model)
    data, q_ref = stance_data(model, height=0.750 + ROBOT.foot_radius + 0.1 + 0.3)
    wrench, velocity = np.zeros(6), np.zeros(6)
    samples = []
    for _ in range(int(1.5 / model.opt.timestep)):
        hold_posture_ctrl(model, data, q_ref)
        mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)  # contact forces at the post-step state
        for leg in range(4):
            found = [
                i
                for i in range(data.ncon)
                if index.foot_geoms[leg] in (data.contact[i].geom1, data.contact[i].geom2)
            ]
            assert len(found) <= 1
            for i in found:
                contact = data.contact[i]
                assert model.geom(contact.geom1).name.startswith("rock") or model.geom(
                    contact.geom2
                ).name.startswith("rock")
                mujoco.mj_contactForce(model, data, i, wrench)
                mujoco.mj_objectVelocity(
                    model, data, mujoco.mjtObj.mjOBJ_SITE, index.tiptoe_sites[leg], velocity, 0
                )
                normal = np.array(contact.frame[:3])
                normal = normal if normal[2] > 0 else -normal
                law = max(
                    ground.stiffness * -contact.dist - ground.damping * float(velocity[3:] @ normal), 0.0
                )
                samples.append((wrench[0], law))
    samples = np.array(samples)
    assert len(samples) > 1000 and samples[:, 1].max() > 300.0
    loaded = samples[:, 1] > 50.0
    assert loaded.sum() > 500
    np.testing.assert_allclose(samples[loaded, 0], samples[loaded, 1], rtol=1e-3)


def test_a_release_start_lands_over_the_terrain_as_laid_out_whatever_its_drift():
    """The release start is placed upstream by its drift: the feet come down over their steps."""
    conditions = dataclasses.replace(
        FLAT, horizontal_velocity=0.8, lateral_velocity=-0.5, foot_offsets=(0.05, 0.05, 0.05, 0.05)
    )
    first, predicted, _ = passive_drop(conditions, start="release", seconds=2.0)
    fall = 2.25 - 0.75 - ROBOT.foot_radius - 0.05  # release height, Table 1 tiptoe depth, foot, step
    assert predicted == pytest.approx(math.sqrt(2 * fall / 1.633), rel=1e-12)
    for leg, (_, pos, _, _, geom) in first.items():
        assert geom == f"leg{leg + 1}_step"
        np.testing.assert_allclose(pos[:2], TABLE1_TIPTOES[leg, :2], atol=0.01)


def test_the_env_varies_and_observes_the_terrain():
    from fllwr_gym.envs.landing import FLLWRLandingEnv

    ranges = {
        "rock_density": (0.0, 8.0),
        "rock_size": (0.05, 0.3),
        "terrain_seed": (0, 50),
        "slope": (0.0, 0.2),
    }
    env = FLLWRLandingEnv(condition_ranges=ranges)
    assert env.observation_names == ("slope", "rock_density", "rock_size", "terrain_seed")
    seeds = set()
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        c = env.conditions
        assert isinstance(c.terrain_seed, int) and 0 <= c.terrain_seed <= 50
        assert 0.0 <= c.rock_density <= 8.0 and 0.05 <= c.rock_size <= 0.3 and 0.0 <= c.slope <= 0.2
        assert np.all(np.abs(obs) <= 1.0) and info["condition_terrain_seed"] == c.terrain_seed
        seeds.add(c.terrain_seed)
    assert len(seeds) > 1
    with pytest.raises(ValueError, match="rock_density"):
        FLLWRLandingEnv(condition_ranges={"rock_density": (0.0, 50.0)})
    for bad in ({"rock_density": -1.0}, {"rock_size": 0.5}, {"terrain_seed": -3}, {"slope": 0.4}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            DescentConditions(**bad)
