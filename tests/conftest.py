"""Shared fixtures: the default model and a posture-holding joint PD used by the physics tests."""

import math

import mujoco
import numpy as np
import pytest

from fllwr_gym.fllwr import kinematics
from fllwr_gym.fllwr.model import ModelIndex, load_model, table1_joint_angles
from fllwr_gym.fllwr.params import RobotParams

HOLD_STIFFNESS = 3000.0  # N·m/rad, test-only posture hold (stiff enough to keep the stance within mm)
HOLD_DAMPING = 60.0  # N·m·s/rad


@pytest.fixture
def model() -> mujoco.MjModel:
    return load_model()


@pytest.fixture
def explicit_ground(monkeypatch: pytest.MonkeyPatch):
    """Landings whose ground damping is stepped explicitly at any damping (never implicitly,
    ``fllwr_gym.fllwr.model.ground_contact_parameters``): B_g = 1e6 N·s/m then blows up at 4 kHz, the way to
    make a landing diverge for the bounds' tests. The shared models are rebuilt on both sides."""
    from fllwr_gym.fllwr.model import setters
    from fllwr_gym.fllwr.simulation import simulate

    monkeypatch.setattr(setters, "GROUND_DAMPING_IMPLICIT_ABOVE", math.inf)
    simulate._shared_model.cache_clear()
    yield
    simulate._shared_model.cache_clear()


def hold_posture_ctrl(model, data, q_ref, foot_load=0.0):
    """IDU commands that hold the paper joint angles q_ref, plus Jᵀ F + H for a downward push foot_load [N]
    per foot (reads the joint sensors only)."""
    index = ModelIndex(model)
    robot = RobotParams()
    q = data.sensordata[index.joint_angle_sensors].reshape(4, 3)
    dq = data.sensordata[index.joint_speed_sensors].reshape(4, 3)
    f_tip = np.zeros((4, 3))
    f_tip[:, 1] = -foot_load
    feedforward = kinematics.joint_torque(q, f_tip, robot.leg)
    tau = HOLD_STIFFNESS * (q_ref - q) - HOLD_DAMPING * dq + feedforward
    data.ctrl[index.actuators.ravel()] = tau.ravel()


def settle_standing(model, data, q_ref, seconds):
    """Hold the posture with each foot pushing down a quarter of the robot's weight for ``seconds``."""
    weight = model.body_mass.sum() * -model.opt.gravity[2]
    for _ in range(round(seconds / model.opt.timestep)):
        hold_posture_ctrl(model, data, q_ref, foot_load=weight / 4)
        mujoco.mj_step(model, data)
    return weight


def stance_data(model, height=None):
    """MjData with the Table 1 posture and the tiptoes' spheres just touching the floor."""
    robot = RobotParams()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("release").id)
    data.qpos[2] = (0.750 + robot.foot_radius) if height is None else height
    mujoco.mj_forward(model, data)
    return data, table1_joint_angles(robot)


def job_help_code(commands: list[list[str]], *, argv0: str | None = None, first_line: bool = False) -> str:
    """Python source that runs ``fllwr_gym.cli.main([*command, "--help"])`` for each command in one
    process, checks each exits 0, and leaves ``out = {"command words": help text}`` (its first line only
    with ``first_line``); the caller appends what else to record and the ``print(json.dumps(out))``."""
    text = "buffer.getvalue().splitlines()[0]" if first_line else "buffer.getvalue()"
    return (
        "import contextlib, io, json, sys\n"
        "from fllwr_gym.cli import main\n"
        + (f"sys.argv[0] = {argv0!r}\n" if argv0 is not None else "")
        + "out = {}\n"
        f"for command in {commands!r}:\n"
        "    buffer = io.StringIO()\n"
        "    with contextlib.redirect_stdout(buffer):\n"
        "        try:\n"
        "            main([*command, '--help'])\n"
        "        except SystemExit as stop:\n"
        "            assert stop.code == 0, (command, stop.code)\n"
        f"    out[' '.join(command)] = {text}\n"
    )


def _fuzz_modules() -> dict[str, object]:
    """The loaded fuzz modules (``tests/test_fuzz*.py``) that counted something, by short name."""
    import sys

    modules = {}
    for name in sorted(sys.modules):
        short = name.rpartition(".")[2]
        if short.startswith("test_fuzz") and getattr(sys.modules[name], "COUNTS", None):
            modules[short] = sys.modules[name]
    return modules


def pytest_sessionfinish(session) -> None:
    """``FLLWR_FUZZ_REPORT=PATH``: the fuzz modules' counts (and problems, where a module keeps them) as
    JSON, ``{"counts": ..., "problems": ...}`` for one module, keyed by module for several."""
    import json
    import os

    path = os.environ.get("FLLWR_FUZZ_REPORT")
    modules = _fuzz_modules()
    if not path or not modules:
        return
    reports = {
        short: {
            "counts": dict(sorted(module.COUNTS.items())),
            "problems": list(getattr(module, "PROBLEMS", [])),
        }
        for short, module in modules.items()
    }
    with open(path, "w") as out:
        json.dump(next(iter(reports.values())) if len(reports) == 1 else reports, out, indent=2)


def pytest_terminal_summary(terminalreporter) -> None:
    """The fuzz modules' counts (each ``tests/test_fuzz*.py`` keeps a ``COUNTS`` counter), one line per
    module, and the command-line fuzz's per job: what CI ran, also where every test passed."""
    for short, module in _fuzz_modules().items():
        counts = module.COUNTS
        terminalreporter.write_sep("-", f"fuzz counts: {short}")
        overall = {k: v for k, v in sorted(counts.items()) if not k.startswith("job ")}
        terminalreporter.write_line(", ".join(f"{key} {value}" for key, value in overall.items()))
        jobs: dict[str, list[str]] = {}
        for key, value in sorted(counts.items()):
            if key.startswith("job "):
                job, _, outcome = key[4:].partition(": ")
                jobs.setdefault(job, []).append(f"{value} {outcome}")
        for job, outcomes in jobs.items():
            terminalreporter.write_line(f"  {job}: {', '.join(outcomes)}")
