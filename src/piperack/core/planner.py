"""Offline E-E path planning of Section 5 (Algorithm 1): grid map, navigation function, shortcutting.

Everything lives in the sagittal plane, as 2-vectors (y, z) of W, at the constant x of the E-E.

- Obstacles (:class:`Circle`, :class:`Rectangle`) are the TRUE shapes (pipe surfaces, supports); the
  planner keeps the E-E farther than ``inflation`` = robot radius + safety margin from each of them.
- Grid map (Algorithm 1, lines 1-14): a cell is blocked if any point of the closed cell is within
  ``inflation`` of an obstacle (not just its centre), so a free cell is clear everywhere.
- Navigation function (lines 15-23): breadth-first wavefront from the goal cell, potential +1 per ring,
  4- or 8-connected.  8-connected moves may not cut a blocked corner, so any two consecutive cells of a
  path span a free convex region (a 1x2 or 2x2 block) and the raw path is collision-free as a polyline.
- Descent (lines 24-28): from the start cell to a neighbour of potential - 1 until the goal: it cannot
  stop in a local minimum, because every reached cell except the goal has such a neighbour.
- Shortcutting: drop a waypoint whenever the segment that skips it is collision-free against the
  inflated obstacles (exact segment distances, not the grid), until nothing changes.

Errors are :class:`PlanningError`, whose message names the point, where it is and why.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Literal, Sequence, Union

import numpy as np

from piperack.core.config import InfeasibleError

Vec2 = tuple[float, float]

UNREACHED = -1
BLOCKED = -2


class PlanningError(InfeasibleError):
    """No collision-free path: the message says which point, where, and why."""


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    denom = float(ab @ ab)
    u = 0.0 if denom == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / denom))
    return float(np.linalg.norm(p - (a + u * ab)))


@dataclass(frozen=True)
class Circle:
    """A circular obstacle (a pipe's cross-section): centre (y, z) in W and radius [m]."""

    center: Vec2
    radius: float
    name: str = 'circle'

    def distance(self, p: np.ndarray) -> float:
        """Distance from point p (y, z) to the surface; negative inside [m]."""
        return float(np.linalg.norm(np.asarray(p, dtype=float) - self.center)) - self.radius

    def segment_distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """Smallest distance from segment a-b to the surface (negative if it enters) [m]."""
        return _point_segment_distance(np.asarray(self.center, dtype=float), a, b) - self.radius

    def cell_distance(self, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """Distance from each closed cell [lower, upper] (arrays (..., 2)) to the surface [m]."""
        c = np.asarray(self.center, dtype=float)
        nearest = np.clip(c, lower, upper)
        return np.linalg.norm(nearest - c, axis=-1) - self.radius

    def as_dict(self, inflation: float) -> dict:
        """The obstacle as JSON-able values (plan.json), with its radius inflated by ``inflation``."""
        return {'name': self.name, 'shape': 'circle', 'center': list(self.center),
                'radius': self.radius, 'inflated_radius': self.radius + inflation}


@dataclass(frozen=True)
class Rectangle:
    """An axis-aligned rectangular obstacle (a rack beam or support): corners (y, z) in W [m]."""

    lower: Vec2
    upper: Vec2
    name: str = 'rectangle'

    def __post_init__(self) -> None:
        if not (self.lower[0] < self.upper[0] and self.lower[1] < self.upper[1]):
            raise ValueError(f'rectangle "{self.name}": lower {self.lower} must be below upper {self.upper}')

    def distance(self, p: np.ndarray) -> float:
        """Distance from point p (y, z) to the rectangle (0 inside) [m]."""
        p = np.asarray(p, dtype=float)
        gap = np.maximum(np.maximum(np.asarray(self.lower) - p, p - np.asarray(self.upper)), 0.0)
        return float(np.linalg.norm(gap))

    def _crosses(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether segment a-b meets the closed rectangle (Liang-Barsky)."""
        u0, u1 = 0.0, 1.0
        d = b - a
        for k in range(2):
            if d[k] == 0.0:
                if a[k] < self.lower[k] or a[k] > self.upper[k]:
                    return False
                continue
            t_lo = (self.lower[k] - a[k]) / d[k]
            t_hi = (self.upper[k] - a[k]) / d[k]
            u0, u1 = max(u0, min(t_lo, t_hi)), min(u1, max(t_lo, t_hi))
            if u0 > u1:
                return False
        return True

    def segment_distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """Smallest distance from segment a-b to the rectangle (0 if it meets it) [m]."""
        if self._crosses(a, b):
            return 0.0
        (y0, z0), (y1, z1) = self.lower, self.upper
        corners = [np.array(c, dtype=float) for c in ((y0, z0), (y1, z0), (y1, z1), (y0, z1))]
        return min([self.distance(a), self.distance(b)]
                   + [_point_segment_distance(c, a, b) for c in corners])

    def cell_distance(self, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """Distance [m] from the rectangle to each cell box [lower, upper] (0 where they overlap)."""
        gap = np.maximum(np.maximum(np.asarray(self.lower) - upper, lower - np.asarray(self.upper)), 0.0)
        return np.linalg.norm(gap, axis=-1)

    def as_dict(self, inflation: float) -> dict:
        """The obstacle as JSON-able values (plan.json), with the inflation used."""
        return {'name': self.name, 'shape': 'rectangle', 'lower': list(self.lower),
                'upper': list(self.upper), 'inflation': inflation}


Obstacle = Union[Circle, Rectangle]


# ---- configuration (the ``planner`` section of planner_node) ---------------------------------------

@dataclass(frozen=True)
class GridConfig:
    """The sagittal grid: lower corner (y, z) in W, size (along y, along z) and cell size [m]."""

    origin: Vec2 = (-2.2, 1.3)
    size: Vec2 = (2.0, 2.0)
    resolution: float = 0.05
    connectivity: int = 4

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        if self.resolution <= 0.0:
            raise ValueError(f'grid.resolution: must be > 0, got {self.resolution}')
        if min(self.size) < self.resolution:
            raise ValueError(f'grid.size: must be at least one cell, got {self.size}')
        if self.connectivity not in (4, 8):
            raise ValueError(f'grid.connectivity: must be 4 or 8, got {self.connectivity}')

    @property
    def shape(self) -> tuple[int, int]:
        """Number of cells (along y, along z)."""
        return (int(round(self.size[0] / self.resolution)), int(round(self.size[1] / self.resolution)))


@dataclass(frozen=True)
class ObstacleConfig:
    """One extra obstacle, as a named sub-map of ``extra_obstacles``.

    ROS parameters have no lists of maps.  ``circle`` uses ``center`` and ``radius``; ``rectangle`` uses
    ``lower`` and ``upper``.
    """

    shape: Literal['circle', 'rectangle']
    center: Vec2 = (0.0, 0.0)
    radius: float = 0.0
    lower: Vec2 = (0.0, 0.0)
    upper: Vec2 = (0.0, 0.0)

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        if self.shape == 'circle' and self.radius <= 0.0:
            raise ValueError(f'radius: a circle needs radius > 0, got {self.radius}')
        if self.shape == 'rectangle' and not (self.lower[0] < self.upper[0] and self.lower[1] < self.upper[1]):
            raise ValueError(f'lower/upper: a rectangle needs lower < upper, got {self.lower}, {self.upper}')

    def obstacle(self, name: str) -> Obstacle:
        """The obstacle this parameter block describes, named ``name``."""
        if self.shape == 'circle':
            return Circle(self.center, self.radius, name)
        return Rectangle(self.lower, self.upper, name)


@dataclass(frozen=True)
class PlannerConfig:
    """Grid and obstacle parameters of Algorithm 1; inflation = robot_radius + safety_margin [m]."""

    grid: GridConfig = GridConfig()
    robot_radius: float = 0.0275
    safety_margin: float = 0.01
    extra_obstacles: dict[str, ObstacleConfig] = field(default_factory=dict)

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        if self.robot_radius < 0.0 or self.safety_margin < 0.0:
            raise ValueError(f'robot_radius and safety_margin must be >= 0, got '
                             f'{self.robot_radius}, {self.safety_margin}')

    @property
    def inflation(self) -> float:
        """How far the obstacles are inflated [m]: robot radius plus safety margin."""
        return self.robot_radius + self.safety_margin

    def obstacles(self) -> list[Obstacle]:
        """The extra obstacles, sorted by name (the pipes are added by the scenario)."""
        return [spec.obstacle(name) for name, spec in sorted(self.extra_obstacles.items())]


# ---- grid map and navigation function ------------------------------------------------------------

@dataclass(frozen=True)
class GridMap:
    """Cells (i along y, j along z) of the sagittal plane and which of them are blocked."""

    origin: np.ndarray       # (y, z) of the lower corner of cell (0, 0) in W [m]
    resolution: float        # cell size [m]
    blocked: np.ndarray      # (n_y, n_z) bool

    @property
    def shape(self) -> tuple[int, int]:
        """Number of cells along y and z."""
        return self.blocked.shape

    def cell_of(self, p: np.ndarray) -> tuple[int, int] | None:
        """The cell containing p (cells are closed on the grid's outer border), None outside."""
        k = np.floor((np.asarray(p, dtype=float) - self.origin) / self.resolution).astype(int)
        top = (np.asarray(p, dtype=float) - self.origin) / self.resolution
        for axis in range(2):
            if k[axis] == self.shape[axis] and math.isclose(top[axis], self.shape[axis]):
                k[axis] -= 1
        if np.any(k < 0) or np.any(k >= np.array(self.shape)):
            return None
        return int(k[0]), int(k[1])

    def center(self, cell: tuple[int, int]) -> np.ndarray:
        """Centre (y, z) [m] of ``cell``."""
        return self.origin + (np.asarray(cell, dtype=float) + 0.5) * self.resolution

    def bounds(self) -> tuple[Vec2, Vec2]:
        """Lower and upper corners (y, z) [m] of the grid."""
        upper = self.origin + np.array(self.shape) * self.resolution
        return (float(self.origin[0]), float(self.origin[1])), (float(upper[0]), float(upper[1]))


def build_grid_map(grid: GridConfig, obstacles: Sequence[Obstacle], inflation: float) -> GridMap:
    """Algorithm 1, lines 1-14: block every cell that touches an obstacle inflated by ``inflation``."""
    n_y, n_z = grid.shape
    origin = np.asarray(grid.origin, dtype=float)
    i, j = np.meshgrid(np.arange(n_y), np.arange(n_z), indexing='ij')
    lower = origin + np.stack([i, j], axis=-1) * grid.resolution
    upper = lower + grid.resolution
    blocked = np.zeros((n_y, n_z), dtype=bool)
    for obstacle in obstacles:
        blocked |= obstacle.cell_distance(lower, upper) <= inflation
    return GridMap(origin, grid.resolution, blocked)


_STEPS_4 = ((1, 0), (-1, 0), (0, 1), (0, -1))
_STEPS_8 = _STEPS_4 + ((1, 1), (1, -1), (-1, 1), (-1, -1))


def neighbours(grid: GridMap, cell: tuple[int, int], connectivity: int) -> list[tuple[int, int]]:
    """Free adjacent cells; diagonal moves only when both cells they pass between are free."""
    n_y, n_z = grid.shape
    out = []
    for di, dj in (_STEPS_4 if connectivity == 4 else _STEPS_8):
        a, b = cell[0] + di, cell[1] + dj
        if not (0 <= a < n_y and 0 <= b < n_z) or grid.blocked[a, b]:
            continue
        if di and dj and (grid.blocked[cell[0] + di, cell[1]] or grid.blocked[cell[0], cell[1] + dj]):
            continue
        out.append((a, b))
    return out


def wavefront(grid: GridMap, goal: tuple[int, int], connectivity: int) -> np.ndarray:
    """Algorithm 1, lines 15-23: the navigation function's integer potential.

    0 at ``goal``, +1 per ring; BLOCKED for obstacle cells and UNREACHED for free cells with no
    connection to the goal.
    """
    potential = np.full(grid.shape, UNREACHED, dtype=int)
    potential[grid.blocked] = BLOCKED
    potential[goal] = 0
    queue = deque([goal])
    while queue:
        cell = queue.popleft()
        for nxt in neighbours(grid, cell, connectivity):
            if potential[nxt] == UNREACHED:
                potential[nxt] = potential[cell] + 1
                queue.append(nxt)
    return potential


def descend(grid: GridMap, potential: np.ndarray, start: tuple[int, int], connectivity: int
            ) -> list[tuple[int, int]]:
    """Algorithm 1, lines 24-28: cells from ``start`` to the goal along potential - 1 steps."""
    path = [start]
    while potential[path[-1]] > 0:
        here = path[-1]
        path.append(next(c for c in neighbours(grid, here, connectivity)
                         if potential[c] == potential[here] - 1))
    return path


# ---- shortcutting --------------------------------------------------------------------------------

def segment_clearance(a: np.ndarray, b: np.ndarray, obstacles: Sequence[Obstacle]) -> float:
    """Smallest distance from segment a-b to any true obstacle surface [m] (inf without obstacles)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return min((o.segment_distance(a, b) for o in obstacles), default=math.inf)


def shortcut(points: Sequence[np.ndarray], obstacles: Sequence[Obstacle], inflation: float
             ) -> list[np.ndarray]:
    """Shortcut the path: remove every waypoint whose skip-segment stays clear of all obstacles.

    Clear: farther than ``inflation``; sweeping until a sweep removes nothing.  Endpoints are kept; the
    result is never longer than the input (triangle inequality).
    """
    path = [np.asarray(p, dtype=float) for p in points]
    changed = True
    while changed:
        changed = False
        k = 1
        while k < len(path) - 1:
            if segment_clearance(path[k - 1], path[k + 1], obstacles) > inflation:
                del path[k]
                changed = True
            else:
                k += 1
    return path


def polyline_length(points: Sequence[np.ndarray]) -> float:
    """Length [m] of the polyline through ``points``."""
    return float(sum(np.linalg.norm(np.asarray(b) - np.asarray(a)) for a, b in zip(points, points[1:])))


# ---- the whole of Algorithm 1 --------------------------------------------------------------------

@dataclass(frozen=True)
class PlannedPath:
    """Result of :func:`plan_path`: the grid, its potential, the raw cell path and the simplified one."""

    grid: GridMap
    potential: np.ndarray
    cells: tuple[tuple[int, int], ...]
    raw: tuple[np.ndarray, ...]        # start, centres of the intermediate cells, goal (y, z) in W
    waypoints: tuple[np.ndarray, ...]  # after shortcutting, (y, z) in W
    obstacles: tuple[Obstacle, ...]
    inflation: float
    connectivity: int


def _describe(label: str, p: np.ndarray) -> str:
    return f'{label} point (y={p[0]:.4f}, z={p[1]:.4f}) m'


def _check_point(label: str, p: np.ndarray, grid: GridMap, obstacles: Sequence[Obstacle],
                 inflation: float) -> tuple[int, int]:
    cell = grid.cell_of(p)
    if cell is None:
        (y0, z0), (y1, z1) = grid.bounds()
        raise PlanningError(f'{_describe(label, p)} is outside the grid y in [{y0:.3f}, {y1:.3f}], '
                            f'z in [{z0:.3f}, {z1:.3f}] m')
    for o in obstacles:
        d = o.distance(p)
        if d <= inflation:
            raise PlanningError(f'{_describe(label, p)} is inside obstacle "{o.name}" inflated by '
                                f'{inflation:.4f} m (distance to its surface {d:.4f} m)')
    if grid.blocked[cell]:
        c = grid.center(cell)
        raise PlanningError(f'{_describe(label, p)} lies in blocked cell {cell} (centre y={c[0]:.4f}, '
                            f'z={c[1]:.4f}): part of the cell is within {inflation:.4f} m of an obstacle; '
                            f'move the point or refine the grid')
    return cell


def plan_path(start: Vec2 | np.ndarray, goal: Vec2 | np.ndarray, config: PlannerConfig,
              obstacles: Sequence[Obstacle]) -> PlannedPath:
    """Algorithm 1 plus shortcutting, from ``start`` to ``goal`` ((y, z) in W, m).

    ``obstacles`` are the true shapes (the scenario's pipes and ``config.extra_obstacles``); they are
    inflated by ``config.inflation``.  Raises PlanningError if an endpoint is outside the grid, inside an
    inflated obstacle or in a blocked cell, or if no free connection joins them.
    """
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    inflation = config.inflation
    grid = build_grid_map(config.grid, obstacles, inflation)
    start_cell = _check_point('start', start, grid, obstacles, inflation)
    goal_cell = _check_point('goal', goal, grid, obstacles, inflation)
    conn = config.grid.connectivity
    potential = wavefront(grid, goal_cell, conn)
    if potential[start_cell] == UNREACHED:
        raise PlanningError(f'no path: {_describe("start", start)} (cell {start_cell}) has no '
                            f'{conn}-connected chain of free cells to {_describe("goal", goal)} '
                            f'(cell {goal_cell}); the inflated obstacles separate them')
    cells = descend(grid, potential, start_cell, conn)
    raw = [start] + [grid.center(c) for c in cells[1:-1]] + [goal]
    if len(cells) == 1:
        raw = [start, goal]
    waypoints = shortcut(raw, obstacles, inflation)
    return PlannedPath(grid, potential, tuple(cells), tuple(raw), tuple(waypoints), tuple(obstacles),
                       inflation, conn)
