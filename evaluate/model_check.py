"""Drop the FLLWR model from the paper's release height with its legs on a plain joint PD, and plot it.

This exercises the model alone (no landing controller yet): release at 2.25 m with 140 kg payload under
lunar gravity (000 Sec. 5), IDU torques clipped at 200 N·m and cut past 5.24 rad/s, Kelvin-Voigt ground.
It prints touchdown time against free fall, peak IDU torque and lowest body height, and saves a figure.

    python -m evaluate.model_check --out runs/model_check
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mujoco
import numpy as np

from fllwr_gym.command_line import cli_main, field, parse
from fllwr_gym.fllwr import kinematics
from fllwr_gym.fllwr.hardware.actuation import idu_torque
from fllwr_gym.fllwr.model import RELEASE_HEIGHT, ModelIndex, load_model, table1_joint_angles
from fllwr_gym.fllwr.params import LUNAR_GRAVITY, NOZZLE_CLEARANCE, PAPER_PAYLOAD, TABLE1_TIPTOES, RobotParams


@dataclass(frozen=True)
class Args:
    out: Path = field(Path("runs/model_check"), "folder for landing.png", path="output")  # noqa: RUF009
    payload: float = field(PAPER_PAYLOAD, "payload mass [kg] (000 Sec. 5)", low=0.0)
    duration: float = field(3.0, "simulated time [s]", positive=True)
    stiffness: float = field(400.0, "joint PD stiffness [N·m/rad] (this check's, not the paper's controller)")
    damping: float = field(40.0, "joint PD damping [N·m·s/rad]")


def parse_args(argv: list[str] | None = None) -> Args:
    return parse(Args, argv, __doc__)


def run(args: Args) -> dict[str, np.ndarray]:
    robot = RobotParams()
    model = load_model(payload=args.payload)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("release").id)
    mujoco.mj_forward(model, data)  # fill the sensors before the first command
    index = ModelIndex(model)
    q_ref = table1_joint_angles(robot)
    steps = round(args.duration / model.opt.timestep)
    log = {
        k: np.empty((steps, *shape))
        for k, shape in {"t": (), "z": (), "vz": (), "contacts": (), "tau": (4, 3)}.items()
    }
    for k in range(steps):
        q = data.sensordata[index.joint_angle_sensors].reshape(4, 3)
        dq = data.sensordata[index.joint_speed_sensors].reshape(4, 3)
        command = (
            args.stiffness * (q_ref - q) - args.damping * dq + kinematics.spring_correction(q, robot.leg)
        )
        data.ctrl[index.actuators.ravel()] = idu_torque(
            command, dq, robot.torque_limit, robot.speed_limit
        ).ravel()
        mujoco.mj_step(model, data)
        log["t"][k], log["z"][k], log["vz"][k], log["contacts"][k] = (
            data.time,
            data.qpos[2],
            data.qvel[2],
            data.ncon,
        )
        log["tau"][k] = data.sensordata[index.joint_torque_sensors].reshape(4, 3)
    return log


@cli_main
def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    log = run(args)
    robot = RobotParams()
    gap = RELEASE_HEIGHT + TABLE1_TIPTOES[0, 2] - robot.foot_radius  # the lowest foot's free fall
    touchdown = log["t"][np.argmax(log["contacts"] > 0)]
    print(f"touchdown {touchdown:.4f} s  (free fall {math.sqrt(2 * gap / LUNAR_GRAVITY):.4f} s)")
    print(f"peak |IDU torque| {np.abs(log['tau']).max():.1f} N·m (limit {robot.torque_limit:.0f})")
    print(
        f"lowest body height {log['z'].min():.4f} m "
        f"(clearance requirement {NOZZLE_CLEARANCE:g} m, 000 Sec. 6)"
    )
    args.out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    for leg in range(4):
        for joint, (name, style) in enumerate(
            zip(("side", "thigh", "rocker"), (":", "-", "--"), strict=True)
        ):
            axes[0].plot(log["t"], log["tau"][:, leg, joint], style, lw=0.8, label=f"leg{leg + 1} {name}")
    axes[0].set_ylabel("IDU torque [N·m]")
    axes[0].legend(ncol=4, fontsize=6)
    axes[1].plot(log["t"], log["z"])
    axes[1].axhline(NOZZLE_CLEARANCE, color="r", lw=0.8, label=f"clearance {NOZZLE_CLEARANCE:g} m")
    axes[1].set_ylabel("body height [m]")
    axes[1].legend()
    axes[2].plot(log["t"], log["vz"])
    axes[2].set_ylabel("body v_z [m/s]")
    axes[2].set_xlabel("time [s]")
    fig.suptitle(
        f"Model check: joint PD K = {args.stiffness:g} N·m/rad, B = {args.damping:g} N·m·s/rad, "
        f"payload {args.payload:g} kg\n(not the landing controller)"
    )
    fig.tight_layout()
    path = args.out / "landing.png"
    fig.savefig(path, dpi=110)
    print(f"saved {path}")


if __name__ == "__main__":
    main()
