"""Property-based fuzz of the landing pipeline.

Over DescentConditions, ComplianceParams, SimulationOptions and env actions at, inside and beyond their
ranges (and of the wrong type): every call either raises the documented error (``ValueError`` or
``TypeError`` naming the field) or returns finite metrics whose ``success`` agrees with its
constraints (all ≤ 0, :func:`fllwr_gym.fllwr.objectives.landing_constraints`).

The CI profile (default) runs about a minute. A longer run:

    FLLWR_FUZZ_PROFILE=long FLLWR_FUZZ_EXAMPLES=2000 FLLWR_FUZZ_REPORT=fuzz.json \\
        python -m pytest -q tests/test_fuzz.py

writes the counts (examples, errors by kind, failures by reason) to ``FLLWR_FUZZ_REPORT``.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import os
from typing import Any

from fuzz_strategies import env_actions
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fllwr_gym import BASELINE_PARAMS, ComplianceParams, DescentConditions, simulate_landing
from fllwr_gym.envs.landing import FLLWRLandingEnv
from fllwr_gym.fllwr.objectives import landing_constraints
from fllwr_gym.fllwr.params.faults import Faults
from fllwr_gym.fllwr.simulation.options import MIN_DURATION_AFTER_TOUCHDOWN
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.provenance import param_info

settings.register_profile(
    "ci", max_examples=700, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
settings.register_profile(
    "long",
    max_examples=int(os.environ.get("FLLWR_FUZZ_EXAMPLES", "1000")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
PROFILE = settings.get_profile(os.environ.get("FLLWR_FUZZ_PROFILE", "ci"))
COUNTS: collections.Counter[str] = collections.Counter()

WRONG_TYPES = st.sampled_from([None, "1.0", True, 1j, [1.0]])


def _numbers(low: float | None, high: float | None, positive: bool) -> st.SearchStrategy[Any]:
    """Values of a real field: inside the range, at its ends, just beyond them, far beyond, non-finite."""
    lo = 0.0 if low is None else low
    hi = lo + 1.0e3 if high is None else high
    span = max(hi - lo, 1e-3)
    inside = st.floats(lo, hi, allow_nan=False, exclude_min=positive)
    ends = st.sampled_from([v for v in (lo, hi) if not (positive and v == lo)])
    beyond = st.sampled_from([lo - 0.01 * span, hi + 0.01 * span, lo - 10 * span, hi + 10 * span])
    special = st.sampled_from([math.nan, math.inf, -math.inf])
    bad = st.one_of(beyond, special, WRONG_TYPES)
    return st.one_of(inside, inside, inside, inside, inside, inside, ends, ends, bad)


def _field_values(cls: type, name: str) -> st.SearchStrategy[Any]:
    info = param_info(cls, name)
    positive = not info.low_inclusive
    if name == "terrain_seed":
        return st.one_of(st.integers(0, 2**31 - 1), st.sampled_from([-1, 2**31, 1.5, None, True]))
    if name == "faults":
        return st.sampled_from(
            [
                Faults(),
                Faults(latency=0.003, imu_noise=0.002, noise_seed=5),
                Faults().with_idu(2, "rocker", scale=0.0),
                Faults(encoder_counts=4096, torque_sensor_noise=0.25, velocity_error=-0.2),
                Faults(payload_com_offset=(0.05, -0.05, 0.0)).with_idu(1, "thigh", locked=True),
                None,
                1.0,
            ]
        )
    if name == "foot_offsets":
        element = _numbers(info.low, info.high, positive)
        return st.one_of(
            st.tuples(element, element, element, element),
            st.tuples(st.floats(0.0, 0.3), st.floats(0.0, 0.3), st.floats(0.0, 0.3), st.floats(0.0, 0.3)),
            st.sampled_from([(0.1, 0.1), [0.0] * 4, None]),
        )
    return _numbers(info.low, info.high, positive)


def _changes(cls: type, names: list[str], most: int) -> st.SearchStrategy[dict[str, Any]]:
    return st.lists(st.sampled_from(names), max_size=most, unique=True).flatmap(
        lambda chosen: st.fixed_dictionaries({name: _field_values(cls, name) for name in chosen})
    )


CONDITION_FIELDS = [f.name for f in dataclasses.fields(DescentConditions)]
PARAM_FIELDS = [f.name for f in dataclasses.fields(ComplianceParams)]
VALID_OPTIONS = {
    "start": ["touchdown", "touchdown", "release"],
    "duration_after_touchdown": [MIN_DURATION_AFTER_TOUCHDOWN, 0.15],
    "control_rate": [4000.0, 4000.0, 2000.0, 8000.0],
    "imu_rate": [500.0, 500.0, 100.0, 1000.0],
    "early_stop": [True],
    "solver": ["vtlsa", "vtlsa", "pinv", "nonnegative"],
    "touchdown_detector": ["impact", "impact", "virtual_force"],
}
BAD_OPTIONS = {
    "start": ["sideways", None],
    "duration_after_touchdown": [0.05, 61.0, math.nan, "0.1"],
    "control_rate": [1999.0, 2.0e5, math.inf, True],
    "imu_rate": [99.0, 1.0e6, 3000.0, None],
    "early_stop": ["no", 1],
    "solver": ["bogus"],
    "touchdown_detector": ["nope"],
}
OPTIONS = st.tuples(
    st.fixed_dictionaries({name: st.sampled_from(values) for name, values in VALID_OPTIONS.items()}),
    st.one_of(
        st.none(),
        st.none(),
        st.none(),
        st.sampled_from(sorted(BAD_OPTIONS)).flatmap(
            lambda name: st.tuples(st.just(name), st.sampled_from(BAD_OPTIONS[name]))
        ),
    ),
).map(lambda pair: {**pair[0], **dict([pair[1]] if pair[1] else [])})


def _count_error(error: Exception, names: Any) -> None:
    """A documented error: ValueError/TypeError whose message names one of the changed fields."""
    assert isinstance(error, ValueError | TypeError), repr(error)
    message = str(error)
    assert any(name in message for name in names), (names, message)
    COUNTS[f"error_{type(error).__name__}"] += 1


def _check_metrics(metrics: dict[str, Any]) -> None:
    for key, value in metrics.items():
        if isinstance(value, float):
            assert math.isfinite(value), (key, value)
    constraints = landing_constraints(metrics)
    assert metrics["success"] == all(v <= 0.0 for v in constraints.values()), (metrics, constraints)
    COUNTS["landed"] += 1
    COUNTS[f"reason_{metrics['failure_reason'] or 'success'}"] += 1


@PROFILE
@given(
    conditions=_changes(DescentConditions, CONDITION_FIELDS, 4),
    params=_changes(ComplianceParams, PARAM_FIELDS, 3),
    options=OPTIONS,
)
def test_every_landing_raises_a_documented_error_or_lands_with_consistent_metrics(
    conditions: dict[str, Any], params: dict[str, Any], options: dict[str, Any]
) -> None:
    COUNTS["examples"] += 1
    gravity = conditions.get("gravity")
    if options["start"] == "release" and isinstance(gravity, float) and 0.0 < gravity < 1.0:
        conditions["gravity"] = 1.0  # long release falls are bounded and tested in test_divergence_bounds
    try:
        built = (
            DescentConditions(**conditions),
            dataclasses.replace(BASELINE_PARAMS, **params),
            SimulationOptions(**options),
        )
    except Exception as error:  # the property: only the documented errors
        _count_error(error, [*conditions, *params, *options])
        return
    try:
        result = simulate_landing(built[0], built[1], options=built[2])
    except Exception as error:
        _count_error(error, [*conditions, *options])
        return
    _check_metrics(result.metrics)


ENV = FLLWRLandingEnv(
    sim_options={"duration_after_touchdown": MIN_DURATION_AFTER_TOUCHDOWN, "early_stop": True}
)
N_ACTIONS = ENV.action_space.shape[0]
ACTIONS = env_actions(N_ACTIONS)


@PROFILE
@given(action=ACTIONS, seed=st.integers(0, 2**16))
def test_every_env_action_raises_a_documented_error_or_lands_with_consistent_metrics(
    action: Any, seed: int
) -> None:
    COUNTS["examples"] += 1
    ENV.reset(seed=seed)
    try:
        _, reward, terminated, _, info = ENV.step(action)
    except Exception as error:
        _count_error(error, ["action"])
        return
    assert terminated and math.isfinite(reward)
    _check_metrics(
        {
            k: v
            for k, v in info.items()
            if not k.startswith(("constraint_", "reward_", "param_", "condition_"))
        }
    )
