"""``fllwr``: one command for every job, installed with the package (``[project.scripts]``).

    fllwr sweep --preset parabolic --n-trials 200      # = python -m train.sweep ...
    fllwr train --algo TD3                             # = python -m train.policy ...
    fllwr evaluate compare --heldout ... --policy ...  # = python -m evaluate.compare_methods ...
    fllwr reproduce --out runs/reproduce               # = python -m evaluate.reproduce_paper ...
    fllwr JOB --help                                   # the job's flags
    fllwr --version                                    # the package's version

Each subcommand runs the ``main()`` of its module with the rest of the command line. From the repository
the modules are the top-level ``train/``, ``evaluate/`` and ``tools/`` folders (``python -m train.sweep``
works there too); an installed wheel carries them as ``fllwr_gym.train``, ``fllwr_gym.evaluate`` and
``fllwr_gym.tools``, which this command imports first. ``python -m fllwr_gym`` is the same command.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence
from types import ModuleType

from fllwr_gym.command_line import program

__all__ = ["EVALUATE_JOBS", "JOBS", "main"]

JOBS: dict[str, tuple[str, str]] = {
    "sweep": ("train.sweep", "Optuna sweep of the compliance parameters for one descent condition"),
    "atlas": ("train.atlas", "a sweep per descent condition of a grid, warm-started from its neighbours"),
    "robustness": ("train.atlas_robustness", "which descent conditions of a grid one parameter set lands"),
    "compare-samplers": ("train.sweep_compare", "TPE, GP and random search on the parabolic case"),
    "train": ("train.policy", "train an SB3 policy (SAC/PPO/TD3): descent condition -> parameters"),
    "policy-curves": (
        "train.policy_curves",
        "SAC, PPO and TD3 learning curves at equal landing budgets, several seeds",
    ),
    "contextual-bo": (
        "train.contextual_bo",
        "contextual BO (CGP-UCB) across descent conditions, a learning curve",
    ),
    "distill-policy": (
        "train.distill_policy",
        "a policy distilled from a contextual-BO study (its recommendations, behaviour-cloned)",
    ),
    "train-closed-loop": (
        "train.closed_loop",
        "PPO on FLLWRLandingControl-v0 (gain scheduling, residual torques, torques): learning curves",
    ),
    "reproduce": ("evaluate.reproduce_paper", "the paper's two simulated landings (000 Sec. 5), Fig. 13-14"),
    "geometry-bound": ("tools.geometry_bound", "quasi-static lower bound on the peak IDU torque"),
    "leg-geometry": ("tools.leg_geometry", "which IDU a leg geometry loads most, and the spring's effect"),
    "repair-journal": ("tools.repair_journal", "a repaired copy of a damaged journal file, and a report"),
}
"""``fllwr NAME``: (module, summary)."""

EVALUATE_JOBS: dict[str, tuple[str, str]] = {
    "compare": ("evaluate.compare_methods", "baseline, policy, atlas and per-condition optimum compared"),
    "closed-loop": (
        "evaluate.closed_loop_comparison",
        "baseline, one-shot and closed-loop policies on held-out landings, with unannounced faults",
    ),
    "render": ("evaluate.render_landing", "a PNG and a GIF of a landing, headless"),
    "render-comparison": ("evaluate.render_comparison", "the baseline and a tuned set side by side, a GIF"),
    "video-benchmark": ("evaluate.video_benchmark", "CPU time of a landing's video against the landing"),
    "benchmark": ("evaluate.benchmark", "cost of a landing against bare mj_step"),
    "throughput": ("evaluate.env_throughput", "landings per second through the env and directly"),
    "control-throughput": (
        "evaluate.control_env_throughput",
        "env steps/s of FLLWRLandingControl-v0 against FLLWRLanding-v0's landings/s",
    ),
    "batch-throughput": ("evaluate.batch_throughput", "landings/s per core: direct, env, batches"),
    "sweep-profile": ("evaluate.sweep_profile", "a sweep's time split: landing, storage, sampler, other"),
    "decided-stopping": ("evaluate.decided_stopping", "the outcome-decided stop against full landings"),
    "model-check": ("evaluate.model_check", "the model dropped with its legs on a joint PD"),
    "calibrate": ("evaluate.calibrate_baseline", "fit the unpublished constants to the paper's landings"),
    "slow-descents": ("evaluate.slow_descents", "the baseline over descent speeds, payloads and slopes"),
    "reproduce": ("evaluate.reproduce_paper", "the paper's two simulated landings (= fllwr reproduce)"),
    "rig": ("evaluate.reproduce_rig", "the paper's rig experiments (000 Sec. 6) predicted, Fig. 18-19"),
    "faults": ("evaluate.fault_effects", "the baseline landing with one fault at a time"),
    "impedance-leg": ("evaluate.impedance_leg_reproduce", "reproduce seed 001's impedance lander"),
    "envelope": ("evaluate.envelope", "where parameter sets land safely over 2-3 condition axes, bisected"),
    "robust-comparison": (
        "evaluate.robust_comparison",
        "baseline, nominal and robust bests on held-out uncertainty",
    ),
    "fault-tolerance": ("evaluate.fault_tolerance", "sweeps and envelopes with one dead IDU"),
    "feasibility": (
        "evaluate.feasibility",
        "a policy's 'no safe set' verdicts against the per-condition optimum's",
    ),
}
"""``fllwr evaluate NAME``: (module, summary)."""


def import_job(module: str) -> ModuleType:
    """The job's module: ``fllwr_gym.<module>`` in an installed wheel, else ``<module>`` from the
    repository (a missing dependency inside the module is raised, not hidden)."""
    for name in (f"fllwr_gym.{module}", module):
        try:
            return importlib.import_module(name)
        except ModuleNotFoundError as error:
            parts = name.split(".")
            if error.name not in {".".join(parts[: i + 1]) for i in range(len(parts))}:
                raise
    raise ModuleNotFoundError(
        f"no module {module!r} nor 'fllwr_gym.{module}': reinstall fllwr-gym, or run from the repository",
        name=module,
    )


def _usage(prog: str, jobs: dict[str, tuple[str, str]], extra: str = "") -> str:
    width = max(len(name) for name in jobs)
    lines = [f"usage: {prog} JOB [--help | FLAGS ...]", "", "jobs:"]
    lines += [f"  {name:<{width}}  {summary}" for name, (_, summary) in jobs.items()]
    return "\n".join([*lines, *([extra] if extra else [])])


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``fllwr JOB ...``; returns the exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    prog = program(default="fllwr")
    jobs: dict[str, tuple[str, str]] = {**JOBS, "evaluate": ("", f"evaluation jobs: {prog} evaluate --help")}
    if args[:1] in (["--version"], ["-V"]):
        from fllwr_gym import __version__

        print(f"{prog} {__version__}")
        return 0
    if args[:1] == ["evaluate"]:
        prog, jobs, args = f"{prog} evaluate", EVALUATE_JOBS, args[1:]
    if not args or args[0] in ("-h", "--help"):
        extra = ""
        if jobs is not EVALUATE_JOBS:
            extra = f"\n{prog} JOB --help lists a job's flags; {prog} --version the version."
        print(_usage(prog, jobs, extra))
        return 0 if args else 2
    name, rest = args[0], args[1:]
    if name not in jobs:
        print(_usage(prog, jobs), file=sys.stderr)
        print(f"\n{prog}: unknown job {name!r}; choose one of {', '.join(jobs)}", file=sys.stderr)
        return 2
    module = import_job(jobs[name][0])
    saved = sys.argv
    sys.argv = [f"{prog} {name}", *rest]  # the jobs' parsers read their flags, and their usage line, here
    try:
        status = module.main()
    finally:
        sys.argv = saved
    return status if isinstance(status, int) else 0
