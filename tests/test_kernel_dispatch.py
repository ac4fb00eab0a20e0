"""The package's kernels (:class:`fllwr_gym.kernels.Kernel`): compiled for their compiled callers
without numba's CPython wrapper, callable from Python all the same, and runnable as plain Python."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest

from fllwr_gym.fllwr import kinematics
from fllwr_gym.fllwr.params import RobotParams
from fllwr_gym.kernels import Kernel, kernels_as_python

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(
    numba.config.DISABLE_JIT, reason="nothing is compiled under NUMBA_DISABLE_JIT=1"
)

_PROBE = textwrap.dedent(
    """
    import json
    from numba.core import event
    from kernelpkg.kernels import caller, callee

    compiled = []

    class Listener(event.Listener):
        def on_start(self, ev):
            pass

        def on_end(self, ev):
            compiled.append(ev.data["dispatcher"].py_func.__qualname__)

    event.register("numba:compile", Listener())
    out = {"caller": caller(2.0)}
    results = list(callee.overloads.values())  # none when the caller came from the cache
    out["callee_has_wrapper"] = [
        r.fndesc.llvm_cpython_wrapper_name in r.library.get_llvm_str() for r in results
    ]
    out["callee_twin_before"] = "_from_python" in callee.__dict__
    out["callee"] = callee(2.0)
    out["compiled"] = compiled
    print(json.dumps(out))
    """
)
_KERNELS = textwrap.dedent(
    """
    import math
    from fllwr_gym.kernels import jit

    @jit
    def callee(x):
        return math.sin(x) * 3.0 + x

    @jit
    def caller(x):
        return callee(x) * 2.0
    """
)


def _run_probe(tmp_path: Path, cache: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{REPO}", "NUMBA_CACHE_DIR": str(cache)}
    env.pop("NUMBA_DISABLE_JIT", None)
    run = subprocess.run(
        [sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, check=True, timeout=300
    )
    return json.loads(run.stdout)


def test_a_kernel_compiles_without_the_python_wrapper_for_its_callers_and_with_it_for_python(tmp_path):
    """A callee compiled for a compiled caller has no CPython wrapper and no Python twin; called from
    Python it compiles its twin (its own cache files) and computes the same; a second process loads both
    from the cache and compiles nothing."""
    package = tmp_path / "kernelpkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "kernels.py").write_text(_KERNELS)
    cache = tmp_path / "cache"
    first = _run_probe(tmp_path, cache)
    expected = np.sin(2.0) * 3.0 + 2.0
    assert first["caller"] == expected * 2.0 and first["callee"] == expected
    assert first["callee_has_wrapper"] == [False] and not first["callee_twin_before"]
    assert sorted(first["compiled"]) == ["callee", "callee_from_python", "caller_from_python"]
    cached = sorted(path.name for path in cache.rglob("*.nbi"))
    assert [name.split("-")[0] for name in cached] == [
        "kernels.callee",
        "kernels.callee_from_python",
        "kernels.caller_from_python",
    ]
    second = _run_probe(tmp_path, cache)
    assert second["compiled"] == [] and second["caller"] == first["caller"] and second["callee"] == expected


def test_the_package_kernels_are_kernels():
    assert isinstance(kinematics.leg_ik, Kernel) and isinstance(kinematics.inverse_kinematics_rows, Kernel)


def test_kernels_as_python_compute_the_compiled_bits():
    """The setup's kinematics run as plain Python (:func:`kernels_as_python`) give the compiled kernels'
    bits: the Table 1 joint angles of four robots, and the inverse kinematics of 2000 reachable targets
    around them."""
    rng = np.random.default_rng(11)
    for robot in (
        RobotParams(),
        RobotParams(thigh_length=0.525),
        RobotParams(shank_length=1.05),
        RobotParams(hip_offset=0.28),
    ):
        geometry = kinematics.geometry_array(robot.leg)
        q = kinematics.table1_joint_angles(robot)
        tips = kinematics.forward_kinematics(q, robot.leg)
        rows = np.repeat(tips, 500, axis=0) + rng.normal(0.0, 0.03, (2000, 3))
        for knee in (1, -1):
            compiled = kinematics.inverse_kinematics_rows(rows, geometry, knee)
            with kernels_as_python():
                plain = kinematics.inverse_kinematics_rows(rows, geometry, knee)
            assert compiled[1] == plain[1]
            assert compiled[0].tobytes() == plain[0].tobytes()
        compiled_q = kinematics.inverse_kinematics(
            kinematics.body_to_leg(
                np.asarray(kinematics.TABLE1_TIPTOES), robot.hip_positions, robot.hip_rotations
            ),
            robot.leg,
        )
        assert compiled_q.tobytes() == q.tobytes()


def test_kernels_as_python_compiles_nothing(monkeypatch):
    """Inside :func:`kernels_as_python` a kernel called from Python runs its plain Python: no twin."""
    kernel = kinematics.inverse_kinematics_rows
    monkeypatch.delitem(kernel.__dict__, "_from_python", raising=False)
    with kernels_as_python():
        kinematics.table1_joint_angles(RobotParams(thigh_length=0.52))
    assert "_from_python" not in kernel.__dict__
