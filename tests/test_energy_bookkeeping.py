"""The energy a landing dissipates counts from the state before its first contact's step, by MuJoCo's
own energy (``mjENBL_ENERGY``), the compiled loop's as the Python loop's."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

import fllwr_gym.fllwr.simulation.simulate as simulate
from fllwr_gym import simulate_landing
from fllwr_gym.fllwr.params import PAPER_CASES
from fllwr_gym.fllwr.simulation.loop import mechanical_energy


@dataclass
class _EnergyScene:
    """The flight scene of ``case`` with MuJoCo's own energy on (``mj_step`` then leaves in
    ``data.energy`` the energy of the state it started from)."""

    model: mujoco.MjModel
    nominal_body: None = None

    def place(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        pass


def _energy_scene(case: str) -> _EnergyScene:
    model = copy.deepcopy(simulate.landing_model(PAPER_CASES[case]))
    model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    return _EnergyScene(model)


@pytest.mark.parametrize("case", sorted(PAPER_CASES))
def test_the_energy_at_touchdown_is_mujocos_before_the_first_contact_step(case, monkeypatch) -> None:
    calls: list[tuple[float, float, float]] = []

    def spy(model: mujoco.MjModel, data: mujoco.MjData) -> float:
        own = float(data.energy.sum())  # MuJoCo's, left by the latest mj_step / mj_forward
        value = mechanical_energy(model, data)
        calls.append((float(data.time), own, value))
        return value

    scene = _energy_scene(case)
    plain = simulate_landing(PAPER_CASES[case], scenario=scene)  # the compiled loop
    monkeypatch.setattr(simulate, "mechanical_energy", spy)  # a Python energy: the Python loop
    monkeypatch.setattr(simulate, "ENERGY_CHECK_TICKS", 1)  # asked every tick: MuJoCo's own each step
    result = simulate_landing(PAPER_CASES[case], scenario=scene)
    np.testing.assert_array_equal(result.qpos, plain.qpos)  # the same landing, loop for loop
    m = result.metrics
    assert m["energy_dissipated"] == pytest.approx(plain.metrics["energy_dissipated"], rel=1e-12, abs=1e-9)
    touchdown = next(call for call in calls if call[0] == m["touchdown_time"])
    _, own, counted = touchdown
    assert counted == pytest.approx(own, rel=1e-12, abs=1e-9)  # the state before the contact's step
    end = calls[-1]
    assert end[2] == pytest.approx(end[1], rel=1e-12, abs=1e-9)  # the final state's own energy
    assert m["energy_dissipated"] == pytest.approx(counted - end[2], rel=1e-12, abs=1e-9)
    # The first contact's step itself takes energy out (what a count from after it missed): MuJoCo's
    # own energy of the state that step reached, left by the next step.
    times = [call[0] for call in calls]
    after_step = calls[times.index(next(t for t in times if t > m["touchdown_time"]))][1]
    missed = counted - after_step
    print(f"{case}: first contact step takes {missed:.3f} J of {counted:.1f} J")
    assert missed > 0.1, missed
