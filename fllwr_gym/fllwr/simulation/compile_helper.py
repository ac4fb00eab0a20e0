"""A second process that compiles part of the control loop's kernels while this one compiles the rest.

numba compiles one function at a time in a process (a global compiler lock), and a cold start of the
landing loop is ~8 s of that (docs/performance.md, "The first landing"). Typing the loop compiles each
kernel the tick calls, in the order of the tick's code, and the full-support stage
(:func:`~fllwr_gym.fllwr.controller.landing_controller.plan_full_support`: the reference inverse kinematics,
the body state, the force distribution, the Eq. 14 torques; ~2 s of the 3.7 s of kernel compiles in a traced
cold start) comes late in it. So when the loop is not in numba's on-disk cache, :func:`start` runs this
module in a child process, which compiles that stage's kernels for the same argument types (it calls
the stage, and a few of the stage's calls written out, on records of the same dtypes), and numba's
cache hands them to the loop's typing when it gets there; a kernel the
child has not finished by then the loop compiles itself, as before. The same compiler on the same
source: the same machine code, so the same landing bit for bit. :func:`stop` ends the child once the
loop is compiled (numba writes each cache file under a temporary name and renames it, so a child
stopped mid-write leaves no broken entry).

Started only where it can help: in a main process (a pool's workers compile on their own), on a machine
with more than one core for this process, and unless ``FLLWR_GYM_COMPILE_HELPER=0``.
"""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
from pathlib import Path

__all__ = ["ENV_SWITCH", "compile_kernels", "should_start", "start", "stop"]

ENV_SWITCH = "FLLWR_GYM_COMPILE_HELPER"
"""``FLLWR_GYM_COMPILE_HELPER=0`` in the environment: never start the helper."""
_STOP_TIMEOUT = 5.0
"""Seconds :func:`stop` waits for the stopped child to end before killing it [s] (assumed)."""


def _usable_cores() -> int:
    affinity = getattr(os, "sched_getaffinity", None)
    return len(affinity(0)) if affinity is not None else os.cpu_count() or 1


def should_start() -> bool:
    """Whether this process starts the helper when it compiles the loop (see the module's docstring)."""
    return (
        os.environ.get(ENV_SWITCH, "1") != "0"
        and multiprocessing.parent_process() is None
        and _usable_cores() > 1
    )


def start() -> subprocess.Popen | None:
    """The helper, started (None where :func:`should_start` says no, or where it cannot start). It
    imports this process's ``fllwr_gym`` (its folder first on ``PYTHONPATH``) and uses the same numba
    cache (the environment, ``NUMBA_CACHE_DIR`` included, is inherited); its output is discarded."""
    if not should_start() or not sys.executable:  # no interpreter to start: compile alone, as before
        return None
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[3])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
    env[ENV_SWITCH] = "0"
    try:
        return subprocess.Popen(
            [sys.executable, "-m", "fllwr_gym.fllwr.simulation.compile_helper"],
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    except OSError:  # the interpreter would not start (an embedded Python): compile alone, as before
        return None


def stop(helper: subprocess.Popen | None) -> None:
    """End ``helper`` (its work is no use once the loop is compiled) and reap it."""
    if helper is None:
        return
    if helper.poll() is None:
        helper.terminate()
        try:
            helper.wait(timeout=_STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            helper.kill()
            helper.wait()


def compile_kernels() -> None:
    """Compile (and so cache) the kernels of the tick's full-support stage for the types the loop calls
    them with (its configuration and state records as the loop views them: 1-element C arrays). The
    loop, typing forward, needs the body state first, then the reference IK, the force distribution and
    the Eq. 14 torques; this child, ~1 s behind at its start, compiles the largest and latest first: the
    IK, the torques, the body state, the distribution (one driver, so one compiler pipeline), then the
    rest of the stage. The calls of the IK and the torques are the stage's own, written out
    (``tests/test_compile_helper.py`` checks that each gives a signature the loop uses)."""
    import numba
    from numba import types

    from fllwr_gym.fllwr.controller.landing_controller import (
        CONFIG_TYPE,
        STATE_TYPE,
        body_state,
        distribute_forces,
        plan_full_support,
    )
    from fllwr_gym.fllwr.controller.trajectory import joint_references_into
    from fllwr_gym.fllwr.kinematics import vertical_force_torques_into

    def largest(config, state, t):
        c, s = config[0], state[0]
        joint_references_into(s.world_tiptoes, t, t, c.hip_pos, c.hip_rot, c.geometry, s.q_ref, s.dq_ref)
        vertical_force_torques_into(s.joint_angle, s.joint_trig, s.forces, c.hip_rot, c.geometry, s.tau_ref)
        body_state(c, s)
        distribute_forces(c, s)

    def stage(config, state, t):
        plan_full_support(config[0], state[0], t)

    signature = types.void(types.Array(CONFIG_TYPE, 1, "C"), types.Array(STATE_TYPE, 1, "C"), types.float64)
    for driver in (largest, stage):
        numba.njit(signature, nogil=True, no_cpython_wrapper=True)(driver)


if __name__ == "__main__":
    compile_kernels()
