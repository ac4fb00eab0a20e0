"""Every job's JSON output records what produced it: package versions and the git commit (``run``)."""

from __future__ import annotations

import json


def _assert_run(document: dict) -> None:
    run = document["run"]
    assert run["versions"]["fllwr-gym"] and run["versions"]["numpy"] and run["versions"]["mujoco"]
    assert "git" in run  # None outside a checkout; in the repository, the commit
    if run["git"] is not None:
        assert len(run["git"]["commit"]) == 40


def test_reproduce_rig_summary_records_run_info(tmp_path) -> None:
    from evaluate import reproduce_rig

    reproduce_rig.main(["--out", str(tmp_path), "--no-tornado"])
    _assert_run(json.loads((tmp_path / "summary.json").read_text()))


def test_calibration_writes_run_info_beside_baseline_json(tmp_path) -> None:
    from evaluate import calibrate_baseline
    from fllwr_gym.param_sets import load_params

    calibrate_baseline.main(["--trials", "2", "--out", str(tmp_path)])
    _assert_run(json.loads((tmp_path / "baseline_run.json").read_text()))
    load_params(tmp_path / "baseline.json")  # still a bare dict of ComplianceParams fields


def test_landing_snapshot_records_run_info_and_compares_with_an_older_snapshot(tmp_path) -> None:
    from tools import landing_snapshot

    before, after = tmp_path / "before.json", tmp_path / "after.json"
    assert landing_snapshot.main(["--random", "1", "--out", str(before)]) == 0
    document = json.loads(before.read_text())
    _assert_run(document)
    del document["run"]  # a snapshot written before run info: still compares
    before.write_text(json.dumps(document))
    assert landing_snapshot.main(["--random", "1", "--out", str(after), "--compare", str(before)]) == 0
