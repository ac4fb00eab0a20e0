"""simulate_landings and parallel_map: the one process pool of the batch jobs (fllwr_gym.batch)."""

import dataclasses
import math
import os

import numpy as np
import pytest

from fllwr_gym import BASELINE_PARAMS, PAPER_CASES, simulate_landing, simulate_landings
from fllwr_gym.batch import parallel_map
from fllwr_gym.result import SERIES_NAMES

VERTICAL = PAPER_CASES["vertical"]
SHORT = {"duration_after_touchdown": 1.5}  # long enough to settle (a success must)
CONDITIONS = [
    dataclasses.replace(VERTICAL, vertical_velocity=-1.5),
    dataclasses.replace(VERTICAL, vertical_velocity=-2.1, horizontal_velocity=0.4),
    dataclasses.replace(VERTICAL, vertical_velocity=-6.0),  # fails: a failed result, not an error
    dataclasses.replace(VERTICAL, vertical_velocity=-2.5, slope=0.1, rock_density=4.0, rock_size=0.15),
    dataclasses.replace(VERTICAL, vertical_velocity=-1.2, payload=0.0),
]
PARAMS = [dataclasses.replace(BASELINE_PARAMS, k0=BASELINE_PARAMS.k0 * f) for f in (0.5, 1.0, 1.5, 1.0, 2.0)]


def same_metrics(a: dict, b: dict) -> bool:
    """Equal, NaN equal to NaN (dict equality would call two NaN metrics different)."""
    return a.keys() == b.keys() and all(
        (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) or a[k] == b[k] for k in a
    )


@pytest.fixture(scope="module")
def serial():
    return [simulate_landing(c, p, **SHORT) for c, p in zip(CONDITIONS, PARAMS, strict=True)]


@pytest.mark.parametrize("n_workers", [1, 2])
def test_batch_equals_serial_landings_bit_for_bit(serial, n_workers: int) -> None:
    batch = simulate_landings(CONDITIONS, PARAMS, n_workers=n_workers, chunksize=2, **SHORT)
    assert serial[0].metrics["success"] and not serial[2].metrics["success"]
    assert len(batch) == len(serial)
    for one, many in zip(serial, batch, strict=True):
        assert one.conditions == many.conditions and one.params == many.params
        assert same_metrics(one.metrics, many.metrics)
        for name in (*SERIES_NAMES, "touchdown_detected"):
            a, b = getattr(one, name), getattr(many, name)
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name


def test_metrics_only_and_broadcasting(serial) -> None:
    metrics = simulate_landings(CONDITIONS, PARAMS, n_workers=2, metrics_only=True, **SHORT)
    assert all(same_metrics(m, r.metrics) for m, r in zip(metrics, serial, strict=True))
    # one parameter set for every condition, one condition for every parameter set
    one_set = simulate_landings(CONDITIONS[:2], PARAMS[1], n_workers=2, metrics_only=True, **SHORT)
    assert same_metrics(one_set[1], serial[1].metrics)
    one_condition = simulate_landings(CONDITIONS[1], PARAMS[:2], n_workers=1, metrics_only=True, **SHORT)
    assert same_metrics(one_condition[1], serial[1].metrics)
    (single,) = simulate_landings(CONDITIONS[1], None, n_workers=1, metrics_only=True, **SHORT)
    assert same_metrics(single, serial[1].metrics)  # params=None: the baseline, which PARAMS[1] equals


def test_bad_inputs_are_refused_before_anything_lands() -> None:
    with pytest.raises(TypeError, match=r"conditions\[1\] must be a DescentConditions, got dict"):
        simulate_landings([VERTICAL, {"vertical_velocity": -2.0}], n_workers=2)
    with pytest.raises(TypeError, match=r"params\[0\] must be a ComplianceParams"):
        simulate_landings([VERTICAL], [None])
    with pytest.raises(ValueError, match="differ in length: 2 != 3"):
        simulate_landings([VERTICAL] * 2, [BASELINE_PARAMS] * 3)
    with pytest.raises(ValueError, match="duration_after_touchdown"):
        simulate_landings([VERTICAL], duration_after_touchdown=-1.0)
    with pytest.raises(ValueError, match="n_workers must be an int >= 1"):
        simulate_landings([VERTICAL], n_workers=0)
    with pytest.raises(TypeError, match="conditions must be a DescentConditions or a sequence"):
        simulate_landings("vertical")
    assert simulate_landings([], n_workers=2) == []


@pytest.mark.parametrize("n_workers", [1, 2])
def test_a_landing_that_raises_names_its_index(n_workers: int) -> None:
    # Checked on the landing's model only: a fall to the first contact longer than MAX_FALL_TIME.
    slow = dataclasses.replace(VERTICAL, gravity=0.001, release_height=3.0)
    with pytest.raises(ValueError, match=r"^landing 2: .*MAX_FALL_TIME"):
        simulate_landings([VERTICAL, VERTICAL, slow], n_workers=n_workers, start="release")


def _square_or_fail(x: int) -> int:
    if x == 5:
        raise KeyError("five")
    return x * x


def test_parallel_map_keeps_order_and_names_a_failing_item() -> None:
    items = list(range(23))
    assert parallel_map(abs, [-3, 2, -1], 2) == [3, 2, 1]
    assert parallel_map(np.square, items, 2, chunksize=3) == [x * x for x in items]
    for n_workers in (1, 2):
        with pytest.raises(KeyError, match="five") as error:
            parallel_map(_square_or_fail, items, n_workers, what="job")
        assert any("raised by job 5" in note for note in error.value.__notes__)


def _exit_at_three(x: int) -> int:
    if x == 3:
        os._exit(1)  # a worker dying (a signal, out of memory), not an exception
    return x


def test_a_dead_worker_raises_and_the_next_call_starts_a_new_pool() -> None:
    with pytest.raises(RuntimeError, match="ended abruptly"):
        parallel_map(_exit_at_three, range(6), 2, chunksize=1)
    assert parallel_map(abs, [-1, -2, -3], 2) == [1, 2, 3]
