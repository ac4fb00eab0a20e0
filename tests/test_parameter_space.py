"""ParameterSpace, the one parameter box of both systems: bounds from the ``param`` declarations (the
FLLWR's ``ComplianceParams`` ranges, the impedance lander's ``ImpedanceBounds``), both action maps both
ways, the per-field options, validation."""

from __future__ import annotations

import dataclasses
import itertools
import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fllwr_gym.fllwr.params import BASELINE_PARAMS, ComplianceParams
from fllwr_gym.fllwr.spaces import DEFAULT_TUNED, LogFloors, compliance_space
from fllwr_gym.impedance_leg.params import CASE_A, CASE_B, ImpedanceBounds, ImpedanceParams
from fllwr_gym.impedance_leg.spaces import (
    ACTION_TOLERANCE,
    BOUND_OF_PARAM,
    PARAM_NAMES,
    ImpedanceSpace,
    impedance_space,
)
from fllwr_gym.parameter_space import LOG_DECADE, ParameterSpace
from fllwr_gym.provenance import param_info
from fllwr_gym.registry import get_system
from fllwr_gym.task import BoxParameterSpace


def test_bounds_come_from_the_field_ranges() -> None:
    space = compliance_space()
    floors = LogFloors()
    assert space.names == DEFAULT_TUNED and len(space) == len(DEFAULT_TUNED)
    for name in DEFAULT_TUNED:
        info = param_info(ComplianceParams, name)
        low, high, log = space.bounds(name)
        assert high == info.high
        if name in ("k0", "k2"):
            assert info.low == 0.0 and low == floors.stiffness
        elif name in ("b0", "b2", "b3"):
            assert info.low == 0.0 and low == floors.damping
        else:
            assert low == info.low
        assert log == (low > 0.0 and high / low >= LOG_DECADE)
    assert space.bounds("transition1_duration")[2] and space.bounds("compression_duration")[2]
    assert not space.bounds("compression")[2] and not space.bounds("transition3_start")[2]


def test_baseline_round_trips_exactly_through_float32() -> None:
    space = compliance_space()
    action = space.to_action(BASELINE_PARAMS)
    assert action.dtype == np.float32
    assert np.array_equal(action, np.zeros(len(space), np.float32))  # the base is the centre a = 0
    assert space.to_params(action) == BASELINE_PARAMS  # every field bit for bit
    assert space.from_values(space.values(BASELINE_PARAMS)) == BASELINE_PARAMS


def test_ends_and_monotonic() -> None:
    space = compliance_space()
    lo, hi = space.to_params(-np.ones(len(space))), space.to_params(np.ones(len(space)))
    grid = [space.to_params(np.full(len(space), x)) for x in np.linspace(-1.0, 1.0, 9)]
    for name in space.names:
        low, high, _ = space.bounds(name)
        assert getattr(lo, name) == pytest.approx(low, rel=1e-14, abs=1e-15)
        assert getattr(hi, name) == pytest.approx(high, rel=1e-14, abs=1e-15)
        column = [getattr(p, name) for p in grid]
        assert all(a < b for a, b in itertools.pairwise(column)), name
    # Log-scaled: equal action steps are equal ratios on each side of the centre.
    k = [space.to_params(np.full(len(space), x)).k0 for x in (0.25, 0.5, 0.75)]
    assert k[1] / k[0] == pytest.approx(k[2] / k[1], rel=1e-12)


def test_float32_actions_round_trip_and_params_within_float32_resolution() -> None:
    space = compliance_space()
    rng = np.random.default_rng(7)
    actions = rng.uniform(-1.0, 1.0, (200, len(space))).astype(np.float32)
    assert np.abs(actions).min() > 1e-6  # the claim holds where float32 spacing exceeds float64 noise
    for a in actions:
        params = space.to_params(a)
        assert np.array_equal(space.to_action(params), a)
        np.testing.assert_allclose(space.unit_action(params), a.astype(np.float64), rtol=0, atol=1e-14)
    # Parameters → float32 action → parameters: off by at most the float32 step of the action.
    for params in (ComplianceParams(), space.to_params(actions[0])):
        back = space.to_params(space.to_action(params))
        x = space.unit_action(params)
        for i, name in enumerate(space.names):
            low, high, log = space.bounds(name)
            centre = getattr(space.base, name)
            side = high if x[i] >= 0 else low
            step = float(np.spacing(np.float32(abs(x[i]))))  # float32 rounding moves a by <= step / 2
            v = getattr(params, name)
            slope = v * abs(math.log(side / centre)) if log else abs(side - centre)
            assert abs(getattr(back, name) - v) <= slope * step * 0.5 * (1 + 1e-9) + 1e-15 * abs(v), name


def test_subset_space_keeps_the_rest_at_base() -> None:
    base = ComplianceParams()
    space = compliance_space(names=("b2", "k0"), base=base)
    params = space.to_params(np.array([0.5, -0.5], np.float32))
    changed = {f.name for f in dataclasses.fields(base) if getattr(params, f.name) != getattr(base, f.name)}
    assert changed == {"b2", "k0"}
    assert list(space.values(params)) == ["b2", "k0"]
    assert params.k0 < base.k0 < params.k0 * 10 and params.b2 > base.b2


def test_ranges_narrow_and_open_fields() -> None:
    space = compliance_space(
        names=("k0", "kp_height"), ranges={"k0": (300.0, 1200.0), "kp_height": (1.0, 1000.0)}
    )
    assert space.bounds("k0") == (300.0, 1200.0, False)  # a factor 4: linear
    assert space.bounds("kp_height") == (1.0, 1000.0, True)
    assert space.to_params(np.ones(2, np.float32)).k0 == 1200.0
    assert hash(space) == hash(pickle.loads(pickle.dumps(space)))
    assert pickle.loads(pickle.dumps(space)) == space


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"names": ("k0", "kk")}, "'kk'"),
        ({"names": ("k0", "k0")}, "repeats"),
        ({"names": ()}, "at least one"),
        ({"names": "k0"}, "sequence"),
        ({"names": ("kp_height",)}, "kp_height has no bounded range"),
        ({"names": ("k0",), "ranges": {"b0": (1.0, 2.0)}}, "'b0', which is not tuned"),
        ({"names": ("k0",), "ranges": {"k0": (100.0, 9000.0)}}, "admissible"),
        ({"names": ("k0",), "ranges": {"k0": (2000.0, 1000.0)}}, "low < high"),
        ({"names": ("compression",), "base": ComplianceParams(compression=0.0)}, "base.compression"),
        ({"base": "baseline"}, "ComplianceParams"),
    ],
)
def test_bad_space_raises(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        compliance_space(**kwargs)


def test_bad_actions_and_values_raise() -> None:
    space = compliance_space()
    n = len(space)
    bad = np.zeros(n)
    bad[1] = np.nan
    with pytest.raises(ValueError, match=r"action\[1\] \(b0\) must be finite"):
        space.to_params(bad)
    bad[1] = -np.inf
    with pytest.raises(ValueError, match=r"action\[1\] \(b0\) must be finite"):
        space.to_params(bad)
    bad[1], bad[9] = 0.0, 1.0001
    with pytest.raises(ValueError, match=r"action\[9\] \(compression\) must lie in \[-1, 1\]"):
        space.to_params(bad)
    with pytest.raises(ValueError, match="shape"):
        space.to_params(np.zeros(n - 1))
    with pytest.raises(ValueError, match="shape"):
        space.to_params(np.zeros((1, n)))
    with pytest.raises(ValueError, match="k0"):
        space.to_action(dataclasses.replace(BASELINE_PARAMS, k0=0.0))  # below the log floor
    with pytest.raises(ValueError, match="'kp_height' is not a tuned"):
        space.from_values({"kp_height": 1.0})
    with pytest.raises(ValueError, match=r"b3 = 400\.0 lies outside"):
        space.from_values({"b3": 400.0})
    with pytest.raises(ValueError, match="b3 must be finite"):
        space.from_values({"b3": math.nan})
    with pytest.raises(ValueError, match="'x' is not a tuned"):
        space.bounds("x")
    with pytest.raises(ValueError, match="ComplianceParams"):
        space.values({"k0": 1.0})  # type: ignore[arg-type]


# --- both systems: one class ------------------------------------------------------------------------


def _declared_default(cls: type, name: str) -> object:
    """The default of field ``name`` as its ``param(...)`` declaration gives it."""
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    return f.default_factory() if f.default is dataclasses.MISSING else f.default  # type: ignore[misc]


def test_both_systems_build_the_one_class() -> None:
    fllwr, leg, tripod = (get_system(n) for n in ("fllwr", "impedance-leg", "impedance-tripod"))
    spaces = [
        fllwr.space(DEFAULT_TUNED, BASELINE_PARAMS),
        leg.space(PARAM_NAMES, CASE_A),
        tripod.space(("k_fy", "b_fy"), CASE_B),
        ImpedanceSpace(PARAM_NAMES),  # the former class's name: the same space
    ]
    for space in spaces:
        assert type(space) is ParameterSpace
        assert isinstance(space, BoxParameterSpace)
    assert spaces[3] == impedance_space() == spaces[1]
    assert (spaces[0].centre, spaces[1].centre) == ("base", "range")


def test_impedance_bounds_come_from_the_impedance_bounds_declarations() -> None:
    space = impedance_space()
    assert space.names == PARAM_NAMES == tuple(f.name for f in dataclasses.fields(ImpedanceParams))
    for name in PARAM_NAMES:
        kind = BOUND_OF_PARAM[name]
        info = param_info(ImpedanceBounds, kind)
        assert name in info.doc  # "range of m_fx and m_fy"
        low, high = _declared_default(ImpedanceBounds, kind)  # type: ignore[misc]
        assert space.bounds(name) == (low, high, True)  # log-scaled whatever the ratio
        admissible = param_info(ImpedanceParams, name)
        assert admissible.low is not None and admissible.low <= low and admissible.high is None
    narrow = impedance_space(("m_fx", "k_fy"), CASE_A, ImpedanceBounds(mass=(5.0, 20.0)))
    assert narrow.bounds("m_fx") == (5.0, 20.0, True)  # a factor 4, still log (the decade rule is off)
    assert narrow.bounds("k_fy") == (*_declared_default(ImpedanceBounds, "stiffness"), True)  # type: ignore[misc]
    assert narrow.ranges == (("k_fy", *narrow.bounds("k_fy")[:2]), ("m_fx", 5.0, 20.0))  # sorted


def test_fllwr_ranges_are_the_declarations() -> None:
    space = compliance_space(tuple(n for n in DEFAULT_TUNED if n not in LogFloors().by_field()))
    for name in space.names:
        info = param_info(ComplianceParams, name)
        assert space.bounds(name)[:2] == (info.low, info.high)
    floors = {f.name: _declared_default(LogFloors, f.name) for f in dataclasses.fields(LogFloors)}
    gains = compliance_space(("k0", "b3"))
    assert gains.bounds("k0")[0] == floors["stiffness"] and gains.bounds("b3")[0] == floors["damping"]


_SPACES = {
    "fllwr": compliance_space(),
    "fllwr-subset": compliance_space(
        names=("b2", "k0", "compression", "kp_height"),
        ranges={"k0": (300.0, 1200.0), "kp_height": (1.0, 1000.0)},
    ),
    "impedance": impedance_space(),
    "impedance-subset": impedance_space(
        ("k_fy", "m_fx", "b_fy"), CASE_B, ImpedanceBounds(mass=(3.0, 70.0), damping=(2.5, 7000.0))
    ),
}


@pytest.mark.parametrize("key", list(_SPACES))
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_actions_round_trip_through_params(key: str, data: st.DataObject) -> None:
    """Any action in [−1, 1]ⁿ: to_params lands inside the bounds, keeps the untuned fields at base, and
    to_action gives the action back (float64: to rounding; float32: to the float32 step)."""
    space = _SPACES[key]
    n = len(space)
    action = np.array(data.draw(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n)), np.float64)
    params = space.to_params(action)
    assert type(params) is type(space.base)
    for f in dataclasses.fields(params):
        if f.name not in space.names:
            assert getattr(params, f.name) == getattr(space.base, f.name)
    for name, value in space.values(params).items():
        low, high, _ = space.bounds(name)
        assert low <= value <= high
    np.testing.assert_allclose(space.unit_action(params), action, rtol=0, atol=1e-12)
    back = space.to_action(params)
    assert back.dtype == np.float32
    np.testing.assert_allclose(back, action, rtol=0, atol=float(np.spacing(np.float32(1.0))))
    # Through the float32 action space: the landed set moves by at most float32 resolution (relative
    # for a log-scaled field, of the range's width for a linear one).
    again = space.values(space.to_params(back))
    for name, value in space.values(params).items():
        low, high, log = space.bounds(name)
        assert abs(again[name] - value) <= 1e-6 * (value if log else high - low), name
    assert space.from_values(space.values(params)) == params


@pytest.mark.parametrize("key", list(_SPACES))
@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_float32_actions_round_trip_exactly(key: str, data: st.DataObject) -> None:
    """A float32 action away from 0 → parameters → float32 action is the same action, bit for bit."""
    space = _SPACES[key]
    n = len(space)
    small = float(np.float32(1e-4))
    component = st.floats(small, 1.0, width=32) | st.floats(-1.0, -small, width=32)
    action = np.array(data.draw(st.lists(component, min_size=n, max_size=n)), np.float32)
    assert np.array_equal(space.to_action(space.to_params(action)), action)


def test_the_maps_differ_only_by_the_centre_option() -> None:
    base_centred = dataclasses.replace(impedance_space(), centre="base", tolerance=0.0)
    action = np.zeros(len(PARAM_NAMES))
    assert base_centred.to_params(action) == CASE_A  # a = 0 is the base
    middle = impedance_space().to_params(action)  # a = 0 is the range's geometric middle
    for name in PARAM_NAMES:
        low, high, _ = impedance_space().bounds(name)
        assert getattr(middle, name) == pytest.approx(math.sqrt(low * high), rel=1e-14)
    assert impedance_space().table().splitlines()[0].split("|")[4].strip() == "Centre (a = 0)"


def test_per_field_options() -> None:
    linear = compliance_space(("k0", "transition1_duration"), log={"transition1_duration": False})
    assert linear.bounds("transition1_duration")[2] is False and linear.bounds("k0")[2] is True
    assert linear.log == (("transition1_duration", False),)
    forced = compliance_space(("k0",), ranges={"k0": (300.0, 1200.0)}, log=True)  # a factor 4: log anyway
    assert forced.bounds("k0") == (300.0, 1200.0, True)
    k0 = BASELINE_PARAMS.k0
    assert forced.to_params(np.array([0.5])).k0 == pytest.approx(k0 * (1200.0 / k0) ** 0.5, rel=1e-14)
    floored = compliance_space(("k0", "b0"), floors={"k0": 100.0, "b0": 0.1, "k2": 5.0})
    assert floored.bounds("k0")[0] == 100.0 and floored.bounds("b0")[0] == 0.1
    assert floored.floors == (("b0", 0.1), ("k0", 100.0), ("k2", 5.0))
    for space in (linear, floored, impedance_space(("b_fx",), CASE_B)):
        assert dataclasses.replace(space) == space  # the stored forms validate again
        assert pickle.loads(pickle.dumps(space)) == space and hash(space) == hash(dataclasses.replace(space))
    with pytest.raises(ValueError, match="cannot be log-scaled"):
        compliance_space(("k0",), floors={}, log=True)  # the range reaches 0 without a floor
    with pytest.raises(ValueError, match="'b0', which is not tuned"):
        compliance_space(("k0",), log={"b0": True})
    with pytest.raises(ValueError, match="centre"):
        compliance_space(centre="middle")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="tolerance"):
        compliance_space(tolerance=-1.0)
    with pytest.raises(ValueError, match="floors"):
        compliance_space(floors={"k0": 0.0})


def test_tolerance_and_base_checks_follow_the_options() -> None:
    imp, fllwr = impedance_space(), compliance_space()
    near = np.full(len(imp), 1.0 + 0.5 * ACTION_TOLERANCE)
    assert imp.to_params(near) == imp.to_params(np.ones(len(imp)))  # clipped
    with pytest.raises(ValueError, match=r"action\[0\] \(m_fx\) must lie in \[-1, 1\]"):
        imp.to_params(np.full(len(imp), 1.0 + 2.0 * ACTION_TOLERANCE))
    with pytest.raises(ValueError, match=r"must lie in \[-1, 1\]"):
        fllwr.to_params(np.full(len(fllwr), 1.0 + 0.5 * ACTION_TOLERANCE))
    at_the_end = dataclasses.replace(CASE_A, m_fx=ImpedanceBounds().mass[0])
    assert impedance_space(base=at_the_end).to_action(at_the_end)[0] == -1.0  # the range's end: allowed
    with pytest.raises(ValueError, match=r"base\.m_fx"):
        impedance_space(base=dataclasses.replace(CASE_A, m_fx=1000.0))
    with pytest.raises(ValueError, match="ImpedanceBounds"):
        impedance_space(bounds={"mass": (1.0, 2.0)})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="ImpedanceParams"):
        impedance_space(base=BASELINE_PARAMS)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="'k0' in the tuned names"):
        impedance_space(("k0",))
    with pytest.raises(ValueError, match="ImpedanceParams"):
        imp.to_action(BASELINE_PARAMS)  # type: ignore[arg-type]
