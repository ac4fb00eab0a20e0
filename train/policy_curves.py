"""Learning curves of SAC, PPO and TD3 at equal landing budgets: held-out success and mean margins
against landings spent, several seeds each, with the atlas and the per-condition optimum as references.

    python -m train.policy_curves                                   # smoke run: 200 landings a run
    python -m train.policy_curves --budget 1500 --checkpoint-every 500 --seeds 0 1 2 \\
        --heldout runs/policy/heldout100.json --reference runs/policy/compare-100/summary.json \\
        --atlas runs/policy/atlas-v2/atlas.json --figure docs/policy_curves.png
    python -m train.policy_curves --budget 3000 --checkpoint-every 500 --extra-curve cBO=runs/cbo/curve.json

Each (algorithm, seed) is one ordinary train.policy run in OUT/ALGO-sSEED (its own config.json,
checkpoints every --checkpoint-every landings and the untrained model as ckpt_0), on one core: one
DummyVecEnv, one torch thread, no EvalCallback. The env is the env's defaults with the height margin
weighted twice (--clearance-weight 2, the comparison in docs/results/policies.md; the shipped policy
uses 3); the algorithms keep train.policy's settings, except PPO's rollout, which at a few thousand
landings is --ppo-n-steps landings per update, minibatches of --ppo-batch-size (the budget must be a
multiple of --ppo-n-steps, so that every algorithm lands exactly --budget times).

Every checkpoint, and the final model.zip, lands the held-out conditions (--heldout; if the file does
not exist, --n-heldout conditions are drawn from the env's distribution with --heldout-seed and saved
there) once each with its deterministic policy; the success rate and mean torque and height margins are
evaluate.compare_methods.summarise's. A checkpoint at n landings is the model after n landings'
worth of updates (PPO: the updates of the rollouts finished by then, n rounded down to a multiple of
--ppo-n-steps).

Resumable: a run that reached the budget is not trained again, a run cut short continues from its last
checkpoint (train.policy --resume), and a checkpoint already landed on the same held-out set is not
landed again (OUT/ALGO-sSEED/curve.json). Written: OUT/curves.csv and OUT/curves.json (one row per
algorithm, seed and checkpoint) and the figure (--figure): three panels, mean over seeds as a line,
the per-seed min–max as a band, the reference methods of --reference (a compare_methods summary.json
on the same held-out set) as horizontal lines. --extra-curve NAME=PATH adds a curve family from a JSON
list of {"landings", "success_rate", "torque_margin_mean", "height_margin_mean", "seed"} rows.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from fllwr_gym.command_line import SEED, cli_main, field, parse, user_errors
from fllwr_gym.errors import UsageError
from fllwr_gym.param_sets import read_json
from fllwr_gym.policy import (
    CONFIG_NAME,
    env_kwargs_from_json,
    env_kwargs_to_json,
    heldout_conditions,
    load_condition_set,
    save_condition_set,
)
from fllwr_gym.run_info import run_info
from fllwr_gym.tuning.atlas_query import load_atlas

from .policy import Args as TrainArgs
from .policy import algorithm_kwargs, env_kwargs_of, train

ALGORITHMS = ("SAC", "PPO", "TD3")
SMOKE_BUDGET = 200  # landings per run by default: a quick check that everything runs
SMOKE_CHECKPOINT_EVERY = 100
FULL_BUDGET = 3000  # the full comparison (docs/results/policies.md reports runs of 1500)
FULL_CHECKPOINT_EVERY = 500
PPO_N_STEPS = 100  # landings per PPO update: 30 updates in 3000 landings (train.policy's 256: 11)
PPO_BATCH_SIZE = 50  # 2 minibatches × 10 epochs = 20 gradient steps per update, 600 in 3000 landings
CLEARANCE_WEIGHT = 2.0  # the comparison in docs/results/policies.md (models/sac-fllwr uses 3)
METRICS = ("success_rate", "torque_margin_mean", "height_margin_mean")
REFERENCES = ("atlas-interp", "atlas-nearest", "optimum")
NOTES = {  # compare_methods.summarise's means are over every landing, failed ones included
    "torque_margin_mean": "\n(over all landings, failed ones included)",
    "height_margin_mean": "\n(all landings; a failed one stops early, so its margin is not its lowest)",
}


@dataclass(frozen=True)
class Args:
    algos: tuple[Literal["SAC", "PPO", "TD3"], ...] = field(ALGORITHMS, "algorithms compared", metavar="ALGO")
    seeds: tuple[int, ...] = field((0, 1, 2), "seeds of each algorithm (train.policy --seed)", **SEED)
    budget: int = field(SMOKE_BUDGET, f"landings per run (the full comparison: {FULL_BUDGET})", low=1)
    checkpoint_every: int = field(
        SMOKE_CHECKPOINT_EVERY,
        f"landings between evaluated checkpoints (full: {FULL_CHECKPOINT_EVERY})",
        low=1,
    )
    heldout: Path = field(  # noqa: RUF009
        Path("runs/policy/heldout100.json"), "held-out conditions file (drawn if missing)", path="output-file"
    )
    n_heldout: int = field(100, "conditions drawn when --heldout does not exist", low=1)
    heldout_seed: int = field(30_000, "seed of that draw (fllwr_gym.policy.heldout_conditions)", **SEED)
    clearance_weight: float = field(CLEARANCE_WEIGHT, "weight of the height margin in the reward")
    ranges: tuple[str, ...] = field(
        (), "condition distribution, FIELD=LOW:HIGH each (default: the env's)", metavar="FIELD=LOW:HIGH"
    )
    duration: float = field(3.0, "simulated seconds after touchdown at most")
    ppo_n_steps: int = field(PPO_N_STEPS, "PPO: landings per update (the budget a multiple of it)", low=1)
    ppo_batch_size: int = field(PPO_BATCH_SIZE, "PPO: minibatch size", low=1)
    learning_starts: int = field(200, "SAC/TD3: uniformly random landings before learning")
    net_arch: tuple[int, ...] = field((256, 256), "hidden layer sizes of actor and critic")
    n_workers: int = field(1, "processes landing the held-out conditions", low=1)
    reference: Path | None = field(  # noqa: RUF009
        None, "compare_methods summary.json: reference lines (none: no lines)", path="input"
    )
    atlas: Path | None = field(  # noqa: RUF009
        None, "the reference's atlas.json, for the atlas's landing count in the legend", path="input"
    )
    extra_curve: tuple[str, ...] = field(
        (), "NAME=PATH: another curve family (JSON rows)", metavar="NAME=PATH"
    )
    figure: Path | None = field(None, "figure path (default: OUT/policy_curves.png)", path="output-file")  # noqa: RUF009
    train: bool = field(True, "train missing runs (--no-train: evaluate and plot what exists)")
    progress: bool = field(False, "training progress bars")
    out: Path = field(Path("runs/policy_curves"), "output folder", path="output")  # noqa: RUF009


# --- runs ------------------------------------------------------------------------------------------


def run_folder(args: Args, algo: str, seed: int) -> Path:
    return args.out / f"{algo.lower()}-s{seed}"


def train_args(args: Args, algo: str, seed: int) -> Any:
    """The ``train.policy.Args`` of one run."""
    ppo = {"n_steps": args.ppo_n_steps, "batch_size": args.ppo_batch_size} if algo == "PPO" else {}
    return TrainArgs(
        algo=algo,  # type: ignore[arg-type]
        total_timesteps=args.budget,
        seed=seed,
        n_envs=1,
        vec_env="dummy",
        ranges=args.ranges,
        duration=args.duration,
        clearance_weight=args.clearance_weight,
        heldout=args.heldout,
        eval_freq=0,  # the checkpoints are landed afterwards, margins included
        checkpoint_freq=args.checkpoint_every,
        initial_checkpoint=True,
        learning_starts=args.learning_starts,
        net_arch=args.net_arch,
        torch_threads=1,
        progress=args.progress,
        out=run_folder(args, algo, seed),
        **ppo,
    )


def _json(value: Any) -> Any:
    return json.loads(json.dumps(value))


def trained_to(folder: Path) -> int:
    """Landings a run's model.zip has learnt from (0: no finished run in ``folder``)."""
    config_path = folder / CONFIG_NAME
    if not (folder / "model.zip").is_file() or not config_path.is_file():
        return 0
    runs = read_json(config_path).get("runs") or []
    return int(runs[-1]["to_timesteps"]) if runs else 0


def checkpoints(folder: Path) -> dict[int, Path]:
    """``{landings: checkpoint}`` of a run (``ckpt_N_steps.zip``)."""
    found = {}
    for path in (folder / "checkpoints").glob("ckpt_*_steps.zip"):
        match = re.fullmatch(r"ckpt_(\d+)_steps\.zip", path.name)
        if match:
            found[int(match[1])] = path
    return dict(sorted(found.items()))


def _within(wanted: Any, saved: Any) -> bool:
    """``wanted`` is ``saved``, which may have more keys (SB3 adds ``use_sde`` to ``policy_kwargs``)."""
    if isinstance(wanted, dict):
        return isinstance(saved, dict) and all(k in saved and _within(v, saved[k]) for k, v in wanted.items())
    return wanted == saved


def check_same_settings(folder: Path, wanted: Any) -> None:
    """``UsageError`` if the run in ``folder`` was made with other env or algorithm settings."""
    config = read_json(folder / CONFIG_NAME)
    env = _json(env_kwargs_to_json(env_kwargs_of(wanted)))
    algo = _json(algorithm_kwargs(wanted))
    saved_env = config.get("env")
    if isinstance(saved_env, Mapping):  # read as load_policy reads it: a key added since takes its default
        saved_env = _json(env_kwargs_to_json(env_kwargs_from_json(saved_env)))
    same = _within(env, saved_env) and _within(algo, config.get("algorithm_kwargs"))
    if config.get("algorithm") != wanted.algo or not same:
        raise UsageError(
            f"{folder} holds a run with other settings than these (env, algorithm or its arguments): "
            "use another --out, or remove the folder"
        )


def ensure_trained(args: Args, algo: str, seed: int) -> float:
    """Train (or continue) one run up to the budget; returns the training seconds spent now."""
    wanted = train_args(args, algo, seed)
    folder = run_folder(args, algo, seed)
    if (folder / CONFIG_NAME).is_file():
        check_same_settings(folder, wanted)
    if trained_to(folder) >= args.budget:
        return 0.0
    if not args.train:
        return 0.0
    saved = {n: p for n, p in checkpoints(folder).items() if 0 < n < args.budget}
    start = time.perf_counter()
    if saved:
        last = saved[max(saved)]
        print(f"{algo} seed {seed}: continuing from {last}", flush=True)
        train(dataclasses.replace(wanted, resume=last, out=None))
    else:
        print(f"{algo} seed {seed}: training {args.budget} landings into {folder}", flush=True)
        train(wanted)
    return time.perf_counter() - start


# --- evaluation ------------------------------------------------------------------------------------


def heldout_set(args: Args) -> list[Any]:
    """The held-out conditions: the file, else a draw saved there (as compare_methods' 100 were)."""
    if not args.heldout.is_file():
        env_kwargs = env_kwargs_of(train_args(args, "SAC", 0))
        conditions = heldout_conditions(env_kwargs, args.n_heldout, args.heldout_seed)
        save_condition_set(args.heldout, conditions, seed=args.heldout_seed, run=run_info())
        print(f"drew {len(conditions)} held-out conditions (seed {args.heldout_seed}) into {args.heldout}")
    return load_condition_set(args.heldout)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def land_model(path: Path, conditions: Sequence[Any], n_workers: int) -> dict[str, Any]:
    """``compare_methods.summarise`` of the deterministic policy in ``path`` on ``conditions``."""
    from fllwr_gym.cli import import_job
    from fllwr_gym.policy import load_policy

    compare = import_job("evaluate.compare_methods")  # fllwr_gym.evaluate in an installed wheel
    policy = load_policy(path)
    params = [policy.params(c) for c in conditions]
    return compare.land_and_summarise(str(path), conditions, params, policy.sim_options, n_workers)


def evaluate_run(args: Args, algo: str, seed: int, conditions: Sequence[Any]) -> list[dict[str, Any]]:
    """One row per checkpoint of a run (the final model.zip at its landings), cached in curve.json."""
    folder = run_folder(args, algo, seed)
    cache_path = folder / "curve.json"
    key = _digest(args.heldout)
    cache: dict[str, Any] = {}
    if cache_path.is_file():
        cache = read_json(cache_path)
        if cache.get("heldout_sha256") != key:
            cache = {}
    done = {int(n): row for n, row in cache.get("rows", {}).items()}
    models = {n: p for n, p in checkpoints(folder).items() if n <= args.budget}
    final = trained_to(folder)
    if final:
        models[min(final, args.budget)] = folder / "model.zip"  # the final model, not its last checkpoint
    for landings, path in sorted(models.items()):
        if landings in done and done[landings]["model"] == path.name:
            continue
        start = time.perf_counter()
        summary = land_model(path, conditions, args.n_workers)
        wall = time.perf_counter() - start
        done[landings] = {
            "algo": algo,
            "seed": seed,
            "landings": landings,
            "model": path.name,
            **{k: v for k, v in summary.items() if k != "method"},
            "eval_wall_s": round(wall, 1),
        }
        print(
            f"{algo} seed {seed} @ {landings:>5} landings: success {100 * summary['success_rate']:.1f} %, "
            f"torque m. {100 * summary['torque_margin_mean']:.1f} %, "
            f"height m. {100 * summary['height_margin_mean']:.1f} % ({wall:.0f} s)",
            flush=True,
        )
        document = {"heldout": str(args.heldout), "heldout_sha256": key, "rows": done}
        cache_path.write_text(json.dumps(document, indent=2) + "\n")
    return [done[n] for n in sorted(done) if n in models]


# --- reference lines, extra curves, figure ---------------------------------------------------------


def reference_lines(args: Args, n_heldout: int) -> list[dict[str, Any]]:
    """The atlas and optimum rows of ``--reference`` with their landing costs (label)."""
    if args.reference is None:
        return []
    document = read_json(args.reference)
    if document.get("n_conditions") != n_heldout:
        print(f"warning: {args.reference} is on {document.get('n_conditions')} conditions, not {n_heldout}")
    atlas_cost = "atlas"
    if args.atlas is not None and args.atlas.is_file():
        cells = load_atlas(args.atlas)["cells"]
        trials = sum(int(c["n_trials"]) for c in cells)
        per = {int(c["n_trials"]) for c in cells}
        each = f" × {per.pop()} trials" if len(per) == 1 else ""
        atlas_cost = f"{len(cells)} cells{each} = {trials} landings, once for all conditions"
    trials = document.get("optimum_trials", 0)
    costs = {
        "atlas-interp": atlas_cost,
        "atlas-nearest": atlas_cost,
        "optimum": f"{trials} trials on each held-out condition itself: {trials * n_heldout} landings",
    }
    lines = []
    for row in document["summary"]:
        if row["method"] in REFERENCES:
            lines.append({**row, "label": f"{row['method']} ({costs[row['method']]})"})
    return lines


def extra_curves(items: Sequence[str]) -> list[dict[str, Any]]:
    """Rows of ``NAME=PATH`` curve files, ``algo`` set to NAME."""
    rows = []
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise UsageError(f"--extra-curve wants NAME=PATH, got {item!r}")
        document = read_json(path)
        items_ = document.get("rows") if isinstance(document, Mapping) else document
        if not isinstance(items_, list) or not items_:
            raise UsageError(f"--extra-curve {path}: expected a non-empty JSON list of rows")
        for i, row in enumerate(items_):
            missing = [k for k in ("landings", *METRICS) if k not in row]
            if missing:
                raise UsageError(f"--extra-curve {path}: row {i} has no {', '.join(missing)}")
            rows.append({**row, "algo": name, "seed": row.get("seed", 0)})
    return rows


def aggregate(rows: Sequence[Mapping[str, Any]], metric: str) -> tuple[np.ndarray, ...]:
    """(landings, mean, min, max, seeds) over the seeds present at each landing count."""
    by: dict[int, list[float]] = {}
    for r in rows:
        by.setdefault(int(r["landings"]), []).append(float(r[metric]))
    x = np.array(sorted(by))
    values = [np.array(by[n]) for n in x]
    return (
        x,
        np.array([v.mean() for v in values]),
        np.array([v.min() for v in values]),
        np.array([v.max() for v in values]),
        np.array([len(v) for v in values]),
    )


def plot_curves(
    rows: Sequence[Mapping[str, Any]], references: Sequence[Mapping[str, Any]], path: Path, title: str
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    families = list(dict.fromkeys(r["algo"] for r in rows))
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.6), sharex=True)
    styles = {"atlas-interp": ("0.45", "--"), "atlas-nearest": ("0.45", ":"), "optimum": ("k", "-.")}
    for ax, metric, label in zip(
        axes, METRICS, ("held-out success", "mean torque margin", "mean height margin"), strict=True
    ):
        for k, family in enumerate(families):
            mine = [r for r in rows if r["algo"] == family]
            x, mean, low, high, _ = aggregate(mine, metric)
            seeds = sorted({r["seed"] for r in mine})
            ax.fill_between(x, 100 * low, 100 * high, color=f"C{k}", alpha=0.18, linewidth=0)
            ax.plot(
                x, 100 * mean, color=f"C{k}", marker="osD^vP"[k % 6], ms=5, lw=2,
                label=f"{family}: mean of {len(seeds)} seed{'s' if len(seeds) > 1 else ''}, band min–max",
            )  # fmt: skip
        for ref in references:
            colour, style = styles[ref["method"]]
            ax.axhline(100 * ref[metric], color=colour, ls=style, lw=1.4, label=ref["label"])
        ax.set_title(label + NOTES.get(metric, "\n(deterministic policy, each condition once)"), fontsize=10)
        ax.set_xlabel("training landings spent")
        ax.set_ylabel(f"{label} [%]")
        ax.grid(alpha=0.3)
    axes[0].set_ylim(-2, 102)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=9, frameon=False)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.1 + 0.03 * max(0, (len(labels) - 3) // 3), 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --- main ------------------------------------------------------------------------------------------

CURVE_COLUMNS = ("algo", "seed", "landings", "model", *METRICS, "n", "height_margin_worst", "failures")


def final_table(rows: Sequence[Mapping[str, Any]], budget: int) -> str:
    """Markdown: the final checkpoint of each algorithm, mean ± half the min–max spread over seeds."""
    lines = [
        "| algorithm | seeds | landings | success | torque m. mean | height m. mean |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for family in dict.fromkeys(r["algo"] for r in rows):
        mine = [r for r in rows if r["algo"] == family]
        last = max(int(r["landings"]) for r in mine)
        final = [r for r in mine if int(r["landings"]) == last]
        cells = []
        for metric in METRICS:
            v = 100 * np.array([float(r[metric]) for r in final])
            cells.append(f"{v.mean():.1f} % (min {v.min():.1f}, max {v.max():.1f})")
        lines.append(f"| {family} | {len(final)} | {last} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def curves(args: Args) -> list[dict[str, Any]]:
    """Train, land and plot as ``args`` says; returns the curve rows (also in OUT/curves.*)."""
    if args.budget < 1 or args.checkpoint_every < 1:
        raise UsageError("--budget and --checkpoint-every must be >= 1")
    if "PPO" in args.algos and args.budget % args.ppo_n_steps:
        raise UsageError(
            f"--budget {args.budget} is not a multiple of --ppo-n-steps {args.ppo_n_steps}: PPO would land "
            "more than the others (it finishes its rollouts)"
        )
    extra = extra_curves(args.extra_curve)  # bad files before hours of training
    args.out.mkdir(parents=True, exist_ok=True)
    conditions = heldout_set(args)
    rows: list[dict[str, Any]] = []
    train_wall = 0.0
    start = time.perf_counter()
    for seed in args.seeds:  # seed-major: a run cut short still has every algorithm
        for algo in args.algos:
            train_wall += ensure_trained(args, algo, seed)
            rows.extend(evaluate_run(args, algo, seed, conditions))
            write_curves(args, rows)
    references = reference_lines(args, len(conditions))
    title = (
        f"{', '.join(args.algos)}, {args.budget} training landings a run, seeds "
        f"{' '.join(map(str, args.seeds))}: "
        f"deterministic policy on {len(conditions)} held-out conditions ({args.heldout.name})"
    )
    figure = args.figure or args.out / "policy_curves.png"
    plot_curves([*rows, *extra], references, figure, title)
    settings = {k: str(v) if isinstance(v, Path) else v for k, v in dataclasses.asdict(args).items()}
    document = {
        "args": _json(settings),
        "wall_s": round(time.perf_counter() - start, 1),
        "train_wall_s_now": round(train_wall, 1),
        "run": run_info(),
    }
    (args.out / "run.json").write_text(json.dumps(document, indent=2) + "\n")
    print(final_table(rows, args.budget))
    print(f"wrote {args.out}/curves.csv, curves.json and {figure}")
    return rows


def write_curves(args: Args, rows: Sequence[Mapping[str, Any]]) -> None:
    with (args.out / "curves.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CURVE_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    document = {"heldout": str(args.heldout), "budget": args.budget, "rows": list(rows)}
    (args.out / "curves.json").write_text(json.dumps(document, indent=2) + "\n")


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError):  # bad flag values
        args = parse(Args, argv, __doc__)
        for algo in args.algos:  # the env and algorithm each run trains with, before any run
            run = train_args(args, algo, args.seeds[0])
            env_kwargs_from_json(env_kwargs_to_json(env_kwargs_of(run)))
            algorithm_kwargs(run)
    curves(args)


if __name__ == "__main__":
    main()
