"""Train a Stable-Baselines3 policy on FLLWRLanding-v0: descent condition -> compliance parameters.

    python -m train.policy --total-timesteps 12000                  # SAC into runs/policy/sac
    python -m train.policy --algo PPO --total-timesteps 50000       # into runs/policy/ppo
    python -m train.policy --total-timesteps 20000 \\
        --resume runs/policy/sac/checkpoints/ckpt_8000_steps.zip    # continue a run, in its folder
    python -m train.policy --ranges vertical_velocity=-2.7:-1.5 payload=100:140 --tune k0 b2 compression

One env step is one whole landing. Training draws conditions from the env's distribution (--ranges,
default the env's DEFAULT_CONDITION_RANGES), in --n-envs SubprocVecEnv workers seeded seed, seed+1, ...
An EvalCallback lands a fixed held-out set (--n-heldout conditions drawn with --heldout-seed, or the
file --heldout) every --eval-freq steps; the best model so far is OUT/best_model.zip. Written into OUT:
config.json (the resolved env and algorithm configuration, seeds, budget, wall time), heldout.json,
model.zip (the final model), best_model.zip, checkpoints/ (every --checkpoint-freq steps, with the replay
buffer for SAC/TD3; with --initial-checkpoint also the untrained model, ckpt_0_steps.zip),
eval/evaluations.npz, progress.csv (and TensorBoard events with --tensorboard); the held-out evaluations
are printed at the end. Load the policy with fllwr_gym.policy.load_policy(OUT / "model.zip") and
fllwr_gym.policy.policy_params.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from fllwr_gym.command_line import SEED, cli_main, field, parse, parse_ranges, user_errors
from fllwr_gym.envs.landing import DEFAULT_CONDITION_RANGES
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.objectives import RewardWeights
from fllwr_gym.fllwr.params import ComplianceParams, DescentConditions
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.fllwr.spaces import DEFAULT_TUNED
from fllwr_gym.param_sets import read_json
from fllwr_gym.parameter_space import tunable_fields
from fllwr_gym.policy import (
    CONFIG_NAME,
    POLICY_FORMAT,
    FixedConditions,
    SuccessInfo,
    algorithm_class,
    atlas_transitions,
    check_spaces,
    env_kwargs_from_json,
    env_kwargs_to_json,
    fill_replay_buffer,
    heldout_conditions,
    load_condition_set,
    make_env,
    save_condition_set,
)
from fllwr_gym.run_info import run_info
from fllwr_gym.tuning.atlas_query import load_atlas


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class Args:
    algo: Literal["SAC", "PPO", "TD3"] = field("SAC", "Stable-Baselines3 algorithm")
    total_timesteps: int = field(12000, "env steps (= landings) in all, counting a resumed run's")
    seed: int = field(0, "seed of the algorithm (torch, numpy) and of the training envs (seed + i)", **SEED)
    n_envs: int = field(_cores(), "parallel training envs (default: the available cores)")
    vec_env: Literal["subproc", "dummy"] = field("subproc", "SubprocVecEnv or single-process DummyVecEnv")
    ranges: tuple[str, ...] = field(
        (),
        "condition distribution, FIELD=LOW:HIGH each, FIELD one of "
        f"{' '.join(f.name for f in dataclasses.fields(DescentConditions))} (default: the env's "
        "DEFAULT_CONDITION_RANGES)",
        metavar="FIELD=LOW:HIGH",
    )
    hidden: tuple[str, ...] = field(
        (),
        "fields of --ranges drawn but left out of the observation (hidden context; docs/env.md)",
        metavar="FIELD",
    )
    base_conditions: Literal["vertical", "parabolic"] = field(
        "vertical", "PAPER_CASES preset giving the fields --ranges does not vary"
    )
    tune: tuple[str, ...] = field(
        DEFAULT_TUNED,
        f"ComplianceParams fields of the action, of {' '.join(tunable_fields(ComplianceParams))}",
    )
    duration: float = field(3.0, "simulated seconds after touchdown at most")
    stop_when_decided: bool = field(
        True,
        "stop each landing once its reward and constraints are decided "
        "(fllwr_gym.fllwr.simulation.stopping): the same feasible set and constraint signs in fewer "
        "ticks (--no-stop-when-decided lands every one to its end)",
    )
    clearance_weight: float = field(
        1.0, "weight of the height margin in the env reward (RewardWeights.clearance)"
    )
    failure_penalty: float = field(
        RewardWeights().failure,
        "gap P between the best failed and the worst successful landing in the env reward "
        "(RewardWeights.failure: the penalty is P + the sum of the other weights)",
    )
    weakest_weight: float = field(
        0.0, "weight of the weaker of the two margins in the env reward (RewardWeights.weakest)"
    )
    prefill: Path | None = field(  # noqa: RUF009 (an immutable Path)
        None,
        "SAC/TD3: an atlas.json of train.atlas whose landings go into the replay buffer before training "
        "(counted in the landings spent, not in --total-timesteps)",
        path="input",
    )
    n_heldout: int = field(48, "held-out evaluation conditions (drawn with --heldout-seed)", low=1)
    heldout_seed: int = field(20_000, "seed of the held-out conditions (not a training env's seed)", **SEED)
    heldout: Path | None = field(  # noqa: RUF009
        None, "held-out conditions file instead (fllwr_gym.policy format)", path="input"
    )
    eval_freq: int = field(2000, "env steps between held-out evaluations (0: none)")
    checkpoint_freq: int = field(2000, "env steps between checkpoints (0: none)")
    initial_checkpoint: bool = field(
        False, "also save the untrained model as checkpoints/ckpt_0_steps.zip (a learning curve's start)"
    )
    resume: Path | None = field(  # noqa: RUF009
        None, "checkpoint .zip to continue from (its run's config.json is used)", path="input"
    )
    learning_rate: float = field(3e-4, "learning rate")
    batch_size: int = field(256, "minibatch size (PPO: 64 is typical)")
    learning_starts: int = field(200, "SAC/TD3: uniformly random landings before learning")
    buffer_size: int = field(100_000, "SAC/TD3 replay buffer size")
    gradient_steps: int = field(
        -1, "SAC/TD3 gradient steps per vectorised step (-1: one per landing)", low=-1
    )
    n_steps: int = field(256, "PPO: landings per env per update")
    net_arch: tuple[int, ...] = field((256, 256), "hidden layer sizes of actor and critic")
    torch_threads: int = field(1, "torch CPU threads (the envs use the other cores)")
    progress: bool = field(True, "progress bar (tqdm)")
    verbose: int = field(0, "SB3 verbosity (1: training statistics on stdout)")
    tensorboard: bool = field(False, "also log to TensorBoard, into OUT (the tensorboard extra)")
    out: Path | None = field(  # noqa: RUF009 (an immutable Path)
        None,
        "output folder (default: runs/policy/ALGO, e.g. runs/policy/td3; with --resume, the run's)",
        path="output",
    )


def out_of(args: Args) -> Path:
    """The output folder: ``--out``, else the resumed run's folder, else ``runs/policy/<algo>``."""
    if args.out is not None:
        return args.out
    if args.resume is not None:
        return args.resume.parent.parent
    return Path("runs/policy") / args.algo.lower()


def env_kwargs_of(args: Args) -> dict[str, Any]:
    return {
        "tuned": tuple(args.tune),
        "condition_ranges": parse_ranges(args.ranges, default=DEFAULT_CONDITION_RANGES),
        "hidden": tuple(args.hidden),
        "base_conditions": args.base_conditions,
        "sim_options": SimulationOptions(
            duration_after_touchdown=args.duration, stop_when_decided=args.stop_when_decided
        ),
        "reward_weights": RewardWeights(
            clearance=args.clearance_weight, weakest=args.weakest_weight, failure=args.failure_penalty
        ),
    }


def algorithm_kwargs(args: Args) -> dict[str, Any]:
    """The resolved algorithm arguments (JSON values) for ``args.algo``."""
    common = {
        "learning_rate": args.learning_rate,
        "batch_size": args.batch_size,
        "policy_kwargs": {"net_arch": list(args.net_arch)},
    }
    if args.algo == "PPO":
        # one-step episodes: the return is the reward, so gamma and GAE do not matter
        return {**common, "n_steps": args.n_steps, "n_epochs": 10, "gamma": 0.99, "ent_coef": 0.0}
    return {
        **common,
        "buffer_size": args.buffer_size,
        "learning_starts": args.learning_starts,
        "train_freq": 1,
        "gradient_steps": args.gradient_steps,
        "gamma": 0.99,
    }


def _make_training_env(env_json: dict[str, Any]) -> Any:
    return SuccessInfo(make_env(env_kwargs_from_json(env_json)))


def _make_eval_env(env_json: dict[str, Any], heldout_json: list[dict[str, Any]]) -> Any:
    from stable_baselines3.common.monitor import Monitor

    from fllwr_gym.param_sets import conditions_from_dict

    conditions = [conditions_from_dict(c) for c in heldout_json]
    return Monitor(FixedConditions(make_env(env_kwargs_from_json(env_json)), conditions))


def set_determinism(threads: int) -> None:
    """torch on ``threads`` CPU threads with deterministic algorithms (same seed → same weights)."""
    import torch

    torch.set_num_threads(max(1, threads))
    torch.use_deterministic_algorithms(True)


class TqdmProgress:
    """A progress bar over env steps (tqdm only; SB3's own bar needs ``rich``, which is not a dependency)."""

    @staticmethod
    def callback(total: int) -> Any:
        from stable_baselines3.common.callbacks import BaseCallback
        from tqdm.auto import tqdm

        class _Bar(BaseCallback):
            def _on_training_start(self) -> None:
                self.bar = tqdm(
                    total=total, initial=self.model.num_timesteps, unit="landing", mininterval=5.0
                )

            def _on_step(self) -> bool:
                self.bar.update(min(self.model.num_timesteps, total) - self.bar.n)
                return True

            def _on_training_end(self) -> None:
                self.bar.close()

        return _Bar()


def _write_json(path: Path, document: dict[str, Any]) -> None:
    path.write_text(json.dumps(document, indent=2) + "\n")


def train(args: Args) -> Path:
    """Train (or resume) as ``args`` says; returns the path of the final model (OUT/model.zip)."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if args.n_envs < 1:
        raise UsageError(f"--n-envs must be >= 1, got {args.n_envs}")
    if args.total_timesteps < 1:
        raise UsageError(f"--total-timesteps must be >= 1, got {args.total_timesteps}")
    if not (math.isfinite(args.learning_rate) and args.learning_rate > 0.0):
        raise UsageError(f"--learning-rate must be a finite number > 0, got {args.learning_rate}")
    if not args.net_arch or any(width < 1 for width in args.net_arch):
        raise UsageError(f"--net-arch takes layer sizes >= 1, got {' '.join(map(str, args.net_arch))}")
    if args.prefill is not None and (args.algo == "PPO" or args.resume is not None):
        raise UsageError("--prefill fills a new SAC/TD3 run's replay buffer (not PPO's, not a resumed run's)")
    if args.tensorboard:
        try:
            import tensorboard  # noqa: F401 (SB3's TensorBoard logger needs it)
        except ModuleNotFoundError:
            hint = 'pip install "fllwr-gym[tensorboard]"'
            raise UsageError(f"--tensorboard needs the tensorboard package: {hint}") from None
    out = out_of(args)
    args = dataclasses.replace(args, out=out)
    previous: dict[str, Any] = {}
    if args.resume is not None:
        config_path = args.resume.parent.parent / CONFIG_NAME
        if not config_path.is_file():
            raise UsageError(f"--resume: no {CONFIG_NAME} in {args.resume.parent.parent} (the run's folder)")
        previous = read_json(config_path, UsageError)
        if previous.get("algorithm") != args.algo:
            raise UsageError(f"--resume: {args.resume} is a {previous.get('algorithm')} run, not {args.algo}")
        trained_envs = previous.get("n_envs")
        if trained_envs is not None and trained_envs != args.n_envs:  # its buffers hold rows of n_envs
            raise UsageError(
                f"--resume: {args.resume} was trained with {trained_envs} envs; resume with "
                f"--n-envs {trained_envs}, not {args.n_envs}"
            )
        env_json = previous["env"]
        heldout_json = read_json(config_path.parent / "heldout.json", UsageError)["conditions"]
    else:
        env_json = env_kwargs_to_json(env_kwargs_of(args))
        env_kwargs = env_kwargs_from_json(env_json)
        if args.heldout is not None:
            heldout = load_condition_set(args.heldout)
        else:
            heldout = heldout_conditions(env_kwargs, args.n_heldout, args.heldout_seed)
        probe = make_env(env_kwargs)
        for c in heldout:  # every held-out condition inside the observed ranges
            probe.conditions_to_observation(c)
        from fllwr_gym.param_sets import conditions_to_dict

        heldout_json = [conditions_to_dict(c) for c in heldout]
    if args.prefill is not None:
        load_atlas(args.prefill)  # a damaged or missing atlas refused before the run's folder is made
    out.mkdir(parents=True, exist_ok=True)
    save_condition_set(
        out / "heldout.json",
        load_condition_set_from_json(heldout_json),
        seed=None if args.heldout or args.resume else args.heldout_seed,
        env=env_json,
        run=run_info(),
    )
    set_determinism(args.torch_threads)
    algo_kwargs = previous.get("algorithm_kwargs") or algorithm_kwargs(args)
    vec_cls = SubprocVecEnv if args.vec_env == "subproc" and args.n_envs > 1 else DummyVecEnv
    vec_kwargs = {"start_method": "spawn"} if vec_cls is SubprocVecEnv else None
    env = make_vec_env(
        functools.partial(_make_training_env, env_json),
        n_envs=args.n_envs,
        seed=args.seed,
        vec_env_cls=vec_cls,
        vec_env_kwargs=vec_kwargs,
        monitor_kwargs={"info_keywords": ("is_success",)},
    )
    config = {
        "format": POLICY_FORMAT,
        "algorithm": args.algo,
        "algorithm_kwargs": algo_kwargs,
        "env": env_json,
        "observation_names": list(make_env(env_kwargs_from_json(env_json)).observation_names),
        "seed": args.seed,
        "n_envs": args.n_envs,
        "vec_env": vec_cls.__name__,
        "total_timesteps": args.total_timesteps,
        "heldout": {"file": "heldout.json", "n": len(heldout_json)},
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in dataclasses.asdict(args).items()},
        "runs": previous.get("runs", []),
        "run": run_info(),
    }
    _write_json(out / CONFIG_NAME, config)
    cls = algorithm_class(args.algo)
    if args.resume is not None:
        model = cls.load(args.resume, env=env, device="cpu")
        check_spaces(model, make_env(env_kwargs_from_json(env_json)), str(args.resume))
        buffer = args.resume.with_name(
            args.resume.name.replace("_steps.zip", "_steps.pkl").replace("ckpt_", "ckpt_replay_buffer_")
        )
        if hasattr(model, "load_replay_buffer") and buffer.is_file():
            model.load_replay_buffer(buffer)
    else:
        model = cls("MlpPolicy", env, seed=args.seed, device="cpu", verbose=args.verbose, **algo_kwargs)
        if args.initial_checkpoint:  # saving draws no random numbers: the run is the same without it
            (out / "checkpoints").mkdir(exist_ok=True)
            model.save(out / "checkpoints" / "ckpt_0_steps.zip")
    if args.prefill is not None:
        config["prefill"] = prefill_replay_buffer(model, args.prefill, env_json)
        _write_json(out / CONFIG_NAME, config)
    formats = ["csv", *(["stdout"] if args.verbose else []), *(["tensorboard"] if args.tensorboard else [])]
    model.set_logger(configure(str(out), formats))
    callbacks: list[Any] = []
    warnings.filterwarnings("ignore", message="Training and eval env are not of the same type")
    if args.eval_freq > 0:
        eval_env = DummyVecEnv([functools.partial(_make_eval_env, env_json, heldout_json)])
        callbacks.append(
            EvalCallback(
                eval_env,
                n_eval_episodes=len(heldout_json),
                eval_freq=max(1, args.eval_freq // args.n_envs),
                best_model_save_path=str(out),
                log_path=str(out / "eval"),
                deterministic=True,
                verbose=0,
            )
        )
    if args.checkpoint_freq > 0:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(1, args.checkpoint_freq // args.n_envs),
                save_path=str(out / "checkpoints"),
                name_prefix="ckpt",
                save_replay_buffer=hasattr(model, "replay_buffer"),
            )
        )
    if args.progress:
        callbacks.append(TqdmProgress.callback(args.total_timesteps))
    start_steps = model.num_timesteps
    remaining = max(0, args.total_timesteps - start_steps)
    start = time.perf_counter()
    try:
        model.learn(remaining, callback=CallbackList(callbacks), reset_num_timesteps=args.resume is None)
    finally:
        env.close()
    wall = time.perf_counter() - start
    path = out / "model.zip"
    model.save(path)
    run = {
        "from_timesteps": start_steps,
        "to_timesteps": model.num_timesteps,
        "wall_s": round(wall, 1),
        "resumed_from": None if args.resume is None else str(args.resume),
    }
    config["runs"] = [*config["runs"], run]
    evaluations = out / "eval" / "evaluations.npz"
    if evaluations.is_file():
        data = np.load(evaluations)
        config["evaluations"] = {
            "timesteps": data["timesteps"].tolist(),
            "mean_reward": data["results"].mean(axis=1).round(4).tolist(),
            "success_rate": data["successes"].mean(axis=1).round(4).tolist() if "successes" in data else None,
        }
    _write_json(out / CONFIG_NAME, config)
    print(
        f"{args.algo}: {run['to_timesteps'] - run['from_timesteps']} landings in {wall:.0f} s "
        f"({args.n_envs} × {vec_cls.__name__}); wrote {path} and {out / CONFIG_NAME}"
    )
    if "evaluations" in config:
        print(heldout_report(config["evaluations"], len(heldout_json)))
    if args.tensorboard:
        print(f"TensorBoard: tensorboard --logdir {out}")
    return path


def prefill_replay_buffer(model: Any, atlas: Path, env_json: dict[str, Any]) -> dict[str, Any]:
    """Put an atlas's landings (``fllwr_gym.policy.atlas_transitions``) into ``model``'s replay buffer
    (``fllwr_gym.policy.fill_replay_buffer``); returns what ``config.json`` records of it."""
    transitions = atlas_transitions(atlas, make_env(env_kwargs_from_json(env_json)))
    used = fill_replay_buffer(model, transitions)
    print(f"prefill: {used} landings of {atlas} in the replay buffer (of {len(transitions.rewards)})")
    return {"atlas": str(atlas), "landings": used, "of": len(transitions.rewards)}


def heldout_report(evaluations: dict[str, Any], n: int) -> str:
    """The held-out evaluations of a run as lines of text (deterministic policy, each condition once)."""
    rewards = evaluations["mean_reward"]
    successes = evaluations.get("success_rate") or [None] * len(rewards)
    best = int(np.argmax(rewards))
    lines = [f"held-out evaluations ({n} landings each, deterministic policy):"]
    rows = zip(evaluations["timesteps"], rewards, successes, strict=True)
    for i, (steps, reward, success) in enumerate(rows):
        rate = "" if success is None else f", success {100 * success:.1f} %"
        mark = "  <- best_model.zip" if i == best else ""
        lines.append(f"  {steps:>8} landings: mean reward {reward:.4f}{rate}{mark}")
    return "\n".join(lines)


def load_condition_set_from_json(items: list[dict[str, Any]]) -> list[Any]:
    from fllwr_gym.param_sets import conditions_from_dict

    return [conditions_from_dict(c) for c in items]


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError):  # bad flag values
        args = parse(Args, argv, __doc__)
        env_kwargs_from_json(
            env_kwargs_to_json(env_kwargs_of(args))
        )  # ranges and env options, before any run
        if args.heldout is not None and args.resume is None:
            load_condition_set(args.heldout)  # a missing or damaged file: one line, nothing made
        if args.prefill is not None:
            load_atlas(args.prefill)
    train(args)


if __name__ == "__main__":
    main()
