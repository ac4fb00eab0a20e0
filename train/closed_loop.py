"""Train PPO on FLLWRLandingControl-v0 in closed loop: per action variant and seed, a learning curve.

    python -m train.closed_loop --out runs/closed_loop                       # every variant, seeds 0 1 2
    python -m train.closed_loop --actions compliance --seeds 0 --landings 2000 --out runs/cl-gain

Each run trains SB3's PPO (one env, torch on one thread) on the control env of one ``--actions`` variant
(``compliance``: the gain-scheduling residual; ``torque_residual``: residual IDU torques; ``torque``: the
learned torques alone), observations scaled by ``fllwr_gym.closed_loop.observation_scale``, conditions drawn
from the env's default ranges by its seeded ``reset``. It stops after ``--landings`` training landings
(episodes). At the start and every ``--eval-every`` landings the deterministic policy lands the
``--n-heldout`` held-out conditions (``fllwr_gym.policy.heldout_conditions`` with ``--heldout-seed``; those
landings are not counted as spent). Written into OUT: heldout.json, curves.csv (variant, seed, landings
spent, env steps, wall time, held-out success and mean reward), curves.png (mean over seeds, each seed
thin), and per run ``<variant>/seed<k>/model.zip`` with its ``config.json``
(``fllwr_gym.closed_loop.load_closed_loop_policy`` reads both).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fllwr_gym.closed_loop import CLOSED_LOOP_FORMAT, land, make_env
from fllwr_gym.command_line import SEED, cli_main, field, parse, user_errors
from fllwr_gym.envs.landing_control import ACTIONS
from fllwr_gym.errors import UsageError
from fllwr_gym.policy import heldout_conditions, save_condition_set
from fllwr_gym.run_info import run_info

LANDINGS = 1500
"""Training landings per run (assumed: what runs in about three minutes on one core here, ~110 agent steps
a landing at ~1000 PPO steps/s, so that 3 variants × 3 seeds fit in about twenty minutes)."""
EVAL_EVERY = 250
"""Training landings between held-out evaluations (assumed: seven points on a curve of LANDINGS)."""
N_HELDOUT = 20
"""Held-out conditions of the learning curves (assumed: a success resolution of 5 % at ~2 s an evaluation)."""
HELDOUT_SEED = 40_000
"""Seed of the curves' held-out conditions (no training env's: those are seeded 0, 1, 2, ...)."""

PPO_KWARGS: dict[str, Any] = {
    "n_steps": 1024,
    "batch_size": 256,
    "n_epochs": 10,
    "learning_rate": 3e-4,
    "gamma": 0.999,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -1.5},
}
"""PPO's settings (assumed: SB3's defaults but ~10 updates per run (n_steps 1024), gamma 0.999 since the only
reward is the last of ~110 steps, small MLPs; log_std_init -1.5 (σ ≈ 0.22) so that the first landings stay
near the controller, the mean action starting near 0 by SB3's small initial action layer)."""


@dataclass(frozen=True)
class Args:
    actions: tuple[str, ...] = field(ACTIONS, f"action variants to train (of {', '.join(ACTIONS)})")
    seeds: tuple[int, ...] = field((0, 1, 2), "seeds (PPO's, torch's, and the training env's reset)")
    landings: int = field(LANDINGS, "training landings (episodes) per run", low=1)
    eval_every: int = field(EVAL_EVERY, "training landings between held-out evaluations", low=1)
    n_heldout: int = field(N_HELDOUT, "held-out conditions of the curves", low=1)
    heldout_seed: int = field(HELDOUT_SEED, "seed of the held-out conditions", **SEED)
    duration: float = field(3.0, "simulated seconds after touchdown at most", positive=True)
    out: Path = field(Path("runs/closed_loop"), "output folder", path="output")  # noqa: RUF009 (an immutable Path)


def _evaluate(env: Any, model: Any, conditions: list[Any]) -> tuple[float, float]:
    def act(observation: np.ndarray) -> np.ndarray:
        return np.clip(model.predict(observation, deterministic=True)[0], -1.0, 1.0)

    infos = [land(env, c, act)[0] for c in conditions]
    rewards = [sum(info[k] for k in info if k.startswith("reward_")) for info in infos]
    return float(np.mean([info["success"] for info in infos])), float(np.mean(rewards))


def train_run(args: Args, action: str, seed: int, heldout: list[Any]) -> list[dict[str, Any]]:
    """One PPO run; its curve's rows."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor

    torch.set_num_threads(1)
    env_config = {"action": action, "duration_after_touchdown": args.duration}
    env = Monitor(make_env(env_config))
    env.reset(seed=seed)
    env.action_space.seed(seed)
    eval_env = make_env(env_config)
    model = PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **PPO_KWARGS)
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()

    def record(landings: int, steps: int) -> None:
        success, reward = _evaluate(eval_env, model, heldout)
        rows.append(
            {
                "variant": action,
                "seed": seed,
                "landings": landings,
                "env_steps": steps,
                "wall_s": round(time.perf_counter() - start, 2),
                "heldout_success": success,
                "heldout_reward": reward,
            }
        )
        print(f"{action} seed {seed}: {landings} landings, success {success:.2f}, reward {reward:.3f}")

    class Landings(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.landings = 0

        def _on_step(self) -> bool:
            for done in self.locals["dones"]:
                if done:
                    self.landings += 1
                    if self.landings % args.eval_every == 0 or self.landings == args.landings:
                        record(self.landings, self.num_timesteps)
            return self.landings < args.landings

    record(0, 0)
    model.learn(total_timesteps=10**9, callback=Landings())
    folder = args.out / action / f"seed{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    model.save(folder / "model.zip")
    config = {
        "format": CLOSED_LOOP_FORMAT,
        "algorithm": "PPO",
        "algorithm_kwargs": PPO_KWARGS,
        "env": env_config,
        "seed": seed,
        "landings": args.landings,
        "env_steps": int(model.num_timesteps),
        "wall_s": round(time.perf_counter() - start, 1),
        "heldout": {"file": "../../heldout.json", "seed": args.heldout_seed, "n": len(heldout)},
        "final": rows[-1],
        "run": run_info(),
    }
    (folder / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    return rows


def plot_curves(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for k, action in enumerate(dict.fromkeys(r["variant"] for r in rows)):
        mine = [r for r in rows if r["variant"] == action]
        seeds = sorted({r["seed"] for r in mine})
        for ax, key in zip(axes, ("heldout_success", "heldout_reward"), strict=True):
            points = sorted({r["landings"] for r in mine})
            by_seed = {s: {r["landings"]: r[key] for r in mine if r["seed"] == s} for s in seeds}
            for s in seeds:
                xs = sorted(by_seed[s])
                ax.plot(xs, [by_seed[s][x] for x in xs], color=f"C{k}", lw=0.6, alpha=0.5)
            means = [np.mean([by_seed[s][x] for s in seeds if x in by_seed[s]]) for x in points]
            ax.plot(points, means, color=f"C{k}", lw=2, label=f"{action} (mean of {len(seeds)} seeds)")
    axes[0].set_ylabel("held-out success [-]")
    axes[1].set_ylabel("held-out mean reward [-]")
    for ax in axes:
        ax.set_xlabel("training landings spent")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main_run(args: Args) -> list[dict[str, Any]]:
    unknown = [a for a in args.actions if a not in ACTIONS]
    if unknown:
        raise UsageError(f"--actions: unknown {unknown}; known: {list(ACTIONS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    heldout = heldout_conditions(None, args.n_heldout, args.heldout_seed)
    save_condition_set(args.out / "heldout.json", heldout, seed=args.heldout_seed, run=run_info())
    rows: list[dict[str, Any]] = []
    for action in args.actions:
        for seed in args.seeds:
            rows += train_run(args, action, seed, heldout)
            with (args.out / "curves.csv").open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=list(rows[0]))
                writer.writeheader()
                writer.writerows(rows)
            plot_curves(rows, args.out / "curves.png")
    settings = {k: str(v) if isinstance(v, Path) else v for k, v in dataclasses.asdict(args).items()}
    (args.out / "args.json").write_text(json.dumps(settings) + "\n")
    return rows


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError):
        args = parse(Args, argv, __doc__)
    main_run(args)


if __name__ == "__main__":
    main()
