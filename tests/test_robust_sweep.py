"""Robust sweeps (--robust N): CVaR against brute force, common random numbers across trials, the
recorded statistics, seeding, the --ranges checks, and the command end to end on both systems."""

from __future__ import annotations

import itertools
import json
import math
from fractions import Fraction

import numpy as np
import optuna
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from optuna.trial import TrialState

from fllwr_gym.command_line import parse_ranges
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.params import PAPER_CASES
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.registry import get_system
from fllwr_gym.tuning.storage import open_storage
from fllwr_gym.tuning.sweep import (
    RobustObjective,
    RunSettings,
    SweepError,
    SweepSpec,
    cvar,
    feasible,
    named_constraints,
    open_study,
    optimize,
    tail_size,
)
from fllwr_gym.tuning.sweep import robust as robust_mod
from fllwr_gym.tuning.sweep.robust import CONDITIONS_ATTR, DIGEST_ATTR, OUTCOMES_ATTR, SUCCESS_RATE_ATTR
from train import sweep

SHORT = 0.3  # s after touchdown: enough for the peak torque and the lowest height (as tests/test_sweep.py)
FAST = ["--duration", str(SHORT), "--no-progress", "--no-plots"]
VZ = {"vertical_velocity": (-2.4, -1.8)}
optuna.logging.set_verbosity(optuna.logging.ERROR)


def spec(robust: RobustObjective, **kwargs) -> SweepSpec:
    return SweepSpec(
        conditions=PAPER_CASES["vertical"],
        options=SimulationOptions(duration_after_touchdown=SHORT),
        robust=robust,
        **kwargs,
    )


def run(name: str, the_spec: SweepSpec, journal, n_trials: int = 3, seed: int = 0) -> optuna.Study:
    settings_ = RunSettings(storage=str(journal), seed=seed, n_startup_trials=2, progress=False)
    return optimize(name, the_spec, settings_, n_trials)


def complete(study: optuna.Study) -> list:
    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


# --- the statistic ---------------------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(
    values=st.lists(
        st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False),
        min_size=1,
        max_size=7,
    ),
    q=st.integers(1, 40),
    data=st.data(),
)
def test_cvar_is_the_lowest_mean_of_ceil_alpha_n_values(values, q, data):
    """CVaR_α = the lowest mean over all subsets of k = max(1, ⌈αN⌉) values (brute force over every
    subset, no sorting), which is the mean of the k smallest; α = 0 the minimum, α = 1 the mean."""
    alpha = Fraction(data.draw(st.integers(0, q)), q)
    n = len(values)
    k = max(1, math.ceil(alpha * n))  # exact, on the fraction
    assert tail_size(n, float(alpha)) == k
    brute = min(math.fsum(subset) / k for subset in itertools.combinations(values, k))
    assert cvar(values, float(alpha)) == pytest.approx(brute, rel=1e-12, abs=1e-9)
    assert cvar(values, 0.0) == min(values)
    assert cvar(values, 1.0) == pytest.approx(math.fsum(values) / n, rel=1e-15, abs=1e-12)
    worst, tail_mean, mean = cvar(values, 0.0), cvar(values, float(alpha)), cvar(values, 1.0)
    assert worst <= tail_mean <= max(values)  # exactly, in floats
    assert tail_mean <= mean + 1e-12 * (1.0 + abs(mean))  # up to the rounding of two different sums


def test_tail_size_rounds_alpha_n_exactly_and_cvar_refuses_nan():
    assert tail_size(10, 0.3) == 3  # 0.3 * 10 = 3.0000000000000004 in floats
    assert tail_size(10, 0.31) == 4
    assert tail_size(8, 0.0) == 1
    assert tail_size(8, 1.0) == 8
    assert cvar([0.788] * 3, 1.0) == 0.788  # fsum / 3 alone gives 0.7879999999999999
    with pytest.raises(ValueError, match="NaN"):
        cvar([1.0, math.nan], 0.5)
    with pytest.raises(ValueError, match="alpha"):
        tail_size(4, 1.5)


# --- the spec ----------------------------------------------------------------------------------------


def test_robust_spec_round_trips_and_checks_its_fields():
    r = RobustObjective({"payload": (100.0, 140.0), **VZ}, n=5, seed=3, cvar=0.25, min_success=0.8)
    s = spec(r)
    assert SweepSpec.from_attrs(s.to_attrs()) == s
    assert "robust" not in SweepSpec().to_attrs()  # one-condition studies keep their stored form
    assert [name for name, _, _ in r.ranges] == ["payload", "vertical_velocity"]  # sorted
    for bad, match in (
        (dict(ranges=VZ, n=0), "n"),
        (dict(ranges=VZ, n=2, cvar=1.5), "cvar"),
        (dict(ranges=VZ, n=2, min_success=-0.1), "min_success"),
        (dict(ranges={"vertical_velocity": (-1.0, -2.0)}, n=2), "low <= high"),
        (dict(ranges={}, n=2), "at least one"),
    ):
        with pytest.raises(ValueError, match=match):
            RobustObjective(**bad)
    with pytest.raises(ValueError, match="vertical_velocty"):
        spec(RobustObjective({"vertical_velocty": (-2.0, -1.0)}, n=2))
    with pytest.raises(ValueError, match="admissible"):
        spec(RobustObjective({"payload": (-5.0, 10.0)}, n=2))
    drawn = s.robust_conditions()
    assert drawn == s.robust_conditions() and len(drawn) == 5  # drawn afresh, the same list
    assert all(100 <= c.payload <= 140 and -2.4 <= c.vertical_velocity <= -1.8 for c in drawn)
    assert {c.slope for c in drawn} == {PAPER_CASES["vertical"].slope}  # the rest from the base


def test_both_systems_draw_only_the_ranged_fields():
    """``condition_space({field: (low, high)})``: the FLLWR's and the impedance lander's draw the named
    fields within their ranges and keep the others at the base (the impedance env's ``ConditionBounds``
    form draws all four observed fields)."""
    for name, ranges in (
        ("fllwr", {"vertical_velocity": (-2.4, -1.8), "foot_offsets": (0.0, 0.03)}),
        ("impedance-leg", {"velocity": (-0.6, -0.3), "friction": (0.3, 0.9)}),
    ):
        system = get_system(name)
        base = system.default_conditions()
        drawn = RobustObjective(ranges, n=6, seed=4).draw(system, base)
        flat_base = get_system(name).condition_space(ranges).flatten(base)
        for c in drawn:
            flat = system.condition_space(ranges).flatten(c)
            for field, value in flat.items():
                key = field.rpartition("_")[0] if field.startswith("foot_offset_") else field
                key = "foot_offsets" if key == "foot_offset" else key
                if key in ranges:
                    assert ranges[key][0] <= value <= ranges[key][1]
                else:
                    assert value == flat_base[field], (name, field)
    with pytest.raises(ValueError, match="friction"):
        get_system("impedance-leg").condition_space({"friction": (0.0, 0.5)})  # μ must be > 0


def test_both_systems_check_condition_ranges_alike():
    """One check (``task.condition_ranges``) of a ``{field: (low, high)}`` mapping for both landers; each
    keeps its own log rule (the FLLWR: a decade; the impedance lander: its log-scaled fields)."""
    for name, field, log in (("fllwr", "payload", False), ("impedance-leg", "gravity", True)):
        system = get_system(name)
        (drawn,) = system.condition_space({field: (1.0, 2.0)}).ranges
        assert (drawn.name, drawn.low, drawn.high, drawn.log) == (field, 1.0, 2.0, log)
        assert system.condition_space({field: np.array([1.0, 2.0])}).ranges == (drawn,)
        with pytest.raises(TypeError, match=rf"condition_ranges\['{field}'\]"):
            system.condition_space({field: ("1.0", 2.0)})
        for bad, match in (({}, "at least one"), ({field: (2.0, 1.0)}, "low <= high")):
            with pytest.raises(ValueError, match=match):
                system.condition_space(bad)
        with pytest.raises(ValueError, match="admissible"):
            system.condition_space({field: (-1.0, 2.0)})


# --- one study -----------------------------------------------------------------------------------------


def test_every_trial_lands_the_same_conditions(tmp_path, monkeypatch):
    """Common random numbers: every trial lands the spec's N conditions, in one order; the study and each
    trial record them (the list, and its digest)."""
    seen = []
    original = robust_mod._land

    def spy(system_name, options, margin, params, conditions):
        seen.append((params, conditions))
        return original(system_name, options, margin, params, conditions)

    monkeypatch.setattr(robust_mod, "_land", spy)
    s = spec(RobustObjective(VZ, n=4, seed=7))
    study = run("crn", s, tmp_path / "j.log", n_trials=3)
    drawn = s.robust_conditions()
    assert len(seen) == 3 * 4
    per_trial = [seen[i : i + 4] for i in range(0, len(seen), 4)]
    assert all([c for _, c in group] == drawn for group in per_trial)
    assert len({p for group in per_trial for p, _ in group}) == 3  # three sets, one per trial
    assert all(len({p for p, _ in group}) == 1 for group in per_trial)
    system = get_system("fllwr")
    assert study.user_attrs[CONDITIONS_ATTR] == robust_mod.conditions_json(system, drawn)
    digests = {t.user_attrs[DIGEST_ATTR] for t in study.trials}
    assert digests == {robust_mod.conditions_digest(system, drawn)}


@pytest.mark.parametrize("alpha", [0.0, 0.5])
def test_recorded_values_are_the_statistic_of_the_recorded_landings(tmp_path, alpha):
    """Each trial's objectives and margin attributes are min / CVaR_α of its per-condition margins, its
    constraint min_success − rate, and those margins are the landings' own (landed again here)."""
    s = spec(RobustObjective(VZ, n=4, seed=1, cvar=alpha, min_success=0.75))
    study = run(f"stat{alpha}", s, tmp_path / "j.log", n_trials=4)
    margins = s.landing_system.tuning.margin_names
    for trial in complete(study):
        outcomes = trial.user_attrs[OUTCOMES_ATTR]
        expected = [cvar(outcomes[name], alpha) for name in margins]
        assert list(trial.values) == expected == [trial.user_attrs[name] for name in margins]
        if alpha == 0.0:
            assert list(trial.values) == [min(outcomes[name]) for name in margins]
        rate = sum(outcomes["safe"]) / 4
        assert trial.user_attrs[SUCCESS_RATE_ATTR] == rate
        assert named_constraints(trial) == {"success": 0.75 - rate}
        assert feasible(trial) == (rate >= 0.75)
    base = study.trials[0]
    land = s.landing_system.tuning.lander(s.options)
    again = [land(c, s.base) for c in s.robust_conditions()]
    assert base.user_attrs[OUTCOMES_ATTR]["torque_margin"] == [x.metrics["torque_margin"] for x in again]
    assert base.user_attrs[OUTCOMES_ATTR]["safe"] == [
        all(v <= 0 for v in x.constraints.values()) for x in again
    ]


def test_same_seed_gives_the_same_study_and_another_robust_seed_other_conditions(tmp_path):
    a = run("a", spec(RobustObjective(VZ, n=3, seed=2)), tmp_path / "a.log", n_trials=4)
    b = run("a", spec(RobustObjective(VZ, n=3, seed=2)), tmp_path / "b.log", n_trials=4)

    def record(study):
        return [
            (t.params, t.values, named_constraints(t), t.user_attrs[OUTCOMES_ATTR], t.user_attrs[DIGEST_ATTR])
            for t in study.trials
        ]

    assert record(a) == record(b)
    other = spec(RobustObjective(VZ, n=3, seed=3))
    assert other.robust_conditions() != spec(RobustObjective(VZ, n=3, seed=2)).robust_conditions()


def test_a_study_refuses_another_robust_spec_and_a_one_condition_one(tmp_path):
    journal = tmp_path / "j.log"
    storage = open_storage(str(journal))
    robust = spec(RobustObjective(VZ, n=3, seed=2))
    open_study("r", robust, storage)
    open_study("r", spec(RobustObjective(VZ, n=3, seed=2)), storage)  # the same: resumes
    for other in (
        spec(RobustObjective(VZ, n=4, seed=2)),
        spec(RobustObjective(VZ, n=3, seed=2, cvar=0.5)),
        spec(RobustObjective({"vertical_velocity": (-2.5, -1.8)}, n=3, seed=2)),
        spec(None),
    ):
        with pytest.raises(SweepError, match=r"differs in \['robust'\]"):
            open_study("r", other, storage)
    open_study("nominal", spec(None), storage)
    with pytest.raises(SweepError, match=r"differs in \['robust'\]"):
        open_study("nominal", robust, storage)
    study = optuna.load_study(study_name="r", storage=storage)  # the sampler changed since: refused
    study.set_user_attr(CONDITIONS_ATTR, study.user_attrs[CONDITIONS_ATTR][::-1])
    with pytest.raises(SweepError, match="other conditions"):
        open_study("r", robust, storage)


# --- the command ---------------------------------------------------------------------------------------


def test_parse_ranges_is_the_policy_parser():
    from train import policy

    assert policy.parse_ranges is parse_ranges
    assert parse_ranges(("vertical_velocity=-2.4:-1.8", " payload = 100:140")) == {
        "vertical_velocity": (-2.4, -1.8),
        "payload": (100.0, 140.0),
    }
    assert parse_ranges(()) == {}
    for bad, match in (
        ("payload=100-140", "FIELD=LOW:HIGH"),
        ("payload=a:b", "numbers"),
        ("x=1:2 x=2:3", "twice"),
    ):
        with pytest.raises(UsageError, match=match):
            parse_ranges(tuple(bad.split()))


@pytest.mark.parametrize(
    "flags, message",
    [
        (
            ["--robust", "4", "--ranges", "vertical_velocty=-2.4:-1.8"],
            "unknown DescentConditions field 'vertical_velocty'",
        ),
        (["--robust", "4", "--ranges", "vertical_velocity=-2.4"], "FIELD=LOW:HIGH"),
        (["--robust", "4"], "needs --ranges"),
        (["--ranges", "vertical_velocity=-2.4:-1.8"], "--ranges need --robust"),
        (["--cvar", "0.2"], "--cvar need --robust"),
        (["--robust", "4", "--ranges", "vertical_velocity=-2.4:-1.8", "--cvar", "2"], "cvar"),
        (["--system", "impedance-leg", "--robust", "2", "--ranges", "velocty=-1:-0.5"], "'velocty'"),
    ],
)
def test_bad_robust_flags_are_one_line_naming_the_problem(tmp_path, capsys, flags, message):
    with pytest.raises(SystemExit) as exit_:
        sweep.main([*flags, "--storage", str(tmp_path / "j.log"), "--out", str(tmp_path / "o"), *FAST])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and message in err


@pytest.mark.parametrize(
    "flags, margins",
    [
        (
            ["--preset", "vertical", "--ranges", "vertical_velocity=-2.4:-1.8", *FAST],
            ("torque margin", "height margin"),
        ),
        (
            [
                "--system",
                "impedance-leg",
                "--ranges",
                "velocity=-0.6:-0.3",
                "--torque-limit",
                "1000",
                "--no-progress",
                "--no-plots",
            ],
            ("torque margin", "bounce margin"),
        ),
    ],
    ids=["fllwr", "impedance-leg"],
)
def test_robust_command_end_to_end_on_the_journal(tmp_path, capsys, flags, margins):
    journal, out = tmp_path / "j.log", tmp_path / "out"
    args = ["--robust", "4", "--n-trials", "3", "--storage", str(journal), "--out", str(out), *flags]
    sweep.main(args)
    printed = capsys.readouterr().out
    assert "-robust' in" in printed and "3 trials" in printed  # default name: the system's + "-robust"
    assert "  robust    4 conditions of " in printed and "the worst case of each margin" in printed
    base_line = next(line for line in printed.splitlines() if line.startswith("  base "))
    assert "conditions (" in base_line and all(m in base_line for m in margins)
    document = json.loads((out / "robust.json").read_text())
    assert len(document["conditions"]) == 4 and document["base"]["trial"] == 0
    assert len(document["base"]["outcomes"]["safe"]) == 4
    header = (out / "trials.csv").read_text().splitlines()[0].split(",")
    assert {"success_rate", "constraint_success", "robust_statistic"} <= set(header)
    sweep.main([*args[:3], "2", *args[4:]])  # resumes: the same spec
    assert "5 trials" in capsys.readouterr().out
    with pytest.raises(SystemExit):  # another draw of conditions: refused
        sweep.main([*args, "--robust-seed", "9"])
    assert "differs in ['robust']" in capsys.readouterr().err
