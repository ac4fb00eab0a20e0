"""The safe envelope of a parameter set: where over two or three condition axes it lands safely, found
by bisecting the safe/unsafe boundary along one axis instead of landing a dense grid.

The box: a **bisected axis** (the first, by default the descent velocity) from ``low`` to ``high`` and
up to two **grid axes**, each at a few evenly spaced values (the cells). Along the bisected axis the
resolution is a lattice of ``n`` values ``low + k·step`` with ``step = (high − low)/(n − 1) ≤
tolerance``: the dense grid of equal resolution lands every cell at every lattice value. The envelope
lands far fewer (:func:`bisect_envelope`):

1. a coarse **scan** of every cell: ``scan`` lattice values evenly spread from ``low`` to ``high``;
2. **bisection** of every sign change of the "safe" indicator between neighbouring landed values: the
   lattice value midway is landed, and the half that still holds the change is kept, until the safe
   and the unsafe value are neighbours on the lattice (one ``step`` apart). Safety need not be monotone
   along the axis: each change is bisected on its own, so a cell may have several safe intervals.

Each round lands one batch (the scan, then one midpoint per open bracket of every cell) through the
caller's ``is_safe`` (:func:`landing_oracle`: :func:`~fllwr_gym.fllwr.simulation.batch.simulate_landings` for
the FLLWR, the system's lander on :func:`~fllwr_gym.parallel.parallel_map` for any other
:class:`~fllwr_gym.task.LandingSystem`), deterministic and in input order. The lattice values
between two landed values of equal safety count as that safety (what the scan cannot see: a safe or
unsafe island narrower than the scan's spacing, is missed, the price of the savings); the safe
intervals are then the runs of safe lattice values (:func:`~fllwr_gym.fllwr.simulation.metrics.flagged_runs`),
each ``(first safe, last safe)`` value, the boundary within one ``step`` outside each end that is not an end
of the box.

"Safe" is every constraint of the system ≤ 0 (the FLLWR:
:func:`~fllwr_gym.fllwr.objectives.landing_constraints` with the robot's torque limit: peak commanded IDU
torque under 200 N·m, nozzle clearance, bounce, tip- over, a successful landing).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
import re
import typing
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fllwr_gym.atomic import save_figure, write_atomic
from fllwr_gym.fllwr.simulation.metrics import flagged_runs
from fllwr_gym.provenance import param_info
from fllwr_gym.task import constraints_met

__all__ = [
    "FORMAT",
    "Axis",
    "Cell",
    "Envelope",
    "EnvelopeReport",
    "EnvelopeSpec",
    "SetEnvelope",
    "axis_label",
    "axis_value",
    "bisect_envelope",
    "dense_disagreements",
    "landing_oracle",
    "load_envelopes",
    "plot_envelopes",
    "save_envelopes",
    "symbol_unit",
]

FORMAT = "fllwr_gym.envelope/1"
"""The ``format`` of an envelope JSON file."""

Point = dict[str, float]
"""One condition of the box: ``{axis name: value}``."""
SafeBatch = Callable[[list[Point]], list[bool]]
"""Lands a batch of points, returns whether each landed safely, in order."""

_DIGITS = 10
"""Lattice and cell values are rounded to this many decimals (no float noise in files and labels)."""


@dataclass(frozen=True)
class Axis:
    """One condition axis: a field of the system's conditions (flat name, as ``with_axes`` takes it)
    from ``low`` to ``high`` in the field's unit."""

    name: str
    low: float
    high: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"axis {self.name}: need finite LOW < HIGH, got {self.low}:{self.high}")

    def values(self, n: int) -> tuple[float, ...]:
        """``n`` evenly spaced values from ``low`` to ``high`` (one: the middle)."""
        if n == 1:
            return (round((self.low + self.high) / 2.0, _DIGITS),)
        return tuple(round(float(v), _DIGITS) for v in np.linspace(self.low, self.high, n))


@dataclass(frozen=True)
class EnvelopeSpec:
    """What an envelope spans: the bisected axis to ``tolerance``, scanned first at ``scan`` values, and
    the grid axes at ``cells`` values each (one number: every grid axis)."""

    bisected: Axis
    grid: tuple[Axis, ...] = ()
    cells: tuple[int, ...] = (5,)
    tolerance: float = 0.02
    scan: int = 9

    def __post_init__(self) -> None:
        if len(self.grid) > 2:
            raise ValueError(
                f"an envelope has at most two grid axes besides the bisected one, got {len(self.grid)}"
            )
        names = [self.bisected.name, *(a.name for a in self.grid)]
        if len(set(names)) != len(names):
            raise ValueError(f"the axes must be distinct fields, got {names}")
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise ValueError(f"tolerance must be > 0, got {self.tolerance!r}")
        if self.grid and len(self.cells) not in (1, len(self.grid)):
            raise ValueError(f"cells: one count or one per grid axis ({len(self.grid)}), got {self.cells}")
        if any(n < 1 for n in self.cells):
            raise ValueError(f"cells must be >= 1, got {self.cells}")
        if self.scan < 2:
            raise ValueError(f"scan must be >= 2 (both ends of the bisected axis), got {self.scan}")

    @property
    def n_lattice(self) -> int:
        """Lattice values along the bisected axis: the dense resolution."""
        span = self.bisected.high - self.bisected.low
        return math.ceil(span / self.tolerance - 1e-9) + 1

    @property
    def step(self) -> float:
        """Spacing of the lattice (≤ ``tolerance``)."""
        return (self.bisected.high - self.bisected.low) / (self.n_lattice - 1)

    def lattice(self) -> tuple[float, ...]:
        return self.bisected.values(self.n_lattice)

    def cell_counts(self) -> tuple[int, ...]:
        """Values per grid axis."""
        if not self.grid:
            return ()
        return self.cells * len(self.grid) if len(self.cells) == 1 else self.cells

    def cell_values(self) -> list[tuple[float, ...]]:
        """The grid axes' values, one per axis."""
        return [axis.values(n) for axis, n in zip(self.grid, self.cell_counts(), strict=True)]

    def cell_points(self) -> list[Point]:
        """Every cell, ``{grid axis: value}``, the last grid axis varying slowest; one empty cell for a
        one-axis envelope."""
        values = self.cell_values()
        if not values:
            return [{}]
        if len(values) == 1:
            return [{self.grid[0].name: v} for v in values[0]]
        return [{self.grid[0].name: a, self.grid[1].name: b} for b in values[1] for a in values[0]]

    def scan_indices(self) -> tuple[int, ...]:
        """The lattice indices of the coarse scan (both ends included)."""
        n = self.n_lattice
        return tuple(sorted({round(i * (n - 1) / (self.scan - 1)) for i in range(self.scan)}))

    @property
    def dense_landings(self) -> int:
        """Landings of the dense grid of equal resolution: every cell at every lattice value."""
        return len(self.cell_points()) * self.n_lattice

    def to_dict(self) -> dict[str, Any]:
        return {
            "bisected": dataclasses.asdict(self.bisected),
            "grid": [dataclasses.asdict(a) for a in self.grid],
            "cells": list(self.cells),
            "tolerance": self.tolerance,
            "scan": self.scan,
            "lattice_step": self.step,
            "lattice_points": self.n_lattice,
        }

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> EnvelopeSpec:
        return cls(
            bisected=Axis(**values["bisected"]),
            grid=tuple(Axis(**a) for a in values["grid"]),
            cells=tuple(int(n) for n in values["cells"]),
            tolerance=float(values["tolerance"]),
            scan=int(values["scan"]),
        )


@dataclass(frozen=True)
class Cell:
    """One cell's envelope: its grid values, the landings made (bisected-axis value, safe) by value, and
    the safe intervals along the bisected axis, ``(first safe, last safe)`` lattice values."""

    at: dict[str, float]
    landed: tuple[tuple[float, bool], ...]
    intervals: tuple[tuple[float, float], ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "at": dict(self.at),
            "intervals": [list(i) for i in self.intervals],
            "landed": [[v, s] for v, s in self.landed],
        }

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> Cell:
        return cls(
            at={k: float(v) for k, v in values["at"].items()},
            landed=tuple((float(v), bool(s)) for v, s in values["landed"]),
            intervals=tuple((float(a), float(b)) for a, b in values["intervals"]),
        )


@dataclass(frozen=True)
class Envelope:
    """The envelope of one set over ``spec``'s box: its cells (in ``spec.cell_points()`` order) and the
    number of batches (rounds) that landed it."""

    spec: EnvelopeSpec
    cells: tuple[Cell, ...]
    rounds: int

    @property
    def landings(self) -> int:
        return sum(len(c.landed) for c in self.cells)

    def safe(self, value: float, cell: int) -> bool:
        """Whether the envelope holds ``value`` of the bisected axis in ``cell`` safe (a lattice value:
        exactly the inferred safety; between: that of an interval reaching it)."""
        slack = 1e-9 * max(1.0, abs(value))
        return any(a - slack <= value <= b + slack for a, b in self.cells[cell].intervals)

    def flags(self) -> np.ndarray:
        """(cells, lattice) booleans: the safety of every lattice value of every cell."""
        lattice = self.spec.lattice()
        return np.array([[self.safe(v, i) for v in lattice] for i in range(len(self.cells))], dtype=bool)

    @property
    def safe_fraction(self) -> float:
        """Share of the box's dense grid (cells × lattice) that lands safely."""
        return float(self.flags().mean())

    def to_dict(self) -> dict[str, Any]:
        return {
            "rounds": self.rounds,
            "landings": self.landings,
            "safe_fraction": self.safe_fraction,
            "cells": [c.to_dict() for c in self.cells],
        }

    @classmethod
    def from_dict(cls, spec: EnvelopeSpec, values: Mapping[str, Any]) -> Envelope:
        return cls(spec, tuple(Cell.from_dict(c) for c in values["cells"]), int(values["rounds"]))


def _open_brackets(known: dict[int, bool]) -> list[int]:
    """The midpoint of every pair of neighbouring landed indices of differing safety more than one
    lattice step apart."""
    order = sorted(known)
    return [(a + b) // 2 for a, b in itertools.pairwise(order) if known[a] != known[b] and b - a > 1]


def bisect_envelope(spec: EnvelopeSpec, is_safe: SafeBatch) -> Envelope:
    """The envelope over ``spec``'s box of the safety ``is_safe`` reports (module docstring): a scan of
    every cell, then bisection of every sign change, each round one call of ``is_safe`` with the points
    of all cells (``{axis: value}``, the bisected axis's value a lattice value)."""
    lattice = spec.lattice()
    cells = spec.cell_points()
    known: list[dict[int, bool]] = [{} for _ in cells]
    pending = [(c, i) for c in range(len(cells)) for i in spec.scan_indices()]
    rounds = 0
    while pending:
        points = [{**cells[c], spec.bisected.name: lattice[i]} for c, i in pending]
        safe = is_safe(points)
        if len(safe) != len(points):
            raise ValueError(f"is_safe returned {len(safe)} values for {len(points)} points")
        for (c, i), s in zip(pending, safe, strict=True):
            known[c][i] = bool(s)
        rounds += 1
        pending = [(c, i) for c in range(len(cells)) for i in _open_brackets(known[c])]
    out = []
    for at, landed in zip(cells, known, strict=True):
        order = sorted(landed)
        flags = [landed[order[np.searchsorted(order, k, side="right") - 1]] for k in range(len(lattice))]
        intervals = tuple(flagged_runs(lattice, flags, step=spec.step))
        out.append(Cell(dict(at), tuple((lattice[k], landed[k]) for k in order), intervals))
    return Envelope(spec, tuple(out), rounds)


def dense_disagreements(envelope: Envelope, is_safe: SafeBatch) -> tuple[int, list[tuple[Point, bool]]]:
    """Land the dense grid of ``envelope``'s resolution (every cell at every lattice value, one batch):
    (landings, the points whose safety differs from the envelope's, each with its landed safety)."""
    spec = envelope.spec
    lattice = spec.lattice()
    cells = spec.cell_points()
    points = [{**at, spec.bisected.name: v} for at in cells for v in lattice]
    landed = is_safe(points)
    expected = envelope.flags().ravel()
    return len(points), [(p, bool(s)) for p, s, e in zip(points, landed, expected, strict=True) if s != e]


# --- landing a set: the oracle --------------------------------------------------------------------------


def landing_oracle(
    system: Any,
    params: Any,
    base: Any = None,
    options: Any = None,
    n_workers: int | None = 1,
    *,
    executor: Executor | None = None,
) -> SafeBatch:
    """``is_safe`` for :func:`bisect_envelope`: lands ``params`` at each point (``base`` conditions,
    default the system's, with the point's fields replaced by ``system.tuning.with_axes``) with ``options``
    (default the system's) and reports every constraint ≤ 0. ``system``: a
    :class:`~fllwr_gym.task.LandingSystem` or its ``--system`` name. The FLLWR's batches go
    through :func:`~fllwr_gym.fllwr.simulation.batch.simulate_landings` (metrics only) on ``n_workers``
    processes; any other system's through its lander (:func:`~fllwr_gym.tuning.robustness.robustness`).
    ``executor``: every batch through that :class:`concurrent.futures.Executor` instead (a Dask cluster's: the
    envelope the same, each bisection round's landings spread over its machines)."""
    from fllwr_gym.fllwr.system import FllwrSystem
    from fllwr_gym.registry import get_system

    system = get_system(system) if isinstance(system, str) else system
    base = system.default_conditions() if base is None else base
    options = system.options if options is None else options

    def conditions(points: list[Point]) -> list[Any]:
        return [system.tuning.with_axes(base, point) for point in points]

    if isinstance(system, FllwrSystem):
        from fllwr_gym.fllwr.simulation.batch import simulate_landings

        def is_safe(points: list[Point]) -> list[bool]:
            metrics = simulate_landings(
                conditions(points),
                params,
                robot=system.robot,
                options=options,
                n_workers=n_workers,
                metrics_only=True,
                executor=executor,
            )
            return [constraints_met(system.constraints(m)) for m in metrics]

        return is_safe

    from fllwr_gym.tuning.robustness import robustness

    def is_safe_other(points: list[Point]) -> list[bool]:
        rows = robustness(
            params, conditions(points), options, n_workers or 1, system=system.name, executor=executor
        )
        return [bool(r["safe"]) for r in rows]

    return is_safe_other


# --- several sets: the report, its file and its figure --------------------------------------------------


@dataclass(frozen=True)
class SetEnvelope:
    """One labelled parameter set (``source``: where it came from) and its envelope."""

    label: str
    source: str
    params: dict[str, Any]
    envelope: Envelope


@dataclass(frozen=True)
class EnvelopeReport:
    """The envelopes of several sets over one box, on one system with one base condition and options."""

    system: str
    spec: EnvelopeSpec
    base_conditions: dict[str, Any]
    options: dict[str, Any]
    sets: tuple[SetEnvelope, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "system": self.system,
            "axes": self.spec.to_dict(),
            "dense_landings": self.spec.dense_landings,
            "base_conditions": self.base_conditions,
            "options": self.options,
            "sets": [
                {"label": s.label, "source": s.source, "params": s.params, **s.envelope.to_dict()}
                for s in self.sets
            ],
        }

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> EnvelopeReport:
        if values.get("format") != FORMAT:
            raise ValueError(f"not an envelope file (format {values.get('format')!r}, expected {FORMAT!r})")
        spec = EnvelopeSpec.from_dict(values["axes"])
        return cls(
            system=values["system"],
            spec=spec,
            base_conditions=dict(values["base_conditions"]),
            options=dict(values["options"]),
            sets=tuple(
                SetEnvelope(s["label"], s["source"], dict(s["params"]), Envelope.from_dict(spec, s))
                for s in values["sets"]
            ),
        )


def save_envelopes(
    path: str | Path,
    report: EnvelopeReport,
    run: Mapping[str, Any] | None = None,
    **extra: Any,
) -> Path:
    """Write ``report`` as JSON with what produced it under ``run`` (default
    :func:`~fllwr_gym.run_info.run_info`) and the ``extra`` top-level keys that are not None."""
    from fllwr_gym.run_info import run_info

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    document = {**report.to_dict(), **{k: v for k, v in extra.items() if v is not None}}
    document["run"] = dict(run) if run is not None else run_info()
    write_atomic(path, json.dumps(document, indent=2) + "\n")
    return path


def load_envelopes(path: str | Path) -> EnvelopeReport:
    from fllwr_gym.param_sets import read_json

    return EnvelopeReport.from_dict(read_json(path))


_SYMBOLS = {
    "vertical_velocity": "v_z",
    "horizontal_velocity": "v_x",
    "lateral_velocity": "v_y",
    "velocity": "release velocity",
    "ground_stiffness": "K_g",
    "ground_damping": "B_g",
}


@functools.cache
def _conditions_class(system: str) -> type:
    from fllwr_gym.registry import get_system

    return type(get_system(system).default_conditions())


def _unit(cls: type, name: str) -> str:
    """The unit of field ``name`` of ``cls``, through nested dataclasses (``faults.latency``: the
    ``latency`` of the ``faults`` field's class; a component of a tuple field, ``faults.idu_scale.
    leg1_rocker``: the tuple field's); "" where there is no ``param`` declaration."""
    head, _, rest = name.partition(".")
    try:
        if rest and dataclasses.is_dataclass(inner := typing.get_type_hints(cls).get(head)):
            return _unit(inner, rest)
        return param_info(cls, head).unit
    except (AttributeError, KeyError, TypeError, ValueError, NameError):
        return ""


def symbol_unit(name: str, system: str = "fllwr") -> tuple[str, str]:
    """(symbol, or the field name in words without a ``faults.`` prefix; the unit of its ``param``
    declaration, "" where none or dimensionless)."""
    idu = re.fullmatch(r"faults\.idu_scale\.leg(\d)_(\w+)", name)
    if idu:  # one IDU's torque capacity (fllwr_gym.fllwr.params.faults): 1 rated, 0 dead
        return f"leg {idu[1]} {idu[2]} IDU capacity", "× rating"
    unit = _unit(_conditions_class(system), name)
    words = name.removeprefix("faults.").replace(".", " ").replace("_", " ")
    return _SYMBOLS.get(name, words), "" if unit == "-" else unit


def axis_label(name: str, system: str = "fllwr") -> str:
    """``"v_z [m/s]"``: the axis's symbol (or its field name) and the unit of its ``param`` declaration."""
    symbol, unit = symbol_unit(name, system)
    return f"{symbol} [{unit}]" if unit else symbol


def axis_value(name: str, value: float, system: str = "fllwr") -> str:
    """``"v_x 0.267 m/s"``: the axis's symbol, the value to 3 significant digits, the unit."""
    symbol, unit = symbol_unit(name, system)
    return f"{symbol} {value:.3g}" + (f" {unit}" if unit else "")


def _edges(values: Sequence[float], low: float, high: float) -> np.ndarray:
    """Cell edges around ``values`` (evenly spaced): midway between neighbours, half a spacing beyond
    the ends (one value: the box)."""
    v = np.asarray(values, dtype=float)
    if len(v) == 1:
        return np.array([low, high])
    mid = (v[1:] + v[:-1]) / 2.0
    half = (v[1] - v[0]) / 2.0
    return np.concatenate([[v[0] - half], mid, [v[-1] + half]])


def plot_envelopes(
    report: EnvelopeReport,
    path: str | Path,
    title: str = "",
    marks: Mapping[str, Sequence[Point]] | None = None,
) -> Path:
    """One panel per set, side by side, on one colour scale (safe filled, unsafe pale), the landings made
    as dots; two axes: the grid axis across, the bisected axis up; three: a row of panels per value of
    the third axis, and the first set's boundary dashed on the others' panels; one axis: a bar of safe
    intervals per set. ``marks``: points to cross, per set label
    (those where a dense check disagrees, :func:`dense_disagreements`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    spec, system = report.spec, report.system
    sets = report.sets
    lattice = np.asarray(spec.lattice())
    b = spec.bisected
    edges_b = _edges(lattice, b.low, b.high)
    cmap = ListedColormap(["#eeeeee", "#59a14f"])
    path = Path(path)
    marks = marks or {}
    reference = {"colors": "k", "linestyles": "--", "linewidths": 1.2}
    cross = {"marker": "x", "color": "#1f4e9c", "linestyle": "", "markersize": 6, "markeredgewidth": 1.5}
    if not spec.grid:
        figure, ax = plt.subplots(figsize=(8.0, 0.6 * len(sets) + 1.6))
        for n, s in enumerate(sets):
            ax.pcolormesh(edges_b, [n - 0.35, n + 0.35], s.envelope.flags(), cmap=cmap, vmin=0, vmax=1)
            landed = s.envelope.cells[0].landed
            ax.plot([v for v, _ in landed], [n] * len(landed), ".", color="k", markersize=3)
            crossed = [p[b.name] for p in marks.get(s.label, ())]
            ax.plot(crossed, [n] * len(crossed), **cross)
        ax.set_yticks(
            range(len(sets)), [f"{s.label} ({100 * s.envelope.safe_fraction:.0f} % safe)" for s in sets]
        )
        ax.set_xlabel(axis_label(b.name, system))
        ax.set_ylim(-0.6, len(sets) - 0.4)
    else:
        g = spec.grid[0]
        values = spec.cell_values()
        slices = values[1] if len(values) > 1 else (None,)
        per_slice = len(values[0])
        figure, axes = plt.subplots(
            len(slices),
            len(sets),
            figsize=(max(3.4 * len(sets) + 0.6, 7.5), 2.9 * len(slices) + 1.2),
            squeeze=False,
            sharex=True,
            sharey=True,
        )
        edges_g = _edges(values[0], g.low, g.high)
        for col, s in enumerate(sets):
            flags = s.envelope.flags()
            for row, third in enumerate(slices):
                ax = axes[row][col]
                cells = range(row * per_slice, (row + 1) * per_slice)
                ax.pcolormesh(edges_g, edges_b, flags[list(cells)].T, cmap=cmap, vmin=0, vmax=1)
                if col > 0:  # the first set's boundary: the edges of its safe intervals inside the box
                    for j, k in enumerate(cells):
                        ends = [
                            y
                            for lo, hi in sets[0].envelope.cells[k].intervals
                            for y in (lo - spec.step / 2, hi + spec.step / 2)
                            if b.low < y < b.high
                        ]
                        ax.hlines(ends, edges_g[j], edges_g[j + 1], **reference)
                for k in cells:
                    x = s.envelope.cells[k].at[g.name]
                    for v, safe in s.envelope.cells[k].landed:
                        ax.plot(x, v, ".", color="k" if safe else "#c0392b", markersize=2.5)
                crossed = [
                    p
                    for p in marks.get(s.label, ())
                    if third is None or math.isclose(p[spec.grid[1].name], third, abs_tol=1e-9)
                ]
                ax.plot([p[g.name] for p in crossed], [p[b.name] for p in crossed], **cross)
                share = 100 * flags[list(cells)].mean()
                head = s.label if row == 0 else ""
                where = axis_value(spec.grid[1].name, third, system) if third is not None else ""
                line = f"{where}, {share:.0f} % safe" if where else f"{share:.0f} % safe"
                ax.set_title(f"{head}\n{line}" if head else line, fontsize=9)
                if row == len(slices) - 1:
                    ax.set_xlabel(axis_label(g.name, system))
                if col == 0:
                    ax.set_ylabel(axis_label(b.name, system))
    handles = [
        matplotlib.patches.Patch(color=cmap(1), label="safe (every constraint ≤ 0)"),
        matplotlib.patches.Patch(color=cmap(0), label="unsafe"),
        matplotlib.lines.Line2D([], [], marker=".", color="k", linestyle="", label="landed: safe"),
        matplotlib.lines.Line2D([], [], marker=".", color="#c0392b", linestyle="", label="landed: unsafe"),
    ]
    if len(sets) > 1 and spec.grid:
        handles.append(
            matplotlib.lines.Line2D([], [], color="k", linestyle="--", label=f"{sets[0].label}'s boundary")
        )
    if any(marks.values()):
        handles.append(matplotlib.lines.Line2D([], [], **cross, label="dense grid disagrees"))
    dense = spec.dense_landings
    spent = ", ".join(f"{s.envelope.landings}" for s in sets)
    figure.suptitle(
        (title + "\n" if title else "")
        + f"bisected to {spec.step:.3g} along {axis_label(b.name, system)}: {spent} landings "
        f"vs {dense} each for the dense grid",
        fontsize=9,
    )
    figure.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    figure.tight_layout(rect=(0, 0.05, 1, 1))
    save_figure(figure, path, dpi=120)
    plt.close(figure)
    return path
