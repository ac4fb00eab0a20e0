"""The safe envelope (fllwr_gym.tuning.envelope, evaluate/envelope.py): bisection finds known boundaries
of synthetic safe functions to the tolerance with far fewer evaluations than the dense grid, several safe
intervals where safety is not monotone, the real simulator's dense scan agrees with a small envelope, and
the JSON file round-trips."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fllwr_gym.registry import get_system
from fllwr_gym.tuning.envelope import (
    Axis,
    EnvelopeReport,
    EnvelopeSpec,
    SetEnvelope,
    bisect_envelope,
    dense_disagreements,
    landing_oracle,
    load_envelopes,
    plot_envelopes,
    save_envelopes,
)
from fllwr_gym.tuning.robustness import robustness

VZ, VX = "vertical_velocity", "horizontal_velocity"


class Counting:
    """A batch ``is_safe`` from a pointwise function, counting calls and points."""

    def __init__(self, safe):
        self.safe, self.calls, self.points = safe, 0, []

    def __call__(self, points):
        self.calls += 1
        self.points += points
        return [bool(self.safe(p)) for p in points]


def boundary(vx: float) -> float:
    return -2.0 + 0.5 * vx**2 - 0.13 * vx  # m/s: safe above (slower than) this


def test_bisection_finds_a_known_boundary_to_the_tolerance_with_few_evaluations():
    spec = EnvelopeSpec(Axis(VZ, -3.5, -0.5), (Axis(VX, -0.8, 0.8),), cells=(7,), tolerance=0.02, scan=9)
    is_safe = Counting(lambda p: p[VZ] > boundary(p[VX]))
    envelope = bisect_envelope(spec, is_safe)
    assert spec.n_lattice == 151 and spec.step <= 0.02
    assert len(envelope.cells) == 7
    for cell in envelope.cells:
        ((first, last),) = cell.intervals
        assert last == -0.5
        b = boundary(cell.at[VX])
        assert b < first <= b + spec.step + 1e-12  # the first safe lattice value above the boundary
        assert math.isclose(first - spec.step, max(v for v in spec.lattice() if v <= b), abs_tol=1e-9)
    # each round one batch, every point landed once, far fewer than the dense grid
    assert is_safe.calls == envelope.rounds <= 1 + math.ceil(math.log2(150 / 8))
    assert envelope.landings == len(is_safe.points) == len({tuple(p.values()) for p in is_safe.points})
    assert envelope.landings * 8 < spec.dense_landings == 7 * 151
    truth = np.array([[v > boundary(at[VX]) for v in spec.lattice()] for at in spec.cell_points()])
    assert (envelope.flags() == truth).all()
    assert math.isclose(envelope.safe_fraction, truth.mean())


def test_non_monotone_safety_gives_each_safe_interval():
    def safe(p):
        return -3.0 < p[VZ] < -2.2 or -1.4 < p[VZ] < -0.8

    spec = EnvelopeSpec(Axis(VZ, -3.5, -0.5), tolerance=0.02, scan=9)
    is_safe = Counting(safe)
    envelope = bisect_envelope(spec, is_safe)
    (cell,) = envelope.cells
    assert len(cell.intervals) == 2
    for (first, last), (low, high) in zip(cell.intervals, [(-3.0, -2.2), (-1.4, -0.8)], strict=True):
        assert low < first <= low + spec.step + 1e-9 and high - spec.step - 1e-9 <= last < high
    assert (envelope.flags()[0] == [safe({VZ: v}) for v in spec.lattice()]).all()
    assert envelope.landings < spec.n_lattice / 3
    # the dense check sees no disagreement on this function
    assert dense_disagreements(envelope, Counting(safe)) == (spec.n_lattice, [])


def test_a_safe_island_narrower_than_the_scan_is_reported_by_the_dense_check():
    def safe(p):
        return p[VZ] > -1.0 or -2.53 < p[VZ] < -2.47

    spec = EnvelopeSpec(Axis(VZ, -3.5, -0.5), tolerance=0.02, scan=5)
    envelope = bisect_envelope(spec, Counting(safe))
    assert len(envelope.cells[0].intervals) == 1
    landed, wrong = dense_disagreements(envelope, Counting(safe))
    assert landed == spec.n_lattice and [round(p[VZ], 6) for p, s in wrong] == [-2.52, -2.5, -2.48]
    assert all(s for _, s in wrong)


def test_spec_checks():
    with pytest.raises(ValueError, match="LOW < HIGH"):
        Axis(VZ, -1.0, -2.0)
    with pytest.raises(ValueError, match="distinct"):
        EnvelopeSpec(Axis(VZ, -3, -1), (Axis(VZ, -2, -1),))
    with pytest.raises(ValueError, match="one count or one per grid axis"):
        EnvelopeSpec(Axis(VZ, -3, -1), (Axis(VX, 0, 1), Axis("slope", 0, 0.2)), cells=(3, 3, 3))
    spec = EnvelopeSpec(Axis(VZ, -3, -1), (Axis(VX, 0, 1), Axis("slope", 0, 0.2)), cells=(3, 2))
    assert spec.cell_points()[:4] == [
        {VX: 0.0, "slope": 0.0},
        {VX: 0.5, "slope": 0.0},
        {VX: 1.0, "slope": 0.0},
        {VX: 0.0, "slope": 0.2},
    ]


def test_axis_labels_name_the_unit_of_nested_and_component_fields():
    from fllwr_gym.tuning.envelope import axis_label, axis_value

    assert axis_label(VZ) == "v_z [m/s]" and axis_value("slope", 0.15) == "slope 0.15 rad"
    assert axis_label("faults.latency") == "latency [s]"
    assert axis_label("faults.imu_bias.roll") == "imu bias roll [rad]"
    assert axis_label("faults.idu_scale.leg1_rocker") == "leg 1 rocker IDU capacity [× rating]"
    assert axis_label("velocity", "impedance-leg") == "release velocity [m/s]"


def test_a_small_envelope_of_the_baseline_matches_the_dense_scan():
    """On the simulator: every dense point's safety agrees with the envelope's intervals."""
    system = get_system("fllwr")
    oracle = landing_oracle(system, system.default_base(), system.presentation.presets["parabolic"])
    spec = EnvelopeSpec(Axis(VZ, -3.2, -1.2), tolerance=0.1, scan=5)
    envelope = bisect_envelope(spec, oracle)
    landed, wrong = dense_disagreements(envelope, oracle)
    assert landed == spec.n_lattice == 21
    assert wrong == []
    assert envelope.cells[0].intervals and envelope.safe_fraction < 1.0  # a boundary inside the range
    assert envelope.landings < landed / 2
    # the oracle's safety is the system's: every constraint of its landing <= 0
    base = system.presentation.presets["parabolic"]
    for v, safe in (envelope.cells[0].landed[0], envelope.cells[0].landed[-1]):  # unsafe, safe
        constraints = system.land(system.tuning.with_axes(base, {VZ: v}), system.default_base()).constraints
        assert safe == all(c <= 0 for c in constraints.values())


def test_the_impedance_lander_through_the_same_oracle():
    system = get_system("impedance-leg")
    spec = EnvelopeSpec(Axis("velocity", -2.0, -0.1), (Axis("gravity", 0.001, 0.01),), cells=(2,), scan=3)
    envelope = bisect_envelope(spec, landing_oracle(system, system.default_base()))
    conditions = [
        system.tuning.with_axes(system.default_conditions(), {**c.at, "velocity": v})
        for c in envelope.cells
        for v, _ in c.landed
    ]
    rows = robustness(system.default_base(), conditions, system=system.name)
    assert [s for c in envelope.cells for _, s in c.landed] == [r["safe"] for r in rows]


def _report(grid: int) -> EnvelopeReport:
    axes = (Axis(VX, -0.8, 0.8), Axis("slope", 0.0, 0.2))[:grid]
    spec = EnvelopeSpec(Axis(VZ, -3.5, -0.5), axes, cells=(4, 2)[:grid] or (1,), tolerance=0.05, scan=7)
    sets = []
    for label, shift in (("baseline", 0.0), ("tuned", 0.4)):
        envelope = bisect_envelope(
            spec,
            Counting(lambda p, s=shift: p[VZ] > boundary(p.get(VX, 0.0)) - s - p.get("slope", 0.0)),
        )
        sets.append(SetEnvelope(label, label, {"k0": 1.0 + shift}, envelope))
    return EnvelopeReport("fllwr", spec, {"payload": 140.0}, {"start": "touchdown"}, tuple(sets))


@pytest.mark.parametrize("grid", [0, 1, 2])
def test_the_json_file_round_trips_and_plots(tmp_path, grid):
    report = _report(grid)
    path = save_envelopes(tmp_path / "envelope.json", report, run={"git": None}, note=None)
    assert load_envelopes(path) == report
    document = json.loads(path.read_text())
    assert document["run"] == {"git": None} and "note" not in document
    assert document["dense_landings"] == report.spec.dense_landings
    assert [s["landings"] for s in document["sets"]] == [s.envelope.landings for s in report.sets]
    point = dict(report.sets[0].envelope.cells[-1].at)
    marks = {"baseline": [{**point, VZ: -2.0}]}
    png = plot_envelopes(report, tmp_path / "envelope.png", "synthetic", marks)
    assert png.stat().st_size > 10_000


def test_the_command_writes_json_with_run_info_and_a_figure(tmp_path, capsys):
    from evaluate.envelope import main

    out = tmp_path / "env"
    main([*f"--axes {VZ}=-3:-1 {VX}=0:0.4 --cells 2 --tolerance 0.25 --scan 3".split(), "--out", str(out)])
    printed = capsys.readouterr().out
    assert "landings spent:" in printed and "fewer" in printed
    report = load_envelopes(out / "envelope.json")
    assert report.spec.dense_landings == 2 * 9 and report.sets[0].label == "baseline"
    assert json.loads((out / "envelope.json").read_text())["run"]["versions"]["mujoco"]
    assert (out / "envelope.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--axes", "nope=0:1"], "nope"),
        (["--axes", f"{VZ}=-9:-1"], "vertical_velocity"),
        (["--axes", f"{VZ}=-3"], "FIELD=LOW:HIGH"),
        (["--axes", f"{VZ}=-3:-1", f"{VZ}=-2:-1"], "twice"),
        (["--params", "baseline", "--labels", "a", "b"], "2 labels for 1 sets"),
    ],
)
def test_the_command_refuses_bad_flags(tmp_path, capsys, flags, message):
    from evaluate.envelope import main

    with pytest.raises(SystemExit) as stop:
        main([*flags, "--out", str(tmp_path)])
    assert stop.value.code == 2
    assert message in capsys.readouterr().err
