"""A policy distilled from a contextual-BO study: what the GP has learnt, taught to a SAC actor, so that
a policy learns as much per landing spent as contextual BO does.

    python -m train.distill_policy --cbo runs/cbo --seed 0 --landings 100 200 300 400 500 \\
        --heldout runs/policy/heldout100.json --out runs/distill

For each N of --landings, from the GP of the study's first N landings (fllwr_gym.tuning.contextual.fit_model,
the model train.contextual_bo recommends with), in two stages that land nothing:
  1. cloning: the GP recommends a set for each of --n-conditions conditions drawn from the env's
     distribution (generator [DISTILL_STREAM, seed, N]; ContextualModel.recommend, the maximiser of
     the posterior mean), and a SAC model's actor (hidden layers --net-arch) is fitted to those
     (condition, set) pairs: the mean squared error of its deterministic action, --epochs full-batch
     Adam steps at --learning-rate;
  2. ascent: --ascent-steps full-batch Adam steps raise the GP's posterior mean of the actor's sets at
     --ascent-conditions further conditions of the same distribution (ContextualModel.posterior_of_batch,
     differentiable): the posterior mean the cloning left at conditions between the recommended ones
     (docs/results/contextual-bo.md, "The distilled policy": the two stages measured apart).
So the policy at N has spent the study's N landings and no more. It is saved as
OUT/seed<seed>/n<N>/model.zip beside a config.json in train.policy's format (the study's env, clearance
weight and duration included), so load_policy, policy_params and evaluate.compare_methods --policy take
it like any trained policy. Each one lands the held-out conditions once (its deterministic action):
OUT/curve.json gets a point in train.contextual_bo's curve format ({"landings", "seed", "success_rate",
"torque_margin_mean", "height_margin_mean", "wall_s"}, wall_s the GP fit, the recommendations and both
stages), OUT/evaluations.json the full summaries. A point already in evaluations.json for the same seed,
N and held-out file is not computed again (other arguments: another --out). Same study, seed and
arguments: the same policy, bit for bit (torch on one thread, deterministic algorithms).

The critic is not trained: the policy is the GP's knowledge in a network, which is what makes it match
contextual BO per landing spent; SAC trained on the same landings as a replay buffer (its critic learning
the reward from them) does not: docs/results/contextual-bo.md, "The distilled policy".
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial

from fllwr_gym.cli import import_job
from fllwr_gym.command_line import SEED, cli_main, field, parse, user_errors
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.params import DescentConditions
from fllwr_gym.param_sets import read_json_or, write_json_atomic
from fllwr_gym.policy import (
    CONFIG_NAME,
    POLICY_FORMAT,
    env_kwargs_to_json,
    load_condition_set,
    load_policy,
    make_env,
    policy_params,
    save_condition_set,
)
from fllwr_gym.run_info import run_info
from fllwr_gym.tuning.contextual import fit_model
from fllwr_gym.tuning.storage import describe_storage, open_storage

DISTILL_STREAM = 2626
"""First word of the distillation conditions' generator seed ([DISTILL_STREAM, seed, N]): neither the
study's condition stream nor a policy run's seed."""
N_CONDITIONS = 300
"""Conditions recommended and fitted per policy (~0.4 s of GP work each at N = 500 on this machine)."""
EPOCHS = 3000
"""Full-batch Adam steps of the behaviour cloning (the training error levels off by ~2000 at N = 500)."""
ASCENT_STEPS = 300
"""Adam steps of the ascent on the GP's posterior mean after the cloning."""
ASCENT_CONDITIONS = 1024
"""Conditions of the ascent's batch: the GP's mean at them costs no landing, only a kernel row each."""


@dataclass(frozen=True)
class Args:
    cbo: Path = field(Path("runs/cbo"), "train.contextual_bo output folder (its journal.log)")  # noqa: RUF009
    seed: int = field(0, "the study's seed (study cbo/seed<seed>) and the distillation's", **SEED)
    landings: tuple[int, ...] = field((100, 200, 300, 400, 500), "distil from the study's first N landings")
    storage: str | None = field(None, "the study's journal file or database URL (default: CBO/journal.log)")
    n_conditions: int = field(N_CONDITIONS, "conditions the GP recommends a set for, per policy")
    epochs: int = field(EPOCHS, "full-batch behaviour-cloning steps")
    learning_rate: float = field(1e-3, "Adam's learning rate of the behaviour cloning")
    net_arch: tuple[int, ...] = field((256, 256), "hidden layer sizes of the actor (and the unused critic)")
    ascent_steps: int = field(
        ASCENT_STEPS, "Adam steps raising the GP's posterior mean of the actor's sets (0: none)"
    )
    ascent_conditions: int = field(ASCENT_CONDITIONS, "conditions of the ascent's batch (drawn once)")
    ascent_learning_rate: float = field(3e-4, "Adam's learning rate of the ascent")
    heldout: Path = field(Path("runs/policy/heldout100.json"), "held-out conditions file", path="input")  # noqa: RUF009
    torch_threads: int = field(1, "torch CPU threads")
    out: Path = field(Path("runs/distill"), "output folder", path="output")  # noqa: RUF009 (an immutable Path)
    figure: Path | None = field(  # noqa: RUF009 (an immutable Path)
        None,
        "also draw OUT's curves (every seed in it) beside the study folder's contextual-BO curve.json",
        path="output-file",
    )


def study_env_kwargs(study: optuna.Study) -> dict[str, Any]:
    """The env a train.contextual_bo study landed in (its clearance weight and duration, recorded in the
    study), as ``make_env`` keyword arguments."""
    cbo = import_job("train.contextual_bo")
    recorded = study.user_attrs.get("env")
    if not isinstance(recorded, dict):
        raise ValueError(f"study {study.study_name} records no env: not a train.contextual_bo study")
    defaults = cbo.Args()
    return cbo.env_kwargs_of(
        cbo.Args(
            clearance_weight=float(recorded.get("clearance_weight", defaults.clearance_weight)),
            duration=float(recorded.get("duration", defaults.duration)),
        )
    )


def fit_actor(
    model: Any, observations: np.ndarray, actions: np.ndarray, *, epochs: int, learning_rate: float
) -> float:
    """Behaviour cloning of ``model``'s actor (an SB3 SAC model): its deterministic action fitted to
    ``actions`` (normalised, in [-1, 1]) at ``observations`` by full-batch Adam on the mean squared
    error; returns the final error."""
    import torch

    obs = torch.as_tensor(observations, dtype=torch.float32)
    target = torch.as_tensor(actions, dtype=torch.float32)
    actor = model.actor
    actor.train()
    optimiser = torch.optim.Adam(actor.parameters(), lr=learning_rate)
    loss = torch.zeros(())
    for _ in range(epochs):
        optimiser.zero_grad()
        loss = torch.mean((actor(obs, deterministic=True) - target) ** 2)
        loss.backward()
        optimiser.step()
    actor.eval()
    return float(loss.detach())


def ascend_posterior_mean(
    model: Any,
    gp: Any,
    observations: np.ndarray,
    action_order: Sequence[int],
    *,
    steps: int,
    learning_rate: float,
) -> tuple[float, float]:
    """Raise the GP's posterior mean of ``model``'s deterministic actions at ``observations`` (the GP's
    context, in :attr:`~fllwr_gym.tuning.contextual.ContextualModel.context` order) by ``steps``
    full-batch Adam steps on the actor; ``action_order[i]`` is the action index of the GP's parameter
    ``i``. Returns the batch's mean posterior mean before and after."""
    import torch

    obs = torch.as_tensor(observations, dtype=torch.float32)
    context = obs.to(torch.float64)
    order = torch.as_tensor(list(action_order))
    actor = model.actor
    optimiser = torch.optim.Adam(actor.parameters(), lr=learning_rate)

    def mean() -> Any:
        params = actor(obs, deterministic=True).index_select(-1, order)
        return gp.posterior_of_batch(context, params)[0].mean()

    with torch.no_grad():
        before = float(mean())
    actor.train()
    for _ in range(steps):
        optimiser.zero_grad()
        loss = -mean()
        loss.backward()
        optimiser.step()
    actor.eval()
    with torch.no_grad():
        after = float(mean())
    return before, after


def distil(
    study: optuna.Study,
    landings: Sequence[FrozenTrial],
    env_kwargs: dict[str, Any],
    heldout: Sequence[DescentConditions],
    args: Args,
    out: Path,
) -> dict[str, Any]:
    """Fit, save and describe the policy distilled from ``landings``, the study's first n; its
    ``"distilled"`` entry holds the held-out summary of the cloned actor before the ascent."""
    from stable_baselines3 import SAC

    cbo = import_job("train.contextual_bo")
    env = make_env(env_kwargs)
    obs_names, action_names = cbo.param_names(env)
    n = len(landings)
    start = time.perf_counter()
    gp = fit_model(study, obs_names, trials=landings)
    rng = np.random.default_rng([DISTILL_STREAM, args.seed, n])
    observations, actions = [], []
    for _ in range(args.n_conditions):
        conditions = env.sample_conditions(rng)
        best = gp.recommend(cbo.fixed_context(env, conditions), seed=args.seed)
        observations.append(env.conditions_to_observation(conditions))
        actions.append([best[name] for name in action_names])
    recommend_s = time.perf_counter() - start
    algorithm_kwargs = {
        "learning_rate": 3e-4,
        "batch_size": 256,
        "policy_kwargs": {"net_arch": list(args.net_arch)},
        "buffer_size": 1,
        "learning_starts": 0,
        "train_freq": 1,
        "gradient_steps": -1,
        "gamma": 0.99,
    }
    model = SAC("MlpPolicy", env, seed=args.seed, device="cpu", **algorithm_kwargs)
    error = fit_actor(
        model,
        np.asarray(observations, np.float32),
        np.asarray(actions, np.float32),
        epochs=args.epochs,
        learning_rate=args.learning_rate,
    )
    cloning_s = time.perf_counter() - start
    # the cloned actor alone on the held-out conditions, so that the two stages are measured apart
    compare = import_job("evaluate.compare_methods")
    cloned = policy_params(model, heldout, env_kwargs=env_kwargs)
    cloned_summary = compare.land_and_summarise("distilled-cloning", heldout, cloned, env.sim_options)
    start = time.perf_counter()
    before = after = None
    if args.ascent_steps > 0:
        if list(gp.context) != obs_names:
            raise ValueError(f"the GP's context {list(gp.context)} is not the env's observation {obs_names}")
        batch = [
            env.conditions_to_observation(env.sample_conditions(rng)) for _ in range(args.ascent_conditions)
        ]
        before, after = ascend_posterior_mean(
            model,
            gp,
            np.asarray(batch, np.float32),
            [action_names.index(name) for name in gp.param_names],
            steps=args.ascent_steps,
            learning_rate=args.ascent_learning_rate,
        )
    wall = cloning_s + time.perf_counter() - start
    out.mkdir(parents=True, exist_ok=True)
    path = out / "model.zip"
    model.save(path)
    save_condition_set(out / "heldout.json", heldout, env=env_kwargs_to_json(env_kwargs), run=run_info())
    config = {
        "format": POLICY_FORMAT,
        "algorithm": "SAC",
        "algorithm_kwargs": algorithm_kwargs,
        "env": env_kwargs_to_json(env_kwargs),
        "observation_names": list(env.observation_names),
        "seed": args.seed,
        "n_envs": 1,
        "total_timesteps": 0,
        "heldout": {"file": "heldout.json", "n": len(heldout)},
        "distilled": {
            "study": study.study_name,
            "storage": describe_storage(args.storage or args.cbo / "journal.log"),
            "landings": n,
            "n_conditions": args.n_conditions,
            "epochs": args.epochs,
            "learning_rate": args.learning_rate,
            "condition_stream": [DISTILL_STREAM, args.seed, n],
            "bc_mse": error,
            "cloning_summary": cloned_summary,
            "ascent_steps": args.ascent_steps,
            "ascent_conditions": args.ascent_conditions,
            "ascent_learning_rate": args.ascent_learning_rate,
            "posterior_mean_before_ascent": before,
            "posterior_mean_after_ascent": after,
            "recommend_s": round(recommend_s, 1),
            "wall_s": round(wall, 1),
        },
        "run": run_info(),
    }
    (out / CONFIG_NAME).write_text(json.dumps(config, indent=2) + "\n")
    return config


def run(args: Args) -> list[dict[str, Any]]:
    """Distil a policy for every N of ``args.landings`` (skipping points already in the curve); returns
    this seed's curve points."""
    import torch

    cbo = import_job("train.contextual_bo")
    compare = import_job("evaluate.compare_methods")
    torch.set_num_threads(max(1, args.torch_threads))
    torch.use_deterministic_algorithms(True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = open_storage(args.cbo / "journal.log" if args.storage is None else args.storage)
    study = optuna.load_study(study_name=f"cbo/seed{args.seed}", storage=storage)
    env_kwargs = study_env_kwargs(study)
    heldout = load_condition_set(args.heldout)
    args.out.mkdir(parents=True, exist_ok=True)
    curve_path, evals_path = args.out / "curve.json", args.out / "evaluations.json"
    curve, evals = read_json_or(curve_path, []), read_json_or(evals_path, [])
    done = {(e["seed"], e["landings"], e["heldout"]) for e in evals}
    landings = cbo.first_landings(study, max(args.landings))  # read once, for every N
    for n in sorted(set(args.landings)):
        if (args.seed, n, str(args.heldout)) in done:
            continue
        folder = args.out / f"seed{args.seed}" / f"n{n}"
        config = distil(study, landings[:n], env_kwargs, heldout, args, folder)
        policy = load_policy(folder / "model.zip")  # what a user loads
        params = policy_params(policy, heldout)
        summary = compare.land_and_summarise("distilled", heldout, params, policy.sim_options)
        point = {"landings": n, "seed": args.seed, "success_rate": summary["success_rate"]}
        point.update(
            torque_margin_mean=summary["torque_margin_mean"], height_margin_mean=summary["height_margin_mean"]
        )
        point["wall_s"] = config["distilled"]["wall_s"]
        curve = [p for p in curve if (p["seed"], p["landings"]) != (args.seed, n)] + [point]
        curve.sort(key=lambda p: (p["seed"], p["landings"]))
        evals.append(
            {
                "landings": n,
                "seed": args.seed,
                "heldout": str(args.heldout),
                "summary": summary,
                "config": config,
            }
        )
        write_json_atomic(curve_path, curve)
        write_json_atomic(evals_path, evals)
        print(
            f"seed {args.seed}, distilled from {n} landings: success {100 * summary['success_rate']:.1f} %, "
            f"torque m. {100 * summary['torque_margin_mean']:.1f} %, "
            f"height m. {100 * summary['height_margin_mean']:.1f} % (GP and fit {point['wall_s']:.0f} s, "
            f"behaviour-cloning error {config['distilled']['bc_mse']:.2e}; the cloned actor alone: success "
            f"{100 * config['distilled']['cloning_summary']['success_rate']:.1f} %); {folder / 'model.zip'}",
            flush=True,
        )
    return [p for p in curve if p["seed"] == args.seed]


def draw(args: Args) -> Path:
    """The figure of ``args.figure``: held-out success and mean margins against landings spent of the
    distilled policies (every seed in OUT/curve.json), of their cloned actors alone, and of contextual
    BO's own recommendations (CBO/curve.json, the same seeds, up to the largest N distilled)."""
    curves = import_job("train.policy_curves")
    assert args.figure is not None
    distilled = read_json_or(args.out / "curve.json", [])
    if not distilled:
        raise ValueError(f"{args.out / 'curve.json'}: no distilled policy to draw")
    seeds = {p["seed"] for p in distilled}
    largest = max(p["landings"] for p in distilled)
    rows = [
        {**p, "algo": "contextual BO (its GP recommending at each condition)"}
        for p in read_json_or(args.cbo / "curve.json", [])
        if p["seed"] in seeds and p["landings"] <= largest
    ]
    rows += [{**p, "algo": "policy distilled from it (cloning + ascent)"} for p in distilled]
    for e in read_json_or(args.out / "evaluations.json", []):
        cloned = e["config"]["distilled"]["cloning_summary"]
        row = {"algo": "its cloned actor alone", "seed": e["seed"], "landings": e["landings"]}
        rows.append({**row, **{m: cloned[m] for m in curves.METRICS}})
    n = len(load_condition_set(args.heldout))
    title = (
        f"contextual BO and the policies distilled from it, seeds {' '.join(map(str, sorted(seeds)))}: "
        f"deterministic policy / recommended sets on {n} held-out conditions ({args.heldout.name})"
    )
    return curves.plot_curves(rows, [], args.figure, title)


def _positive(args: Args, names: Sequence[str]) -> None:
    for name in names:
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError, KeyError):
        args = parse(Args, argv, __doc__)
        _positive(args, ("n_conditions", "epochs", "ascent_conditions"))
        if args.ascent_steps < 0:
            raise ValueError(f"--ascent-steps must be >= 0, got {args.ascent_steps}")
        if not args.landings or min(args.landings) < 1:
            raise ValueError(f"--landings must be positive landing counts, got {list(args.landings)}")
        journal = args.cbo / "journal.log"
        if args.storage is None and not journal.is_file():  # opening it would create an empty journal
            raise UsageError(f"--cbo {args.cbo}: no {journal} (a train.contextual_bo output folder)")
        load_condition_set(args.heldout)
        run(args)
        if args.figure is not None:
            print(f"wrote {draw(args)}")


if __name__ == "__main__":
    main()
