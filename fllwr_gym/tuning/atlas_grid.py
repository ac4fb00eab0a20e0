"""The grids of descent conditions an atlas spans: :class:`AtlasGrid` (the FLLWR: vertical speed ×
horizontal speed × payload) and :class:`ImpedanceGrid` (001's lander: release velocity × gravity × ground
stiffness), each naming its cells, their neighbours and their studies."""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from typing import Any

from fllwr_gym.fllwr.params import PAPER_CASES, DescentConditions
from fllwr_gym.impedance_leg.params import COMET_GRAVITY, ImpedanceConditions
from fllwr_gym.param_sets import conditions_to_dict
from fllwr_gym.registry import get_system

__all__ = ["AtlasGrid", "Cell", "Grid", "ImpedanceGrid", "grid_type"]

Cell = tuple[int, int, int]


@dataclass(frozen=True)
class AtlasGrid:
    """Descent conditions ``base`` with vertical velocity, horizontal velocity and payload on a grid."""

    vertical: tuple[float, ...] = (-1.5, -2.1, -2.7)
    horizontal: tuple[float, ...] = (0.0, 0.4)
    payload: tuple[float, ...] = (100.0, 140.0)
    base: DescentConditions = field(default_factory=lambda: PAPER_CASES["vertical"])

    def __post_init__(self) -> None:
        for name in ("vertical", "horizontal", "payload"):
            values = tuple(float(v) for v in getattr(self, name))
            if not values or len(set(values)) != len(values):
                raise ValueError(f"AtlasGrid.{name} must hold distinct values, got {values}")
            object.__setattr__(self, name, values)
        for cell in self.cells():
            self.conditions(cell)  # validates every grid point

    @property
    def shape(self) -> tuple[int, int, int]:
        return len(self.vertical), len(self.horizontal), len(self.payload)

    def cells(self) -> list[Cell]:
        """All cells, payload outermost, vertical speed innermost (the order the atlas runs them)."""
        return [
            (i, j, k)
            for k in range(self.shape[2])
            for j in range(self.shape[1])
            for i in range(self.shape[0])
        ]

    def conditions(self, cell: Cell) -> DescentConditions:
        i, j, k = cell
        return dataclasses.replace(
            self.base,
            vertical_velocity=self.vertical[i],
            horizontal_velocity=self.horizontal[j],
            payload=self.payload[k],
        )

    def neighbours(self, cell: Cell) -> list[Cell]:
        out = []
        for axis, step in itertools.product(range(3), (-1, 1)):
            other = list(cell)
            other[axis] += step
            if 0 <= other[axis] < self.shape[axis]:
                out.append((other[0], other[1], other[2]))
        return out

    def study_name(self, prefix: str, cell: Cell) -> str:
        c = self.conditions(cell)
        return f"{prefix}/vz={c.vertical_velocity:+.2f}/vx={c.horizontal_velocity:+.2f}/m={c.payload:g}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "vertical": list(self.vertical),
            "horizontal": list(self.horizontal),
            "payload": list(self.payload),
            "base": conditions_to_dict(self.base),
        }

    system = "fllwr"
    labels = {  # noqa: RUF012 (read-only)
        "vertical_velocity": "descent speed |v_z| [m/s]",
        "horizontal_velocity": "v_x [m/s]",
        "payload": "payload [kg]",
    }

    def axis_values(self) -> dict[str, tuple[float, ...]]:
        """The grid's values per condition field (the system's ``axes``)."""
        return {
            "vertical_velocity": self.vertical,
            "horizontal_velocity": self.horizontal,
            "payload": self.payload,
        }

    def cell_values(self, cell: Cell) -> dict[str, float]:
        return get_system(self.system).tuning.axis_values(self.conditions(cell))


_IMPEDANCE_CONDITIONS = ImpedanceConditions()
"""001's descent (Sec. 5), whose ground stiffness is the impedance grid's default."""


@dataclass(frozen=True)
class ImpedanceGrid:
    """001's descent conditions ``base`` with release velocity, gravity and ground stiffness on a grid
    (the atlas of the impedance systems; the interface of :class:`AtlasGrid`)."""

    velocity: tuple[float, ...] = (-0.2, -0.4, -0.8, -1.2, -1.6)
    gravity: tuple[float, ...] = (COMET_GRAVITY,)
    ground_stiffness: tuple[float, ...] = (_IMPEDANCE_CONDITIONS.ground_stiffness,)
    base: Any = None
    system: str = "impedance-leg"
    labels = {  # noqa: RUF012 (read-only)
        "velocity": "release speed |ẏ_b0| [m/s]",
        "gravity": "g [m/s²]",
        "ground_stiffness": "ground K [N/m]",
    }

    def __post_init__(self) -> None:
        if grid_type(self.system) is not ImpedanceGrid:
            raise ValueError(
                f"ImpedanceGrid grids ImpedanceConditions; system {self.system!r} lands other conditions "
                "(use AtlasGrid)"
            )
        if self.base is None:
            object.__setattr__(self, "base", get_system(self.system).default_conditions())
        for name in ("velocity", "gravity", "ground_stiffness"):
            values = tuple(float(v) for v in getattr(self, name))
            if not values or len(set(values)) != len(values):
                raise ValueError(f"ImpedanceGrid.{name} must hold distinct values, got {values}")
            object.__setattr__(self, name, values)
        for cell in self.cells():
            self.conditions(cell)  # validates every grid point

    @property
    def shape(self) -> tuple[int, int, int]:
        return len(self.velocity), len(self.gravity), len(self.ground_stiffness)

    cells = AtlasGrid.cells
    neighbours = AtlasGrid.neighbours
    cell_values = AtlasGrid.cell_values

    def axis_values(self) -> dict[str, tuple[float, ...]]:
        return {"velocity": self.velocity, "gravity": self.gravity, "ground_stiffness": self.ground_stiffness}

    def conditions(self, cell: Cell) -> Any:
        values = {axis: self.axis_values()[axis][i] for axis, i in zip(self.axis_values(), cell, strict=True)}
        return get_system(self.system).tuning.with_axes(self.base, values)

    def study_name(self, prefix: str, cell: Cell) -> str:
        v = self.cell_values(cell)
        return f"{prefix}/v={v['velocity']:+.2f}/g={v['gravity']:g}/K={v['ground_stiffness']:g}"

    def to_dict(self) -> dict[str, Any]:
        return {
            **{axis: list(values) for axis, values in self.axis_values().items()},
            "base": get_system(self.system).forms.conditions_to_dict(self.base),
            "system": self.system,
        }


Grid = AtlasGrid | ImpedanceGrid


def grid_type(system: str) -> type[AtlasGrid] | type[ImpedanceGrid]:
    """The grid class for the atlas of ``system`` (a registered name): the one that grids the type of
    conditions the system lands."""
    conditions = type(get_system(system).default_conditions())
    grids: dict[type, type[AtlasGrid] | type[ImpedanceGrid]] = {
        DescentConditions: AtlasGrid,
        ImpedanceConditions: ImpedanceGrid,
    }
    if conditions not in grids:
        raise ValueError(f"no atlas grid for {system!r}, which lands {conditions.__name__}")
    return grids[conditions]
