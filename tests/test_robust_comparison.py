"""The robust comparison's building blocks (evaluate.robust_comparison) and train.sweep --faults."""

from __future__ import annotations

import pytest

from evaluate import robust_comparison as rc
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.params import PAPER_CASES
from fllwr_gym.fllwr.params.faults import IDU_NAMES
from train import sweep


def test_every_idu_in_turn_kills_each_of_the_12_idus_once_per_12_conditions():
    conditions = [PAPER_CASES["vertical"]] * 24
    faulty = rc.every_idu_in_turn(conditions)
    dead = []
    for c in faulty:
        grid = c.faults.idu_scale
        zeros = [(leg + 1, IDU_NAMES[j]) for leg in range(4) for j in range(3) if grid[leg][j] == 0.0]
        assert len(zeros) == 1  # exactly one dead IDU, the others at full capacity
        assert sum(v for row in grid for v in row) == 11.0
        dead.append(zeros[0])
    assert dead[:12] == [(leg, idu) for leg in (1, 2, 3, 4) for idu in IDU_NAMES]
    assert dead[12:] == dead[:12]
    assert all(c.faults.idu_scale == ((1.0,) * 3,) * 4 for c in conditions)  # inputs untouched


def test_sweep_faults_flag_sets_the_base_conditions_faults():
    args = sweep.Args(preset="vertical", faults=("idu_scale.leg2_rocker=0", "latency=0.002"))
    conditions = sweep.conditions_of(args)
    assert conditions.faults.idu_scale[1][2] == 0.0
    assert conditions.faults.latency == 0.002
    assert conditions.vertical_velocity == PAPER_CASES["vertical"].vertical_velocity
    for bad, match in (("idu_scal=0", "idu_scal"), ("latency=x", "latency=x"), ("latency=-1", "-1")):
        with pytest.raises(UsageError, match=match):
            sweep.conditions_of(sweep.Args(preset="vertical", faults=(bad,)))
