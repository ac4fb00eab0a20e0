"""Faults and sensor imperfection as descent conditions: :class:`Faults`, the ``faults`` field of
:class:`~fllwr_gym.fllwr.params.DescentConditions`.

``Faults()`` is the perfect robot (every landing bit-identical to one without the field). Each field
degrades one part of the hardware; the **controller sees only the degraded sensors, the physics the real
robot**:

* **IDUs** (the physics): ``idu_scale`` scales each IDU's torque capacity (0 = a dead IDU: it delivers
  nothing), ``locked_joints`` holds an IDU's output at its start angle (a seized reducer or an engaged
  brake; each IDU has one, 000 Sec. 2.3), ``torque_sensor_error`` / ``torque_sensor_noise`` corrupt the
  torque sensor each IDU closes its torque loop on, so the joint gets the command divided by
  ``1 + error`` minus the noise. The controller reads no torque (000's touchdown detection and stabiliser
  use angles, speeds and the IMU), so a torque sensor's error acts through the IDU alone.
* **Sensors** (what the controller reads, :func:`fllwr_gym.fllwr.hardware.sensors.read_sensors`):
  ``encoder_counts`` quantises the joint angles, ``imu_*`` add noise and bias to the IMU's readouts,
  ``latency`` delays every readout by whole control ticks, ``velocity_error`` is the navigation's error in the
  vertical velocity the controller starts from.
* **Mass properties** (the physics): ``payload_com_offset`` moves the payload's centre of mass; the
  controller keeps its design data (the centred payload).

Noise is a pure function of ``(noise_seed, tick, channel)``
(:func:`fllwr_gym.fllwr.hardware.sensors.sensor_noise`): the same seed gives the same landing bit for bit,
different seeds different landings. The table of the fields (unit, range, source) is :func:`fault_table`
(docs/faults.md, "The fields").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from fllwr_gym.fllwr.params.constants import (
    CONTROL_RATE,
    ENCODER_COUNTS,
    LEG_NAMES,
    TORQUE_SENSOR_PRECISION,
    TORQUE_SENSOR_RANGE,
)
from fllwr_gym.provenance import param, param_info, validate

__all__ = [
    "IDU_NAMES",
    "MAX_LATENCY_TICKS",
    "PERFECT",
    "Faults",
    "fault_table",
    "idu_components",
]

IDU_NAMES = ("side", "thigh", "rocker")
"""The three IDUs of a leg, in the controller's joint order ``[θs, θt, θr]``."""
MAX_LATENCY_TICKS = 511
"""The longest ``latency`` in control ticks (the sensor ring of the controller's state holds 512
readouts: 128 ms at 4 kHz)."""

_Row = tuple[float, float, float]
_Grid = tuple[_Row, _Row, _Row, _Row]
_BoolRow = tuple[bool, bool, bool]
_BoolGrid = tuple[_BoolRow, _BoolRow, _BoolRow, _BoolRow]
_GRID_FIELDS = ("idu_scale", "locked_joints")
_VECTOR_FIELDS = {"imu_bias": 2, "imu_rate_bias": 2, "payload_com_offset": 3}
_INT_FIELDS = ("encoder_counts", "noise_seed")


def idu_components() -> tuple[str, ...]:
    """The names of the 12 IDUs, leg-major: ``leg1_side``, ``leg1_thigh`` ... ``leg4_rocker``."""
    return tuple(f"{leg}_{idu}" for leg in LEG_NAMES for idu in IDU_NAMES)


_COMPONENTS = {
    "idu_scale": idu_components(),
    "locked_joints": idu_components(),
    "imu_bias": ("roll", "pitch"),
    "imu_rate_bias": ("roll", "pitch"),
    "payload_com_offset": ("x", "y", "z"),
}


@dataclass(frozen=True)
class Faults:
    """Faults of the IDUs, the sensors' imperfection and the payload's placement (module docstring).

    IDU grids are 4 legs × 3 IDUs ``[side, thigh, rocker]`` (the rocker IDU drives θr through the
    parallelogram); a list or array of that shape is stored as nested tuples."""

    idu_scale: _Grid = param(  # noqa: RUF009 (nested tuples: immutable)
        ((1.0, 1.0, 1.0),) * 4,
        unit="-",
        source="assumed (a derated or dead IDU; the rating, 200 N·m, is 000 Sec. 2.3's)",
        doc="torque capacity of each IDU as a fraction of its rating (0 = dead: it delivers no torque)",
        low=0.0,
        high=1.0,
    )
    locked_joints: _BoolGrid = param(  # noqa: RUF009 (nested tuples: immutable)
        ((False, False, False),) * 4,
        unit="-",
        source="assumed (a seized reducer or an engaged brake; each IDU has a brake, 000 Sec. 2.3)",
        doc="IDUs whose output is locked at its start angle (Table 1's pose): a MuJoCo limit of zero width",
    )
    latency: float = param(
        0.0,
        unit="s",
        source="assumed (000 Sec. 2.4 gives the rates, 4 kHz EtherCAT and 0.5 kHz IMU, not the delay)",
        doc="sensor-to-command delay, rounded to the nearest whole control tick",
        low=0.0,
        high=0.05,
    )
    encoder_counts: int = param(
        0,
        unit="counts/rev",
        source=f"000 Sec. 2.3 ({ENCODER_COUNTS} counts per turn; assumed on the joint side of the reducer)",
        doc="encoder resolution: joint angles read as whole multiples of 2π/counts (0 = exact)",
        low=0,
        high=2**24,
    )
    imu_noise: float = param(
        0.0,
        unit="rad",
        source="assumed (000 Sec. 2.4 gives the IMU's 0.5 kHz rate, no noise figure)",
        doc="standard deviation of the IMU's roll and pitch, per sample",
        low=0.0,
        high=0.1,
    )
    imu_rate_noise: float = param(
        0.0,
        unit="rad/s",
        source="assumed (as imu_noise)",
        doc="standard deviation of the IMU's roll and pitch rates, per sample",
        low=0.0,
        high=1.0,
    )
    imu_accel_noise: float = param(
        0.0,
        unit="m/s²",
        source="assumed (as imu_noise)",
        doc="standard deviation of the IMU's vertical specific force, per sample",
        low=0.0,
        high=5.0,
    )
    imu_bias: tuple[float, float] = param(
        (0.0, 0.0),
        unit="rad",
        source="assumed (a misaligned IMU)",
        doc="bias of the IMU's (roll, pitch)",
        low=-0.1,
        high=0.1,
    )
    imu_rate_bias: tuple[float, float] = param(
        (0.0, 0.0),
        unit="rad/s",
        source="assumed (gyro bias)",
        doc="bias of the IMU's (roll rate, pitch rate)",
        low=-0.2,
        high=0.2,
    )
    imu_accel_bias: float = param(
        0.0,
        unit="m/s²",
        source="assumed (accelerometer bias)",
        doc="bias of the IMU's vertical specific force",
        low=-1.0,
        high=1.0,
    )
    torque_sensor_error: float = param(
        0.0,
        unit="-",
        source=f"000 Sec. 2.3 (precision {100 * TORQUE_SENSOR_PRECISION:g} %); assumed: a gain error",
        doc="relative error of each IDU's torque sensor: the joint gets τ / (1 + error) of a command τ",
        low=-0.2,
        high=0.2,
    )
    torque_sensor_noise: float = param(
        0.0,
        unit="N·m",
        source=(
            f"000 Sec. 2.3 (precision {100 * TORQUE_SENSOR_PRECISION:g} % of ±{TORQUE_SENSOR_RANGE:g} N·m = "
            f"{TORQUE_SENSOR_PRECISION * TORQUE_SENSOR_RANGE:g} N·m); assumed white, per control tick"
        ),
        doc="standard deviation of each IDU's torque sensor: the joint torque's error, per tick",
        low=0.0,
        high=10.0,
    )
    velocity_error: float = param(
        0.0,
        unit="m/s",
        source="assumed (the lander's navigation; 000 gives no accuracy)",
        doc="error of the vertical velocity the controller is told at its start (the physics' is exact)",
        low=-1.0,
        high=1.0,
    )
    payload_com_offset: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0),
        unit="m",
        source="assumed (up to the payload box's half width, 0.2 m, on each axis)",
        doc="the payload's centre of mass off the body origin, body frame (the controller assumes 0)",
        low=-0.2,
        high=0.2,
    )
    noise_seed: int = param(
        0,
        unit="-",
        source="assumed",
        doc="seed of every noise (same seed, same landing, bit for bit)",
        low=0,
        high=2**31 - 1,
    )

    def __post_init__(self) -> None:
        for name in _GRID_FIELDS:
            object.__setattr__(self, name, _grid(name, getattr(self, name)))
        for name in _VECTOR_FIELDS:
            value = getattr(self, name)
            if isinstance(value, np.ndarray | list):
                object.__setattr__(self, name, tuple(np.asarray(value).tolist()))
        for name in _INT_FIELDS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ValueError(f"Faults.{name} must be an int, got {value!r}")
            object.__setattr__(self, name, int(value))
        validate(self)

    # --- which parts are faulty -----------------------------------------------------------------------
    @property
    def perfect(self) -> bool:
        """Whether this is the perfect robot (``Faults()``)."""
        return self == PERFECT

    @property
    def sensors_faulty(self) -> bool:
        """Whether the controller's readout differs from the truth (latency, encoder, IMU)."""
        return (
            self.latency > 0.0
            or self.encoder_counts > 0
            or self.imu_noise > 0.0
            or self.imu_rate_noise > 0.0
            or self.imu_accel_noise > 0.0
            or any(self.imu_bias)
            or any(self.imu_rate_bias)
            or self.imu_accel_bias != 0.0
        )

    @property
    def idus_faulty(self) -> bool:
        """Whether an IDU delivers other than its envelope (capacity, torque sensor)."""
        return (
            any(scale != 1.0 for row in self.idu_scale for scale in row)
            or self.torque_sensor_error != 0.0
            or self.torque_sensor_noise > 0.0
        )

    @property
    def model_part(self) -> tuple:
        """The fields that change the MuJoCo model (locked IDUs, the payload's centre of mass)."""
        return (self.locked_joints, self.payload_com_offset)

    def latency_ticks(self, control_rate: float = CONTROL_RATE) -> int:
        """``latency`` in whole control ticks at ``control_rate`` [Hz]: the nearest (Python's ``round``,
        ties to even); ``ValueError`` past :data:`MAX_LATENCY_TICKS`."""
        ticks = round(self.latency * control_rate)
        if ticks > MAX_LATENCY_TICKS:
            raise ValueError(
                f"Faults.latency = {self.latency!r} s is {ticks} control ticks at {control_rate:g} Hz, "
                f"more than the {MAX_LATENCY_TICKS} the sensor ring holds"
            )
        return ticks

    # --- construction helpers -------------------------------------------------------------------------
    def with_idu(
        self, leg: int, idu: str, *, scale: float | None = None, locked: bool | None = None
    ) -> Faults:
        """These faults with IDU ``idu`` (``"side"``, ``"thigh"``, ``"rocker"``) of leg ``leg`` (1-4)
        given a capacity ``scale`` and/or ``locked``; e.g. ``Faults().with_idu(1, "rocker", scale=0.0)``."""
        if isinstance(leg, bool) or leg not in (1, 2, 3, 4):
            raise ValueError(f"leg must be 1, 2, 3 or 4, got {leg!r}")
        if idu not in IDU_NAMES:
            raise ValueError(f"idu must be one of {list(IDU_NAMES)}, got {idu!r}")
        changes: dict[str, Any] = {}
        for name, value in (("idu_scale", scale), ("locked_joints", locked)):
            if value is not None:
                grid = [list(row) for row in getattr(self, name)]
                grid[leg - 1][IDU_NAMES.index(idu)] = value
                changes[name] = grid
        return dataclasses.replace(self, **changes)

    @classmethod
    def datasheet_sensors(cls, noise_seed: int = 0) -> Faults:
        """The sensors as 000 Sec. 2.3's datasheet figures give them: 4096-count encoders (on the joint
        side) and torque sensors of 0.1 % of ±250 N·m (0.25 N·m of noise); the IMU and latency perfect."""
        return cls(
            encoder_counts=ENCODER_COUNTS,
            torque_sensor_noise=TORQUE_SENSOR_PRECISION * TORQUE_SENSOR_RANGE,
            noise_seed=noise_seed,
        )

    # --- flat forms (the env's condition space, info, files) ----------------------------------------
    @staticmethod
    def components(name: str) -> tuple[str, ...]:
        """The flat names of field ``name``'s values: ``()`` for a scalar, ``leg1_side`` ... of an IDU
        grid, ``roll``/``pitch`` of a bias, ``x``/``y``/``z`` of the payload offset."""
        if name not in _FIELD_NAMES:
            raise KeyError(name)
        return _COMPONENTS.get(name, ())

    def flat(self) -> dict[str, float]:
        """Every value as ``{name: float}``: scalars by field name, the others ``field.component``
        (``idu_scale.leg1_rocker``, ``imu_bias.pitch``, ``payload_com_offset.x``; locks as 1.0 / 0.0)."""
        out: dict[str, float] = {}
        for name in _FIELD_NAMES:
            value = getattr(self, name)
            parts = self.components(name)
            if not parts:
                out[name] = float(value)
                continue
            values = [v for row in value for v in row] if name in _GRID_FIELDS else list(value)
            out.update({f"{name}.{part}": float(v) for part, v in zip(parts, values, strict=True)})
        return out

    def replace_flat(self, values: Mapping[str, Any]) -> Faults:
        """These faults with fields replaced: ``{field: value}``, a tuple field given whole (an IDU grid
        also as 12 values, leg-major) or by ``field.component``; ``ValueError`` naming an unknown name."""
        changes: dict[str, Any] = {}
        for key, value in values.items():
            name, _, part = key.partition(".")
            if name not in _FIELD_NAMES or (part and part not in self.components(name)):
                raise ValueError(f"unknown Faults field {key!r}; known: {sorted(self.flat())}")
            if not part:
                if name in _GRID_FIELDS and np.shape(value) == (12,):
                    value = np.reshape(np.asarray(value, dtype=object), (4, 3)).tolist()
                changes[name] = value
                continue
            current = changes.get(name, getattr(self, name))
            flat = [v for row in current for v in row] if name in _GRID_FIELDS else list(current)
            flat[self.components(name).index(part)] = value
            changes[name] = (
                [flat[i : i + 3] for i in range(0, 12, 3)] if name in _GRID_FIELDS else tuple(flat)
            )
        return dataclasses.replace(self, **changes)

    def describe(self) -> str:
        """The faults in one line (``"perfect"`` for none): each field that differs from ``Faults()``."""
        if self.perfect:
            return "perfect"
        parts = []
        for name in _FIELD_NAMES:
            value = getattr(self, name)
            if value == getattr(PERFECT, name) or name == "noise_seed":
                continue
            info = param_info(Faults, name)
            if name in _GRID_FIELDS:
                default = getattr(PERFECT, name)
                changed = [
                    f"{component}={v!r}"
                    for component, v, d in zip(
                        self.components(name),
                        [v for row in value for v in row],
                        [d for row in default for d in row],
                        strict=True,
                    )
                    if v != d
                ]
                parts.append(f"{name} {' '.join(changed)}")
            else:
                unit = "" if info.unit == "-" else f" {info.unit}"
                parts.append(f"{name} {value!r}{unit}")
        if any(
            getattr(self, n) > 0
            for n in ("imu_noise", "imu_rate_noise", "imu_accel_noise", "torque_sensor_noise")
        ):
            parts.append(f"noise_seed {self.noise_seed}")
        return ", ".join(parts)


def _grid(name: str, value: Any) -> Any:
    """An IDU grid as nested tuples; ``ValueError`` naming the field unless it is 4 × 3."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if (
        not isinstance(value, tuple | list)
        or len(value) != 4
        or not all(isinstance(row, tuple | list | np.ndarray) and len(row) == 3 for row in value)
    ):
        raise ValueError(f"Faults.{name} must be 4 legs × 3 IDUs [side, thigh, rocker], got {value!r}")
    return tuple(
        tuple(np.asarray(row).tolist()) if isinstance(row, np.ndarray) else tuple(row) for row in value
    )


_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(Faults))
PERFECT = Faults()
"""The perfect robot, :class:`Faults`' default."""


def fault_table() -> str:
    """The Markdown table of :class:`Faults`' fields: default, unit, admissible range, source, meaning
    (docs/faults.md, "The fields", quotes it)."""
    rows = [
        "| field | default | unit | range | source | meaning |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for field in dataclasses.fields(Faults):
        info = param_info(Faults, field.name)
        default = getattr(PERFECT, field.name)
        if field.name in _GRID_FIELDS:
            shown = f"4 × 3 × {default[0][0]!r}"
        else:
            shown = repr(default)
        if info.low is None and info.high is None:
            span = "True / False"
        else:
            span = f"[{_g(info.low)}, {_g(info.high)}]"
        rows.append(f"| `{field.name}` | {shown} | {info.unit} | {span} | {info.source} | {info.doc} |")
    return "\n".join(rows)


def _g(value: float | None) -> str:
    if value is None:
        return "—"
    if isinstance(value, int) and value >= 2**20:
        exponent = round(math.log2(value + 1))
        return f"2^{exponent} − 1" if value == 2**exponent - 1 else f"2^{exponent}"
    return f"{value:g}"
