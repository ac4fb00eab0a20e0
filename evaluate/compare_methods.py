"""Compare ways of choosing compliance parameters on the same held-out landings.

    python -m evaluate.compare_methods --heldout runs/policy/sac/heldout.json \\
        --policy runs/policy/sac/model.zip --atlas runs/policy/atlas/atlas.json --out runs/policy/compare

Methods, each landing every held-out condition once (same conditions, same simulation options):

* ``baseline``: ``BASELINE_PARAMS`` everywhere;
* ``policy``: a trained policy (``fllwr_gym.policy.policy_params``, its mean action);
* ``atlas-nearest``: the set of the nearest safe atlas cell (``fllwr_gym.tuning.atlas_query.atlas_lookup``);
* ``atlas-interp``: the tuned fields interpolated between the safe atlas cells around the condition
  (``fllwr_gym.tuning.atlas_query.atlas_interpolated``: trilinear weights over v_z, v_x, payload,
  renormalised over the safe corners; geometric for log-scaled fields); outside the grid the nearest
  grid values are used;
* ``optimum``: per condition, an Optuna study (``train.sweep``'s TPE, two margins, landing constraints)
  of --optimum-trials trials, trial 0 the baseline and the atlas-nearest set warm-started: its best
  feasible set (largest weakest margin), or, if it found none, its best-reward trial (a failure).
  Only for the first --optimum-max conditions (0: all); rows say on how many conditions.

Writes OUT/summary.csv, OUT/summary.json (the table and the settings), OUT/landings.csv (one row per
landing) and OUT/margins_vs_vz.png (torque and height margins in % against |v_z|, per method;
failed landings crossed in the torque panel and left out of the height panel, since they stop early);
prints the table (markdown).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fllwr_gym.command_line import SEED, cli_main, field, parse, user_errors
from fllwr_gym.fllwr.objectives import landing_constraints, landing_reward, total_reward
from fllwr_gym.fllwr.params import BASELINE_PARAMS, ComplianceParams, DescentConditions
from fllwr_gym.fllwr.simulation.batch import simulate_landings
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.fllwr.spaces import DEFAULT_TUNED
from fllwr_gym.parallel import parallel_map
from fllwr_gym.param_sets import conditions_to_dict, params_to_dict
from fllwr_gym.policy import load_condition_set, load_policy
from fllwr_gym.run_info import run_info
from fllwr_gym.tuning.atlas_query import atlas_interpolated, atlas_lookup, load_atlas

METHODS = ("baseline", "policy", "atlas-nearest", "atlas-interp", "optimum")


@dataclass(frozen=True)
class Args:
    heldout: Path = field(Path("runs/policy/sac/heldout.json"), "held-out conditions file", path="input")  # noqa: RUF009
    policy: Path | None = field(  # noqa: RUF009
        None, "trained policy (.zip, its config.json beside it); none: skip", path="input"
    )
    atlas: Path | None = field(None, "atlas.json of train.atlas; none: skip the atlas methods", path="input")  # noqa: RUF009
    optimum_trials: int = field(30, "Optuna trials per condition for the optimum (0: skip it)")
    optimum_max: int = field(0, "optimise only the first N held-out conditions (0: all)")
    optimum_seed: int = field(0, "sampler seed of the per-condition studies", **SEED)
    duration: float | None = field(None, "simulated s after touchdown (default: the policy's, else 3.0)")
    n_workers: int = field(2, "processes for the landings and the per-condition studies", low=1)
    progress: bool = field(True, "progress bars (on stderr) for the studies and the landings")
    out: Path = field(Path("runs/policy/compare"), "output folder", path="output")  # noqa: RUF009 (an immutable Path)


# --- landings --------------------------------------------------------------------------------------


def _row(metrics: Mapping[str, Any]) -> dict[str, Any]:
    reward = total_reward(landing_reward(metrics))
    return {
        "success": bool(metrics["success"]),
        "failure_reason": str(metrics["failure_reason"]),
        "torque_margin": float(metrics["torque_margin"]),
        "height_margin": float(metrics["height_margin"]),
        "peak_torque": float(metrics["peak_torque"]),
        "peak_command_torque": float(metrics["peak_command_torque"]),
        "command_torque_margin": -landing_constraints(metrics)["torque"],
        "min_body_height": float(metrics["min_body_height"]),
        "reward": float(reward),
    }


def _optimum(job: tuple[int, DescentConditions, ComplianceParams | None, SimulationOptions, int, int, str]):
    """Per-condition study; returns (best params, how it was chosen, trials run, feasible count)."""
    import optuna

    from fllwr_gym.tuning.sweep import (
        RunSettings,
        SweepSpec,
        best_trial,
        feasible_trials,
        optimize,
        trial_params,
        trial_reward,
    )

    index, conditions, warm, options, n_trials, seed, storage = job
    spec = SweepSpec(conditions=conditions, objective="margins", tuned=DEFAULT_TUNED, options=options)
    settings = RunSettings(seed=seed + index, n_workers=1, storage=storage, progress=False)
    name = f"optimum/{index:03d}"
    warm_start = [] if warm is None else [(warm, "atlas-nearest")]
    existing = optuna.get_all_study_summaries(settings.open_storage(), include_best_trial=False)
    done = 0
    for summary in existing:
        if summary.study_name == name:
            done = summary.n_trials
    study = optimize(name, spec, settings, max(0, n_trials - done), warm_start=warm_start)
    best = best_trial(study)
    chosen = "best feasible"
    if best is None:
        complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
        best = max(complete, key=trial_reward)
        chosen = "no safe set found (best reward)"
    return trial_params(study, best), chosen, len(study.trials), len(feasible_trials(study))


# --- summary ---------------------------------------------------------------------------------------

COLUMNS = (
    "method",
    "n",
    "success_rate",
    "torque_margin_mean",
    "command_torque_margin_worst",
    "height_margin_mean",
    "height_margin_worst",
    "torque_margin_mean_success",
    "height_margin_mean_success",
    "reward_mean",
    "failures",
)


def summarise(method: str, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Success rate, mean and worst margins, mean reward and failure reasons (counts) of ``rows``;
    means over every landing, failed ones included (a failed landing stops early, at the failure, so
    its height margin may be large), and the mean margins of the successful landings alone. The worst
    torque margin is that of the *commanded* peak torque, 1 − τ_cmd / 200 N·m (negative: saturated): the
    delivered torque is clipped at the limit, so its worst margin would read 0 % wherever one landing
    saturates."""
    torque = np.array([r["torque_margin"] for r in rows])
    command = np.array([r["command_torque_margin"] for r in rows])
    height = np.array([r["height_margin"] for r in rows])
    ok = np.array([bool(r["success"]) for r in rows])
    reasons = Counter(r["failure_reason"] for r in rows if not r["success"])
    return {
        "method": method,
        "n": len(rows),
        "success_rate": float(np.mean([r["success"] for r in rows])),
        "torque_margin_mean": float(torque.mean()),
        "command_torque_margin_worst": float(command.min()),
        "height_margin_mean": float(height.mean()),
        "height_margin_worst": float(height.min()),
        "torque_margin_mean_success": float(torque[ok].mean()) if ok.any() else math.nan,
        "height_margin_mean_success": float(height[ok].mean()) if ok.any() else math.nan,
        "reward_mean": float(np.mean([r["reward"] for r in rows])),
        "failures": ", ".join(f"{k} {v}" for k, v in sorted(reasons.items())) or "none",
    }


def land_and_summarise(
    method: str,
    conditions: Sequence[DescentConditions],
    params: Sequence[ComplianceParams],
    options: SimulationOptions,
    n_workers: int = 1,
) -> dict[str, Any]:
    """Land each condition once with its set (``simulate_landings``, metrics only) and :func:`summarise`
    the landings: one method's row, for jobs that choose the sets their own way (train.policy_curves,
    train.contextual_bo)."""
    metrics = simulate_landings(conditions, params, options=options, n_workers=n_workers, metrics_only=True)
    return summarise(method, [_row(m) for m in metrics])


def markdown_table(summary: Sequence[Mapping[str, Any]]) -> str:
    head = (
        "| method | landings | success | torque m. mean | commanded torque m. worst | height m. mean "
        "| height m. worst | successes: torque m. / height m. mean | reward mean | failures |"
    )
    lines = [head, "| " + " | ".join(["---"] * 10) + " |"]
    for s in summary:
        lines.append(
            f"| {s['method']} | {s['n']} | {100 * s['success_rate']:.1f} % "
            f"| {100 * s['torque_margin_mean']:.1f} % | {100 * s['command_torque_margin_worst']:.1f} % "
            f"| {100 * s['height_margin_mean']:.1f} % | {100 * s['height_margin_worst']:.1f} % "
            f"| {100 * s['torque_margin_mean_success']:.1f} % / "
            f"{100 * s['height_margin_mean_success']:.1f} % "
            f"| {s['reward_mean']:.3f} | {s['failures']} |"
        )
    return "\n".join(lines)


def plot_margins(rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = [m for m in METHODS if any(r["method"] == m for r in rows)]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharex=True)
    n_failed = sum(not r["success"] for r in rows)
    for ax, key, label in (
        (axes[0], "torque_margin", "torque margin"),
        (axes[1], "height_margin", "height margin"),
    ):
        for k, method in enumerate(methods):
            mine = [r for r in rows if r["method"] == method]
            vz = np.array([abs(r["vertical_velocity"]) for r in mine]) + 0.012 * (k - len(methods) / 2)
            ok = np.array([bool(r["success"]) for r in mine])
            y = 100.0 * np.array([float(r[key]) for r in mine])
            colour = f"C{k}"
            ax.scatter(vz[ok], y[ok], s=18, color=colour, label=method)
            if key == "torque_margin" and (~ok).any():  # a failed landing's height margin is not real
                ax.scatter(
                    vz[~ok], y[~ok], s=40, color=colour, marker="x", label=f"{method}: failed (stopped early)"
                )
        ax.set_xlabel("descent speed |v_z| at touchdown [m/s]")
        ax.set_ylabel(f"{label} [%]")
        ax.grid(alpha=0.3)
    axes[0].set_title("torque margin (×: failed landing, stopped early)", fontsize=10)
    axes[1].set_title(
        f"height margin of safe landings ({n_failed} failed landings left out: they stop early)", fontsize=10
    )
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=8)
    fig.suptitle("held-out landings: margins against descent speed |v_z|")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# --- main ------------------------------------------------------------------------------------------


def compare(args: Args) -> list[dict[str, Any]]:
    """Run the comparison ``args`` describes; returns the summary rows (also written to ``args.out``)."""
    with user_errors(ValueError, TypeError, OSError):  # the input files: missing, unreadable, not theirs
        heldout = load_condition_set(args.heldout)
        policy = load_policy(args.policy) if args.policy is not None else None
        atlas = load_atlas(args.atlas) if args.atlas is not None else None
        if args.duration is not None:
            options = SimulationOptions(duration_after_touchdown=args.duration)
        elif policy is not None:
            options = policy.sim_options
        else:
            options = SimulationOptions()
    chosen: dict[str, list[ComplianceParams | None]] = {"baseline": [BASELINE_PARAMS] * len(heldout)}
    if policy is not None:
        chosen["policy"] = [policy.params(c) for c in heldout]
    if atlas is not None:
        chosen["atlas-nearest"] = [atlas_lookup(atlas, c) for c in heldout]
        chosen["atlas-interp"] = [atlas_interpolated(atlas, c) for c in heldout]
    args.out.mkdir(parents=True, exist_ok=True)
    notes: dict[int, str] = {}
    optimum_time = 0.0
    if args.optimum_trials > 0:
        count = len(heldout) if args.optimum_max <= 0 else min(args.optimum_max, len(heldout))
        storage = str(args.out / "optimum.log")
        warm = chosen.get("atlas-nearest", [None] * len(heldout))
        jobs = [
            (i, heldout[i], warm[i], options, args.optimum_trials, args.optimum_seed, storage)
            for i in range(count)
        ]
        start = time.perf_counter()
        label = f"optimum: {count} studies of {args.optimum_trials} trials"
        results = parallel_map(_optimum, jobs, args.n_workers, chunksize=1, progress=args.progress and label)
        optimum_time = time.perf_counter() - start
        chosen["optimum"] = [r[0] for r in results]
        notes = {i: f"{r[1]}, {r[3]} of {r[2]} trials feasible" for i, r in enumerate(results)}
    landed, keys = [], []
    for method in METHODS:
        for i, params in enumerate(chosen.get(method, [])):
            if params is not None:
                landed.append((heldout[i], params))
                keys.append((method, i, params))
    start = time.perf_counter()
    metrics = simulate_landings(
        [c for c, _ in landed],
        [p for _, p in landed],
        options=options,
        n_workers=args.n_workers,
        metrics_only=True,
        progress=args.progress and f"landings of {len(chosen)} methods",
    )
    results = [_row(m) for m in metrics]
    landing_time = time.perf_counter() - start
    rows = []
    for (method, i, params), result in zip(keys, results, strict=True):
        c = heldout[i]
        rows.append(
            {
                "method": method,
                "condition": i,
                **{k: v for k, v in conditions_to_dict(c).items() if k not in ("foot_offsets", "faults")},
                **result,
                "note": notes.get(i, "") if method == "optimum" else "",
                "params": params_to_dict(params),
            }
        )
    summary = [summarise(m, [r for r in rows if r["method"] == m]) for m in METHODS if m in chosen]
    missing = {m: sum(p is None for p in chosen[m]) for m in chosen if any(p is None for p in chosen[m])}
    with (args.out / "summary.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(summary)
    with (args.out / "landings.csv").open("w", newline="") as f:
        names = [k for k in rows[0] if k != "params"]
        writer = csv.DictWriter(f, fieldnames=names, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    document = {
        "heldout": str(args.heldout),
        "n_conditions": len(heldout),
        "policy": None if args.policy is None else str(args.policy),
        "atlas": None if args.atlas is None else str(args.atlas),
        "optimum_trials": args.optimum_trials,
        "options": dataclasses.asdict(options),
        "no_set": missing,
        "wall_s": {"optimum": round(optimum_time, 1), "landings": round(landing_time, 1)},
        "summary": summary,
        "landings": rows,
        "run": run_info(),
    }
    (args.out / "summary.json").write_text(json.dumps(document, indent=2) + "\n")
    plot_margins(rows, args.out / "margins_vs_vz.png")
    print(markdown_table(summary))
    if missing:
        print(f"no parameter set (not landed): {missing}")
    print(
        f"{len(heldout)} held-out conditions; optimum studies {optimum_time:.0f} s, landings "
        f"{landing_time:.0f} s; wrote {args.out}/summary.csv, summary.json, landings.csv, margins_vs_vz.png"
    )
    return summary


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError):  # bad flag values
        args = parse(Args, argv, __doc__)
    compare(args)


if __name__ == "__main__":
    main()
