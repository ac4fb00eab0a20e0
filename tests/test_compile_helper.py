"""The compile helper (:mod:`fllwr_gym.fllwr.simulation.compile_helper`): the kernels it compiles are the ones
the loop's first compile then loads from numba's cache, and it starts and ends only where it should."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import pytest

from fllwr_gym.fllwr.simulation import compile_helper

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(
    numba.config.DISABLE_JIT, reason="nothing is compiled under NUMBA_DISABLE_JIT=1"
)

_KERNELS = textwrap.dedent(
    """
    import json
    from fllwr_gym.fllwr.controller.compliance_planning import switch_to
    from fllwr_gym.fllwr.controller.force_distribution import vtlsa_into
    from fllwr_gym.fllwr.controller.trajectory import joint_references_into
    from fllwr_gym.fllwr.kinematics import body_state_into, rotation_into, vertical_force_torques_into

    KERNELS = {
        "vertical_force_torques_into": vertical_force_torques_into,
        "vtlsa_into": vtlsa_into,
        "joint_references_into": joint_references_into,
        "switch_to": switch_to,
        "body_state_into": body_state_into,
        "rotation_into": rotation_into,
    }
    """
)
_HELPER = _KERNELS + textwrap.dedent(
    """
    from fllwr_gym.fllwr.simulation import compile_helper

    compile_helper.compile_kernels()
    print(json.dumps({name: len(k.signatures) for name, k in KERNELS.items()}))
    """
)
_LANDING = _KERNELS + textwrap.dedent(
    """
    import fllwr_gym

    fllwr_gym.simulate_landing(fllwr_gym.PAPER_CASES["vertical"], duration_after_touchdown=0.1)
    print(json.dumps({
        name: [sum(k.stats.cache_hits.values()), sum(k.stats.cache_misses.values())]
        for name, k in KERNELS.items()
    }))
    """
)


def _run(code_or_module: list[str], cache: Path) -> str:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), FLLWR_GYM_COMPILE_HELPER="0")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    done = subprocess.run(
        [sys.executable, *code_or_module], env=env, cwd=REPO, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def test_the_loop_loads_the_helpers_kernels_from_the_cache(tmp_path) -> None:
    """In an empty cache: the helper alone, then a first landing (which compiles the loop). The helper
    compiles one signature of each of the full-support stage's kernels (its written-out calls give the
    stage's own), and each is a cache hit for the loop's typing, none a miss: the helper compiled them
    for exactly the types the loop calls them with."""
    signatures = json.loads(_run(["-c", _HELPER], tmp_path).strip().splitlines()[-1])
    assert signatures == dict.fromkeys(signatures, 1), signatures
    counts = json.loads(_run(["-c", _LANDING], tmp_path).strip().splitlines()[-1])
    assert counts == {name: [1, 0] for name in counts}, counts


def test_the_helper_starts_only_where_it_can_help(monkeypatch) -> None:
    monkeypatch.setattr(compile_helper, "_usable_cores", lambda: 2)
    monkeypatch.setattr(compile_helper.multiprocessing, "parent_process", lambda: None)
    monkeypatch.delenv(compile_helper.ENV_SWITCH, raising=False)
    assert compile_helper.should_start()
    monkeypatch.setenv(compile_helper.ENV_SWITCH, "0")
    assert not compile_helper.should_start()
    assert compile_helper.start() is None
    monkeypatch.delenv(compile_helper.ENV_SWITCH)
    monkeypatch.setattr(compile_helper, "_usable_cores", lambda: 1)
    assert not compile_helper.should_start()
    monkeypatch.setattr(compile_helper, "_usable_cores", lambda: 2)
    monkeypatch.setattr(compile_helper.multiprocessing, "parent_process", lambda: object())  # a worker
    assert not compile_helper.should_start()


def test_stop_ends_a_running_helper(monkeypatch, tmp_path) -> None:
    monkeypatch.setattr(compile_helper, "should_start", lambda: True)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))  # a cold cache: the helper has work to do
    helper = compile_helper.start()
    assert helper is not None and helper.poll() is None
    compile_helper.stop(helper)
    assert helper.returncode is not None
    compile_helper.stop(None)
