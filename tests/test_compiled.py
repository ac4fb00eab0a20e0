"""The compiled control loop: its kernels' own properties, and the whole composition run as plain Python
(``NUMBA_DISABLE_JIT=1``) against the compiled one."""

import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from fllwr_gym.fllwr import kinematics
from fllwr_gym.fllwr.controller.force_distribution import VTLSA_GROUPS, distribution_matrix, vtlsa
from fllwr_gym.fllwr.controller.phases import TOUCHDOWN_DETECTORS
from fllwr_gym.fllwr.controller.trajectory import joint_references_into
from fllwr_gym.fllwr.hardware.sensors import roll_pitch
from fllwr_gym.fllwr.model import table1_joint_angles
from fllwr_gym.fllwr.params import TABLE1_TIPTOES, DescentConditions, RobotParams
from fllwr_gym.fllwr.simulation.simulate import simulate_landing
from fllwr_gym.kernels import cache_directory, drop_stale_numba_caches, power

ROBOT = RobotParams()
LEG = ROBOT.leg
GEOMETRY = kinematics.geometry_array(LEG)
REPO = Path(__file__).resolve().parents[1]


def test_ik_kernel_flags_unreachable_targets():
    _, ok = kinematics.inverse_kinematics_rows(np.array([[-3.0, -0.5, 0.0]]), GEOMETRY, 1)
    assert not ok


def test_vtlsa_is_the_sum_of_the_three_leg_solutions():
    rng = np.random.default_rng(2)
    for _ in range(50):
        xy = TABLE1_TIPTOES[:, :2] + rng.normal(0, 0.05, (4, 2))
        demand = np.array([rng.uniform(100, 2000), rng.normal(0, 50), rng.normal(0, 50)])
        matrix = distribution_matrix(xy)
        expected = np.zeros(4)
        for group in VTLSA_GROUPS:
            expected[list(group)] += np.linalg.solve(matrix[:, group], demand / 4.0)
        np.testing.assert_allclose(vtlsa(matrix, demand), expected, rtol=1e-10, atol=1e-9)


def test_references_put_the_tiptoes_where_recorded():
    q = table1_joint_angles(ROBOT) + np.random.default_rng(3).normal(0, 0.05, (4, 3))
    p_body = kinematics.leg_to_body(
        kinematics.forward_kinematics(q, LEG), ROBOT.hip_positions, ROBOT.hip_rotations
    )
    q_ref, dq_ref = np.full((4, 3), np.nan), np.zeros((4, 3))
    ok = joint_references_into(
        p_body, -0.05, -0.3, ROBOT.hip_positions, ROBOT.hip_rotations, GEOMETRY, q_ref, dq_ref
    )
    assert ok
    lowered = kinematics.leg_to_body(
        kinematics.forward_kinematics(q_ref, LEG), ROBOT.hip_positions, ROBOT.hip_rotations
    )
    np.testing.assert_allclose(lowered, p_body + np.array([0.0, 0.0, 0.05]), atol=1e-12)
    # the joint rates move the tiptoes up relative to the body as it sinks at 0.3 m/s
    v_leg = np.einsum("lij,lj->li", kinematics.jacobian(q_ref, LEG), dq_ref)
    v_body = np.einsum("lij,lj->li", ROBOT.hip_rotations, v_leg)
    np.testing.assert_allclose(v_body, np.tile([0.0, 0.0, 0.3], (4, 1)), atol=1e-12)


def test_roll_pitch_inverts_the_body_rotation():
    """The IMU's roll and pitch (sensors) of the quaternion of R_b(roll, pitch) (kinematics) are those."""
    rng = np.random.default_rng(3)
    rotation, quat = np.empty((3, 3)), np.empty(4)
    for roll, pitch in rng.uniform(-1.2, 1.2, (200, 2)):
        kinematics.rotation_into(roll, pitch, rotation)
        mujoco.mju_mat2Quat(quat, rotation.ravel())
        stored = np.concatenate([rng.normal(size=3), quat])
        assert roll_pitch(stored, 3) == pytest.approx((roll, pitch), abs=1e-12)


def test_power_is_numbas_integer_power():
    rng = np.random.default_rng(4)
    for x in rng.normal(0, 3, 100):
        assert [power(x, n) for n in range(8)] == [power.py_func(x, n) for n in range(8)]
        assert power(x, 3) == x * (x * x)


# --- the whole composition, compiled and as plain Python -------------------------------------------------

_LANDING = """
import json, sys
import numpy as np
from fllwr_gym import simulate_landing
from fllwr_gym.fllwr.params import DescentConditions
kwargs = json.loads(sys.argv[1])
conditions = DescentConditions(foot_offsets=(0.06, 0.03, 0.0, 0.01), roll=0.05, pitch=-0.04)
result = simulate_landing(conditions, duration_after_touchdown=0.25, early_stop=False, **kwargs)
series = {name: getattr(result, name).tolist() for name in ("joint_torque", "command_torque", "qpos",
    "stiffness", "damping", "height_reference", "leg_phase", "body_phase", "touchdown_detected")}
print(json.dumps({"metrics": result.metrics, "series": series}))
"""


@pytest.mark.parametrize(
    "options",
    [
        {"solver": "vtlsa"},
        {"solver": "pinv"},
        {"solver": "nonnegative", "touchdown_detector": "virtual_force"},
    ],
    ids=str,
)
def test_the_composition_run_uncompiled_lands_exactly_as_compiled(options: dict) -> None:
    """The same kernels, as plain Python under ``NUMBA_DISABLE_JIT=1`` (a researcher's debugger sees
    this), give the compiled landing bit for bit: touchdowns, compression, transition 3 on uneven, tilted
    ground (0.3 s, 1005 ticks)."""
    assert set(TOUCHDOWN_DETECTORS) == {"impact", "virtual_force"}
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "PYTHONPATH": str(REPO)}
    run = subprocess.run(
        [sys.executable, "-c", _LANDING, json.dumps(options)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    uncompiled = json.loads(run.stdout)
    conditions = DescentConditions(foot_offsets=(0.06, 0.03, 0.0, 0.01), roll=0.05, pitch=-0.04)
    compiled = simulate_landing(conditions, duration_after_touchdown=0.25, early_stop=False, **options)
    assert compiled.metrics["full_support_time"] > 0 and np.isfinite(compiled.touchdown_detected).all()
    for name, values in uncompiled["series"].items():
        np.testing.assert_array_equal(np.array(values, dtype=float), getattr(compiled, name), err_msg=name)
    expected = json.loads(json.dumps(compiled.metrics))  # NaN and floats as the child wrote them
    assert uncompiled["metrics"] == expected or _same_with_nan(uncompiled["metrics"], expected)


def _same_with_nan(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]) for k in a)


def test_numba_cache_guard_drops_caches_of_changed_sources(tmp_path) -> None:
    package = tmp_path / "pkg"
    (package / "__pycache__").mkdir(parents=True)
    source = package / "kernels.py"
    source.write_text("x = 1\n")
    cached = [package / "__pycache__" / name for name in ("kernels.f-1.py311.nbi", "kernels.f-1.py311.1.nbc")]
    unrelated = package / "__pycache__" / "kernels.cpython-311.pyc"
    for path in (*cached, unrelated):
        path.write_text("")
    drop_stale_numba_caches([source])  # first sight: no stamp yet, caches of unknown origin are dropped
    assert not any(p.exists() for p in cached) and unrelated.exists()
    for path in cached:
        path.write_text("")
    drop_stale_numba_caches([source])  # unchanged sources: the caches stay
    assert all(p.exists() for p in cached)
    source.write_text("x = 2\n")
    drop_stale_numba_caches([source])
    assert not any(p.exists() for p in cached)


def test_numba_cache_guard_cleans_numba_cache_dir_when_set(tmp_path, monkeypatch) -> None:
    """With ``NUMBA_CACHE_DIR`` numba keeps the caches there (one folder per source folder), not in
    ``__pycache__``: the guard looks where numba does."""
    import numba

    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "cache"))
    package = tmp_path / "pkg"
    package.mkdir()
    source = package / "kernels.py"
    source.write_text("x = 1\n")
    folder = cache_directory(source)
    assert folder.parent == tmp_path / "cache" and folder.name.startswith("pkg_")
    folder.mkdir(parents=True)
    cached = folder / "kernels.f-1.py311.nbi"
    cached.write_text("")
    drop_stale_numba_caches([source])
    assert not cached.exists() and (folder / "numba-sources.sha256").exists()
    cached.write_text("")
    drop_stale_numba_caches([source])
    assert cached.exists()
    source.write_text("x = 2\n")
    drop_stale_numba_caches([source])
    assert not cached.exists()


_CALLEE = "import numba\n\n@numba.njit(cache=True)\ndef f(x):\n    return x + {}\n"
_CALLER = (
    "import numba\nfrom cachepkg.callee import f\n\n"
    "@numba.njit(cache=True)\ndef g(x):\n    return f(x) * 2.0\n"
)


def test_numba_alone_keeps_a_cached_caller_of_an_edited_callee(tmp_path) -> None:
    """Why the guard exists: numba keys a cache on its own file only, so a caller cached in one module
    keeps the old code of a callee edited in another (as the loop would keep an edited part's kernel)."""
    package = tmp_path / "cachepkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "callee.py").write_text(_CALLEE.format("1.0"))
    (package / "caller.py").write_text(_CALLER)
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    env.pop("NUMBA_DISABLE_JIT", None)
    probe = "from cachepkg.caller import g; from cachepkg.callee import f; print(g(1.0), f(1.0))"

    def run() -> list[float]:
        out = subprocess.run(
            [sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True
        )
        return [float(v) for v in out.stdout.split()]

    assert run() == [4.0, 2.0]
    callee = package / "callee.py"
    callee.write_text(_CALLEE.format("100.0"))
    stat = callee.stat()
    os.utime(callee, (stat.st_atime + 10, stat.st_mtime + 10))  # a later edit, whatever the clock's grain
    assert run() == [4.0, 101.0]  # the caller still runs the old callee: stale


@pytest.mark.parametrize("cached", [False, True])
def test_an_optional_part_is_compiled_once_and_announced_only_when_not_cached(
    monkeypatch, capfd, cached
) -> None:
    import numba

    from fllwr_gym import c_entries as _entries

    if numba.config.DISABLE_JIT:
        pytest.skip("nothing is compiled under NUMBA_DISABLE_JIT=1")

    def part(config: int, state: int) -> None:  # pragma: no cover - never compiled here
        return None

    monkeypatch.setattr(_entries, "is_cached", lambda function: cached)
    monkeypatch.setattr(_entries.CFunc, "compile", lambda self: None)  # what it would compile or load
    monkeypatch.setattr(_entries.CFunc, "address", 1234)
    monkeypatch.setattr(_entries, "_compiled", {})
    assert _entries.entry_address(part, "a part", 2) == 1234
    assert _entries.entry_address(part, "a part", 2) == 1234
    assert capfd.readouterr().err.count("compiling a part (first use") == (0 if cached else 1)


@pytest.mark.parametrize(
    ("solver", "detector"), [("vtlsa", "impact"), ("pinv", "impact"), ("vtlsa", "virtual_force")]
)
def test_only_the_optional_parts_a_landing_uses_get_a_c_function(solver: str, detector: str) -> None:
    """The default solver and detector are compiled into the loop; another one's C function is made for
    the configuration that names it (its address: the loop calls it)."""
    import numba

    from fllwr_gym.fllwr.controller.landing_controller import NominalBody, make_config
    from fllwr_gym.fllwr.params import BASELINE_PARAMS

    body = NominalBody(mass=50.0, inertia_xy=(1.0, 1.0), com_offset=(0.0, 0.0), gravity=1.62,
                       initial_vertical_velocity=-1.0)  # fmt: skip
    addresses = dict.fromkeys(("angle", "speed", "quat", "gyro", "accel"), 0)
    config = make_config(ROBOT, BASELINE_PARAMS, body, 2.5e-4, solver, addresses, 4, detector)[0]
    compiled = not numba.config.DISABLE_JIT
    assert (config["solver_entry"] != 0) == (compiled and solver != "vtlsa")
    assert (config["detector_entry"] != 0) == (compiled and detector != "impact")


def test_the_cache_guard_covers_every_module_that_defines_a_kernel() -> None:
    """A kernel module missing from COMPILED_SOURCES would leave its stale machine code inlined into the
    loop after an edit: every module of the package that defines a numba kernel is in the list."""
    import importlib
    import inspect
    import pkgutil

    from numba.core.registry import CPUDispatcher

    import fllwr_gym
    from fllwr_gym.kernels import COMPILED_SOURCES

    listed = {Path(p).resolve() for p in COMPILED_SOURCES}
    defining = set()
    for info in pkgutil.walk_packages(fllwr_gym.__path__, "fllwr_gym."):
        if info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for value in vars(module).values():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == info.name:
                defining.add(Path(inspect.getsourcefile(value.py_func)).resolve())
    assert len(defining) > 10 and defining <= listed, sorted(map(str, defining - listed))
