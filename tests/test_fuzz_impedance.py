"""Property-based fuzz of the impedance lander (seed 001), as ``tests/test_fuzz.py`` fuzzes the FLLWR's.

Over ``ImpedanceConditions``, ``ImpedanceParams``, ``SimOptions``, ``Criteria``, the lander
(``LegParams`` or ``TripodParams``) and the env's actions, at, inside and beyond their ranges and of the
wrong type: every call either raises the documented error (``ValueError`` or ``TypeError`` naming the
field) or returns finite metrics, every key of ``METRIC_KEYS``, a ``failure_reason`` of the documented
kinds (:data:`REASONS`) and a ``success`` that agrees with it and with the two constraints. Landings are
bounded: ``MAX_SIMULATED_STEPS`` is lowered to :data:`STEP_BOUND` here, so a longer landing must be
refused up front (naming its fields), never run.

The CI profile (default) runs a few seconds; ``FLLWR_FUZZ_PROFILE=long FLLWR_FUZZ_EXAMPLES=2000`` runs
longer and ``FLLWR_FUZZ_REPORT`` writes the counts (also printed at the end of the run).
"""

from __future__ import annotations

import collections
import dataclasses
import math
import os
from typing import Any

import pytest
from fuzz_strategies import env_actions
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fllwr_gym.impedance_leg.params as impedance_params
import fllwr_gym.impedance_leg.simulate as impedance_simulate
from fllwr_gym.envs.impedance_leg import ImpedanceLegLandingEnv
from fllwr_gym.impedance_leg import (
    CASE_A,
    PAPER_CONDITIONS,
    Criteria,
    ImpedanceConditions,
    ImpedanceParams,
    LegParams,
    SimOptions,
    TripodParams,
    simulate_impedance_landing,
)
from fllwr_gym.impedance_leg.simulate import METRIC_KEYS
from fllwr_gym.provenance import param_info

LONG = os.environ.get("FLLWR_FUZZ_PROFILE", "ci") == "long"
PROFILE = settings(
    max_examples=int(os.environ.get("FLLWR_FUZZ_EXAMPLES", "1000")) if LONG else 700,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    derandomize=not LONG,
)
STEP_BOUND = 8000
"""``MAX_SIMULATED_STEPS`` in this fuzz: what a landing may take at most (a few tenths of a second)."""
REASONS = ("", "singular leg: ", "singular dynamics: ", "diverged: ", "collapsed: ", "no touchdown")
"""The failure reasons' kinds (``fllwr_gym.impedance_leg.simulate``): none, or one of these prefixes."""
COUNTS: collections.Counter[str] = collections.Counter()

WRONG_TYPES = st.sampled_from([None, "1.0", True, 1j, [1.0]])


@pytest.fixture(autouse=True)
def _bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    for module in (impedance_params, impedance_simulate):
        monkeypatch.setattr(module, "MAX_SIMULATED_STEPS", STEP_BOUND)


def _numbers(low: float | None, high: float | None, positive: bool, scale: float) -> st.SearchStrategy[Any]:
    """A real field's values: inside the range (near ``scale`` where it is open), at its ends, beyond them,
    non-finite, of the wrong type."""
    lo = (0.0 if high is None or high > 0.0 else high - 2.0 * scale) if low is None else low
    hi = lo + 2.0 * scale if high is None else high
    span = max(hi - lo, 1e-3)
    inside = st.floats(lo, hi, allow_nan=False, exclude_min=positive)
    ends = st.sampled_from([v for v in (low, high) if v is not None and not (positive and v == low)] or [lo])
    beyond = st.sampled_from([lo - 0.01 * span, hi + 0.01 * span, lo - 10 * span, hi + 10 * span, -1.0])
    special = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, 0.0])
    bad = st.one_of(beyond, special, WRONG_TYPES)
    return st.one_of(*[inside] * 12, ends, ends, bad)


def _field_values(cls: type, name: str, default: float) -> st.SearchStrategy[Any]:
    info = param_info(cls, name)
    return _numbers(info.low, info.high, not info.low_inclusive, max(abs(default), 1.0))


def _changes(cls: type, most: int, skip: tuple[str, ...] = ()) -> st.SearchStrategy[dict[str, Any]]:
    fields = {f.name: f.default for f in dataclasses.fields(cls) if f.name not in skip}
    return st.lists(st.sampled_from(sorted(fields)), max_size=most, unique=True).flatmap(
        lambda chosen: st.fixed_dictionaries({n: _field_values(cls, n, fields[n]) for n in chosen})
    )


VALID_OPTIONS = {
    "timestep": [5.0e-4, 1.0e-3, 2.0e-3, 0.01],
    "window": [0.05, 0.2, 0.5, 1.5],
    "start_clearance": [0.01, 0.001, 0.05],
    "ground_law": ["kelvin_voigt", "contact"],
    "flight_cutoff": [1.0, 0.05],
    "max_body_drop": [0.8, 0.05],
}
BAD_OPTIONS = {
    "timestep": [0.0, -1e-3, math.nan, 0.02, "1e-3", 1e-7],
    "window": [0.0, -1.0, math.inf, 1e9, None],
    "start_clearance": [0.0, -0.01, math.nan],
    "ground_law": ["bogus", None, 1],
    "flight_cutoff": [0.0, math.inf],
    "max_body_drop": [-1.0, True],
}
OPTIONS = st.tuples(
    st.fixed_dictionaries({name: st.sampled_from(values) for name, values in VALID_OPTIONS.items()}),
    st.one_of(
        *[st.none()] * 5,
        st.sampled_from(sorted(BAD_OPTIONS)).flatmap(
            lambda name: st.tuples(st.just(name), st.sampled_from(BAD_OPTIONS[name]))
        ),
    ),
).map(lambda pair: {**pair[0], **dict([pair[1]] if pair[1] else [])})
LANDERS = st.sampled_from(["leg", "leg", "leg", "tripod", "tripod", "not a lander"])


def _count_error(error: Exception, names: Any, test: str) -> None:
    """A documented error: ValueError/TypeError whose message names one of the changed fields."""
    assert isinstance(error, ValueError | TypeError), repr(error)
    message = str(error)
    assert any(name in message for name in names), (names, message)
    COUNTS[f"{test}_error_{type(error).__name__}"] += 1


def _check_metrics(metrics: dict[str, Any], steps: int, test: str) -> None:
    assert set(metrics) >= set(METRIC_KEYS), sorted(set(METRIC_KEYS) - set(metrics))
    for key, value in metrics.items():
        assert isinstance(value, float | int | bool | str | list), (key, value)
        if isinstance(value, float):
            assert math.isfinite(value), (key, value)
    reason = metrics["failure_reason"]
    assert isinstance(reason, str) and (reason == "" or reason.startswith(REASONS[1:])), reason
    constraints_met = metrics["constraint_torque"] <= 0.0 and metrics["constraint_bounce"] <= 0.0
    assert metrics["success"] == (reason == "" and constraints_met), metrics
    assert steps <= STEP_BOUND + 2, steps
    COUNTS[f"{test}_landed"] += 1
    COUNTS[f"{test}_reason_{reason.split(':')[0] or 'none'}"] += 1
    COUNTS[f"{test}_success"] += bool(metrics["success"])


@PROFILE
@given(
    conditions=_changes(ImpedanceConditions, 3),
    params=_changes(ImpedanceParams, 3),
    leg=_changes(LegParams, 2),
    criteria=_changes(Criteria, 1),
    options=OPTIONS,
    lander=LANDERS,
)
def test_every_impedance_landing_raises_a_documented_error_or_lands_with_consistent_metrics(
    conditions: dict[str, Any],
    params: dict[str, Any],
    leg: dict[str, Any],
    criteria: dict[str, Any],
    options: dict[str, Any],
    lander: str,
) -> None:
    COUNTS["landing_examples"] += 1
    changed = [*conditions, *params, *leg, *criteria, *options, "lander"]
    try:
        leg_params = LegParams(**leg)
        built = (
            dataclasses.replace(PAPER_CONDITIONS, **conditions),
            dataclasses.replace(CASE_A, **params),
            {"leg": leg_params, "tripod": TripodParams(leg=leg_params)}.get(lander, 1.0),
            SimOptions(**options),
            Criteria(**criteria),
        )
    except Exception as error:  # the property: only the documented errors
        _count_error(error, changed, "landing")
        return
    try:
        result = simulate_impedance_landing(*built)  # type: ignore[arg-type]
    except Exception as error:
        _count_error(error, changed, "landing")
        return
    _check_metrics(result.metrics, len(result.t), "landing")


ENV = ImpedanceLegLandingEnv(options=SimOptions(window=0.5, timestep=1.0e-3))
TRIPOD_ENV = ImpedanceLegLandingEnv(lander=TripodParams(), options=SimOptions(window=0.3, timestep=2.0e-3))
N_ACTIONS = ENV.action_space.shape[0]
ACTIONS = env_actions(N_ACTIONS)


@settings(PROFILE, max_examples=max(PROFILE.max_examples // 3, 1))
@given(action=ACTIONS, seed=st.integers(0, 2**16), tripod=st.booleans())
def test_every_impedance_env_action_raises_a_documented_error_or_lands_with_consistent_metrics(
    action: Any, seed: int, tripod: bool
) -> None:
    COUNTS["env_examples"] += 1
    env = TRIPOD_ENV if tripod else ENV
    env.reset(seed=seed)
    try:
        _, reward, terminated, _, info = env.step(action)
    except Exception as error:
        _count_error(error, ["action"], "env")
        return
    assert terminated and math.isfinite(reward), (terminated, reward)
    metrics = {k: info[k] for k in METRIC_KEYS if k in info}
    assert set(metrics) == set(METRIC_KEYS), sorted(set(METRIC_KEYS) - set(metrics))
    _check_metrics(metrics, 0, "env")
