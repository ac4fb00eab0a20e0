"""The ground a landing meets, as one surface: a tilted plane, a step under each foot, and seeded rocks.

:class:`Terrain` is built from a :class:`~fllwr_gym.fllwr.params.DescentConditions` and is the single
statement of the ground: :meth:`Terrain.apply` writes it into the MuJoCo model (whose contacts then realise
it), and :meth:`Terrain.height_and_normal` / :meth:`Terrain.vertical_gap` answer, for any point, where the
ground is and which way it faces. The start placement and every height metric use these; the tests
check them against MuJoCo's own contacts on each kind of terrain.

The pieces, in the level world frame of the landing (the first touchdown is planned over the origin):

- **Plane.** Through the origin, tilted by ``slope`` about the horizontal axis perpendicular to
  ``slope_direction`` so that it falls towards ``slope_direction`` (measured from +x about +z).
- **Steps.** Under each foot with a non-zero ``foot_offsets[i]``, a box aligned with the plane whose top
  face is the plane raised by that height (vertically), :data:`STEP_HALF_SIZE` across, centred on the
  foot's Table 1 position.
- **Rocks.** ``rock_density`` rocks per m² (a Poisson count) over the square of half side
  :data:`ROCK_FIELD_HALF` around the origin, at uniform random positions drawn from ``terrain_seed``,
  each a sphere half-buried in the plane (centre on the plane) whose diameter is ``rock_size`` times a
  uniform factor in :data:`ROCK_SIZE_SPREAD`. Rocks overlap neither each other nor a step: every rock
  drawn is placed (a field denser than :data:`MAX_ROCK_COVERAGE`, or a rock that finds no room, is
  refused with a ``ValueError`` naming the values, never thinned silently).

Why rocks are spheres and not a MuJoCo height field (``hfield``): the height field's collision with a
sphere is a union of triangular prisms, one contact per prism the sphere touches. Measured on a flat
height field of 4 cm cells (a 45 kg sphere of 5 cm radius at rest, this file's ground law): 4 to 6
contacts, contact normals tilted up to 15.5° from the vertical, and a rest penetration of 1.0-2.7 mm
instead of the 6.1 mm of K_g p = W, i.e. the ground 2-6 times stiffer depending on where the foot
stands. Each sphere-sphere or sphere-plane contact is one contact that realises ``F = K_g p + B_g ṗ``
exactly (``tests/test_physics.py``), so the rough ground keeps the paper's ground law everywhere.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fllwr_gym.fllwr.params import TABLE1_TIPTOES
from fllwr_gym.kernels import jit

if TYPE_CHECKING:
    from fllwr_gym.fllwr.params import DescentConditions

__all__ = [
    "HIDDEN_Z",
    "MAX_ROCK_COVERAGE",
    "ROCK_FIELD_HALF",
    "ROCK_SIZE_SPREAD",
    "ROCK_SLOTS",
    "STEP_HALF_SIZE",
    "Terrain",
]

STEP_HALF_SIZE = (0.30, 0.30, 0.20)
"""Half extents of the box under each foot that raises its ground (``foot_offsets``) [m] (assumed: wider
than any foot slip seen, 14 mm, and deeper than the highest step, 0.3 m, so its sides stay buried)."""
ROCK_FIELD_HALF = 1.2
"""Half side of the square around the touchdown point that holds the rocks [m] (assumed: the tiptoes
stand at ±0.788 m (000 Table 1), plus the widest rock and the feet's slip)."""
ROCK_SIZE_SPREAD = (0.5, 1.5)
"""Each rock's diameter is ``rock_size`` times a uniform factor in this range [-] (assumed)."""
ROCK_SLOTS = 96
"""Most rocks one terrain holds; a draw of more keeps the first ones (assumed: 1.7 × the mean count at
the highest admissible density, 10 rocks/m² over 5.76 m²)."""
HIDDEN_Z = -10.0
"""Where an unused step waits, out of every foot's reach [m]."""
MAX_ROCK_COVERAGE = 0.5
"""Largest admissible mean share of the rock field the rocks cover, rock_density × π E[r²] [-] (assumed:
just below 0.547, the jamming limit of discs placed one by one at random without overlap (Feder,
J. Theor. Biol. 87, 1980), where the last rocks find no room; a denser field of large rocks is refused,
as 10 rocks/m² of 0.4 m, 1.36, whose draw placed 36.5 of 58.7 rocks on average before: measured over
30 seeds)."""
_PLACEMENT_TRIES = 2000
"""Draws per rock before a rock that keeps overlapping its neighbours (or a step) is refused
(``ValueError``) [-] (assumed: near :data:`MAX_ROCK_COVERAGE` a draw lands in free room a few times
in a hundred, so a rock finds room within 2000 draws but for ~1e-18; the draws of a field that needed
no more than the 20 of before are unchanged)."""


def _plane_rotation(slope: float, direction: float) -> np.ndarray:
    """Rotation whose third column is the plane's normal (the plane frame's x axis points downhill)."""
    c, s = math.cos(slope), math.sin(slope)
    cd, sd = math.cos(direction), math.sin(direction)
    downhill = np.array([c * cd, c * sd, -s])
    across = np.array([-sd, cd, 0.0])
    normal = np.cross(downhill, across)
    return np.column_stack([downhill, across, normal])


LOOP_FIELDS = [
    ("terrain_rotation", np.float64, (3, 3)),  # Terrain.rotation (its third column: the plane's normal)
    ("step_tops", np.float64, (4,)),
    ("step_centres", np.float64, (4, 3)),
    ("rocks", np.float64, (ROCK_SLOTS, 4)),
    ("rock_count", np.int64),
]
"""The terrain's fields in the compiled loop's configuration (:meth:`Terrain.fill` writes them), which
the stop checks and the outcome-decided stop read through the kernels below."""


@dataclass(frozen=True, eq=False)
class Terrain:
    """The ground of one landing (see the module docstring); build it with :meth:`from_conditions`."""

    slope: float
    slope_direction: float
    step_tops: np.ndarray  # (4,) height of each foot's step above the plane [m]; 0 = no step
    step_xy: np.ndarray  # (4, 2) where each step is centred (the plane point below it) [m]
    rocks: np.ndarray  # (n, 4) centre x, y, z and radius of each rock [m]

    @staticmethod
    def from_conditions(conditions: DescentConditions) -> Terrain:
        return Terrain.build(*Terrain.fields_of(conditions))

    @staticmethod
    def fields_of(conditions: DescentConditions) -> tuple:
        """The conditions' terrain fields, in :meth:`build`'s order (hashable: a cache key)."""
        c = conditions
        return (
            c.slope,
            c.slope_direction,
            tuple(c.foot_offsets),
            c.rock_density,
            c.rock_size,
            c.terrain_seed,
        )

    @staticmethod
    def build(
        slope: float,
        slope_direction: float,
        foot_offsets: tuple[float, ...],
        rock_density: float,
        rock_size: float,
        terrain_seed: int,
    ) -> Terrain:
        """The terrain of these ``DescentConditions`` fields (cached: same fields, same object)."""
        return _terrain(slope, slope_direction, tuple(foot_offsets), rock_density, rock_size, terrain_seed)

    # --- geometry --------------------------------------------------------------------------------------

    @functools.cached_property
    def rotation(self) -> np.ndarray:
        """The plane frame: columns downhill, across, normal."""
        return _plane_rotation(self.slope, self.slope_direction)

    @property
    def normal(self) -> np.ndarray:
        return self.rotation[:, 2]

    def plane_height(self, xy: np.ndarray) -> np.ndarray:
        n = self.normal
        xy = np.asarray(xy, dtype=float)
        return -(n[0] * xy[..., 0] + n[1] * xy[..., 1]) / n[2]

    def fill(self, c: np.void) -> None:
        """Write the terrain into the :data:`LOOP_FIELDS` of the loop configuration ``c`` (one record)."""
        c["terrain_rotation"] = self.rotation
        c["step_tops"] = self.step_tops
        c["step_centres"] = self.step_centres()
        c["rock_count"] = len(self.rocks)
        c["rocks"][: len(self.rocks)] = self.rocks

    def step_centres(self) -> np.ndarray:
        """(4, 3) centre of each step's top face (on the raised plane)."""
        z = self.plane_height(self.step_xy) + self.step_tops
        return np.column_stack([self.step_xy, z])

    def height_and_normal(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ground height [m] and outward unit normal under each point ``xy`` (..., 2): the highest of
        the plane, the steps' top faces and the rocks' upper halves."""
        return self._ground(xy, normals=True)

    def height(self, xy: np.ndarray) -> np.ndarray:
        """The ground height of :meth:`height_and_normal` alone (its normals not computed)."""
        return self._ground(xy, normals=False)[0]

    def height_above(self, points: np.ndarray) -> np.ndarray:
        """How far each point (``(..., 3)``, e.g. the body origin over a landing) lies above the ground
        straight below it [m] (:meth:`height` at its x, y)."""
        points = np.asarray(points, dtype=float)
        return points[..., 2] - self.height(points[..., :2])

    def _ground(self, xy: np.ndarray, normals: bool) -> tuple[np.ndarray, np.ndarray | None]:
        xy = np.asarray(xy, dtype=float)
        shape = xy.shape[:-1]
        flat = xy.reshape(-1, 2)
        plane = self.plane_height(flat)
        heights = plane
        normal = np.broadcast_to(self.normal, (flat.shape[0], 3)).copy() if normals else None
        rotation = self.rotation
        for top, centre in zip(self.step_tops, self.step_centres(), strict=True):
            if top <= 0.0:
                continue
            z = plane + top
            points = np.column_stack([flat, z]) - centre
            local = points @ rotation
            inside = (np.abs(local[:, 0]) <= STEP_HALF_SIZE[0]) & (np.abs(local[:, 1]) <= STEP_HALF_SIZE[1])
            higher = inside & (z > heights)
            heights = np.where(higher, z, heights)
        for x, y, zc, radius in self.rocks:
            rho2 = (flat[:, 0] - x) ** 2 + (flat[:, 1] - y) ** 2
            inside = rho2 < radius * radius
            z = zc + np.sqrt(np.where(inside, radius * radius - rho2, 0.0))
            higher = inside & (z > heights)
            heights = np.where(higher, z, heights)
            if normals:
                rock_normal = np.column_stack([flat[:, 0] - x, flat[:, 1] - y, z - zc]) / radius
                normal = np.where(higher[:, None], rock_normal, normal)
        return heights.reshape(shape), normal.reshape(*shape, 3) if normals else None

    def vertical_gap(self, centres: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """How far each sphere (``centres`` (n, 3), ``radius`` [m]) must move straight down to touch the
        ground: gap [m] (negative if it already penetrates), contact point (n, 3) and ground normal (n, 3)
        there. Steps are met on their top face (feet start over the step centres, far from its edges)."""
        centres = np.atleast_2d(np.asarray(centres, dtype=float))
        n = self.normal
        gaps = (centres @ n - radius) / n[2]
        points = centres - gaps[:, None] * np.array([0.0, 0.0, 1.0]) - radius * n
        normals = np.broadcast_to(n, centres.shape).copy()
        rotation = self.rotation
        for top, centre in zip(self.step_tops, self.step_centres(), strict=True):
            if top <= 0.0:
                continue
            gap = ((centres - centre) @ n - radius) / n[2]
            point = centres - gap[:, None] * np.array([0.0, 0.0, 1.0]) - radius * n
            local = (point - centre) @ rotation
            inside = (np.abs(local[:, 0]) <= STEP_HALF_SIZE[0]) & (np.abs(local[:, 1]) <= STEP_HALF_SIZE[1])
            first = inside & (gap < gaps)
            gaps = np.where(first, gap, gaps)
            points = np.where(first[:, None], point, points)
        for x, y, zc, rock_radius in self.rocks:
            reach = radius + rock_radius
            rho2 = (centres[:, 0] - x) ** 2 + (centres[:, 1] - y) ** 2
            hit = rho2 < reach * reach
            gap = centres[:, 2] - zc - np.sqrt(np.where(hit, reach * reach - rho2, 0.0))
            first = hit & (gap < gaps)
            touching = centres - gap[:, None] * np.array([0.0, 0.0, 1.0])
            rock_normal = (touching - np.array([x, y, zc])) / reach
            gaps = np.where(first, gap, gaps)
            points = np.where(first[:, None], touching - radius * rock_normal, points)
            normals = np.where(first[:, None], rock_normal, normals)
        return gaps, points, normals


@functools.lru_cache(maxsize=256)
def _terrain(
    slope: float,
    slope_direction: float,
    foot_offsets: tuple[float, ...],
    rock_density: float,
    rock_size: float,
    seed: int,
) -> Terrain:
    rotation = _plane_rotation(slope, slope_direction)
    step_xy = TABLE1_TIPTOES[:, :2].copy()
    step_tops = np.array(foot_offsets, dtype=float)
    rocks = _draw_rocks(rotation, step_xy, step_tops, rock_density, rock_size, seed)
    terrain = Terrain(slope, slope_direction, step_tops, step_xy, rocks)
    for array in (step_xy, step_tops, rocks):
        array.setflags(write=False)
    return terrain


def _draw_rocks(
    rotation: np.ndarray,
    step_xy: np.ndarray,
    step_tops: np.ndarray,
    density: float,
    size: float,
    seed: int,
) -> np.ndarray:
    """Rocks (n, 4) of a Poisson process over the rock field, from ``seed`` alone (same seed, same rocks)."""
    if density <= 0.0:
        return np.zeros((0, 4))
    spread_low, spread_high = ROCK_SIZE_SPREAD
    mean_square_radius = (
        (0.5 * size) ** 2 * (spread_high**3 - spread_low**3) / (3.0 * (spread_high - spread_low))
    )
    coverage = density * math.pi * mean_square_radius
    if coverage > MAX_ROCK_COVERAGE:
        most = MAX_ROCK_COVERAGE / (math.pi * mean_square_radius)
        raise ValueError(
            f"DescentConditions.rock_density = {density!r} /m² of rock_size = {size!r} m rocks would cover "
            f"{coverage:.2f} of the ground, more than MAX_ROCK_COVERAGE = {MAX_ROCK_COVERAGE:g} (there is no "
            f"room for them without overlap); use rock_density <= {most:.3g} /m² for this size"
        )
    rng = np.random.default_rng(seed)
    area = (2.0 * ROCK_FIELD_HALF) ** 2
    count = min(int(rng.poisson(density * area)), ROCK_SLOTS)
    n = rotation[:, 2]
    steps = [(xy, top) for xy, top in zip(step_xy, step_tops, strict=True) if top > 0.0]
    rocks: list[tuple[float, float, float, float]] = []
    for placed in range(count):
        for _ in range(_PLACEMENT_TRIES):
            x, y = rng.uniform(-ROCK_FIELD_HALF, ROCK_FIELD_HALF, 2)
            radius = 0.5 * size * rng.uniform(*ROCK_SIZE_SPREAD)
            if any((x - a) ** 2 + (y - b) ** 2 < (radius + r) ** 2 for a, b, _, r in rocks):
                continue
            if any(
                abs(x - xy[0]) < STEP_HALF_SIZE[0] + radius and abs(y - xy[1]) < STEP_HALF_SIZE[1] + radius
                for xy, _ in steps
            ):
                continue
            z = -(n[0] * x + n[1] * y) / n[2]
            rocks.append((float(x), float(y), float(z), float(radius)))
            break
        else:
            raise ValueError(
                f"DescentConditions.rock_density = {density!r} /m² of rock_size = {size!r} m rocks "
                f"(terrain_seed = {seed!r}): rock {placed + 1} of {count} found no room without overlapping "
                f"another rock or a step in {_PLACEMENT_TRIES} draws; lower rock_density or rock_size"
            )
    return np.array(rocks, dtype=float).reshape(-1, 4)


# --- the terrain in the compiled loop (its configuration's LOOP_FIELDS) -----------------------------


@jit
def _plane_height(r: np.ndarray, x: float, y: float) -> float:
    return -(r[0, 2] * x + r[1, 2] * y) / r[2, 2]


@jit
def terrain_height(lc, x: float, y: float) -> float:
    """The ground's height under ``(x, y)`` [m] from the terrain in the loop configuration ``lc``
    (:data:`LOOP_FIELDS`, :meth:`Terrain.fill`): the highest of the plane, the steps' top faces and the
    rocks' upper halves (as :meth:`Terrain.height`, the metrics' ground)."""
    r = lc.terrain_rotation
    plane = _plane_height(r, x, y)
    height = plane
    for i in range(4):
        top = lc.step_tops[i]
        if top <= 0.0:
            continue
        z = plane + top
        p0, p1, p2 = x - lc.step_centres[i, 0], y - lc.step_centres[i, 1], z - lc.step_centres[i, 2]
        along = p0 * r[0, 0] + p1 * r[1, 0] + p2 * r[2, 0]
        across = p0 * r[0, 1] + p1 * r[1, 1] + p2 * r[2, 1]
        if abs(along) <= STEP_HALF_SIZE[0] and abs(across) <= STEP_HALF_SIZE[1] and z > height:
            height = z
    for i in range(lc.rock_count):
        rx, ry, rz, radius = lc.rocks[i, 0], lc.rocks[i, 1], lc.rocks[i, 2], lc.rocks[i, 3]
        rho2 = (x - rx) ** 2 + (y - ry) ** 2
        if rho2 < radius * radius:
            z = rz + math.sqrt(radius * radius - rho2)
            if z > height:
                height = z
    return height


@jit
def _segment_distance(px: float, py: float, x0: float, y0: float, x1: float, y1: float) -> float:
    """Distance from the point ``(px, py)`` to the segment from ``(x0, y0)`` to ``(x1, y1)``."""
    dx, dy = x1 - x0, y1 - y0
    length2 = dx * dx + dy * dy
    u = 0.0 if length2 == 0.0 else min(max(((px - x0) * dx + (py - y0) * dy) / length2, 0.0), 1.0)
    return math.hypot(px - x0 - u * dx, py - y0 - u * dy)


@jit
def perch(lc, foot_pos: np.ndarray) -> float:
    """How far the highest foot stands above the lowest one, each over the ground plane under it [m]: a
    foot on a rock's flank may still slide off it, and the body sink by as much."""
    r = lc.terrain_rotation
    high, low = -math.inf, math.inf
    for leg in range(4):
        x, y, z = foot_pos[3 * leg], foot_pos[3 * leg + 1], foot_pos[3 * leg + 2]
        above = z - _plane_height(r, x, y)
        high, low = max(high, above), min(low, above)
    return high - low


@jit
def terrain_height_bound(lc, x0: float, y0: float, x1: float, y1: float, radius: float) -> float:
    """An upper bound of the ground's height [m] anywhere within ``radius`` of the segment from
    ``(x0, y0)`` to ``(x1, y1)``: the plane at the higher end raised by its slope over ``radius``; a step
    whose face may reach the region, raised by its top; each rock's highest point over the region."""
    r = lc.terrain_rotation
    grade = math.sqrt(r[0, 2] ** 2 + r[1, 2] ** 2) / r[2, 2]
    plane = max(_plane_height(r, x0, y0), _plane_height(r, x1, y1)) + grade * radius
    height = plane
    half_diagonal = math.hypot(STEP_HALF_SIZE[0], STEP_HALF_SIZE[1])
    for i in range(4):
        top = lc.step_tops[i]
        cx, cy = lc.step_centres[i, 0], lc.step_centres[i, 1]
        if top > 0.0 and _segment_distance(cx, cy, x0, y0, x1, y1) <= radius + half_diagonal:
            height = max(height, plane + top)
    for i in range(lc.rock_count):
        rx, ry, rz, rock = lc.rocks[i, 0], lc.rocks[i, 1], lc.rocks[i, 2], lc.rocks[i, 3]
        gap = _segment_distance(rx, ry, x0, y0, x1, y1) - radius
        if gap < rock:
            g = max(gap, 0.0)
            height = max(height, rz + math.sqrt(rock * rock - g * g))
    return height


@jit
def above_plane(lc, x: float, y: float, z: float) -> float:
    """How far ``(x, y, z)`` lies above the ground plane along its normal [m] (negative: below)."""
    r = lc.terrain_rotation
    return r[0, 2] * x + r[1, 2] * y + r[2, 2] * z
