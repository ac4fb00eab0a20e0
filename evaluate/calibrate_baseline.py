"""Calibrate the controller constants the paper does not print against its two simulated landings, with
what the paper says of their mechanism as hard constraints.

000 Sec. 5 reports, for the vertical and the parabolic landing (Table 3), the peak IDU torque and when it
comes, the lowest body height and when, the parabolic pitch peak and how soon the body is level again,
but no K, B, transition time, d, T or PID gain. This script searches those 15 constants
(``SEARCH_SPACE``) with one seeded multi-objective Optuna study (TPE, multivariate, constraints by
``Trial.set_constraint``) on the paper's own timeline (release from rest at 2.25 m), then a second one
(``--refine-trials``) started from the first's sets that land both cases (the sampler, exploring where
nothing is feasible, rarely comes back to them):

    fllwr evaluate calibrate --trials 1800 --refine-trials 1200 --side-hold-trials 1500 --out runs/calibration

(the defaults, ``--trials 20 --refine-trials 10 --side-hold-trials 0``, take about 15 s: a smoke test.)

**Hard constraints** (every trial must meet them to be chosen; ≤ 0 feasible):

- the gains in the order of Sec. 4.4 / Fig. 11, by construction of the search space: K0 < K2 (K2 the
  maximum stiffness), B0 < B2 < B3 (B2 a median damping, B3 the maximum). The sampler draws K2 and B3 and
  the others as fractions of them, so no trial breaks the order;
- the side joints, held at (K2, B3) throughout, keep their angle within :data:`SIDE_HOLD_DEG` of Table 1's
  in both landings (landing and rest);
- in both landings the largest IDU torque is a thigh IDU's (Sec. 3.2; Sec. 5 and 6 report the thigh
  IDU's peak) and comes in the compression, at least :data:`IN_COMPRESSION` after touchdown (not at
  the impact);
- both landings succeed (IDUs not saturated, no bounce, no body contact), no joint faster than the IDU's
  5.236 rad/s rating (000 Sec. 2.3), settled within the window;
- the parabolic body level again (|roll|, |pitch| < 0.5°) within 3 s of touchdown, the vertical roll and
  pitch under 2°, the parabolic lowest height below the vertical one (0.3965 < 0.3983 m).

**Objectives** (both in units of an acceptance band, < 1 = inside): the worst error of the magnitudes
(peak torques ± 10 %, lowest heights ± 5 %, parabolic pitch ± 30 %), and the worst error of the timing
(the peak torque ± 0.03 s and the lowest height ± 0.03 s, each counted from touchdown: the free fall
fixes our touchdown at 1.3465 s, 20.5 ms before the paper's 1.367 s).

The chosen set (:func:`choose`): of the trials meeting every hard constraint, one with both objectives
inside their bands if any (smallest sum of squared band errors); else the feasible Pareto point with the
smaller worse objective. It writes ``baseline.json`` (ComplianceParams fields only), ``baseline_run.json``
(what produced it: versions, commit), ``trials.csv`` and the Pareto plot ``pareto.png``
(:mod:`evaluate.calibration_pareto`) under ``--out`` and prints the table paper / chosen set with in-band
flags. The study lives in a journal file under ``--out`` and resumes by name.

**The side-hold study** (``--side-hold-trials``): a third, single-objective study that asks how far the side
joints can be held at all. It minimises the parabolic side-joint deflection subject to every other hard
constraint, started from the sets of the first two that land both cases, and prints the trade-off of
what it finds (:func:`side_hold_front`): the least deflection for each parabolic peak torque. It does not
change the chosen set.

Pitch is reported in the paper's sign everywhere (its parabolic pitch is −7.898°).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import optuna

from fllwr_gym.command_line import SEED, cli_main, field, parse
from fllwr_gym.fllwr.model.index import ModelIndex
from fllwr_gym.fllwr.params import BASELINE_PARAMS, IDU_SPEED_LIMIT, PAPER_CASES, ComplianceParams
from fllwr_gym.fllwr.simulation.simulate import LandingResult, landing_model, simulate_landing
from fllwr_gym.run_info import run_info

from .paper_sec5 import PAPER as PAPER_SEC5

CASES = tuple(PAPER_CASES)
MAGNITUDES = {
    **{
        f"{case}_{figure}": (float(PAPER_SEC5[case][figure]), band * float(PAPER_SEC5[case][figure]), unit)
        for figure, band, unit in (("peak_torque", 0.10, "N·m"), ("min_body_height", 0.05, "m"))
        for case in CASES
    },
    "parabolic_pitch_paper_deg": (-7.898, 0.30 * 7.898, "°"),
}
"""Banded magnitudes (000 Sec. 5): ``{name: (paper value, band half-width, unit)}``; pitch in 000's sign."""
TIME_BAND = 0.03
"""Half-width of the timing bands [s] (± 0.03 s around the paper's event times)."""
TIMINGS = {
    f"{case}_{figure}_after_touchdown": (
        float(PAPER_SEC5[case][figure]) - float(PAPER_SEC5[case]["touchdown_time"]),
        TIME_BAND,
        "s",
    )
    for figure in ("peak_torque_time", "min_body_height_time")
    for case in CASES
}
"""Banded event times after touchdown (000 Sec. 5): vertical peak 0.211 s, lowest 0.341 s; parabolic peak
0.268 s, lowest 0.317 s."""
BANDED = {**MAGNITUDES, **TIMINGS}
LEVEL_WITHIN = float(PAPER_SEC5["parabolic"]["pitch_level_time"])
"""The parabolic body must be level (|roll|, |pitch| < 0.5°) again within this long after touchdown [s]
(000 Sec. 5: 'stabilized to be zero in about 3 s')."""
VERTICAL_ATTITUDE_LIMIT = float(PAPER_SEC5["vertical"]["max_pitch_deg"][1])
"""The vertical landing's largest |roll| and |pitch| [°] (000 Sec. 5-6: 'only 2° of fluctuation')."""
SIDE_HOLD_DEG = 1.0
"""Largest side-joint deflection from Table 1's angle, in the landing and at rest [°] (000 Sec. 4.4: the
side joints keep the high K2 and B3 'all the time'; held within 1°: assumed)."""
IN_COMPRESSION = 0.05
"""The peak torque must come at least this long after touchdown [s]: in the compression, not at the impact
(000 Sec. 5: 0.211 s and 0.268 s after touchdown)."""
REFINE_SEEDS = 30
"""The refining study starts from up to this many of the first study's sets that land both cases."""
DURATION_AFTER_TOUCHDOWN = LEVEL_WITHIN + 0.5
"""Simulated after touchdown [s]: past the 3 s level check (the run stops early once the body is calm)."""
SEARCH_SPACE = {
    # name: (low, high, log). K0, B0 and B2 are fractions of the gain they must stay under (Sec. 4.4).
    "k2": (300.0, 5000.0, True),
    "k0_fraction": (0.01, 0.9, True),  # K0 / K2
    "b3": (20.0, 300.0, True),
    "b2_fraction": (0.05, 0.9, True),  # B2 / B3
    "b0_fraction": (0.02, 0.9, True),  # B0 / B2
    "transition1_duration": (0.002, 0.05, True),
    "transition2_duration": (0.005, 0.2, True),
    "transition3_start": (0.0, 1.0, False),
    "transition3_duration": (0.01, 0.5, True),
    "compression": (-0.45, -0.2, False),
    "compression_duration": (0.2, 0.8, False),
    "kp_height": (1.0, 400.0, True),
    "kd_height": (0.5, 60.0, True),
    "kp_attitude": (1.0, 600.0, True),
    "kd_attitude": (0.5, 80.0, True),
}
START = {
    "k2": 1000.0,
    "k0_fraction": 0.1,
    "b3": 100.0,
    "b2_fraction": 0.2,
    "b0_fraction": 0.1,
    "transition1_duration": 0.003,
    "transition2_duration": 0.13,
    "transition3_start": 0.2,
    "transition3_duration": 0.08,
    "compression": -0.34,
    "compression_duration": 0.40,
    "kp_height": 50.0,
    "kd_height": 0.6,
    "kp_attitude": 5.0,
    "kd_attitude": 0.6,
}
"""The study's trial 0: a hand-picked set in the order of Sec. 4.4 (measured: both landings succeed)."""


@dataclass(frozen=True)
class Args:
    trials: int = field(20, "trials to add to the study")
    refine_trials: int = field(
        10, "trials to add to the refining study, started from the first study's sets that land both cases"
    )
    out: Path = field(  # noqa: RUF009
        Path("runs/calibration"), "folder for the journal, baseline.json, pareto.png", path="output"
    )
    side_hold_trials: int = field(
        0,
        "trials to add to the side-hold study (least parabolic side deflection under every other hard "
        "constraint); its trade-off is printed whenever the study exists",
    )
    study: str = field("baseline-calibration-mechanism", "study name (resumed if it exists)")
    seed: int = field(0, "sampler seed", **SEED)


def parse_args(argv: list[str] | None = None) -> Args:
    return parse(Args, argv, __doc__)


def params_from(values: Mapping[str, float], digits: int = 7) -> ComplianceParams:
    """``BASELINE_PARAMS`` with the searched values in place: the fractions turned into K0, B2, B0, every
    value rounded to ``digits`` significant digits (what ``BASELINE_PARAMS`` records)."""

    def rounded(value: float) -> float:
        return float(f"{value:.{digits}g}")

    fields = {k: rounded(v) for k, v in values.items() if not k.endswith("_fraction")}
    fields["k0"] = rounded(fields["k2"] * values["k0_fraction"])
    fields["b2"] = rounded(fields["b3"] * values["b2_fraction"])
    fields["b0"] = rounded(fields["b2"] * values["b0_fraction"])
    return dataclasses.replace(BASELINE_PARAMS, **fields)


def landings(params: ComplianceParams) -> dict[str, LandingResult]:
    """Both paper landings on the release timeline (000 Sec. 5)."""
    return {
        name: simulate_landing(
            case, params, start="release", duration_after_touchdown=DURATION_AFTER_TOUCHDOWN
        )
        for name, case in PAPER_CASES.items()
    }


@functools.cache
def _side_qpos() -> np.ndarray:
    """qpos addresses of the four side joints (the flight model's layout: terrain adds no joint)."""
    return ModelIndex(landing_model()).leg_qpos[:, 0]


def side_deflection_deg(result: LandingResult) -> float:
    """Largest |side angle| of the four legs after touchdown [°] (Table 1's side angle is 0: its tiptoes
    lie in each leg's sagittal plane)."""
    after = result.t >= result.metrics["touchdown_time"]
    if not after.any():
        return 0.0
    return float(np.degrees(np.abs(result.qpos[after][:, _side_qpos()]).max()))


def figures(results: Mapping[str, LandingResult]) -> dict[str, float | bool | str]:
    """The figures of the two landings the criteria read; times of events relative to touchdown."""
    out: dict[str, float | bool | str] = {}
    for case, result in results.items():
        m = result.metrics
        touchdown = float(m["touchdown_time"])
        after = result.t >= touchdown
        for name in ("touchdown_time", "peak_torque", "min_body_height", "peak_torque_joint"):
            out[f"{case}_{name}"] = m[name]
        out[f"{case}_peak_torque_time_after_touchdown"] = float(m["peak_torque_time"]) - touchdown
        out[f"{case}_min_body_height_time_after_touchdown"] = float(m["min_body_height_time"]) - touchdown
        out[f"{case}_peak_joint_speed"] = (
            float(np.abs(result.joint_speed[after]).max()) if after.any() else 0.0
        )
        out[f"{case}_side_deflection_deg"] = side_deflection_deg(result)
        out[f"{case}_settling_time"] = float(m["settling_time"])
        out[f"{case}_success"] = bool(m["success"])
        out[f"{case}_failure_reason"] = str(m["failure_reason"])
    out["parabolic_pitch_paper_deg"] = float(results["parabolic"].metrics["pitch_extreme_deg"])
    out["parabolic_level_time"] = float(results["parabolic"].metrics["level_time"])
    out["vertical_max_roll_deg"] = float(results["vertical"].metrics["max_roll_deg"])
    out["vertical_max_pitch_deg"] = float(results["vertical"].metrics["max_pitch_deg"])
    return out


def band_errors(fig: Mapping[str, object]) -> dict[str, float]:
    """Signed error of every banded figure in units of its band (|error| ≤ 1: inside)."""
    return {name: (float(fig[name]) - paper) / band for name, (paper, band, _) in BANDED.items()}


def constraints(fig: Mapping[str, object]) -> dict[str, float]:
    """The hard constraints' values (≤ 0 met), scaled to comparable sizes."""
    out = {}
    for case in CASES:
        out[f"{case}_failed"] = 0.0 if fig[f"{case}_success"] else 1.0
        out[f"{case}_overspeed"] = float(fig[f"{case}_peak_joint_speed"]) / IDU_SPEED_LIMIT - 1.0
        settled = float(fig[f"{case}_settling_time"])
        out[f"{case}_not_settled"] = 0.0 if 0.0 <= settled < DURATION_AFTER_TOUCHDOWN else 1.0
        out[f"{case}_side_hold"] = float(fig[f"{case}_side_deflection_deg"]) / SIDE_HOLD_DEG - 1.0
        out[f"{case}_peak_not_thigh"] = (
            0.0 if str(fig[f"{case}_peak_torque_joint"]).endswith("_thigh") else 1.0
        )
        out[f"{case}_peak_at_impact"] = (
            IN_COMPRESSION - float(fig[f"{case}_peak_torque_time_after_touchdown"])
        ) / IN_COMPRESSION
    level = float(fig["parabolic_level_time"])
    out["parabolic_level_after_3s"] = level - LEVEL_WITHIN if level >= 0.0 else 1.0
    for axis in ("roll", "pitch"):
        out[f"vertical_{axis}_over_2deg"] = (
            float(fig[f"vertical_max_{axis}_deg"]) / VERTICAL_ATTITUDE_LIMIT - 1
        )
    order = float(fig["parabolic_min_body_height"]) - float(fig["vertical_min_body_height"])
    out["lowest_height_order"] = 1000.0 * order  # [mm]; the paper's −1.8 mm, < 0 required
    return out


CONSTRAINT_NAMES = (
    *(f"{case}_{name}" for case in CASES for name in
      ("failed", "overspeed", "not_settled", "side_hold", "peak_not_thigh", "peak_at_impact")),
    "parabolic_level_after_3s",
    "vertical_roll_over_2deg",
    "vertical_pitch_over_2deg",
    "lowest_height_order",
)  # fmt: skip
"""Keys of :func:`constraints`, in order."""


def feasible(constraint_values: Mapping[str, float]) -> bool:
    """Every hard constraint met (the order strictly: parabolic below vertical)."""
    return all(
        value < 0.0 if name == "lowest_height_order" else value <= 0.0
        for name, value in constraint_values.items()
    )


def objectives(errors: Mapping[str, float]) -> tuple[float, float]:
    """(worst |band error| of the magnitudes, worst |band error| of the timings)."""
    return max(abs(errors[n]) for n in MAGNITUDES), max(abs(errors[n]) for n in TIMINGS)


def land_trial(trial: optuna.Trial, constrained: tuple[str, ...]) -> dict[str, float | bool | str]:
    """Land both cases with the trial's set; keep the figures, constraints and squared band error as
    the trial's attributes and set the ``constrained`` hard constraints as its constraints."""
    values = {
        name: trial.suggest_float(name, lo, hi, log=log) for name, (lo, hi, log) in SEARCH_SPACE.items()
    }
    fig = figures(landings(params_from(values)))
    errors = band_errors(fig)
    cons = constraints(fig)
    for key, value in fig.items():
        trial.set_user_attr(key, value)
    trial.set_user_attr("constraints", cons)
    trial.set_user_attr("band_loss", math.fsum(e * e for e in errors.values()))
    for name in constrained:
        trial.set_constraint(name, cons[name] if name != "lowest_height_order" else cons[name] + 1e-6)
    return fig


def objective(trial: optuna.Trial) -> tuple[float, float]:
    return objectives(band_errors(land_trial(trial, CONSTRAINT_NAMES)))


SIDE_HOLD_OTHERS = tuple(name for name in CONSTRAINT_NAMES if not name.endswith("_side_hold"))
"""The hard constraints the side-hold study keeps (all but the side holds it minimises)."""


def side_hold_objective(trial: optuna.Trial) -> float:
    """The parabolic side-joint deflection [°], every hard constraint but the side holds set as a
    constraint."""
    return float(land_trial(trial, SIDE_HOLD_OTHERS)["parabolic_side_deflection_deg"])


LabelledTrial = tuple[str, optuna.trial.FrozenTrial]
"""A trial and the name of its study."""


def side_hold_front(trials: list[LabelledTrial]) -> list[LabelledTrial]:
    """Of the trials meeting every hard constraint but the side holds, the non-dominated ones in
    (parabolic side deflection, parabolic peak torque), sorted by the deflection."""
    side_holds = {f"{case}_side_hold" for case in CASES}
    ok = [(s, t) for s, t in trials if not set(unmet(t.user_attrs["constraints"])) - side_holds]
    points = [
        (float(t.user_attrs["parabolic_side_deflection_deg"]), float(t.user_attrs["parabolic_peak_torque"]))
        for _, t in ok
    ]
    return [ok[i] for i in pareto_front(points)]


def side_hold_table(front: list[LabelledTrial]) -> str:
    """Markdown table of :func:`side_hold_front`."""
    rows = [
        "| parabolic side deflection [°] | parabolic peak torque [N·m] | K2 [N·m/rad] | B3 [N·m·s/rad] "
        "| study, trial |",
        "| --- | --- | --- | --- | --- |",
    ]
    for study, t in front:
        rows.append(
            f"| {t.user_attrs['parabolic_side_deflection_deg']:.3f} "
            f"| {t.user_attrs['parabolic_peak_torque']:.1f} | {t.params['k2']:.0f} | {t.params['b3']:.1f} "
            f"| {study}, {t.number} |"
        )
    return "\n".join(rows)


def pareto_front(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the non-dominated points (both coordinates minimised), sorted by the first."""
    order = sorted(range(len(points)), key=lambda i: points[i])
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


MECHANISM_WORDS = tuple(f"{case}_{name}" for case in CASES for name in ("side_hold", "peak_not_thigh"))
"""The hard constraints from what the paper says in words that the fallback of :func:`choose` may miss."""


def unmet(constraint_values: Mapping[str, float]) -> list[str]:
    """Names of the hard constraints a trial misses."""
    return [
        name
        for name, value in constraint_values.items()
        if not (value < 0.0 if name == "lowest_height_order" else value <= 0.0)
    ]


def choose(trials: list[optuna.trial.FrozenTrial]) -> tuple[optuna.trial.FrozenTrial, str]:
    """The chosen trial and why. Of the trials meeting every hard constraint: one inside both bands if any
    (smallest squared band error), else the Pareto point with the smaller worse objective. If none meets
    them all: of those missing only constraints of :data:`MECHANISM_WORDS`, the one missing the fewest,
    then the smallest sum of squared band errors; if none, the trial missing the fewest constraints (what
    it misses is printed with the table). Raises ``SystemExit`` for no trial at all."""
    if not trials:
        raise SystemExit("the study has no complete trial")
    ok = [t for t in trials if feasible(t.user_attrs["constraints"])]
    if ok:
        inside = [t for t in ok if max(t.values) <= 1.0]
        if inside:
            best = min(inside, key=lambda t: t.user_attrs["band_loss"])
            return best, f"meets every constraint and band ({len(inside)} trials do); smallest squared error"
        front = [ok[i] for i in pareto_front([tuple(t.values) for t in ok])]
        best = min(front, key=lambda t: max(t.values))
        return best, (
            f"{len(ok)} trials meet every constraint, none every band: the Pareto point (magnitudes vs "
            "timing) with the smaller worse objective"
        )
    near = [t for t in trials if set(unmet(t.user_attrs["constraints"])) <= set(MECHANISM_WORDS)]
    if not near:
        best = min(trials, key=lambda t: (len(unmet(t.user_attrs["constraints"])), t.user_attrs["band_loss"]))
        missed = ", ".join(unmet(best.user_attrs["constraints"]))
        return (
            best,
            f"none of the {len(trials)} trials meets the landing's constraints: the one missing fewest "
            f"({missed})",
        )
    best = min(near, key=lambda t: (len(unmet(t.user_attrs["constraints"])), t.user_attrs["band_loss"]))
    missed = ", ".join(unmet(best.user_attrs["constraints"]))
    return best, (
        f"none of the {len(trials)} trials meets every hard constraint; {len(near)} meet all but some of "
        f"{', '.join(MECHANISM_WORDS)}: the one missing fewest ({missed}), then the smallest squared "
        "band error"
    )


def _cell(value: object, unit: str = "") -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, str):
        return value
    digits = {"m": 4, "s": 3, "N·m": 1, "°": 2}.get(unit, 3)
    return f"{float(value):.{digits}f}"


def table(fig: Mapping[str, object]) -> str:
    """Markdown table: every banded figure and hard constraint, paper vs the chosen set."""
    errors, cons = band_errors(fig), constraints(fig)
    rows = ["| figure | paper (band) | chosen set | met |", "| --- | --- | --- | --- |"]
    for name, (paper, band, unit) in BANDED.items():
        rows.append(
            f"| {name} [{unit}] | {_cell(paper, unit)} (± {_cell(band, unit)}) | {_cell(fig[name], unit)} | "
            f"{_cell(abs(errors[name]) <= 1.0)} |"
        )
    shown = (
        ("peak_torque_joint", "a thigh IDU", "", "peak_not_thigh"),
        ("peak_joint_speed", f"≤ {IDU_SPEED_LIMIT:.3f}", "rad/s", "overspeed"),
        ("side_deflection_deg", f"≤ {SIDE_HOLD_DEG}", "°", "side_hold"),
        ("settling_time", f"< {DURATION_AFTER_TOUCHDOWN}", "s", "not_settled"),
        ("failure_reason", "(succeeds)", "", "failed"),
    )
    for case in CASES:
        for key, paper, unit, constraint in shown:
            value = fig[f"{case}_{key}"] or "succeeds"
            rows.append(
                f"| {case} {key} [{unit or '-'}] | {paper} | {_cell(value, unit)} | "
                f"{_cell(cons[f'{case}_{constraint}'] <= 0.0)} |"
            )
    extra = (
        ("parabolic level after touchdown [s]", "≈ 3 (≤ 3)", fig["parabolic_level_time"],
         "parabolic_level_after_3s"),
        ("vertical max roll [°]", "< 2", fig["vertical_max_roll_deg"], "vertical_roll_over_2deg"),
        ("vertical max pitch [°]", "< 2", fig["vertical_max_pitch_deg"], "vertical_pitch_over_2deg"),
        ("lowest height order: parabolic − vertical [mm]", "−1.8 (< 0)", cons["lowest_height_order"], None),
    )  # fmt: skip
    for label, paper, value, constraint in extra:
        met = cons["lowest_height_order"] < 0.0 if constraint is None else cons[constraint] <= 0.0
        rows.append(f"| {label} | {paper} | {float(value):.3f} | {_cell(met)} |")
    return "\n".join(rows)


def write_trials(path: Path, trials: list[optuna.trial.FrozenTrial]) -> None:
    keys = list(SEARCH_SPACE)
    extra = [*BANDED, "band_loss"]
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["number", "magnitude_error_bands", "timing_error_bands", "feasible", *extra, *keys])
        for t in trials:
            writer.writerow(
                [
                    t.number,
                    *t.values,
                    feasible(t.user_attrs["constraints"]),
                    *(t.user_attrs[k] for k in extra),
                    *(t.params[k] for k in keys),
                ]
            )


def side_hold_study(storage: optuna.storages.BaseStorage, args: Args, trials: list[LabelledTrial]) -> None:
    """Run the side-hold study (started from the sets of ``trials`` that land both cases, least
    deflection first) and print the trade-off front of its trials and ``trials``."""
    study = optuna.create_study(
        study_name=f"{args.study}-side-hold",
        storage=storage,
        sampler=optuna.samplers.TPESampler(seed=args.seed, multivariate=True, n_startup_trials=0),
        load_if_exists=True,
    )
    if not study.trials:
        landed = [t for _, t in trials if all(t.user_attrs[f"{case}_success"] for case in CASES)]
        landed.sort(key=lambda t: t.user_attrs["parabolic_side_deflection_deg"])
        seen: set[tuple[tuple[str, float], ...]] = set()
        for t in landed:
            key = tuple(sorted(t.params.items()))
            if key not in seen:
                seen.add(key)
                study.enqueue_trial(t.params)
    start = time.perf_counter()
    study.optimize(side_hold_objective, n_trials=args.side_hold_trials, show_progress_bar=False)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    front = side_hold_front([*trials, *((study.study_name, t) for t in done)])
    held = [t for t in done if not unmet(t.user_attrs["constraints"])]
    print(
        f"side-hold study: {args.side_hold_trials} trials in {time.perf_counter() - start:.0f} s "
        f"({len(done)} in all); {len(held)} meet every hard constraint, side holds included"
    )
    if front:
        print(
            "least parabolic side deflection at each parabolic peak torque, over the "
            f"{len(trials) + len(done)} trials of the three studies ({len(front)} sets):"
        )
        print(side_hold_table(front))
    else:
        print("no trial meets every hard constraint but the side holds")


@cli_main
def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(args.out / "journal.log"))
    )
    sampler = optuna.samplers.TPESampler(
        seed=args.seed,
        multivariate=True,
        n_startup_trials=40,
    )
    study = optuna.create_study(
        study_name=args.study,
        storage=storage,
        sampler=sampler,
        directions=["minimize", "minimize"],
        load_if_exists=True,
    )
    if not study.trials:
        study.enqueue_trial(START)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    start = time.perf_counter()

    def progress(study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        if (trial.number + 1) % 50 == 0:
            done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
            ok = [t for t in done if feasible(t.user_attrs["constraints"])]
            best = min((max(t.values) for t in ok), default=math.nan)
            print(
                f"  trial {trial.number + 1}: {time.perf_counter() - start:.0f} s, {len(ok)} meet every "
                f"constraint, best worse objective {best:.2f} bands",
                flush=True,
            )

    study.optimize(objective, n_trials=args.trials, callbacks=[progress], show_progress_bar=False)
    print(f"{args.trials} trials in {time.perf_counter() - start:.0f} s ({len(study.trials)} in all)")
    trials = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    refine = optuna.create_study(
        study_name=f"{args.study}-refine",
        storage=storage,
        sampler=optuna.samplers.TPESampler(seed=args.seed, multivariate=True, n_startup_trials=0),
        directions=["minimize", "minimize"],
        load_if_exists=True,
    )
    if not refine.trials:  # warm start: the sets that land both cases, the fewest constraints missed first
        landed = [t for t in trials if all(t.user_attrs[f"{case}_success"] for case in CASES)]
        landed.sort(key=lambda t: (len(unmet(t.user_attrs["constraints"])), t.user_attrs["band_loss"]))
        for t in landed[:REFINE_SEEDS]:
            refine.enqueue_trial(t.params)
    start = time.perf_counter()
    refine.optimize(objective, n_trials=args.refine_trials, callbacks=[progress], show_progress_bar=False)
    print(f"refining: {args.refine_trials} trials in {time.perf_counter() - start:.0f} s")
    trials += [t for t in refine.trials if t.state == optuna.trial.TrialState.COMPLETE]
    write_trials(args.out / "trials.csv", trials)
    refined = {t._trial_id for t in refine.trials}
    if args.side_hold_trials or f"{args.study}-side-hold" in optuna.get_all_study_names(storage):
        labelled = [(refine.study_name if t._trial_id in refined else args.study, t) for t in trials]
        side_hold_study(storage, args, labelled)
    best, why = choose(trials)
    chosen_study = refine.study_name if best._trial_id in refined else args.study
    params = params_from(best.params)
    fig = figures(landings(params))  # the rounded values, as BASELINE_PARAMS will hold them
    print(
        f"chosen: trial {best.number} of {chosen_study} ({why}); objectives {best.values[0]:.3f}, "
        f"{best.values[1]:.3f}"
    )
    print(table(fig))
    from evaluate.calibration_pareto import plot_pareto

    plot_pareto(args.out / "pareto.png", trials, chosen=best)
    print(f"Pareto plot: {args.out / 'pareto.png'}")
    data = dataclasses.asdict(params)
    (args.out / "baseline.json").write_text(json.dumps(data, indent=2))  # ComplianceParams fields only
    run = {"baseline": "baseline.json", "study": chosen_study, "trial": best.number, "run": run_info()}
    (args.out / "baseline_run.json").write_text(json.dumps(run, indent=2))
    names = [n for n in SEARCH_SPACE if not n.endswith("_fraction")] + ["k0", "b2", "b0"]
    print(json.dumps({k: data[k] for k in names}, indent=2))


if __name__ == "__main__":
    main()
