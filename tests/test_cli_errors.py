"""Every user error of the sweep and atlas commands, and a bad input file of any command, is one line and
exit status 2, found before any study, journal or output file is created."""

from __future__ import annotations

import json

import pytest

from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES
from fllwr_gym.param_sets import params_to_dict, save_params
from train import atlas as atlas_cli
from train import sweep

FAST = ["--duration", "0.3", "--no-progress", "--no-plots"]


def refused(main, argv, capsys) -> str:
    with pytest.raises(SystemExit) as caught:
        main(argv)
    err = capsys.readouterr().err
    assert caught.value.code == 2, err
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err, err
    return err


@pytest.mark.parametrize(
    ("flags", "names"),
    [
        (["--sampler", "cmaes"], "--objective reward"),
        (["--seed", "-1"], "seed"),
        (["--seed", "1" * 20], "seed"),
        (["--heartbeat-interval", "0"], "heartbeat_interval"),
        (["--n-trials", "-5"], "-5"),
        (["--n-startup-trials", "-1"], "--n-startup-trials"),
        (["--stale-after", "nan"], "--stale-after"),
        (["--max-retry", "-1"], "--max-retry"),
        (["--torque-limit", "100"], "--torque-limit"),
        (["--system", "impedance-leg", "--slope", "0.1"], "--slope"),
    ],
)
def test_sweep_user_errors_create_nothing(tmp_path, capsys, flags, names):
    journal, out = tmp_path / "j.log", tmp_path / "out"
    argv = ["--study", "s", "--storage", str(journal), "--out", str(out), "--n-trials", "1", *FAST, *flags]
    assert names in refused(sweep.main, argv, capsys)
    assert not journal.exists() and not out.exists()


def test_sweep_storage_that_is_a_folder(tmp_path, capsys):
    err = refused(sweep.main, ["--storage", str(tmp_path), "--out", str(tmp_path / "o"), *FAST], capsys)
    assert str(tmp_path) in err and "folder" in err


@pytest.mark.parametrize(("main", "flags"), [(sweep.main, FAST), (atlas_cli.main, ["--duration", "0.3"])])
def test_an_unopenable_storage_leaves_no_output_folder(tmp_path, capsys, main, flags):
    out = tmp_path / "new" / "out"
    err = refused(main, ["--storage", "nope://host/db", "--out", str(out), *flags], capsys)
    assert "nope://host/db" in err and not (tmp_path / "new").exists()
    kept = tmp_path / "kept"
    (kept / "mine.txt").parent.mkdir()
    (kept / "mine.txt").write_text("a user's file")
    refused(main, ["--storage", "nope://host/db", "--out", str(kept), *flags], capsys)
    assert (kept / "mine.txt").read_text() == "a user's file"


@pytest.mark.parametrize(
    ("flags", "names"),
    [
        (["--n-trials", "-1"], "-1"),
        (["--range-points", "-1"], "--range-points"),
        (["--range-span", "nan"], "--range-span"),
        (["--warm-per-neighbour", "-2"], "--warm-per-neighbour"),
        (["--seed", "-3"], "seed"),
    ],
)
def test_atlas_user_errors_run_nothing(tmp_path, capsys, flags, names):
    out = tmp_path / "atlas"
    argv = ["--out", str(out), "--n-trials", "1", "--duration", "0.3", "--no-progress", *flags]
    assert names in refused(atlas_cli.main, argv, capsys)
    assert not (out / "journal.log").exists() and not (out / "atlas.json").exists()


@pytest.mark.parametrize(
    ("flags", "names"),
    [
        (["--learning-rate", "nan"], "--learning-rate"),
        (["--net-arch", "0"], "--net-arch"),
        (["--ranges", "payload=0:1000"], "payload"),
    ],
)
def test_train_user_errors_train_nothing(tmp_path, capsys, flags, names):
    from train import policy as policy_cli

    out = tmp_path / "run"
    argv = ["--out", str(out), "--total-timesteps", "1", "--n-envs", "1", "--vec-env", "dummy", *flags]
    assert names in refused(policy_cli.main, argv, capsys)
    assert not out.exists()


def test_reproduce_and_compare_refuse_bad_paths(tmp_path, capsys):
    from evaluate import compare_methods, reproduce_paper

    assert "/proc/nope" in refused(reproduce_paper.main, ["--out", "/proc/nope"], capsys)
    missing = tmp_path / "missing.json"
    err = refused(compare_methods.main, ["--heldout", str(missing), "--out", str(tmp_path / "c")], capsys)
    assert str(missing) in err


BAD_FILES = {
    "typo": lambda: json.dumps({"params": params_to_dict(BASELINE_PARAMS), "condtions": {}}).encode(),
    "deep": lambda: b"[" * 100_000,
    "latin-1": lambda: b'{"params": {"k0": 1.0}, "note": "caf\xe9"}',
}
NEEDLES = {"typo": "'condtions'", "deep": "nested more than 100 deep", "latin-1": "not UTF-8 text"}
FILE_COMMANDS = {
    "robustness": ("train.atlas_robustness", ["--params", "{file}", "--out", "{out}"]),
    "sweep --enqueue": (
        "train.sweep",
        ["--enqueue", "{file}", "--storage", "{out}/j.log", "--out", "{out}", "--n-trials", "1", *FAST],
    ),
    "envelope": ("evaluate.envelope", ["--params", "{file}", "--out", "{out}"]),
    "render-comparison": ("evaluate.render_comparison", ["--params", "{file}", "--out", "{out}/a.gif"]),
    "reproduce": ("evaluate.reproduce_paper", ["--params", "{file}", "--out", "{out}"]),
    "compare --heldout": ("evaluate.compare_methods", ["--heldout", "{file}", "--out", "{out}"]),
    "compare --atlas": (
        "evaluate.compare_methods",
        ["--heldout", "{heldout}", "--atlas", "{file}", "--out", "{out}"],
    ),
    "train --prefill": ("train.policy", ["--prefill", "{file}", "--out", "{out}", "--total-timesteps", "1"]),
    "train --heldout": ("train.policy", ["--heldout", "{file}", "--out", "{out}", "--total-timesteps", "1"]),
}


@pytest.mark.parametrize("bad", list(BAD_FILES))
@pytest.mark.parametrize("command", list(FILE_COMMANDS))
def test_a_bad_input_file_is_one_line_naming_it_and_nothing_is_made(tmp_path, capsys, command, bad):
    """An unknown key, deep nesting or bytes that are not UTF-8, in the file of any command that reads one:
    one line naming the file and what is wrong, exit status 2, no output folder."""
    import importlib

    from fllwr_gym.policy import save_condition_set

    path, out = tmp_path / f"{bad}.json", tmp_path / "out"
    path.write_bytes(BAD_FILES[bad]())
    heldout = save_condition_set(tmp_path / "heldout.json", [PAPER_CASES["vertical"]], seed=1)
    module, argv = FILE_COMMANDS[command]
    argv = [a.format(file=path, out=out, heldout=heldout) for a in argv]
    err = refused(importlib.import_module(module).main, argv, capsys)
    assert str(path) in err and NEEDLES[bad] in err, err
    assert not out.exists()


def test_robustness_index_out_of_range_is_one_line(tmp_path, capsys):
    from train import atlas_robustness

    path = save_params(tmp_path / "set.json", BASELINE_PARAMS)
    err = refused(
        atlas_robustness.main, ["--params", str(path), "--index", "4", "--out", str(tmp_path / "o")], capsys
    )
    assert "holds 1 parameter sets, asked for index 4" in err and not (tmp_path / "o").exists()
