"""Sampler comparison on the paper's parabolic case (000 Table 3: v_z −2.1 m/s, v_x 0.4 m/s, 180 kg).

    python -m train.sweep_compare                        # small budgets (SMALL_BUDGETS), a quick check
    python -m train.sweep_compare --budgets 50 200       # the reference budgets (REFERENCE_BUDGETS), ~10 min

For each sampler (TPE multivariate, GP, random search; same seed), a two-objective study (torque margin,
height margin, with the landing constraints) starting cold (no baseline trial, so that "trials to the
first feasible set" means something), run up to the largest budget. Prints, per sampler and budget, the
trials to the first feasible set and, over the feasible trials among the first BUDGET, the best torque
margin, the best height margin and the margins of the best set (largest weakest margin, min(torque,
height), as train.sweep's best.json), against the baseline parameters' margins. Studies live in
OUT/journal.log and resume (rerunning with a larger budget only adds the missing trials); the table
goes to OUT/compare.json.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import TrialState

from fllwr_gym.command_line import SEED, check_writable, cli_main, field, parse
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.objectives import landing_constraints, landing_reward, total_reward
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions, simulate_landing
from fllwr_gym.parallel import parallel_map
from fllwr_gym.run_info import run_info
from fllwr_gym.tuning.storage import open_storage
from fllwr_gym.tuning.sweep import LandingObjective, SweepSpec, feasible, make_sampler, weakest_margin

REFERENCE_BUDGETS = (50, 200)
"""The budgets of a full comparison (docs/results/samplers.md reports 50, 100 and 200 trials)."""
SMALL_BUDGETS = (10, 20)
"""The default: a check that the script runs, in about a minute."""
SAMPLERS = ("tpe", "gp", "random")
CASE = "parabolic"


@dataclass(frozen=True)
class Args:
    budgets: tuple[int, ...] = field(SMALL_BUDGETS, f"trial budgets to report (full: {REFERENCE_BUDGETS})")
    samplers: tuple[str, ...] = field(SAMPLERS, "samplers to compare")
    seed: int = field(0, "seed of every sampler", **SEED)
    n_startup_trials: int = field(10, "random trials before TPE / GP model the results")
    n_workers: int = field(
        2, "samplers run in parallel processes (each sampler's trials stay sequential)", low=1
    )
    out: Path = field(Path("runs/compare"), "folder of the journal and compare.json", path="output")  # noqa: RUF009


MARGINS = ("torque_margin", "height_margin")


def _run(sampler: str, args: Args) -> None:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    spec = SweepSpec(conditions=PAPER_CASES[CASE])
    study = optuna.create_study(
        study_name=f"compare/{sampler}/seed{args.seed}",
        storage=open_storage(args.out / "journal.log"),
        sampler=make_sampler(sampler, "margins", args.seed, args.n_startup_trials),
        directions=spec.directions,
        load_if_exists=True,
    )
    study.set_user_attr("sweep_spec", spec.to_attrs())
    done = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
    study.optimize(LandingObjective(spec), n_trials=max(0, max(args.budgets) - done))


def _summary(trials: list, budget: int, base: dict[str, float]) -> dict[str, Any]:
    first = trials[:budget]
    ok = [t for t in first if feasible(t)]
    better = [t for t in ok if all(t.user_attrs[m] > base[m] for m in MARGINS)]
    feasible_at = next((i + 1 for i, t in enumerate(trials) if feasible(t)), None)
    row: dict[str, Any] = {"trials": len(first), "feasible": len(ok), "first_feasible": feasible_at}
    if ok:
        best = max(ok, key=lambda t: (weakest_margin(t), -t.number))
        row.update(
            best_torque_margin=max(t.user_attrs["torque_margin"] for t in ok),
            best_height_margin=max(t.user_attrs["height_margin"] for t in ok),
            best_set=(best.number, best.user_attrs["torque_margin"], best.user_attrs["height_margin"]),
            better_than_baseline=len(better),
        )
    if better:
        top = max(better, key=lambda t: (weakest_margin(t), -t.number))
        row["best_better_set"] = (
            top.number,
            top.user_attrs["torque_margin"],
            top.user_attrs["height_margin"],
        )
    return row


@cli_main
def main(argv: list[str] | None = None) -> None:
    args = parse(Args, argv, __doc__)
    for sampler in args.samplers:  # every sampler made once, before any study
        try:
            make_sampler(sampler, "margins", args.seed, args.n_startup_trials)
        except ValueError as error:
            raise UsageError(f"--samplers {sampler!r}: {error}") from None
    check_writable(args.out)
    parallel_map(
        functools.partial(_run, args=args), args.samplers, args.n_workers, chunksize=1, what="sampler"
    )
    base = simulate_landing(PAPER_CASES[CASE], BASELINE_PARAMS, options=SimulationOptions()).metrics
    assert all(v <= 0.0 for v in landing_constraints(base).values()), "the baseline lands the case safely"
    report: dict[str, Any] = {
        "case": CASE,
        "baseline": {
            "torque_margin": base["torque_margin"],
            "height_margin": base["height_margin"],
            "reward": total_reward(landing_reward(base)),
        },
        "samplers": {},
    }
    print(
        f"parabolic case; baseline: torque margin {100 * base['torque_margin']:.1f} %, "
        f"height margin {100 * base['height_margin']:.1f} %"
    )
    print(
        "sampler | budget | feasible | first feasible | best torque m. | best height m. | best set (tm, hm)"
        " | sets better than the baseline on both margins (best)"
    )
    for sampler in args.samplers:
        study = optuna.load_study(
            study_name=f"compare/{sampler}/seed{args.seed}", storage=open_storage(args.out / "journal.log")
        )
        trials = sorted(
            study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)), key=lambda t: t.number
        )
        rows = {budget: _summary(trials, budget, base) for budget in args.budgets}
        report["samplers"][sampler] = rows
        for budget, r in rows.items():
            if r["feasible"]:
                n, tm, hm = r["best_set"]
                cells = (
                    f"{100 * r['best_torque_margin']:.1f} % | {100 * r['best_height_margin']:.1f} % | "
                    f"#{n}: {100 * tm:.1f} %, {100 * hm:.1f} % | {r['better_than_baseline']}"
                )
                if "best_better_set" in r:
                    n, tm, hm = r["best_better_set"]
                    cells += f" (#{n}: {100 * tm:.1f} %, {100 * hm:.1f} %)"
            else:
                cells = "- | - | no feasible set"
            print(f"{sampler} | {budget} | {r['feasible']}/{r['trials']} | {r['first_feasible']} | {cells}")
    (args.out / "compare.json").write_text(json.dumps({**report, "run": run_info()}, indent=2) + "\n")
    print(f"wrote {args.out / 'compare.json'}")


if __name__ == "__main__":
    main()
