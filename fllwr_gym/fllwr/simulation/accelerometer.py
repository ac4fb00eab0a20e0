"""The IMU's accelerometer, filled by the landing loop on the steps before an IMU sample only
(:func:`make_accelerometer_lazy`): MuJoCo computes an accelerometer in every step, and it alone there needs
``mj_rnePostConstraint``, while the controller reads it every ``imu_period``-th tick."""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = [
    "ACCELEROMETER",
    "accelerometer_at",
    "accelerometer_into",
    "fits_lazy_accelerometer",
    "lazy_accelerometer",
    "make_accelerometer_eager",
    "make_accelerometer_lazy",
    "step_sampling",
]

ACCELEROMETER = "imu_accel"
"""The name of the IMU's accelerometer in the robot's MJCF (``fllwr_gym/fllwr/model/mjcf.py``)."""


def make_accelerometer_lazy(model: mujoco.MjModel) -> bool:
    """Make ``model``'s IMU accelerometer one the landing loop fills itself, on the steps before an IMU
    sample only; returns whether it did. MuJoCo computes an accelerometer in every step's sensor stage,
    and it alone there needs ``mj_rnePostConstraint`` (~6 % of this model's step), while the controller
    reads it every ``imu_period``-th tick. The sensor becomes a position-stage user sensor, so that
    ``mj_step`` skips that call. Before an IMU sample, :func:`~fllwr_gym.fllwr.simulation.loop.landing_loop`
    steps through ``mj_step``'s own sequence (the checks, ``mj_forward``, ``mj_Euler``) with
    ``mj_rnePostConstraint`` and ``mj_objectAcceleration`` of the sensor's site in between: the sensor's own
    computation on the same data, so the same bits (``tests/test_loop.py``). A model this does not fit
    (another integrator, ``mjENBL_FWDINV``, a cutoff, no such sensor) is left as it is."""
    sensor = _accelerometer_sensor(model)
    if (
        sensor < 0
        or model.sensor_type[sensor] != mujoco.mjtSensor.mjSENS_ACCELEROMETER
        or model.sensor_objtype[sensor] != mujoco.mjtObj.mjOBJ_SITE
        or model.sensor_cutoff[sensor] != 0.0
        or not fits_lazy_accelerometer(model)
    ):
        return False
    model.sensor_type[sensor] = mujoco.mjtSensor.mjSENS_USER
    model.sensor_needstage[sensor] = mujoco.mjtStage.mjSTAGE_POS
    return True


def make_accelerometer_eager(model: mujoco.MjModel) -> None:
    """Undo :func:`make_accelerometer_lazy` on ``model``: its accelerometer MuJoCo's own sensor again,
    computed in every step's sensor stage (as the MJCF defines it). Nothing for a model without a lazy
    accelerometer."""
    sensor = _accelerometer_sensor(model)
    if sensor >= 0 and model.sensor_type[sensor] == mujoco.mjtSensor.mjSENS_USER:
        model.sensor_type[sensor] = mujoco.mjtSensor.mjSENS_ACCELEROMETER
        model.sensor_needstage[sensor] = mujoco.mjtStage.mjSTAGE_ACC


def _accelerometer_sensor(model: mujoco.MjModel) -> int:
    """The id of ``model``'s sensor named :data:`ACCELEROMETER` (-1: none)."""
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, ACCELEROMETER)


def fits_lazy_accelerometer(model: mujoco.MjModel) -> bool:
    """Whether ``mj_step`` on ``model`` is the sequence :func:`~fllwr_gym.fllwr.simulation.loop.landing_loop`
    runs for a lazy accelerometer (the checks, ``mj_forward``, ``mj_Euler``)."""
    euler = model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    return euler and not model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_FWDINV


def lazy_accelerometer(model: mujoco.MjModel) -> tuple[int, int] | None:
    """(site id, first sensordata index) of ``model``'s accelerometer made lazy by
    :func:`make_accelerometer_lazy`, or None."""
    sensor = _accelerometer_sensor(model)
    if sensor < 0 or model.sensor_type[sensor] != mujoco.mjtSensor.mjSENS_USER:
        return None
    return int(model.sensor_objid[sensor]), int(model.sensor_adr[sensor])


def accelerometer_into(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """The lazy accelerometer's reading of ``data``'s forward state into its ``sensordata`` (after
    ``mj_forward``; nothing for a model without a lazy accelerometer)."""
    lazy = lazy_accelerometer(model)
    if lazy is not None:
        accelerometer_at(model, data, *lazy, np.empty(6))


def accelerometer_at(model, data, site: int, address: int, acceleration: np.ndarray) -> None:
    mujoco.mj_rnePostConstraint(model, data)
    mujoco.mj_objectAcceleration(model, data, mujoco.mjtObj.mjOBJ_SITE, site, acceleration, 1)
    data.sensordata[address : address + 3] = acceleration[3:]


def step_sampling(model, data, site: int, address: int, acceleration: np.ndarray) -> None:
    """``mj_step`` (Euler) of a model with a lazy accelerometer at ``site`` and ``address``, the
    accelerometer read in it: what :func:`~fllwr_gym.fllwr.simulation.loop.landing_loop` runs before an IMU
    sample, from Python (``mj_step`` itself on the other steps: the same sequence)."""
    mujoco.mj_checkPos(model, data)
    mujoco.mj_checkVel(model, data)
    mujoco.mj_forward(model, data)
    mujoco.mj_checkAcc(model, data)
    accelerometer_at(model, data, site, address, acceleration)
    mujoco.mj_Euler(model, data)
