"""The constraints a landing is judged by: joint overspeed against the IDU rating, settling within the
window, the design margin, and the constraints table in docs/constraints.md rendered from the code."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fllwr_gym import simulate_landing
from fllwr_gym.envs.landing import FLLWRLandingEnv
from fllwr_gym.fllwr.objectives import (
    CONSTRAINT_NAMES,
    CONSTRAINTS,
    constraints_markdown,
    landing_constraints,
)
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES, DescentConditions, RobotParams
from fllwr_gym.fllwr.simulation.metrics import (
    FAILURE_REASONS,
    LEG_QPOS,
    SETTLE_HEIGHT_TOLERANCE,
    SETTLE_HOLD,
    SETTLE_SPEED,
    joint_speeds,
)
from fllwr_gym.fllwr.simulation.simulate import _index, landing_model
from fllwr_gym.fllwr.simulation.stopping import CALM_SPEED, SETTLE_TIME
from fllwr_gym.fllwr.system import FllwrSystem
from tools.constraints_table import TARGET

SHIFTED = ("torque", "clearance", "joint_overspeed")
"""The constraints the design margin shifts (the capacities)."""


def test_docs_constraints_table_is_current() -> None:
    assert TARGET.read_text(encoding="utf-8") == constraints_markdown(), (
        "docs/constraints.md is stale: run `python -m tools.constraints_table`"
    )
    text = constraints_markdown()
    assert [c.name for c in CONSTRAINTS] == list(CONSTRAINT_NAMES)
    for name in CONSTRAINT_NAMES:
        assert f"| `{name}` |" in text
    assert FllwrSystem.constraint_names == CONSTRAINT_NAMES


def test_the_settled_criterion_agrees_with_the_early_stop() -> None:
    """A landing the early stop ends as calm has settled; a hold at the settle speed keeps the band."""
    assert CALM_SPEED <= SETTLE_SPEED and SETTLE_HOLD == SETTLE_TIME
    assert SETTLE_SPEED * SETTLE_HOLD < SETTLE_HEIGHT_TOLERANCE
    assert FAILURE_REASONS[-2:] == ("joint_overspeed", "not_settled")


def test_joint_speeds_are_mujocos_joint_velocities() -> None:
    """The difference quotients of the recorded angles are the joint velocities the perfect sensors read
    (a few ticks later, the loop's pipeline), and LEG_QPOS are the model's leg columns."""
    assert np.array_equal(_index(landing_model()).leg_qpos.ravel(), np.arange(19)[LEG_QPOS])
    result = simulate_landing(PAPER_CASES["vertical"], duration_after_touchdown=0.3, early_stop=False)
    speed = joint_speeds(result)
    errors = [
        np.abs(
            speed[: speed.shape[0] - shift] - result.joint_speed[1 + shift : 1 + shift + speed.shape[0]]
        ).max()
        for shift in range(4)
    ]
    assert min(errors) < 1e-9 and np.abs(speed).max() > 1.0
    m = result.metrics
    assert m["peak_joint_speed"] == pytest.approx(np.abs(speed[result.t[1:] >= m["touchdown_time"]]).max())
    assert m["joint_speed_margin"] == pytest.approx(1.0 - m["peak_joint_speed"] / RobotParams().speed_limit)


def test_a_landing_past_the_speed_rating_fails_as_joint_overspeed() -> None:
    """A rating below the landing's peak: the IDU may still brake past it, the ground drives the joint
    faster than rated, and the landing fails as joint_overspeed with a positive constraint."""
    nominal = simulate_landing(PAPER_CASES["vertical"]).metrics
    assert nominal["success"] and nominal["peak_joint_speed"] < RobotParams().speed_limit
    robot = RobotParams(speed_limit=0.5 * nominal["peak_joint_speed"])
    m = simulate_landing(PAPER_CASES["vertical"], robot=robot).metrics
    assert m["peak_joint_speed"] > robot.speed_limit
    assert not m["success"] and m["failure_reason"] == "joint_overspeed"
    c = FllwrSystem(robot=robot).constraints(m)
    assert c["joint_overspeed"] == pytest.approx(m["peak_joint_speed"] / robot.speed_limit - 1.0)
    assert c["joint_overspeed"] > 0.0 and c["failure"] == 1.0


def test_a_landing_not_settled_within_its_window_fails() -> None:
    short = simulate_landing(PAPER_CASES["vertical"], duration_after_touchdown=0.5).metrics
    assert not short["success"] and short["failure_reason"] == "not_settled"
    assert not short["settled"] and short["settling_time"] == -1.0 and short["settle_excess"] > 0.0
    assert landing_constraints(short)["settling"] == short["settle_excess"]
    full = simulate_landing(PAPER_CASES["vertical"]).metrics
    assert full["settled"] and 0.0 < full["settling_time"] < full["duration"] - full["touchdown_time"]
    assert full["settle_excess"] <= 0.0 and landing_constraints(full)["settling"] == 0.0


@pytest.fixture(scope="module")
def landings() -> list[tuple[dict, FllwrSystem]]:
    """Landings of every outcome (metrics and the system judging them): the paper's cases, slow and fast
    descents, a short window, a rating below the peak, rocks and a slope."""
    cases = []
    for vz in (-0.5, -1.5, -2.5, -3.5):
        for payload in (0.0, 140.0):
            cases.append(
                (dataclasses.replace(PAPER_CASES["vertical"], vertical_velocity=vz, payload=payload), {})
            )
    cases += [(c, {}) for c in PAPER_CASES.values()]
    cases.append((PAPER_CASES["parabolic"], {"duration_after_touchdown": 0.6}))
    cases.append((DescentConditions(slope=0.15, rock_density=4.0, rock_size=0.15, terrain_seed=2), {}))
    out = [(simulate_landing(c, BASELINE_PARAMS, **kw).metrics, FllwrSystem()) for c, kw in cases]
    robot = RobotParams(speed_limit=3.0)
    out.append((simulate_landing(PAPER_CASES["vertical"], robot=robot).metrics, FllwrSystem(robot=robot)))
    return out


def test_all_constraints_met_is_success_exactly(landings: list[tuple[dict, FllwrSystem]]) -> None:
    reasons = {m["failure_reason"] for m, _ in landings}
    assert {"", "joint_overspeed", "not_settled"} <= reasons and len(reasons) >= 4
    for m, system in landings:
        assert all(v <= 0.0 for v in system.constraints(m).values()) == m["success"]


@pytest.mark.parametrize("margin", [0.05, 0.1, 0.2, 0.5])
def test_the_margin_shifts_feasibility_exactly(
    landings: list[tuple[dict, FllwrSystem]], margin: float
) -> None:
    """At margin m the shifted constraints move by m (no others), and a landing is feasible exactly when
    it succeeds with a fraction m of the torque and speed ratings and of the clearance to spare."""
    for m, system in landings:
        at_zero = system.constraints(m)
        at_m = dataclasses.replace(system, margin=margin).constraints(m)
        for name in CONSTRAINT_NAMES:
            expected = margin if name in SHIFTED else 0.0
            assert at_m[name] - at_zero[name] == pytest.approx(expected, abs=1e-12), name
        command_margin = 1.0 - m["peak_command_torque"] / system.robot.torque_limit
        spare = min(command_margin, m["height_margin"], m["joint_speed_margin"])
        feasible = all(v <= 0.0 for v in at_m.values())
        if abs(spare - margin) > 1e-9:  # away from the boundary, where rounding could decide
            assert feasible == (m["success"] and spare >= margin)


def test_the_margin_reaches_the_env_and_is_checked() -> None:
    env = FLLWRLandingEnv(margin=0.1)
    env.reset(options={"conditions": "vertical"})
    _, reward, _, _, info = env.step(env.params_to_action(BASELINE_PARAMS))
    expected = landing_constraints(info, margin=0.1)
    assert {name: info[f"constraint_{name}"] for name in CONSTRAINT_NAMES} == expected
    assert reward == math.fsum(info[k] for k in info if k.startswith("reward_"))
    for bad in (-0.1, 1.0, math.nan, True, "0.1"):
        with pytest.raises(ValueError, match="margin"):
            FllwrSystem(margin=bad)  # type: ignore[arg-type]
        with pytest.raises(ValueError, match="margin"):
            landing_constraints(info, margin=bad)  # type: ignore[arg-type]
