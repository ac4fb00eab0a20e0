"""simulate_landings and parallel_map: the one process pool of the batch jobs
(fllwr_gym.fllwr.simulation.batch)."""

import dataclasses
import math
import os
import subprocess
import sys
import textwrap
from concurrent.futures import Executor, Future, ThreadPoolExecutor

import numpy as np
import pytest

from fllwr_gym import BASELINE_PARAMS, PAPER_CASES, simulate_landing, simulate_landings
from fllwr_gym.fllwr.simulation.result import SERIES_NAMES
from fllwr_gym.parallel import parallel_map
from fllwr_gym.tuning.sweep import RunSettings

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


class _InOrder(Executor):
    """An executor whose futures are no concurrent.futures.Future (they are read in order)."""

    class _Done:
        def __init__(self, value):
            self.value = value

        def result(self):
            return self.value

        def cancel(self):
            return False

    def submit(self, fn, /, *args, **kwargs):
        return self._Done(fn(*args, **kwargs))


def test_any_executor_gives_the_serial_results_in_order(serial) -> None:
    with ThreadPoolExecutor(2) as threads:
        batch = simulate_landings(CONDITIONS, PARAMS, executor=threads, **SHORT)
        assert parallel_map(np.square, range(23), executor=threads, chunksize=4) == [x * x for x in range(23)]
        with pytest.raises(KeyError, match="five") as error:
            parallel_map(_square_or_fail, range(9), executor=threads, what="job")
        assert any("raised by job 5" in note for note in error.value.__notes__)
    for one, many in zip(serial, batch, strict=True):
        assert same_metrics(one.metrics, many.metrics) and one.body_pos.tobytes() == many.body_pos.tobytes()
    metrics = simulate_landings(CONDITIONS, PARAMS, executor=_InOrder(), metrics_only=True, **SHORT)
    assert all(same_metrics(m, r.metrics) for m, r in zip(metrics, serial, strict=True))
    assert simulate_landings([], executor=_InOrder()) == []
    with pytest.raises(TypeError, match=r"executor must be a concurrent\.futures\.Executor or None, got int"):
        simulate_landings(CONDITIONS, executor=2)
    assert isinstance(ThreadPoolExecutor(1).submit(abs, -1), Future)
    # a study's landing_executor: one process drives the trials
    with pytest.raises(ValueError, match="landing_executor needs n_workers=1"):
        RunSettings(n_workers=2, landing_executor=_InOrder())
    with pytest.raises(ValueError, match="landing_executor must be a concurrent"):
        RunSettings(landing_executor="tcp://scheduler:8786")


def _run_script(tmp_path, body: str) -> subprocess.CompletedProcess:
    script = tmp_path / "landings.py"
    script.write_text(
        "import dataclasses\n"
        "from fllwr_gym import PAPER_CASES, simulate_landings\n"
        'cases = [dataclasses.replace(PAPER_CASES["vertical"], vertical_velocity=v) for v in (-1.5, -2.0)]\n'
        + textwrap.dedent(body)
    )
    return subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )


BATCH = "print(len(simulate_landings(cases, n_workers=2, metrics_only=True, duration_after_touchdown=0.2)))"


def test_a_script_without_its_main_guard_gets_one_clear_error(tmp_path) -> None:
    run = _run_script(tmp_path, BATCH + "\n")  # line 4, at the top level: refused before any worker starts
    assert run.returncode == 1 and "ended abruptly" not in run.stderr
    last = run.stderr.strip().splitlines()[-1]
    assert last.startswith(f"RuntimeError: {tmp_path / 'landings.py'} line 4 (print(len(simulate_landings(")
    assert 'outside `if __name__ == "__main__":`' in last and "or pass n_workers=1" in last
    assert "spawned worker" not in run.stderr  # no worker started
    # where something might keep a worker from the call (a try), the workers start, stop at the call
    # (one line each) and the error says why
    run = _run_script(tmp_path, f"try:\n    {BATCH}\nexcept KeyboardInterrupt:\n    pass\n")
    assert run.returncode == 1 and "ended abruptly" not in run.stderr
    last = run.stderr.strip().splitlines()[-1]
    assert last.startswith("RuntimeError: the pool's worker processes could not start: ")
    assert "landings.py line 5 " in last and 'outside `if __name__ == "__main__":`' in last
    assert "fllwr_gym: a spawned worker of the batch's pool ran the script" in run.stderr
    # with the guard (here around a function's call) the batch runs
    run = _run_script(tmp_path, f"def main():\n    {BATCH}\nif __name__ == '__main__':\n    main()\n")
    assert run.returncode == 0 and run.stdout.strip() == "2", run.stderr
    # python -c: no script for a worker to run again, the same lines run
    source = (
        (tmp_path / "landings.py").read_text().replace("if __name__ == '__main__':\n    main()\n", "main()\n")
    )
    run = subprocess.run(
        [sys.executable, "-c", source], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0 and run.stdout.strip() == "2", run.stderr
