"""ParameterSpace: bounds from ComplianceParams' ranges, the centred action map both ways, validation."""

from __future__ import annotations

import dataclasses
import itertools
import math
import pickle

import numpy as np
import pytest

from fllwr_gym.parameter_space import DEFAULT_TUNED, LOG_DECADE, LogFloors, ParameterSpace
from fllwr_gym.params import BASELINE_PARAMS, ComplianceParams
from fllwr_gym.provenance import param_info


def test_bounds_come_from_the_field_ranges() -> None:
    space = ParameterSpace()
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
    space = ParameterSpace()
    action = space.to_action(BASELINE_PARAMS)
    assert action.dtype == np.float32
    assert np.array_equal(action, np.zeros(len(space), np.float32))  # the base is the centre a = 0
    assert space.to_params(action) == BASELINE_PARAMS  # every field bit for bit
    assert space.from_values(space.values(BASELINE_PARAMS)) == BASELINE_PARAMS


def test_ends_and_monotonic() -> None:
    space = ParameterSpace()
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
    space = ParameterSpace()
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
    space = ParameterSpace(names=("b2", "k0"), base=base)
    params = space.to_params(np.array([0.5, -0.5], np.float32))
    changed = {f.name for f in dataclasses.fields(base) if getattr(params, f.name) != getattr(base, f.name)}
    assert changed == {"b2", "k0"}
    assert list(space.values(params)) == ["b2", "k0"]
    assert params.k0 < base.k0 < params.k0 * 10 and params.b2 > base.b2


def test_ranges_narrow_and_open_fields() -> None:
    space = ParameterSpace(
        names=("k0", "kp_height"), ranges={"k0": (500.0, 2000.0), "kp_height": (10.0, 1000.0)}
    )
    assert space.bounds("k0") == (500.0, 2000.0, False)  # a factor 4: linear
    assert space.bounds("kp_height") == (10.0, 1000.0, True)
    assert space.to_params(np.ones(2, np.float32)).k0 == 2000.0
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
        ParameterSpace(**kwargs)


def test_bad_actions_and_values_raise() -> None:
    space = ParameterSpace()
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
