"""A policy's "no safe set" verdicts against the per-condition optimum's, on held-out conditions.

    python -m evaluate.feasibility --policy pretrained --n-conditions 40 --optimum-trials 60
    python -m evaluate.feasibility --hidden slope=0.05:0.2      # the hidden-context split

The policy's feasibility estimate (fllwr_gym.policy.calibrate_feasibility: a logistic map of its
critic's value at its own action, fitted on --n-calibration landings of the policy on conditions drawn
from its env with --calibration-seed) gives p_safe at each held-out condition (--n-conditions drawn
with --seed from the policy's env: the i.i.d. split; with --hidden FIELD=LOW:HIGH, those unobserved
fields drawn too: fllwr_gym.envs.splits, the hidden split). Its verdict "no safe set" (p_safe <
--threshold) is scored against two truths: the per-condition optimum's (an Optuna study per condition,
evaluate.compare_methods' optimum, --optimum-trials trials: "no safe set" where no trial is feasible)
and the policy's own landing (it fails). Prints the table (precision, recall, the counts; AUROC of
p_safe against the policy's outcome) and writes OUT/feasibility.json (every condition's p_safe, outcome
and verdict, the calibration, the settings, the times).
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fllwr_gym.cli import import_job
from fllwr_gym.command_line import SEED, cli_main, field, parse, parse_ranges, user_errors
from fllwr_gym.envs.splits import ContextSplits
from fllwr_gym.fllwr.simulation.batch import simulate_landings
from fllwr_gym.parallel import parallel_map
from fllwr_gym.param_sets import conditions_to_dict
from fllwr_gym.policy import (
    CALIBRATION_LANDINGS,
    CALIBRATION_SEED,
    FEASIBILITY_THRESHOLD,
    calibrate_feasibility,
    heldout_conditions,
    load_policy,
    policy_verdict,
)
from fllwr_gym.run_info import run_info


@dataclass(frozen=True)
class Args:
    policy: str = field("pretrained", "trained policy (.zip, its config.json beside it) or 'pretrained'")
    n_conditions: int = field(40, "held-out conditions", low=1)
    seed: int = field(2024, "seed of the held-out conditions", **SEED)
    hidden: tuple[str, ...] = field(
        (), "unobserved fields drawn too, FIELD=LOW:HIGH each (the hidden split)", metavar="FIELD=LOW:HIGH"
    )
    n_calibration: int = field(
        CALIBRATION_LANDINGS, "landings of the policy its estimate is fitted on", low=2
    )
    calibration_seed: int = field(CALIBRATION_SEED, "seed of the calibration conditions", **SEED)
    threshold: float = field(FEASIBILITY_THRESHOLD, "p_safe below which the verdict is 'no safe set'")
    optimum_trials: int = field(60, "Optuna trials of each per-condition study", low=1)
    optimum_seed: int = field(0, "sampler seed of the per-condition studies", **SEED)
    n_workers: int = field(1, "processes for the landings and the studies", low=1)
    progress: bool = field(True, "progress bars (on stderr)")
    out: Path = field(Path("runs/feasibility"), "output folder", path="output")  # noqa: RUF009 (an immutable Path)


def scores(predicted: Sequence[bool], truth: Sequence[bool]) -> dict[str, Any]:
    """Precision and recall of ``predicted`` (positive: "no safe set") against ``truth``, with the
    counts; None where a ratio has no case."""
    p, t = np.asarray(predicted, dtype=bool), np.asarray(truth, dtype=bool)
    tp, fp, fn = int(np.sum(p & t)), int(np.sum(p & ~t)), int(np.sum(~p & t))
    return {
        "precision": tp / (tp + fp) if tp + fp else None,
        "recall": tp / (tp + fn) if tp + fn else None,
        "true_positive": tp,
        "false_positive": fp,
        "false_negative": fn,
        "positives": int(t.sum()),
        "n": len(t),
    }


def auroc(scores_: Sequence[float], positive: Sequence[bool]) -> float | None:
    """Area under the ROC curve of ``scores_`` ranking the ``positive`` cases first (ties half), None
    where one class is empty."""
    s, y = np.asarray(scores_, dtype=np.float64), np.asarray(positive, dtype=bool)
    pos, neg = s[y], s[~y]
    if not len(pos) or not len(neg):
        return None
    wins = (pos[:, None] > neg[None, :]).sum() + 0.5 * (pos[:, None] == neg[None, :]).sum()
    return float(wins / (len(pos) * len(neg)))


def _ratio(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def evaluate(args: Args) -> dict[str, Any]:
    """Run what ``args`` describes; returns the document written to OUT/feasibility.json."""
    _optimum = import_job("evaluate.compare_methods")._optimum  # fllwr_gym.evaluate in a wheel

    with user_errors(ValueError, TypeError, OSError):
        policy = load_policy(args.policy)
        hidden = parse_ranges(args.hidden, flag="--hidden")
        if hidden:
            splits = ContextSplits.of_env(policy.env, hidden=hidden)
            conditions = splits.draw("hidden", args.n_conditions, args.seed)
        else:
            conditions = heldout_conditions(policy.env_kwargs, args.n_conditions, args.seed)
    options = policy.env.sim_options
    start = time.perf_counter()
    feasibility = calibrate_feasibility(
        policy, n=args.n_calibration, seed=args.calibration_seed, n_workers=args.n_workers
    )
    calibration_s = time.perf_counter() - start
    params, p_safe = policy_verdict(policy, conditions, feasibility)
    landed = simulate_landings(
        conditions, params, options=options, n_workers=args.n_workers, metrics_only=True
    )
    policy_success = [bool(m["success"]) for m in landed]
    args.out.mkdir(parents=True, exist_ok=True)
    storage = str(args.out / "optimum.log")
    jobs = [
        (i, c, None, options, args.optimum_trials, args.optimum_seed, storage)
        for i, c in enumerate(conditions)
    ]
    start = time.perf_counter()
    label = f"optimum: {len(jobs)} studies of {args.optimum_trials} trials"
    results = parallel_map(_optimum, jobs, args.n_workers, chunksize=1, progress=args.progress and label)
    optimum_s = time.perf_counter() - start
    feasible = [r[3] for r in results]
    verdict = [bool(p < args.threshold) for p in p_safe]
    against_optimum = scores(verdict, [n == 0 for n in feasible])
    against_policy = scores(verdict, [not s for s in policy_success])
    document = {
        "policy": args.policy,
        "split": "hidden" if hidden else "iid",
        "hidden": {k: list(v) for k, v in hidden.items()},
        "seed": args.seed,
        "threshold": args.threshold,
        "optimum_trials": args.optimum_trials,
        "calibration": {**feasibility.to_dict(), "seed": args.calibration_seed},
        "against_optimum": against_optimum,
        "against_policy": {**against_policy, "auroc": auroc(-p_safe, [not s for s in policy_success])},
        "wall_s": {"calibration": round(calibration_s, 1), "optimum": round(optimum_s, 1)},
        "conditions": [
            {
                "conditions": conditions_to_dict(c),
                "p_safe": float(p),
                "policy_success": s,
                "optimum_feasible_trials": n,
            }
            for c, p, s, n in zip(conditions, p_safe, policy_success, feasible, strict=True)
        ],
        "run": run_info(),
    }
    (args.out / "feasibility.json").write_text(json.dumps(document, indent=2) + "\n")
    print(
        f"| 'no safe set' (p_safe < {args.threshold:g}) against | precision | recall | TP | FP | FN | "
        "truth positives / n |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, s in (
        ("the optimum (no feasible trial)", against_optimum),
        ("the policy's landing (fails)", against_policy),
    ):
        print(
            f"| {name} | {_ratio(s['precision'])} | {_ratio(s['recall'])} | {s['true_positive']} | "
            f"{s['false_positive']} | {s['false_negative']} | {s['positives']} / {s['n']} |"
        )
    print(
        f"AUROC of p_safe against the policy's failures: {_ratio(document['against_policy']['auroc'])}; "
        f"calibration: {feasibility.successes} of {feasibility.n} landings safe, {calibration_s:.0f} s; "
        f"optimum studies {optimum_s:.0f} s; wrote {args.out}/feasibility.json"
    )
    return document


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError):
        args = parse(Args, argv, __doc__)
    evaluate(args)


if __name__ == "__main__":
    main()
