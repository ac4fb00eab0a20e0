"""simulate_landings on a real Dask cluster (a scheduler and two worker processes): the results those of
the serial calls, bit for bit, in order (fllwr_gym.fllwr.simulation.batch, ``executor=``)."""

import logging
from concurrent.futures import Executor

import pytest
from test_batch import CONDITIONS, PARAMS, SHORT, _square_or_fail, same_metrics

from fllwr_gym import simulate_landing, simulate_landings
from fllwr_gym.fllwr.params import PAPER_CASES
from fllwr_gym.fllwr.simulation.result import SERIES_NAMES
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.parallel import parallel_map
from fllwr_gym.tuning.robustness import robustness
from fllwr_gym.tuning.sweep import RobustObjective, RunSettings, SweepSpec, optimize
from fllwr_gym.tuning.sweep.robust import OUTCOMES_ATTR

distributed = pytest.importorskip(
    "distributed", reason='Dask distributed is not installed (pip install "fllwr-gym[distributed]")'
)


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2,
        processes=True,
        threads_per_worker=1,
        dashboard_address=None,  # no port for a dashboard (other tests may run beside)
        silence_logs=logging.ERROR,
    )
    client = distributed.Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def test_landings_on_a_dask_cluster_equal_the_serial_ones_bit_for_bit(client) -> None:
    assert len(client.scheduler_info()["workers"]) == 2
    executor = client.get_executor()
    serial = [simulate_landing(c, p, **SHORT) for c, p in zip(CONDITIONS, PARAMS, strict=True)]
    batch = simulate_landings(CONDITIONS, PARAMS, executor=executor, chunksize=2, **SHORT)
    assert len(batch) == len(serial) and serial[0].metrics["success"] and not serial[2].metrics["success"]
    for one, many in zip(serial, batch, strict=True):
        assert one.conditions == many.conditions and one.params == many.params
        assert same_metrics(one.metrics, many.metrics)
        for name in (*SERIES_NAMES, "touchdown_detected"):
            a, b = getattr(one, name), getattr(many, name)
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name
    # one landing per task (no n_workers: the executor's width is unknown), metrics only
    metrics = simulate_landings(CONDITIONS, PARAMS, executor=executor, metrics_only=True, **SHORT)
    assert all(same_metrics(m, r.metrics) for m, r in zip(metrics, serial, strict=True))


def test_errors_and_the_package_jobs_on_a_dask_cluster(client) -> None:
    executor = client.get_executor()
    with pytest.raises(KeyError, match="five") as error:
        parallel_map(_square_or_fail, range(8), executor=executor, what="job")
    assert any("raised by job 5" in note for note in error.value.__notes__)
    # the atlas's range landings (fllwr_gym.tuning.robustness) through the executor, rows in order
    options = SimulationOptions(**SHORT)
    rows = robustness(PARAMS[1], CONDITIONS[:3], options, executor=executor)
    expected = robustness(PARAMS[1], CONDITIONS[:3], options)
    assert [r["safe"] for r in rows] == [True, True, False]
    assert all(same_metrics(a, b) for a, b in zip(rows, expected, strict=True))


def test_a_robust_study_lands_its_trials_on_the_cluster(client, tmp_path) -> None:
    # a robust comparison's (and a robust atlas cell's) trials: N landings each, through the executor
    spec = SweepSpec(
        conditions=PAPER_CASES["vertical"],
        options=SimulationOptions(duration_after_touchdown=0.3),
        robust=RobustObjective({"vertical_velocity": (-2.4, -1.8)}, n=4, seed=1),
    )
    counting = _Counting(client.get_executor())
    studies = []
    for name, executor in (("serial", None), ("dask", counting)):
        journal = str(tmp_path / f"{name}.log")
        settings = RunSettings(storage=journal, n_startup_trials=2, progress=False, landing_executor=executor)
        studies.append(optimize("robust", spec, settings, 2))
    assert counting.chunks == 2 * 4  # one landing per task (the width of the executor unknown)
    serial, dask = ([t for t in study.trials if t.values] for study in studies)
    assert len(serial) == len(dask) == 2
    for a, b in zip(serial, dask, strict=True):
        assert a.values == b.values and a.params == b.params
        assert a.user_attrs[OUTCOMES_ATTR] == b.user_attrs[OUTCOMES_ATTR]


class _Counting(Executor):
    """The tasks submitted to ``inner``, counted."""

    def __init__(self, inner: Executor) -> None:
        self.inner, self.chunks = inner, 0

    def submit(self, fn, /, *args, **kwargs):
        self.chunks += 1
        return self.inner.submit(fn, *args, **kwargs)
