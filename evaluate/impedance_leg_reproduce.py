"""Reproduce seed 001 (Mitros, Garyfallidis, Papadopoulos): Cases A and B, the soft velocity range, Fig. 2-3.

Prints the paper's numbers next to ours and writes, into ``--out``:

* ``cases.png``: main-mass height, foot height, joint torques and ground force of Case A and Case B
  (in the spirit of 001 Fig. 4-8);
* ``fig2_params_vs_velocity.png``: the Sec. 4 grid search, the parameter ratios and values of the sets
  that land softly, and of those that also meet the torque limit, against descent velocity (Fig. 2);
* ``fig3_velocity_range_vs_kfy.png``: which descent velocities land softly as k_fy varies, the other
  parameters at Case A (Fig. 3);
* ``fig2_atlas_parameters.png`` and ``atlas.json``: the Optuna atlas of the tuning tools on
  ``ImpedanceLegLanding-v0`` (:mod:`fllwr_gym.tuning.atlas`, as ``python -m train.atlas --system
  impedance-leg``): per release velocity of ``--atlas-velocities``, ``--atlas-trials`` TPE trials over all
  six parameters (m_f included) with Sec. 4's criteria as constraints, and the best set found (Fig. 2 as
  the paper defines it: both torques and the bounce under their limits); its studies are kept in
  ``atlas_journal.log`` (a rerun tops them up), the sampler is seeded;
* ``summary.json``: every number printed.

The simulation is deterministic and the sweeps sample nothing; only the atlas samples (TPE, seed 0, so
a fresh run repeats it; with ``--workers`` > 1 its trials interleave and may differ). The defaults
(about 600 sweep landings and 320 atlas trials) took 216 s on a shared 2-core machine; each landing
costs 0.05-0.5 s, so ``--grid-levels 3`` (405 grid landings instead of 80), a longer ``--kfy`` list or
more ``--atlas-trials`` scale from there (``--atlas-trials 0`` skips the atlas), and ``--workers``
divides the time.

    python evaluate/impedance_leg_reproduce.py --out runs/impedance_leg
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fllwr_gym.command_line import cli_main, field, parse, plain, user_errors
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.simulation.metrics import flagged_runs
from fllwr_gym.impedance_leg.params import (
    CASE_A,
    CASE_B,
    PAPER_CONDITIONS,
    Criteria,
    ImpedanceParams,
    LegParams,
    SimOptions,
)
from fllwr_gym.impedance_leg.search import SearchRow, grid_search, velocity_sweep
from fllwr_gym.impedance_leg.simulate import ImpedanceLandingResult, simulate_impedance_landing
from fllwr_gym.run_info import run_info

PAPER = {
    "touchdown_time": "24.29 s",
    "main-mass lift": "none (Fig. 5)",
    "foot bounce": "some mm (Fig. 6b)",
    "slip": "< 2 mm (Fig. 6a)",
    "peak torque hip / knee": "486 / 875.5 N·m",
    "Case B": "bounces, escapes (Fig. 4)",
    "soft range (Case A)": "[-1.25, -0.55] ∪ {-0.45, -0.4} m/s",
}


@dataclass(frozen=True)
class Args:
    out: Path = field(Path("runs/impedance_leg"), "output folder", path="output")  # noqa: RUF009
    window: float = field(60.0, "simulated time after touchdown, Case A/B [s]", positive=True)
    velocity_min: float = field(-2.0, "fastest release velocity [m/s]")
    velocity_max: float = field(-0.05, "slowest release velocity [m/s]")
    velocity_step: float = field(0.05, "velocity grid step [m/s]")
    kfy: tuple[float, ...] = field(
        (1.0, 8.0, 30.0, 100.0, 300.0, 1000.0), "k_fy values of the Fig. 3 sweep [N/m]"
    )
    grid_velocities: tuple[float, ...] = field(
        (-0.2, -0.4, -0.8, -1.2, -1.6), "release velocities of the Fig. 2 grid search [m/s]"
    )
    grid_levels: int = field(
        2, "log-spaced values per parameter between 8 and 1000 in the Fig. 2 grid (2 = Table 2's values)"
    )
    torque_limit: float = field(Criteria().torque_limit, "Sec. 4 torque limit [N·m]")
    bounce_limit: float = field(Criteria().bounce_limit, "Sec. 4 bounce limit [m]")
    workers: int = field(1, "processes for the sweeps", low=1)
    atlas_velocities: tuple[float, ...] = field(
        (-0.1, -0.15, -0.2, -0.25, -0.3, -0.4, -0.8, -1.2),
        "release velocities of the Optuna atlas (Fig. 2 with both criteria) [m/s]",
    )
    atlas_trials: int = field(40, "Optuna trials per atlas velocity (0: no atlas)")


def _args(argv: list[str] | None = None) -> Args:
    args = parse(Args, argv, plain(__doc__.split("\n\n")[0]))
    if args.velocity_step <= 0 or args.velocity_min >= args.velocity_max or args.velocity_max >= 0:
        raise UsageError("need velocity_min < velocity_max < 0 and velocity_step > 0")
    if args.grid_levels < 1:
        raise UsageError("--grid-levels must be >= 1")
    return args


def _row(name: str, m: dict) -> str:
    return (
        f"| {name} | {m['touchdown_time']:.3f} | {1e3 * m['bounce_height']:.1f} | "
        f"{1e3 * m['foot_bounce']:.1f} | "
        f"{1e3 * m['slip']:.3f} | {m['peak_torque_hip']:.1f} / {m['peak_torque_knee']:.1f} | "
        f"{m['peak_torque_time']:.3f} | {m['peak_ground_force']:.0f} |"
    )


def _ranges(rows: list[SearchRow], attr: str = "soft") -> str:
    velocities = [r.velocity for r in rows]
    runs = flagged_runs(velocities, [getattr(r, attr) for r in rows])
    if not runs:
        return "none"
    parts = [f"{{{a:.2f}}}" if a == b else f"[{min(a, b):.2f}, {max(a, b):.2f}]" for a, b in runs]
    return " ∪ ".join(parts)


def _plot_cases(results: dict[str, ImpedanceLandingResult], path: Path) -> None:
    """Main-mass height from release (the closed-form free fall, then the simulation) and, around
    touchdown, foot height, torques and ground force."""
    fig, axes = plt.subplots(5, 1, figsize=(8, 13))
    c = PAPER_CONDITIONS
    for name, r in results.items():
        fall = np.linspace(0.0, float(r.t[0]), 200)
        line = axes[0].plot(r.t, r.body_height, label=name)[0]
        axes[0].plot(
            fall, c.height + c.velocity * fall - 0.5 * c.gravity * fall**2, ":", color=line.get_color()
        )
        axes[1].plot(r.t, r.body_height, label=name)
        axes[2].plot(r.t, 1e3 * r.foot_height[:, 0], label=name)
        axes[3].plot(r.t, r.torque[:, 0], label=f"{name} τ1 (hip)")
        axes[3].plot(r.t, r.torque[:, 1], "--", label=f"{name} τ2 (knee)")
        axes[4].plot(r.t, r.ground_force[:, 0], label=name)
    t0 = min(float(r.metrics["touchdown_time"]) for r in results.values())
    y0 = min(float(r.metrics["body_height_touchdown"]) for r in results.values())
    axes[0].set_ylabel("main mass y_b [m]")
    axes[0].set_ylim(0.0, 12.0)
    axes[0].set_title("from release at 10.85 m (dotted: closed-form free fall)", fontsize=9)
    axes[1].set_ylabel("y_b, zoom [m]")
    axes[1].set_ylim(y0 - 0.05, y0 + 0.1)
    axes[2].set_ylabel("foot height y_f [mm]")
    axes[2].set_ylim(-15, 60)
    axes[3].set_ylabel("torque [N·m]")
    axes[4].set_ylabel("ground force f_y [N]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_xlabel("time since release [s]")
    for ax in axes[1:]:
        ax.set_xlim(t0 - 1.0, t0 + 25.0)
    fig.suptitle("001 Case A / Case B from 10.85 m at −0.4 m/s, g = 1 mm/s² (cf. Fig. 4-8)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_fig2(rows: list[SearchRow], criteria: Criteria, path: Path) -> None:
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    panels = [
        ("k_fy / k_fx", lambda p: p.k_fy / p.k_fx),
        ("b_fy / b_fx", lambda p: p.b_fy / p.b_fx),
        ("k_fy [N/m]", lambda p: p.k_fy),
        ("b_fy [N·s/m]", lambda p: p.b_fy),
    ]
    soft = [r for r in rows if r.soft and not r.feasible]
    feasible = [r for r in rows if r.feasible]
    rng = np.random.default_rng(0)  # horizontal jitter only, so coinciding points stay visible
    for ax, (label, value) in zip(axes.ravel(), panels, strict=True):
        for group, style, name in (
            (soft, dict(marker="o", color="tab:blue", alpha=0.5), f"bounce < {criteria.bounce_limit} m only"),
            (
                feasible,
                dict(marker="*", color="tab:green", s=80),
                f"and τ1, τ2 < {criteria.torque_limit:g} N·m",
            ),
        ):
            if group:
                x = np.array([r.velocity for r in group]) + rng.uniform(-0.02, 0.02, len(group))
                ax.scatter(x, [value(r.params) for r in group], label=f"{name} ({len(group)})", **style)
            else:
                ax.scatter([], [], label=f"{name} (none)", **style)
        ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("release velocity ẏ_b0 [m/s]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"Sec. 4 grid search, m_fx = m_fy = 10 kg, {len(rows)} landings (cf. 001 Fig. 2)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _plot_fig3(sweeps: dict[float, list[SearchRow]], criteria: Criteria, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 5))
    for k_fy, rows in sweeps.items():
        soft = [r.velocity for r in rows if r.soft]
        hard = [r.velocity for r in rows if not r.soft]
        ax.scatter([k_fy] * len(soft), soft, marker="o", color="tab:green")
        ax.scatter([k_fy] * len(hard), hard, marker="x", color="tab:red")
    ax.scatter([], [], marker="o", color="tab:green", label=f"soft (bounce < {criteria.bounce_limit} m)")
    ax.scatter([], [], marker="x", color="tab:red", label="bounces higher")
    ax.set_xscale("log")
    ax.set_xlabel("k_fy [N/m] (other parameters: Case A)")
    ax.set_ylabel("release velocity ẏ_b0 [m/s]")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left")
    ax.set_title("Descent velocities that land softly against k_fy (cf. 001 Fig. 3)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


@cli_main
def main(argv: list[str] | None = None) -> None:
    args = _args(argv)
    with user_errors(ValueError):  # limits and window the dataclasses refuse, before anything is made
        criteria = Criteria(torque_limit=args.torque_limit, bounce_limit=args.bounce_limit)
        long = SimOptions(window=args.window, flight_cutoff=args.window + 1.0)
    args.out.mkdir(parents=True, exist_ok=True)
    leg = LegParams()
    started = time.perf_counter()
    summary: dict[str, object] = {"paper": PAPER}

    results = {
        "Case A": simulate_impedance_landing(PAPER_CONDITIONS, CASE_A, leg, long, criteria),
        "Case B": simulate_impedance_landing(PAPER_CONDITIONS, CASE_B, leg, long, criteria),
    }
    contact_law = dataclasses.replace(long, ground_law="contact")
    case_a_contact = simulate_impedance_landing(PAPER_CONDITIONS, CASE_A, leg, contact_law, criteria)
    print(
        "| run | touchdown [s] | main-mass bounce [mm] | foot bounce [mm] | slip [mm] | peak τ1 / τ2 [N·m] "
        "| at [s] | peak f_y [N] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    print("| paper Case A | 24.29 | none | some mm | < 2 | 486 / 875.5 | 25.3 (sic) | - |")
    print(_row("ours Case A", results["Case A"].metrics))
    print(_row("ours Case A, ground_law=contact", case_a_contact.metrics))
    print("| paper Case B | - | bounces away | - | - | - | - | - |")
    print(_row("ours Case B", results["Case B"].metrics))
    summary["cases"] = {name: r.metrics for name, r in results.items()}
    summary["case_a_contact"] = case_a_contact.metrics
    _plot_cases(results, args.out / "cases.png")

    n = round((args.velocity_max - args.velocity_min) / args.velocity_step) + 1
    velocities = [round(args.velocity_max - i * args.velocity_step, 6) for i in range(n)]
    sweep_options = SimOptions()
    sweep = velocity_sweep(CASE_A, velocities, leg, sweep_options, criteria, workers=args.workers)
    sweep_contact = velocity_sweep(
        CASE_A,
        velocities,
        leg,
        dataclasses.replace(sweep_options, ground_law="contact"),
        criteria,
        workers=args.workers,
    )
    print(f"\nCase A soft range (bounce < {criteria.bounce_limit} m), paper {PAPER['soft range (Case A)']}:")
    print(f"  ours (Eq. 7 as printed):   {_ranges(sweep)}")
    print(f"  ours (unilateral contact): {_ranges(sweep_contact)}")
    print(f"  with τ < {criteria.torque_limit:g} N·m too: {_ranges(sweep, 'feasible')}")
    print("  velocity [m/s]: bounce [m] (Eq. 7) / bounce [m] (contact) / peak knee torque [N·m]")
    for r, c in zip(sweep, sweep_contact, strict=True):
        print(
            f"    {r.velocity:+.2f}: {r.metrics['bounce_height']:.4f} / {c.metrics['bounce_height']:.4f} / "
            f"{r.metrics['peak_torque_knee']:.0f}"
        )
    summary["velocity_sweep"] = {
        "velocities": velocities,
        "kelvin_voigt": [r.metrics for r in sweep],
        "contact": [r.metrics for r in sweep_contact],
        "soft_range": _ranges(sweep),
        "soft_range_contact": _ranges(sweep_contact),
    }

    sweeps = {
        k: velocity_sweep(
            dataclasses.replace(CASE_A, k_fy=k),
            velocities,
            leg,
            sweep_options,
            criteria,
            workers=args.workers,
        )
        for k in args.kfy
    }
    print("\nFig. 3, soft range against k_fy (other parameters Case A):")
    for k, rows in sweeps.items():
        print(f"  k_fy = {k:g} N/m: {_ranges(rows)}")
    summary["fig3"] = {str(k): _ranges(rows) for k, rows in sweeps.items()}
    _plot_fig3(sweeps, criteria, args.out / "fig3_velocity_range_vs_kfy.png")

    levels = (
        [float(v) for v in np.geomspace(8.0, 1000.0, args.grid_levels)] if args.grid_levels > 1 else [8.0]
    )
    grid = grid_search(
        args.grid_velocities, levels, levels, 10.0, leg, sweep_options, criteria, workers=args.workers
    )
    print(f"\nFig. 2 grid search ({len(grid)} landings, levels {[round(v, 1) for v in levels]}):")
    for v in args.grid_velocities:
        rows = [r for r in grid if r.velocity == v]
        knees = [float(r.metrics["peak_torque_knee"]) for r in rows]
        print(
            f"  {v:+.2f} m/s: soft {sum(r.soft for r in rows)}/{len(rows)}, "
            f"feasible {sum(r.feasible for r in rows)}, "
            f"peak knee torque {min(knees):.0f}-{max(knees):.0f} N·m"
        )
    summary["fig2"] = [
        {"velocity": r.velocity, "params": dataclasses.asdict(r.params), "metrics": r.metrics} for r in grid
    ]
    _plot_fig2(grid, criteria, args.out / "fig2_params_vs_velocity.png")

    if args.atlas_trials > 0:
        summary["atlas"] = _atlas(args, criteria)

    elapsed = time.perf_counter() - started
    summary["elapsed_s"] = elapsed
    summary["run"] = run_info()
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1, default=_json_default))
    print(
        f"\nwrote cases.png, fig2_params_vs_velocity.png, fig3_velocity_range_vs_kfy.png, "
        f"{'fig2_atlas_parameters.png, atlas.json, ' if args.atlas_trials > 0 else ''}summary.json "
        f"into {args.out}"
    )
    print(f"elapsed {elapsed:.0f} s")


def _atlas(args: Args, criteria: Criteria) -> list[dict]:
    """The tuning tools' atlas on ImpedanceLegLanding-v0 (one TPE study per velocity, through the env)."""
    from fllwr_gym.registry import EnvOptions
    from fllwr_gym.tuning.atlas import ImpedanceGrid, atlas_document, plot_parameters, run_atlas
    from fllwr_gym.tuning.sweep import RunSettings, SweepSpec

    grid = ImpedanceGrid(velocity=tuple(args.atlas_velocities))
    template = SweepSpec(system="impedance-leg", options=EnvOptions(criteria=criteria))
    storage = str(args.out / "atlas_journal.log")
    settings = RunSettings(storage=storage, n_workers=args.workers, progress=False)
    studies = run_atlas("atlas", grid, template, settings, args.atlas_trials, log=lambda _: None)
    atlas = {**atlas_document("atlas", grid, studies, template, storage), "run": run_info()}
    (args.out / "atlas.json").write_text(json.dumps(atlas, indent=2, default=_json_default) + "\n")
    plot_parameters(atlas, args.out / "fig2_atlas_parameters.png")
    print(
        f"\nOptuna atlas on ImpedanceLegLanding-v0 ({args.atlas_trials} trials per velocity, all six "
        f"parameters, τ1, τ2 < {criteria.torque_limit:g} N·m and bounce < {criteria.bounce_limit:g} m):"
    )
    for cell in atlas["cells"]:
        if cell["params"] is None:
            print(f"  {cell['velocity']:+.2f} m/s: no safe set found in {cell['n_trials']} trials")
            continue
        p, m = cell["params"], cell["metrics"]
        print(
            f"  {cell['velocity']:+.2f} m/s: {cell['n_feasible']}/{cell['n_trials']} feasible; best m_f "
            f"{p['m_fx']:.1f}/{p['m_fy']:.1f} kg, b_f {p['b_fx']:.1f}/{p['b_fy']:.1f} N·s/m, k_f "
            f"{p['k_fx']:.1f}/{p['k_fy']:.1f} N/m: τ1/τ2 {m['peak_torque_hip']:.1f}/"
            f"{m['peak_torque_knee']:.1f} N·m, bounce {1e3 * m['bounce_height']:.1f} mm"
        )
    return atlas["cells"]


def _json_default(value: object) -> object:
    if isinstance(value, ImpedanceParams):
        return dataclasses.asdict(value)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    raise TypeError(f"not JSON serialisable: {value!r}")


if __name__ == "__main__":
    main()
