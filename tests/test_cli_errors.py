"""Every user error of the sweep and atlas commands is one line and exit status 2, found before any
study, journal or output file is created."""

from __future__ import annotations

import pytest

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
        (["--n-startup-trials", "-1"], "n_startup_trials"),
        (["--stale-after", "nan"], "stale_after"),
        (["--max-retry", "-1"], "max_retry"),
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
