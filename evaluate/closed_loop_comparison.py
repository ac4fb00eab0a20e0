"""The baseline, the one-shot policy and closed-loop policies on the same held-out landings, with and
without faults the policies are not told of.

    python -m evaluate.closed_loop_comparison --policies models/ppo-fllwr-gain/model.zip \\
        runs/closed_loop/torque_residual/seed0/model.zip runs/closed_loop/torque/seed0/model.zip \\
        --out runs/closed_loop/compare

Every method lands each of ``--n`` held-out conditions (``fllwr_gym.policy.heldout_conditions`` with
``--heldout-seed``, a seed no training uses; written to OUT/heldout.json) once per fault setting of
:data:`FAULT_SETTINGS`, through ``FLLWRLandingControl-v0`` with the same simulation options:

* ``baseline``: ``BASELINE_PARAMS``, zero action (the paper's controller);
* ``one-shot``: the compliance set ``--one-shot`` (default the shipped ``models/sac-fllwr``) chooses from the
  descent condition, zero action (``--no-with-one-shot``: left out);
* each closed-loop policy of ``--policies`` (``fllwr_gym.closed_loop.load_closed_loop_policy``), named by its
  action variant, acting every agent step on the baseline's schedule.

Faults are fields of the conditions the landings run with; the observation holds the descent condition's
observed fields only, so no policy is told of them. Writes OUT/landings.csv (one row per landing),
OUT/summary.csv and OUT/summary.json (success with its Wilson 95 % interval, mean margins and reward per
fault setting and method) and OUT/survives.png (the body height of one landing that a closed-loop policy
survives and the one-shot set does not, if there is one: the summary says which); prints the table.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fllwr_gym.closed_loop import land, load_closed_loop_policy, make_env
from fllwr_gym.command_line import SEED, cli_main, field, parse, user_errors
from fllwr_gym.fllwr.params import BASELINE_PARAMS
from fllwr_gym.fllwr.params.faults import Faults
from fllwr_gym.policy import heldout_conditions, load_policy, save_condition_set
from fllwr_gym.run_info import run_info

FAULT_SETTINGS: dict[str, Faults] = {
    "none": Faults(),
    "dead rocker IDU, leg 1": Faults().with_idu(1, "rocker", scale=0.0),
    "latency 4 ms": Faults(latency=0.004),
    "IMU bias 1° roll and pitch": Faults(imu_bias=(0.0175, 0.0175)),
}
"""The fault settings (assumed: one of each kind of ``evaluate.fault_effects``'s table, a dead IDU, a
readout delay of 16 control ticks, a biased IMU attitude of 0.0175 rad)."""

WILSON_Z = 1.959964
"""The standard normal quantile of a two-sided 95 % interval [-]."""


def wilson_interval(successes: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """Wilson's score interval of a binomial proportion (successes of n)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class Args:
    policies: tuple[Path, ...] = field(
        (), "closed-loop policies (model.zip, config.json beside each)", path="input"
    )
    one_shot: Path | None = field(  # noqa: RUF009 (an immutable Path)
        None,
        "one-shot policy model.zip, config.json beside it (none: the shipped models/sac-fllwr)",
        path="input",
    )
    with_one_shot: bool = field(True, "land the one-shot policy too")
    n: int = field(100, "held-out conditions", low=1)
    heldout_seed: int = field(50_000, "seed of the held-out conditions (no training uses it)", **SEED)
    duration: float = field(3.0, "simulated seconds after touchdown at most", positive=True)
    out: Path = field(Path("runs/closed_loop/compare"), "output folder", path="output")  # noqa: RUF009 (an immutable Path)


def _row(method: str, fault: str, index: int, info: dict[str, Any]) -> dict[str, Any]:
    return {
        "fault": fault,
        "method": method,
        "condition": index,
        "success": bool(info["success"]),
        "failure_reason": str(info["failure_reason"]),
        "torque_margin": float(info["torque_margin"]),
        "height_margin": float(info["height_margin"]),
        "reward": math.fsum(float(v) for k, v in info.items() if k.startswith("reward_")),
    }


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per fault setting and method: success (Wilson 95 %), mean margins (every landing; the successes),
    mean reward."""
    out = []
    for fault in dict.fromkeys(r["fault"] for r in rows):
        for method in dict.fromkeys(r["method"] for r in rows):
            mine = [r for r in rows if r["fault"] == fault and r["method"] == method]
            if not mine:
                continue
            ok = [r for r in mine if r["success"]]
            low, high = wilson_interval(len(ok), len(mine))
            torque_ok = float(np.mean([r["torque_margin"] for r in ok])) if ok else math.nan
            height_ok = float(np.mean([r["height_margin"] for r in ok])) if ok else math.nan
            out.append(
                {
                    "fault": fault,
                    "method": method,
                    "n": len(mine),
                    "successes": len(ok),
                    "success_rate": len(ok) / len(mine),
                    "success_low": low,
                    "success_high": high,
                    "torque_margin_mean": float(np.mean([r["torque_margin"] for r in mine])),
                    "height_margin_mean": float(np.mean([r["height_margin"] for r in mine])),
                    "torque_margin_mean_success": torque_ok,
                    "height_margin_mean_success": height_ok,
                    "reward_mean": float(np.mean([r["reward"] for r in mine])),
                }
            )
    return out


def table(summary: list[dict[str, Any]]) -> str:
    lines = [
        "| fault | method | success (95 % CI) | torque m. mean | height m. mean "
        "| successes: torque m. / height m. | reward mean |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for s in summary:
        lines.append(
            f"| {s['fault']} | {s['method']} | {s['successes']}/{s['n']} = {100 * s['success_rate']:.0f} % "
            f"({100 * s['success_low']:.0f}-{100 * s['success_high']:.0f} %) "
            f"| {100 * s['torque_margin_mean']:.1f} % | {100 * s['height_margin_mean']:.1f} % "
            f"| {100 * s['torque_margin_mean_success']:.1f} % "
            f"/ {100 * s['height_margin_mean_success']:.1f} % "
            f"| {s['reward_mean']:.3f} |"
        )
    return "\n".join(lines)


def _plot(path: Path, title: str, traces: dict[str, tuple[np.ndarray, bool]], period: float) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for k, (name, (heights, success)) in enumerate(traces.items()):
        t = period * np.arange(len(heights))
        ax.plot(t, heights, color=f"C{k}", label=f"{name}: {'lands' if success else 'fails'}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("body height [m]")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def compare(args: Args) -> dict[str, Any]:
    one_shot = load_policy(args.one_shot or "pretrained") if args.with_one_shot else None
    policies = [load_closed_loop_policy(p) for p in args.policies]
    args.out.mkdir(parents=True, exist_ok=True)
    conditions = heldout_conditions(None, args.n, args.heldout_seed)
    save_condition_set(args.out / "heldout.json", conditions, seed=args.heldout_seed, run=run_info())
    plain = make_env({"action": "compliance", "duration_after_touchdown": args.duration})
    for policy in policies:
        policy.env = make_env({**policy.config["env"], "duration_after_touchdown": args.duration})
    names = [f"closed loop: {p.action}" for p in policies]
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()
    survived: tuple[str, int, str] | None = None
    for fault, faults in FAULT_SETTINGS.items():
        for i, c in enumerate(conditions):
            faulty = dataclasses.replace(c, faults=faults)
            plain.unwrapped.base_params = BASELINE_PARAMS
            rows.append(_row("baseline", fault, i, land(plain, faulty)[0]))
            one_shot_ok = True
            if one_shot is not None:
                plain.unwrapped.base_params = one_shot.params(c)
                info = land(plain, faulty)[0]
                one_shot_ok = bool(info["success"])
                rows.append(_row("one-shot policy", fault, i, info))
            for name, policy in zip(names, policies, strict=True):
                info = land(policy.env, faulty, policy.act)[0]
                rows.append(_row(name, fault, i, info))
                if survived is None and info["success"] and not one_shot_ok:
                    survived = (fault, i, name)
        print(f"{fault}: {time.perf_counter() - start:.0f} s", flush=True)
    summary = summarise(rows)
    with (args.out / "landings.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    with (args.out / "summary.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(summary[0]))
        writer.writeheader()
        writer.writerows(summary)
    figure = None
    if survived is not None and one_shot is not None:
        fault, i, name = survived
        faulty = dataclasses.replace(conditions[i], faults=FAULT_SETTINGS[fault])
        plain.unwrapped.base_params = BASELINE_PARAMS
        traces = {"baseline": land(plain, faulty)}
        plain.unwrapped.base_params = one_shot.params(conditions[i])
        traces["one-shot policy"] = land(plain, faulty)
        policy = policies[names.index(name)]
        traces[name] = land(policy.env, faulty, policy.act)
        figure = {"fault": fault, "condition": i, "method": name, "file": "survives.png"}
        c = conditions[i]
        title = (
            f"held-out condition {i} (v_z {c.vertical_velocity:.2f} m/s, "
            f"v_x {c.horizontal_velocity:.2f} m/s, payload {c.payload:.0f} kg), fault: {fault}"
        )
        _plot(
            args.out / "survives.png",
            title,
            {k: (h, bool(info["success"])) for k, (info, h) in traces.items()},
            plain.unwrapped.agent_period,
        )
    document = {
        "settings": {
            "n": args.n,
            "heldout_seed": args.heldout_seed,
            "duration": args.duration,
            "one_shot": str(args.one_shot or "pretrained") if args.with_one_shot else None,
            "policies": [str(p) for p in args.policies],
            "faults": list(FAULT_SETTINGS),
        },
        "summary": summary,
        "survives": figure,
        "wall_s": round(time.perf_counter() - start, 1),
        "run": run_info(),
    }
    (args.out / "summary.json").write_text(json.dumps(document, indent=2) + "\n")
    print(table(summary))
    if figure is None:
        print("no landing that a closed-loop policy survives and the one-shot set fails")
    else:
        print(f"survives.png: condition {figure['condition']}, fault {figure['fault']}, {figure['method']}")
    return document


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError):
        args = parse(Args, argv, __doc__)
    compare(args)


if __name__ == "__main__":
    main()
