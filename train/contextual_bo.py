"""Contextual Bayesian optimisation (CGP-UCB) on FLLWRLanding-v0: the baseline a policy must beat per
landing spent.

    python -m train.contextual_bo --n-landings 1000 --seed 0 --heldout runs/policy/heldout100.json
    python -m train.contextual_bo --n-landings 1200 --seed 0   # same study again: adds 200 landings

One Optuna study (fllwr_gym.tuning.contextual.ContextualGPSampler) whose search space is the env's
observation (the 9 normalised condition fields, ``obs_<field>``, fixed per trial with enqueue_trial) and
its action (the 11 normalised compliance parameters, ``action_<field>``); one trial is one landing of the
env (its reward, the same one a policy maximises, clearance weight --clearance-weight), the condition of
landing n drawn from the env's condition distribution (the one its reset samples) with the generator
numpy.random.default_rng([CONTEXT_STREAM, seed, n]). Trial 0 lands the baseline (action 0); the first
--n-startup-trials are random. Every --eval-every landings, ContextualModel.recommend (the posterior
mean's maximiser over the action, at each held-out condition) gives one set per held-out condition,
landed once each: success rate and mean margins (evaluate.compare_methods.summarise) go to
OUT/curve.json, a list of {"landings", "seed", "success_rate", "torque_margin_mean",
"height_margin_mean", "wall_s"} (wall_s: the study's time up to those landings, sampler and landings,
without the evaluations), one file for every seed. OUT/evaluations.json keeps the full summaries and
the evaluation times, the GP's probability that each recommended set lands safely (p_safe: the
posterior probability that the reward beats safe_reward, the gap between failures and successes) and
the precision and recall of its "no safe set" verdicts (p_safe < 0.5) against the landings
(no_safe_set); OUT/timing.json the sampler's and the landing's seconds per trial by trial number.
The study lives in OUT/journal.log (or --storage), as cbo/seed<seed>, and resumes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import TrialState

from fllwr_gym.cli import import_job
from fllwr_gym.command_line import SEED, cli_main, field, parse, user_errors
from fllwr_gym.envs.landing import DEFAULT_CONDITION_RANGES
from fllwr_gym.fllwr.objectives import RewardWeights, reward_bounds
from fllwr_gym.fllwr.params import DescentConditions
from fllwr_gym.fllwr.simulation.batch import simulate_landings
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.param_sets import read_json_or, write_json_atomic
from fllwr_gym.policy import FEASIBILITY_THRESHOLD, load_condition_set, make_env
from fllwr_gym.run_info import run_info
from fllwr_gym.tuning.contextual import ContextualGPSampler, fit_model
from fllwr_gym.tuning.storage import open_storage

BUDGET = 1000
"""Landings of the default run: the GP's fit grows as n³ (docs/results/contextual-bo.md: seconds per
trial against n)."""
EVAL_EVERY = 100
"""Landings between held-out evaluations (one point of the learning curve each)."""
N_STARTUP = 20
"""Random landings before the GP proposes."""
CONTEXT_STREAM = 1818
"""First word of the condition generator's seed ([CONTEXT_STREAM, seed, n]): no policy run's seed."""
CURVE_KEYS = ("landings", "seed", "success_rate", "torque_margin_mean", "height_margin_mean", "wall_s")


@dataclass(frozen=True)
class Args:
    n_landings: int = field(BUDGET, "landings (trials) of the study in all, counting those already run")
    seed: int = field(0, "seed of the sampler and of the condition stream", **SEED)
    eval_every: int = field(EVAL_EVERY, "landings between held-out evaluations (and at the end)")
    heldout: Path = field(Path("runs/policy/heldout100.json"), "held-out conditions file", path="input")  # noqa: RUF009
    n_startup_trials: int = field(N_STARTUP, "random landings before the GP proposes")
    refit_every: int = field(1, "fit the GP's kernel parameters every N trials (1: every trial)")
    beta_scale: float = field(0.2, "scale of the UCB's beta_t (fllwr_gym.tuning.contextual.ucb_beta)")
    kappa: float = field(0.0, "recommend the maximiser of mean - kappa * std (0: the posterior mean)")
    clearance_weight: float = field(2.0, "weight of the height margin in the reward (the shipped policy's)")
    duration: float = field(3.0, "simulated seconds after touchdown at most")
    stop_when_decided: bool = field(
        True,
        "stop each landing once its reward and constraints are decided "
        "(fllwr_gym.fllwr.simulation.stopping): the same feasible set and constraint signs in fewer "
        "ticks (--no-stop-when-decided lands every one to its end)",
    )
    torch_threads: int = field(1, "torch CPU threads")
    storage: str | None = field(None, "journal file or database URL (default: OUT/journal.log)")
    out: Path = field(Path("runs/cbo"), "output folder", path="output")  # noqa: RUF009 (an immutable Path)


def env_kwargs_of(args: Args) -> dict[str, Any]:
    return {
        "condition_ranges": DEFAULT_CONDITION_RANGES,
        "sim_options": SimulationOptions(
            duration_after_touchdown=args.duration, stop_when_decided=args.stop_when_decided
        ),
        "reward_weights": RewardWeights(clearance=args.clearance_weight),
    }


def context_of(env: Any, seed: int, n: int) -> DescentConditions:
    """The condition of landing ``n``: the env's distribution, generator ``[CONTEXT_STREAM, seed, n]``."""
    return env.sample_conditions(np.random.default_rng([CONTEXT_STREAM, seed, n]))


def param_names(env: Any) -> tuple[list[str], list[str]]:
    """The study's parameter names: the observation's (``obs_<field>``), the action's (``action_<field>``)."""
    return [f"obs_{n}" for n in env.observation_names], [f"action_{n}" for n in env.parameter_space.names]


def completed_trials(study: optuna.Study) -> list[Any]:
    """The study's complete trials, its landings, in the order they were run."""
    return sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)), key=lambda t: t.number)


def first_landings(study: optuna.Study, n: int) -> list[Any]:
    """The study's first ``n`` landings; ``ValueError`` naming the count where it has fewer."""
    trials = completed_trials(study)
    if len(trials) < n:
        raise ValueError(f"study {study.study_name} has {len(trials)} complete landings, fewer than {n}")
    return trials[:n]


def fixed_context(env: Any, conditions: DescentConditions) -> dict[str, float]:
    """The study's context parameters of ``conditions`` (their normalised observation), to enqueue or
    to recommend at."""
    obs_names, _ = param_names(env)
    return dict(zip(obs_names, map(float, env.conditions_to_observation(conditions)), strict=True))


def _fail_leftovers(study: optuna.Study) -> None:
    """One worker per study: a RUNNING or WAITING trial is left by a killed run; fail it."""
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(trial.number, state=TrialState.FAIL)
    while study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
        study.tell(study.ask(), state=TrialState.FAIL)


def evaluate(
    env: Any, study: optuna.Study, trials: list[Any], heldout: list[DescentConditions], args: Args
) -> dict[str, Any]:
    """Recommend a set for every held-out condition from the GP of ``trials`` and land each once; with
    each set the GP's probability that it lands safely (:func:`safe_reward`), and the precision and
    recall of its "no safe set" verdicts against the landings."""
    # compare_methods' rows and summary (an installed wheel has it as fllwr_gym.evaluate.compare_methods)
    compare = import_job("evaluate.compare_methods")
    feasibility = import_job("evaluate.feasibility")
    obs_names, action_names = param_names(env)
    start = time.perf_counter()
    model = fit_model(study, obs_names, trials=trials)
    actions, p_safe = [], []
    threshold = safe_reward(env.reward_weights)
    for conditions in heldout:
        best, p = model.recommend_with_feasibility(
            fixed_context(env, conditions), threshold, kappa=args.kappa, seed=args.seed
        )
        actions.append(np.array([best[n] for n in action_names], dtype=np.float32))
        p_safe.append(p)
    recommend_s = time.perf_counter() - start
    params = [env.action_to_params(a) for a in actions]
    metrics = simulate_landings(heldout, params, options=env.sim_options, n_workers=1, metrics_only=True)
    rows = [compare._row(m) for m in metrics]
    verdict = [p < FEASIBILITY_THRESHOLD for p in p_safe]
    return {
        "summary": compare.summarise("cbo", rows),
        "p_safe": p_safe,
        "no_safe_set": feasibility.scores(verdict, [not r["success"] for r in rows]),
        "recommend_s": recommend_s,
        "land_s": time.perf_counter() - start - recommend_s,
    }


def safe_reward(weights: RewardWeights) -> float:
    """The reward halfway between the best failure and the worst success (``reward_bounds``): a
    landing above it is safe, below it a failure."""
    bounds = reward_bounds(weights)
    return (bounds["failure"][1] + bounds["success"][0]) / 2.0


def _ratio(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def run(args: Args) -> list[dict[str, Any]]:
    """Run (or resume) the study up to ``args.n_landings``; returns this seed's curve points."""
    import torch

    torch.set_num_threads(max(1, args.torch_threads))
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    heldout = load_condition_set(args.heldout)
    args.out.mkdir(parents=True, exist_ok=True)
    env = make_env(env_kwargs_of(args))
    obs_names, action_names = param_names(env)
    sampler = ContextualGPSampler(
        obs_names,
        seed=args.seed,
        n_startup_trials=args.n_startup_trials,
        beta_scale=args.beta_scale,
        refit_every=args.refit_every,
    )
    storage = open_storage(args.out / "journal.log" if args.storage is None else args.storage)
    study = optuna.create_study(
        study_name=f"cbo/seed{args.seed}",
        storage=storage,
        sampler=sampler,
        direction="maximize",
        load_if_exists=True,
    )
    study.set_user_attr("env", {"clearance_weight": args.clearance_weight, "duration": args.duration})
    _fail_leftovers(study)
    curve_path, evals_path, timing_path = (
        args.out / n for n in ("curve.json", "evaluations.json", "timing.json")
    )
    curve = read_json_or(curve_path, [])
    evals = read_json_or(evals_path, [])

    def write_timing() -> None:
        timing = read_json_or(timing_path, {})
        trials = completed_trials(study)
        timing[str(args.seed)] = {k: [t.user_attrs.get(k) for t in trials] for k in ("sample_s", "land_s")}
        write_json_atomic(timing_path, timing)

    def checkpoint(n: int) -> None:
        if any(p["seed"] == args.seed and p["landings"] == n for p in curve):
            return
        trials = completed_trials(study)[:n]
        wall = sum((t.datetime_complete - t.datetime_start).total_seconds() for t in trials)
        result = evaluate(env, study, trials, heldout, args)
        s = result["summary"]
        point = {"landings": n, "seed": args.seed, "success_rate": s["success_rate"]}
        point.update(torque_margin_mean=s["torque_margin_mean"], height_margin_mean=s["height_margin_mean"])
        point["wall_s"] = round(wall, 1)
        curve.append(point)
        curve.sort(key=lambda p: (p["seed"], p["landings"]))
        evals.append(
            {"landings": n, "seed": args.seed, **result, "heldout": str(args.heldout), "run": run_info()}
        )
        write_json_atomic(curve_path, curve)
        write_json_atomic(evals_path, evals)
        print(
            f"seed {args.seed}, {n} landings ({wall:.0f} s): success {100 * s['success_rate']:.1f} %, "
            f"torque m. {100 * s['torque_margin_mean']:.1f} %, "
            f"height m. {100 * s['height_margin_mean']:.1f} %, "
            f"'no safe set' precision {_ratio(result['no_safe_set']['precision'])} recall "
            f"{_ratio(result['no_safe_set']['recall'])} against its landings "
            f"(recommend {result['recommend_s']:.0f} s, land {result['land_s']:.0f} s)",
            flush=True,
        )

    done = len(completed_trials(study))
    # the points a killed run did not write (each is a function of the first n trials alone)
    for n in sorted({*range(args.eval_every, min(done, args.n_landings) + 1, args.eval_every)}):
        checkpoint(n)
    if done >= args.n_landings:
        checkpoint(args.n_landings)
    for n in range(done, args.n_landings):
        conditions = context_of(env, args.seed, n)
        fixed = fixed_context(env, conditions)
        if n == 0:
            fixed.update({name: 0.0 for name in action_names})  # the baseline
        study.enqueue_trial(fixed)
        trial = study.ask()
        start = time.perf_counter()
        for name in obs_names:
            trial.suggest_float(name, -1.0, 1.0)
        action = np.array([trial.suggest_float(name, -1.0, 1.0) for name in action_names], dtype=np.float32)
        sampled = time.perf_counter()
        env.reset(options={"conditions": conditions})
        _, reward, _, _, info = env.step(action)
        landed = time.perf_counter()
        for name in ("success", "failure_reason", "torque_margin", "height_margin"):
            trial.set_user_attr(name, info[name] if name == "failure_reason" else float(info[name]))
        trial.set_user_attr("sample_s", round(sampled - start, 4))
        trial.set_user_attr("land_s", round(landed - sampled, 4))
        study.tell(trial, float(reward))
        if (n + 1) % args.eval_every == 0 or n + 1 == args.n_landings:
            write_timing()
            checkpoint(n + 1)
    write_timing()
    return [p for p in curve if p["seed"] == args.seed]


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError):
        args = parse(Args, argv, __doc__)
        for name in ("n_landings", "eval_every", "refit_every"):
            if getattr(args, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
        env_kwargs_of(args)  # the landing's options and reward weights
        load_condition_set(args.heldout)  # a damaged file: one line, nothing made
    run(args)


if __name__ == "__main__":
    main()
