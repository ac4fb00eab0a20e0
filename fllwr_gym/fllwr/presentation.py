"""The FLLWR in words and flags: :class:`FllwrPresentation`, the part ``FllwrSystem.presentation`` that the
command lines and the atlas read (:class:`fllwr_gym.tuning.part.Presentation`); :class:`TerrainFlags`,
the terrain fields of ``DescentConditions`` as the flags of every script that lands on a terrain; and
:class:`StopFlags`, the outcome-decided stops of ``SimulationOptions`` as the flags of the search jobs."""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

from fllwr_gym.command_line import field
from fllwr_gym.fllwr.model.terrain import Terrain
from fllwr_gym.fllwr.params import PAPER_CASES, DescentConditions
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.provenance import param_info

__all__ = [
    "SEARCH_STOPS",
    "STOP_FLAGS",
    "TERRAIN_FIELDS",
    "FllwrPresentation",
    "StopFlags",
    "TerrainFlags",
    "search_options",
    "stop_overrides",
    "terrain_overrides",
]

T = TypeVar("T")

TERRAIN_FIELDS: tuple[str, ...] = tuple(inspect.signature(Terrain.build).parameters)
"""The ``DescentConditions`` fields a terrain is built of, in :meth:`Terrain.build`'s order."""


def _terrain_flag(name: str, **metadata: Any) -> Any:
    """A flag of the terrain field ``name``, unset by default, its help the field's declared meaning."""
    info = param_info(DescentConditions, name)
    unit = "" if info.unit == "-" else f" [{info.unit}]"
    return field(None, f"fllwr: {info.doc}{unit}", **metadata)


@dataclass(frozen=True)
class TerrainFlags:
    """The terrain of the landings (``DescentConditions`` fields; unset: the conditions' own), the base of
    the ``Args`` of the scripts that take it."""

    slope: float | None = _terrain_flag("slope")
    slope_direction: float | None = _terrain_flag("slope_direction")
    foot_offsets: tuple[float, ...] | None = _terrain_flag("foot_offsets", metavar="HEIGHT")
    rock_density: float | None = _terrain_flag("rock_density")
    rock_size: float | None = _terrain_flag("rock_size")
    terrain_seed: int | None = _terrain_flag("terrain_seed")


def terrain_overrides(args: TerrainFlags) -> dict[str, Any]:
    """The terrain fields that ``args`` sets, for ``dataclasses.replace`` of a ``DescentConditions``."""
    values = {name: getattr(args, name) for name in TERRAIN_FIELDS}
    return {name: value for name, value in values.items() if value is not None}


STOP_FLAGS = ("stop_when_decided", "stop_when_failed")
"""The ``SimulationOptions`` stops (:mod:`fllwr_gym.fllwr.simulation.stopping`) the search jobs take as
flags of the same names."""
SEARCH_STOPS = {"stop_when_decided": True}
"""The stops every search job (sweeps, the atlas, envelopes, contextual BO, training) turns on where its
system has them and its flags leave them unset: the outcome-decided stop keeps every constraint and
objective a search reads (``evaluate.decided_stopping``); the figure reproductions keep it off."""


@dataclass(frozen=True)
class StopFlags:
    """The outcome-decided stops of the landings (unset: :data:`SEARCH_STOPS`), the base of the ``Args`` of
    the search jobs that take them."""

    stop_when_decided: bool | None = field(
        None,
        "fllwr: stop each landing once its constraints and objectives are decided "
        "(fllwr_gym.fllwr.simulation.stopping): the same feasible set and constraint values, in fewer "
        "ticks (default: on; --no-stop-when-decided lands every trial to its end)",
    )
    stop_when_failed: bool | None = field(
        None,
        "fllwr: stop a landing at once when it fails for good (torque over the limit, nozzle strike, "
        "bounce): the same feasible set, but a failed trial's violations only up to the stop",
    )


def stop_overrides(args: StopFlags, options: T) -> T:
    """``options`` with the stops ``args`` sets (``--stop-when-decided`` / ``--no-stop-when-decided``,
    ...); a stop left unset (None) takes :data:`SEARCH_STOPS` where the system's options have it;
    ``ValueError`` for a stop set on options without it (the impedance lander's)."""
    values = {name: bool(getattr(args, name)) for name in STOP_FLAGS if getattr(args, name) is not None}
    fields = {f.name for f in dataclasses.fields(options)}  # type: ignore[arg-type]
    missing = [name for name in values if name not in fields]
    if missing:
        flags = " ".join("--" + name.replace("_", "-") for name in missing)
        raise ValueError(f"{flags}: the FLLWR's stops; system {getattr(args, 'system', '?')!r} has none")
    return search_options(values, options)


def search_options(values: dict[str, bool], options: T) -> T:
    """``options`` with ``values`` set and the :data:`SEARCH_STOPS` they leave unset turned on, each where
    the options have that field (the impedance lander's have none)."""
    fields = {f.name for f in dataclasses.fields(options)}  # type: ignore[arg-type]
    values = {**{k: v for k, v in SEARCH_STOPS.items() if k in fields}, **values}
    return dataclasses.replace(options, **values) if values else options  # type: ignore[type-var]


class FllwrPresentation:
    """The FLLWR's presets, command-line options and one-line descriptions."""

    presets: ClassVar[Mapping[str, DescentConditions]] = PAPER_CASES
    parameter_ratios: ClassVar[tuple[tuple[str, str], ...]] = ()

    def atlas_title(self, criteria: Mapping[str, Any]) -> str:
        return "best safe set per descent condition (red ×: no safe set found)"

    def options_from_flags(
        self,
        duration: float | None = None,
        start: str | None = None,
        torque_limit: float | None = None,
        bounce_limit: float | None = None,
    ) -> SimulationOptions:
        """The options of a command line's flags (``duration`` after touchdown, ``start`` mode; the
        torque limit is the robot's IDU limit and the bounce limit fixed, so those two are not used)."""
        default = SimulationOptions()
        return SimulationOptions(
            start=default.start if start is None else start,
            duration_after_touchdown=default.duration_after_touchdown if duration is None else duration,
        )

    def describe(self, c: DescentConditions) -> str:
        """The descent condition in one line: velocities, payload, and the terrain where it is not flat."""
        parts = [
            f"v_z {c.vertical_velocity:g} m/s, v_x {c.horizontal_velocity:g} m/s, "
            f"v_y {c.lateral_velocity:g} m/s",
            f"payload {c.payload:g} kg",
            f"slope {c.slope:g} rad" + (f" towards {c.slope_direction:g} rad" if c.slope else ""),
        ]
        if any(c.foot_offsets):
            parts.append(f"steps {' '.join(f'{h:g}' for h in c.foot_offsets)} m")
        if c.rock_density:
            parts.append(f"rocks {c.rock_density:g}/m² of {c.rock_size:g} m (seed {c.terrain_seed})")
        if not c.faults.perfect:
            parts.append(f"faults: {c.faults.describe()}")
        return ", ".join(parts)

    def summary(self, metrics: Mapping[str, Any]) -> str:
        """One line on a landing for the command lines."""
        reason = metrics.get("failure_reason")
        return (
            f"torque margin {100 * metrics['torque_margin']:.1f} %, height margin "
            f"{100 * metrics['height_margin']:.1f} %, peak {metrics['peak_torque']:.1f} N·m "
            f"(commanded {metrics['peak_command_torque']:.1f}), lowest {metrics['min_body_height']:.4f} m"
            f"{f', fails: {reason}' if reason else ', safe'}"
        )
