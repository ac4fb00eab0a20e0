"""The FLLWR's two spaces: its parameters (:func:`compliance_space`: the tuned ``ComplianceParams`` fields,
:data:`DEFAULT_TUNED` around the calibrated ``BASELINE_PARAMS``, the gains' :class:`LogFloors`) and its
conditions (the ``DescentConditions`` fields that ``condition_ranges`` varies,
:data:`DEFAULT_CONDITION_RANGES`, checked by :func:`fllwr_gym.task.condition_ranges` against
:data:`RANGE_FIELDS`), with :class:`FllwrEnv`, the part ``FllwrSystem.env`` that the env reads
(:class:`fllwr_gym.envs.base.EnvConditions`).

**Faults as condition fields.** The nested :class:`~fllwr_gym.fllwr.params.faults.Faults` is flat everywhere a
condition is a name: ``faults.<field>`` names a fault field (``condition_ranges={"faults.latency":
(0.0, 0.01)}``, ``--ranges faults.imu_noise=0:0.01``, a reset dict, an atlas axis), observed as
``faults.<field>`` for a scalar and ``faults.<field>.<component>`` for a tuple (one range for all its
values, as ``foot_offsets``: ``faults.idu_scale.leg1_side`` ... ``leg4_rocker``, ``faults.imu_bias.roll``,
``faults.payload_com_offset.x``); ``locked_joints`` (booleans) is set, not drawn. Varied fault fields
follow the ``DescentConditions`` fields, in ``Faults`` field order. :func:`condition_values` (the env's
``info``) lists every fault value so; the dict form of files keeps ``faults`` as one object."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fllwr_gym.fllwr.forms import faults_from_dict
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES, ComplianceParams, DescentConditions
from fllwr_gym.fllwr.params.faults import Faults
from fllwr_gym.parameter_space import ParameterSpace
from fllwr_gym.provenance import param, param_info, validate
from fllwr_gym.task import ConditionRange, RangeField, condition_ranges

__all__ = [
    "DEFAULT_CONDITION_RANGES",
    "DEFAULT_TUNED",
    "NAVIGATION_CONDITION_RANGES",
    "NAVIGATION_HIDDEN",
    "RANGE_FIELDS",
    "FllwrEnv",
    "LogFloors",
    "coerce_condition_ranges",
    "coerce_conditions",
    "compliance_space",
    "condition_values",
    "replace_conditions",
]

DEFAULT_TUNED: tuple[str, ...] = (
    "k0",
    "b0",
    "k2",
    "b2",
    "b3",
    "transition1_duration",
    "transition2_duration",
    "transition3_start",
    "transition3_duration",
    "compression",
    "compression_duration",
)
"""The compliance set of 000 Sec. 4 that the user tunes (K0, B0, K2, B2, B3, the transition times, d and
its duration T). The PID gains, virtual spring and touchdown threshold stay at the base: they shape the
attitude loop and the touchdown detection rather than the legs' compliance."""

_STIFFNESS_FIELDS = ("k0", "k2")
_DAMPING_FIELDS = ("b0", "b2", "b3")


@dataclass(frozen=True)
class LogFloors:
    """Low ends of the action ranges of the gains whose ``ComplianceParams`` range starts at 0."""

    stiffness: float = param(
        10.0,
        unit="N·m/rad",
        source="assumed (limp: a quarter of the 180 kg lunar weight, ≈ 73 N on a ≈ 0.5 m lever, would "
        "deflect such a joint by ≈ 3.7 rad; 2.7 decades below the 5000 N·m/rad top)",
        doc="lowest K0 / K2 of the action range (log-scaled)",
        positive=True,
    )
    damping: float = param(
        0.1,
        unit="N·m·s/rad",
        source="assumed (at the 5.24 rad/s IDU speed limit it gives 0.5 N·m, 0.26 % of the 200 N·m "
        "rating; 3.3 decades below the 200 N·m·s/rad top)",
        doc="lowest B0 / B2 / B3 of the action range (log-scaled)",
        positive=True,
    )

    def __post_init__(self) -> None:
        validate(self)

    def by_field(self) -> dict[str, float]:
        """``{ComplianceParams field: floor}``: K0 and K2 at ``stiffness``, B0, B2 and B3 at ``damping``."""
        return {
            **{name: self.stiffness for name in _STIFFNESS_FIELDS},
            **{name: self.damping for name in _DAMPING_FIELDS},
        }


def compliance_space(
    names: Sequence[str] = DEFAULT_TUNED,
    base: ComplianceParams = BASELINE_PARAMS,
    ranges: Mapping[str, tuple[float, float]] | None = None,
    **options: Any,
) -> ParameterSpace[ComplianceParams]:
    """The FLLWR's :class:`~fllwr_gym.parameter_space.ParameterSpace` (``FLLWRLanding-v0``'s action):
    ``names`` around ``base``, the gains' ranges from :class:`LogFloors` (``options``: the space's
    other fields, ``floors`` included)."""
    options.setdefault("floors", LogFloors())
    return ParameterSpace(names, base, ranges=ranges or {}, **options)


DEFAULT_CONDITION_RANGES: dict[str, tuple[float, float]] = {
    "vertical_velocity": (-3.0, -1.0),
    "horizontal_velocity": (-0.6, 0.6),
    "lateral_velocity": (-0.6, 0.6),
    "payload": (0.0, 140.0),
    "ground_stiffness": (6000.0, 24000.0),
    "ground_damping": (1000.0, 4000.0),
    "friction": (0.5, 1.0),
    "roll": (-0.1, 0.1),
    "pitch": (-0.1, 0.1),
}
"""The descent conditions drawn at ``reset`` by default, ``{DescentConditions field: (low, high)}`` in the
field's unit (m/s, kg, N/m, N·s/m, -, rad); the other fields stay at the paper's vertical case. Assumed:
around 000 Table 3's case (v_z −2.1 m/s, v_x 0.4 m/s, 140 kg, K_g 12000 N/m, B_g 2000 N·s/m), ±50 % in
v_z, up to the paper's 140 kg payload (000 Sec. 2), ground stiffness and damping ×/÷ 2, regolith-like
friction 0.5-1.0, and up to 5.7° of roll and pitch at the start."""

NAVIGATION_CONDITION_RANGES: dict[str, tuple[float, float]] = {
    **DEFAULT_CONDITION_RANGES,
    "slope": (0.0, 0.2),
    "slope_direction": (-3.141592653589793, 3.141592653589793),
    "rock_density": (0.0, 0.5),
    "terrain_seed": (0.0, 1.0e6),
}
"""The descent conditions of :data:`DEFAULT_CONDITION_RANGES` and the terrain under the landing site:
``slope`` up to 0.2 rad (11.5°, assumed), any ``slope_direction`` [rad] (observed linearly on
(−π, π]: the ends meet), ``rock_density`` up to 0.5 rocks/m² of decimetre rocks (assumed), each draw
with its own rock field (``terrain_seed``). With :data:`NAVIGATION_HIDDEN` the env observes what the
lander measures itself."""

NAVIGATION_HIDDEN: tuple[str, ...] = ("ground_stiffness", "ground_damping", "friction", "terrain_seed")
"""The fields of :data:`NAVIGATION_CONDITION_RANGES` a lander does not measure before touchdown: the
regolith's stiffness, damping and friction (mechanical properties no camera image gives) and the rock
field's layout (``terrain_seed``: which rocks lie under which foot). Observed are the velocities and the
attitude (navigation: IMU, altimeter, velocimeter), the payload (known mass), the slope, its direction
and the rock density (the descent camera's hazard map; Epp et al. 2008, "Autonomous Landing and Hazard
Avoidance Technology (ALHAT)", IEEE Aerospace Conf., measures slope and rocks from a lidar map) and,
where varied, ``gravity`` (the body's gravity model)."""

_FOOT_FIELDS = tuple(f"foot_offset_{leg}" for leg in range(1, 5))
_FIELDS = {f.name: f for f in dataclasses.fields(DescentConditions)}
_FAULTS = "faults."
_FAULT_FIELDS = {f.name: f for f in dataclasses.fields(Faults)}
_VARIED_FAULTS = tuple(name for name in _FAULT_FIELDS if name != "locked_joints")
"""The fault fields ``condition_ranges`` may vary (every numeric one)."""
_RANGE_NAMES = (*(name for name in _FIELDS if name != "faults"), *(_FAULTS + n for n in _VARIED_FAULTS))
"""Every name ``condition_ranges`` takes, in observation order."""


def condition_values(conditions: DescentConditions) -> dict[str, float]:
    """Every field of ``conditions`` as a flat ``{name: value}`` (``foot_offsets`` as ``foot_offset_1..4``,
    the faults as ``faults.<field>[.<component>]``), in ``DescentConditions`` field order."""
    values = {}
    for name in _FIELDS:
        if name == "foot_offsets":
            values.update(zip(_FOOT_FIELDS, map(float, conditions.foot_offsets), strict=True))
        elif name == "faults":
            values.update({_FAULTS + k: v for k, v in conditions.faults.flat().items()})
        else:
            values[name] = float(getattr(conditions, name))
    return values


def replace_conditions(base: DescentConditions, values: Mapping[str, Any]) -> DescentConditions:
    """``base`` with fields replaced: ``DescentConditions`` fields by name (``faults`` a ``Faults`` or a
    dict of its fields), fault fields also flat as ``faults.<field>[.<component>]``; ``ValueError`` naming
    an unknown name."""
    fields, faults = {}, {}
    for name, value in values.items():
        if name.startswith(_FAULTS):
            faults[name.removeprefix(_FAULTS)] = value
        elif name in _FIELDS:
            fields[name] = value
        else:
            raise ValueError(
                f"unknown DescentConditions field {name!r}; known: {sorted(_FIELDS)} and faults.<field> "
                f"of {sorted(_FAULT_FIELDS)}"
            )
    if isinstance(fields.get("faults"), Mapping):
        fields["faults"] = faults_from_dict(fields["faults"])
    if isinstance(fields.get("foot_offsets"), list | np.ndarray):
        fields["foot_offsets"] = tuple(fields["foot_offsets"])
    if faults:
        fields["faults"] = fields.get("faults", base.faults).replace_flat(faults)
    return dataclasses.replace(base, **fields)


def _components(name: str) -> tuple[str, ...]:
    if name == "foot_offsets":
        return _FOOT_FIELDS
    if name.startswith(_FAULTS):
        parts = Faults.components(name.removeprefix(_FAULTS))
        return tuple(f"{name}.{part}" for part in parts) or (name,)
    return (name,)


def _range_field(name: str) -> RangeField:
    if name.startswith(_FAULTS):
        field = name.removeprefix(_FAULTS)
        cls, declared = Faults, _FAULT_FIELDS[field]
    else:
        cls, declared = DescentConditions, _FIELDS[name]
    return RangeField(
        f"{cls.__name__}.{declared.name}",
        param_info(cls, declared.name),
        components=_components(name),
        integer=declared.type in (int, "int"),
    )


RANGE_FIELDS: dict[str, RangeField] = {name: _range_field(name) for name in _RANGE_NAMES}
"""What ``condition_ranges`` takes, in observation order: every ``DescentConditions`` field but ``faults``,
then ``faults.<field>`` of every varied fault field (log-scaled where a range spans a decade)."""


def coerce_condition_ranges(ranges: object) -> list[ConditionRange]:
    """The :class:`ConditionRange` of each field of ``{field: (low, high)}``, in ``DescentConditions``
    order, each checked against the field's admissible range (``ValueError`` naming it)."""
    return condition_ranges(ranges, RANGE_FIELDS, "DescentConditions")


def coerce_conditions(value: object, base: DescentConditions) -> DescentConditions:
    """``DescentConditions`` from an instance, a preset name of ``PAPER_CASES`` or a dict of fields
    replacing ``base``'s."""
    if isinstance(value, DescentConditions):
        return value
    if isinstance(value, str):
        if value not in PAPER_CASES:
            raise ValueError(f"unknown condition preset {value!r}; presets: {sorted(PAPER_CASES)}")
        return PAPER_CASES[value]
    if isinstance(value, Mapping):
        unknown = sorted(k for k in value if k not in _FIELDS and not str(k).startswith(_FAULTS))
        if unknown:
            raise ValueError(f"unknown DescentConditions fields {unknown}")
        return replace_conditions(base, value)
    raise ValueError(
        f"options['conditions'] must be a DescentConditions, a preset name or a dict, got {value!r}"
    )


class FllwrEnv:
    """The FLLWR's conditions as the env takes and reports them
    (:class:`fllwr_gym.envs.base.EnvConditions`)."""

    def coerce_conditions(self, value: object, base: DescentConditions) -> DescentConditions:
        return coerce_conditions(value, base)

    def condition_info(self, conditions: DescentConditions) -> dict[str, float]:
        return condition_values(conditions)
