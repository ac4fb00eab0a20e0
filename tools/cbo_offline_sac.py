"""SAC trained offline on a contextual-BO study's landings: the comparison train.distill_policy is
measured against (docs/results/contextual-bo.md, "The distilled policy").

    python -m tools.cbo_offline_sac --cbo runs/cbo --seed 0 --landings 500 --gradient-steps 5000

The study's first --landings landings (condition observed, set as the action, the study's value, which
is the env reward, as the reward) fill a SAC replay buffer; SAC then takes --gradient-steps gradient steps
(train.policy's learning rate, batch size and --net-arch), with no landing of its own. Its deterministic
policy lands the held-out conditions once; printed: success and mean margins. Same study and seeds: the
same numbers (torch on one thread, deterministic algorithms).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import optuna

from fllwr_gym.cli import import_job
from fllwr_gym.command_line import cli_main, field, parse, user_errors
from fllwr_gym.policy import Transitions, fill_replay_buffer, load_condition_set, make_env, policy_params
from fllwr_gym.tuning.storage import open_storage


@dataclass(frozen=True)
class Args:
    cbo: Path = field(Path("runs/cbo"), "train.contextual_bo output folder (its journal.log)")  # noqa: RUF009
    seed: int = field(0, "the study's seed (study cbo/seed<seed>) and SAC's")
    landings: int = field(500, "the study's first N landings go into the replay buffer")
    gradient_steps: int = field(5000, "SAC gradient steps on them")
    net_arch: tuple[int, ...] = field((256, 256), "hidden layer sizes of actor and critic")
    heldout: Path = field(Path("runs/policy/heldout100.json"), "held-out conditions file")  # noqa: RUF009


def run(args: Args) -> dict[str, float]:
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import configure

    cbo = import_job("train.contextual_bo")
    distill = import_job("train.distill_policy")
    compare = import_job("evaluate.compare_methods")
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(
        study_name=f"cbo/seed{args.seed}", storage=open_storage(args.cbo / "journal.log")
    )
    env_kwargs = distill.study_env_kwargs(study)
    env = make_env(env_kwargs)
    obs_names, action_names = cbo.param_names(env)
    trials = cbo.first_landings(study, args.landings)
    model = SAC(
        "MlpPolicy",
        env,
        seed=args.seed,
        device="cpu",
        buffer_size=max(1, args.landings),
        policy_kwargs={"net_arch": list(args.net_arch)},
    )
    transitions = Transitions(
        np.array([[t.params[n] for n in obs_names] for t in trials], dtype=np.float32),
        np.array([[t.params[n] for n in action_names] for t in trials], dtype=np.float32),
        np.array([t.value for t in trials], dtype=np.float64),
    )
    fill_replay_buffer(model, transitions)
    model.set_logger(configure(None, []))
    model.train(gradient_steps=args.gradient_steps, batch_size=model.batch_size)
    heldout = load_condition_set(args.heldout)
    params = policy_params(model, heldout, env_kwargs=env_kwargs)
    summary = compare.land_and_summarise("sac-offline", heldout, params, env.sim_options)
    print(
        f"SAC offline on {args.landings} landings of {study.study_name}, "
        f"{args.gradient_steps} gradient steps, net {list(args.net_arch)}: "
        f"success {100 * summary['success_rate']:.1f} %, torque m. "
        f"{100 * summary['torque_margin_mean']:.1f} %, height m. {100 * summary['height_margin_mean']:.1f} %"
    )
    return summary


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError, KeyError):
        args = parse(Args, argv, __doc__)
        if args.landings < 1 or args.gradient_steps < 1:
            raise ValueError(
                f"--landings and --gradient-steps must be >= 1, got {args.landings}, {args.gradient_steps}"
            )
        run(args)


if __name__ == "__main__":
    main()
