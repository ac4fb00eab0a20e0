"""Touchdown detection and compliance switching wherever a search goes (no early touchdowns at low
K0, no negative stiffness from chained switches)."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evaluate.touchdown_grid import CI_DESCENTS, TERRAINS, summary, touchdown_grid
from fllwr_gym.fllwr.controller.compliance_planning import CoefficientSwitch, bounded_start_rate
from fllwr_gym.fllwr.params import BASELINE_PARAMS, ComplianceParams, DescentConditions
from fllwr_gym.fllwr.simulation.simulate import simulate_landing
from fllwr_gym.provenance import param_info


def test_touchdown_is_never_early_and_at_most_one_tick_late_over_the_grid():
    """8 terrains × K0 0-5000 × B0 0-200 × transition 1 at both ends × v_z −1 and −3 m/s (3072 legs)."""
    rows = touchdown_grid(CI_DESCENTS)
    counts = summary(rows)
    assert counts["legs"] == len(TERRAINS) * len(CI_DESCENTS) * 6 * 4 * 2 * 4
    bad = [r for r in rows if not (r.ticks_after_contact == 1.0)]
    assert not bad, (counts, bad[:3])


def test_the_papers_virtual_force_detector_fires_early():
    """Why it is not the default: on the 0.2 rad slope, aerial legs swung by the body pass its threshold
    in the air, soft ones (low K0) first."""
    rows = touchdown_grid(
        CI_DESCENTS[:1], {"slope 0.2 rad": TERRAINS["slope 0.2 rad"]}, detector="virtual_force"
    )
    early = [r for r in rows if r.ticks_after_contact < 0]
    assert any(r.k0 <= 100.0 for r in early)
    assert min(r.ticks_after_contact for r in early) < -100  # tens of milliseconds


def test_slow_touchdowns_start_and_are_detected():
    """|v_z| below √(2 g · 2 mm) used to raise a math domain error in the touchdown start."""
    for vz in (-0.05, -0.08):
        result = simulate_landing(DescentConditions(vertical_velocity=vz), duration_after_touchdown=0.5)
        assert result.metrics["touchdown_velocity"] == pytest.approx(vz, abs=0.01)
        assert np.isfinite(result.touchdown_detected).all(), result.touchdown_detected


@pytest.mark.parametrize(
    "start, end, duration", [(985.0, 0.0, 0.002), (0.0, 153.7, 0.05), (10.4, 243.7, 0.06)]
)
@pytest.mark.parametrize("rate", [-1e6, -1e3, 0.0, 1e3, 1e6])
def test_a_switch_with_a_bounded_start_rate_stays_between_its_ends(start, end, duration, rate):
    switch = CoefficientSwitch(
        t0=0.0,
        duration=duration,
        start=start,
        end=end,
        start_rate=bounded_start_rate(start, end, duration, rate),
    )
    values = np.array([switch.value(t) for t in np.linspace(-0.1 * duration, 1.1 * duration, 2001)])
    assert values.min() >= min(start, end) - 1e-9 and values.max() <= max(start, end) + 1e-9
    if 0.0 <= rate * (end - start) and abs(rate) * duration / 3.0 <= abs(end - start):
        assert switch.start_rate == rate  # an inherited rate that fits is kept: the switch stays smooth


def _range(name):
    info = param_info(ComplianceParams, name)
    return info.low, info.high


terrain_strategy = st.builds(
    lambda slope, direction, offsets, density, seed, roll, pitch, vz: DescentConditions(
        slope=slope,
        slope_direction=direction,
        foot_offsets=offsets,
        rock_density=density,
        rock_size=0.2,
        terrain_seed=seed,
        roll=roll,
        pitch=pitch,
        vertical_velocity=vz,
    ),
    slope=st.floats(0.0, 0.25),
    direction=st.floats(-math.pi, math.pi),
    offsets=st.tuples(*[st.sampled_from([0.0, 0.0, 0.01, 0.05, 0.12])] * 4),
    density=st.sampled_from([0.0, 0.0, 3.0, 8.0]),
    seed=st.integers(0, 1000),
    roll=st.floats(-0.1, 0.1),
    pitch=st.floats(-0.1, 0.1),
    vz=st.floats(-3.0, -1.0),
)
params_strategy = st.builds(
    lambda k0, b0, k2, b2, b3, t1, t2, t3s, t3: dataclasses.replace(
        BASELINE_PARAMS,
        k0=k0,
        b0=b0,
        k2=k2,
        b2=b2,
        b3=b3,
        transition1_duration=t1,
        transition2_duration=t2,
        transition3_start=t3s,
        transition3_duration=t3,
    ),
    k0=st.floats(*_range("k0")),
    b0=st.floats(*_range("b0")),
    k2=st.floats(*_range("k2")),
    b2=st.floats(*_range("b2")),
    b3=st.floats(*_range("b3")),
    t1=st.floats(*_range("transition1_duration")),
    t2=st.floats(*_range("transition2_duration")),
    t3s=st.floats(*_range("transition3_start")),
    t3=st.floats(*_range("transition3_duration")),
)


def _between(values, start, end):
    low, high = min(start, end), max(start, end)
    return bool(
        np.all(values >= low - 1e-9 * max(1.0, high)) and np.all(values <= high + 1e-9 * max(1.0, high))
    )


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(conditions=terrain_strategy, params=params_strategy)
def test_switching_never_leaves_the_interval_it_switches_across(conditions, params):
    """Each leg's commanded stiffness and damping, between two of its switches, stay between the value the
    switch started from and its target (so never negative), on random terrain with random parameters."""
    result = simulate_landing(conditions, params, duration_after_touchdown=1.0)
    # Row r holds tick r's commands; tick r ran at the time the loop showed it, the previous row's time.
    tick_times = np.concatenate([[0.0], result.t[:-1]])

    def row(time):
        """The first tick at or after ``time``: where the controller's ``t >= time`` test first held."""
        return int(np.searchsorted(tick_times, time, side="left"))

    full = result.metrics["full_support_time"]
    third = full + params.transition3_start if full >= 0 else math.inf  # the controller's own float sum
    for leg in range(4):
        k, b = result.stiffness[:, leg], result.damping[:, leg]
        assert k.min() >= 0.0 and b.min() >= 0.0
        touchdown = result.touchdown_detected[leg]
        if not np.isfinite(touchdown):
            assert np.all(k == params.k0) and np.all(b == params.b0)
            continue
        a = row(touchdown)
        assert np.all(k[:a] == params.k0) and np.all(b[:a] == params.b0)
        z = row(full) if full >= 0 else len(k)
        assert _between(k[a:z], params.k0, 0.0) and _between(b[a:z], params.b0, 0.0)
        if full < 0:
            continue
        w = min(row(third), len(k)) if math.isfinite(third) else len(k)
        assert _between(k[z:], k[z], params.k2), (leg, k[z], params.k2, k[z:].min(), k[z:].max())
        assert _between(b[z:w], b[z], params.b2)
        if w < len(b):
            assert _between(b[w:], b[w], params.b3)
