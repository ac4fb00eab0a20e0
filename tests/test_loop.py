"""The compiled landing loop: MuJoCo's C ``mj_step`` called from numba, inside ``mjb_apply``."""

from __future__ import annotations

import contextlib
import copy
import threading

import mujoco
import numpy as np
import pytest

from fllwr_gym import mujoco_runtime, simulate_landing
from fllwr_gym.fllwr.params import PAPER_CASES, DescentConditions
from fllwr_gym.fllwr.simulation import accelerometer, loop
from fllwr_gym.fllwr.simulation import simulate as simulate_module
from fllwr_gym.fllwr.simulation.result import SERIES_NAMES

SHORT = {"duration_after_touchdown": 0.3, "early_stop": True}


def land(compiled: bool, *args, **kwargs):
    with contextlib.nullcontext() if compiled else loop.python_loop():
        return simulate_landing(*args, **kwargs)


def assert_same_landing(a, b) -> None:
    for name in SERIES_NAMES:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.metrics.keys() == b.metrics.keys()
    for key, value in a.metrics.items():
        other = b.metrics[key]
        assert value == other or (value != value and other != other), key  # NaN == NaN here


@pytest.mark.parametrize(
    ("conditions", "options"),
    [
        (PAPER_CASES["vertical"], {"early_stop": False, "duration_after_touchdown": 1.0}),
        (PAPER_CASES["parabolic"], {"start": "release", **SHORT}),
        (DescentConditions(slope=0.15, rock_density=3.0, terrain_seed=4), SHORT),
        (DescentConditions(vertical_velocity=-6.0, pitch=0.4), SHORT),  # tips over or hits the body
    ],
)
def test_the_compiled_loop_lands_as_the_python_loop_bit_for_bit(conditions, options) -> None:
    assert_same_landing(land(True, conditions, **options), land(False, conditions, **options))


def test_a_mujoco_error_in_the_compiled_loop_raises_as_from_the_bindings(monkeypatch) -> None:
    # An invalid integrator passes the setup (mj_forward) and fails in the loop's first mj_step; without
    # mjb_apply's error recovery MuJoCo would print it and exit the process.
    shared = simulate_module._shared_model

    def broken(*args):
        model = copy.deepcopy(shared(*args))
        _make_eager(model)  # mj_step itself, which checks the integrator
        model.opt.integrator = 99
        return model

    monkeypatch.setattr(simulate_module, "_shared_model", broken)
    for compiled in (True, False):
        with pytest.raises(mujoco.FatalError, match="invalid integrator"):
            land(compiled, **SHORT)
    monkeypatch.undo()
    again = simulate_landing(**SHORT).metrics  # the thread's batch still works (too short to settle)
    assert again["stop_reason"] == "done" and again["failure_reason"] == "not_settled"


def test_landings_on_threads_each_run_their_own_batch() -> None:
    expected = simulate_landing(PAPER_CASES["vertical"], **SHORT)
    results: list = []
    threads = [
        threading.Thread(target=lambda: results.append(simulate_landing(PAPER_CASES["vertical"], **SHORT)))
        for _ in range(3)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(results) == 3
    for result in results:
        assert_same_landing(result, expected)


def test_other_energy_callables_run_the_python_loop(monkeypatch) -> None:
    calls = []

    def energy(model, data):
        calls.append(data.time)
        return loop.mechanical_energy(model, data)

    monkeypatch.setattr(simulate_module, "mechanical_energy", energy)
    simulate_landing(**SHORT)
    assert len(calls) > 10  # every ENERGY_CHECK_TICKS ticks, from Python


def test_run_loop_refuses_arrays_the_compiled_loop_cannot_take() -> None:
    model = simulate_module.landing_model()
    data = mujoco.MjData(model)
    bound = simulate_module.EnergyBound(0.0, simulate_module.RobotParams())
    arrays = (np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros((1, 1)))
    with pytest.raises(ValueError, match="dtypes"):
        loop.run_loop(model, data, 1, arrays, loop.mechanical_energy, bound.exceeded, 40)


def test_the_cache_check_tells_a_compiled_loop_from_a_cold_one() -> None:
    simulate_landing(**SHORT)
    (entry,) = loop._entries
    assert loop.is_cached(entry)

    def never_compiled(model, data, sim, argument) -> None:  # pragma: no cover
        return None

    signature = loop.sigutils.normalize_signature(loop._ENTRY_SIGNATURE)
    cold = loop.CFunc(never_compiled, signature, locals={}, options={})
    cold.enable_caching()
    assert not loop.is_cached(cold)


@pytest.mark.parametrize("cached", [False, True])
def test_compilation_is_announced_only_when_the_cache_is_cold(monkeypatch, capfd, cached: bool) -> None:
    monkeypatch.setattr(loop, "_entries", [])
    monkeypatch.setattr(loop, "is_cached", lambda function: cached)
    monkeypatch.setattr(loop.CFunc, "compile", lambda self: None)  # what it would compile or load
    monkeypatch.setattr(loop.CFunc, "address", 0)
    loop._compiled_entry()
    err = capfd.readouterr().err
    assert ("compiling the control loop" in err) is not cached


def test_models_of_past_conditions_are_freed() -> None:
    """Landings of ever new conditions (an env's or a policy's training) keep a bounded number of models:
    a cache whose entry refers to its model would keep every model alive (~5 MB a landing)."""
    import dataclasses
    import gc
    import weakref

    from fllwr_gym.fllwr.simulation.simulate import SimulationOptions

    options = SimulationOptions(duration_after_touchdown=0.1)
    first = dataclasses.replace(PAPER_CASES["vertical"], payload=0.5)
    simulate_landing(first, options=options)
    key = simulate_module._model_key(first)
    model = weakref.ref(
        simulate_module._shared_model(simulate_module._DEFAULT_ROBOT, key, options.control_rate)
    )
    for i in range(simulate_module._INDEX_CACHE_SIZE + 2):
        simulate_landing(dataclasses.replace(first, payload=1.0 + i), options=options)
    gc.collect()
    assert model() is None


@pytest.mark.skipif(
    mujoco_runtime.MJCB_TIME is None, reason="MuJoCo's library not found: the loop runs in Python"
)
@pytest.mark.parametrize("compiled", [True, False])
def test_mujoco_profiler_timer_is_off_during_a_landing_and_restored_after(compiled: bool) -> None:
    """The landing's steps are counted in its data's timer but not timed (``mjcb_time`` null while it
    runs); afterwards the bindings' clock is back, so the same data's next step is timed (the
    integrator's timer: the loop runs ``mj_step``'s sequence itself,
    ``accelerometer.make_accelerometer_lazy``, and the setup's ``mj_forward`` runs timed)."""
    clock = mujoco_runtime.MJCB_TIME.value
    assert clock is not None  # the bindings set it at import
    result = land(compiled, PAPER_CASES["vertical"], duration_after_touchdown=0.1)
    assert mujoco_runtime.MJCB_TIME.value == clock
    rate = simulate_module.SimulationOptions().control_rate
    model = simulate_module._shared_model(
        simulate_module._DEFAULT_ROBOT, simulate_module._model_key(result.conditions), rate
    )
    data = simulate_module._landing_data(model)
    advance = data.timer[int(mujoco.mjtTimer.mjTIMER_ADVANCE)]  # the integrator's, each step's alone
    assert advance.number >= result.t.size - 1 and advance.duration == 0.0
    mujoco.mj_step(model, data)
    assert advance.duration > 0.0


def test_the_profiler_timer_comes_back_after_nested_and_threaded_landings() -> None:
    """Landings on two threads at once: the timer is off until the last one ends, then restored."""
    clock = mujoco_runtime.MJCB_TIME.value
    seen = []

    def landing() -> None:
        with mujoco_runtime.profiler_timer_off():
            seen.append(mujoco_runtime.MJCB_TIME.value)
            simulate_landing(PAPER_CASES["vertical"], duration_after_touchdown=0.1)
            seen.append(mujoco_runtime.MJCB_TIME.value)

    threads = [threading.Thread(target=landing) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert seen == [None] * 4 and mujoco_runtime.MJCB_TIME.value == clock


def _make_eager(model: mujoco.MjModel) -> None:
    """``model``'s accelerometer MuJoCo's own sensor again (computed in every step)."""
    assert accelerometer.lazy_accelerometer(model) is not None
    accelerometer.make_accelerometer_eager(model)
    sensor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, accelerometer.ACCELEROMETER)
    assert model.sensor_type[sensor] == mujoco.mjtSensor.mjSENS_ACCELEROMETER
    assert model.sensor_needstage[sensor] == mujoco.mjtStage.mjSTAGE_ACC
    assert accelerometer.lazy_accelerometer(model) is None


def test_a_lazy_accelerometer_on_another_integrator_is_refused(monkeypatch) -> None:
    shared = simulate_module._shared_model

    def rk4(*args):
        model = copy.deepcopy(shared(*args))
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        return model

    monkeypatch.setattr(simulate_module, "_shared_model", rk4)
    with pytest.raises(ValueError, match="integrator = 1"):
        simulate_landing(**SHORT)


def _eager(monkeypatch) -> None:
    """Landings from here on with MuJoCo's own accelerometer computed in every step (no lazy one)."""
    monkeypatch.setattr(simulate_module, "make_accelerometer_lazy", lambda model: False)
    simulate_module._shared_model.cache_clear()


LAZY_CASES = [
    (PAPER_CASES["vertical"], {"duration_after_touchdown": 0.3}),
    (PAPER_CASES["parabolic"], {"duration_after_touchdown": 0.3, "start": "release"}),
    (PAPER_CASES["vertical"], {"duration_after_touchdown": 0.2, "imu_rate": 4000.0}),  # a sample every tick
    (PAPER_CASES["vertical"], {"duration_after_touchdown": 0.2, "imu_rate": 1000.0}),
]


@pytest.mark.parametrize("compiled", [True, False])
def test_the_lazy_accelerometer_lands_as_mujocos_own_bit_for_bit(monkeypatch, compiled: bool) -> None:
    """The flight model's accelerometer, filled by the loop on the steps before an IMU sample only, gives
    every landing bit for bit as MuJoCo's sensor computed in every step: perfect and imperfect sensors
    (noise, bias, latency), IMU rates that do and do not divide the control rate, both start modes."""
    import dataclasses

    from fllwr_gym.fllwr.params.faults import Faults

    noisy = Faults(imu_noise=0.0035, imu_accel_noise=0.05, imu_accel_bias=0.02, latency=0.002)
    cases = [
        *LAZY_CASES,
        (dataclasses.replace(PAPER_CASES["vertical"], faults=noisy), {"duration_after_touchdown": 0.3}),
    ]
    model = simulate_module._shared_model(
        simulate_module._DEFAULT_ROBOT, simulate_module._model_key(cases[0][0]), 4000.0
    )
    assert accelerometer.lazy_accelerometer(model) is not None
    lazy = [land(compiled, conditions, **options) for conditions, options in cases]
    _eager(monkeypatch)
    assert accelerometer.lazy_accelerometer(simulate_module.landing_model(cases[0][0])) is None
    for (conditions, options), first in zip(cases, lazy, strict=True):
        assert_same_landing(first, land(compiled, conditions, **options))
    simulate_module._shared_model.cache_clear()


def test_the_lazy_accelerometer_reads_as_mujocos_sensor() -> None:
    """On a landing's states, accelerometer_into gives the sensor's reading of the same forward state."""
    conditions = PAPER_CASES["vertical"]
    result = simulate_landing(conditions, duration_after_touchdown=0.3)
    lazy_model = simulate_module.landing_model(conditions)
    _, address = accelerometer.lazy_accelerometer(lazy_model)
    eager_model = simulate_module.landing_model(conditions)
    _make_eager(eager_model)
    lazy, eager = mujoco.MjData(lazy_model), mujoco.MjData(eager_model)
    rows = np.linspace(0, result.t.size - 1, 40).astype(int)
    readings = []
    for row in rows:
        for data, model in ((lazy, lazy_model), (eager, eager_model)):
            data.qpos[:] = result.qpos[row]
            data.qvel[:] = 0.1 * np.sin(np.arange(model.nv) + row)  # a moving state, contacts and all
            mujoco.mj_forward(model, data)
        accelerometer.accelerometer_into(lazy_model, lazy)
        np.testing.assert_array_equal(
            lazy.sensordata[address : address + 3], eager.sensordata[address : address + 3]
        )
        readings.append(eager.sensordata[address : address + 3].copy())
    assert np.ptp(np.array(readings), axis=0).min() > 0.0  # the readings vary: the test compares something


def _in_pieces(ticks: int, conditions, options, compiled: bool):
    """The landing of ``simulate_landing(conditions, **options)`` advanced ``ticks`` control ticks at a
    time, in an MjData of its own."""
    with contextlib.nullcontext() if compiled else loop.python_loop():
        landing = simulate_module.prepare_landing(conditions, own_data=True, **options)
    assert landing.loop.compiled is compiled
    pieces = 0
    while landing.advance(ticks) == loop.GO_ON:
        pieces += 1
        assert landing.ticks == pieces * ticks
    assert pieces > 1 and landing.ended
    return landing.finish()


@pytest.mark.parametrize(
    ("conditions", "options"),
    [
        (PAPER_CASES["vertical"], {"early_stop": False, "duration_after_touchdown": 0.4}),
        (PAPER_CASES["parabolic"], {"start": "release", **SHORT}),
        (DescentConditions(vertical_velocity=-6.0, pitch=0.4), SHORT),  # tips over or hits the body
    ],
)
@pytest.mark.parametrize("compiled", [True, False])
def test_a_landing_advanced_in_pieces_is_the_uninterrupted_landing_bit_for_bit(
    conditions, options, compiled: bool
) -> None:
    whole = land(compiled, conditions, **options)
    for ticks in (1, 37, 40) if compiled else (1, 37):  # 37 divides no window; 40: the env's agent step
        assert_same_landing(_in_pieces(ticks, conditions, options, compiled), whole)


def test_a_prepared_landing_finishes_only_once_stopped() -> None:
    landing = simulate_module.prepare_landing(own_data=True, **SHORT)
    assert landing.advance(10) == loop.GO_ON and landing.ticks == 10 and not landing.ended
    with pytest.raises(ValueError, match="advance it to its stop"):
        landing.finish()
    stop = landing.advance(landing.max_steps + 1)
    assert landing.ended and landing.advance(5) == stop
    assert landing.finish() is landing.finish()
