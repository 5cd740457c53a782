"""Algorithm 1 (grid map, wavefront, descent), shortcutting and PlanningError."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy import ndimage

from piperack.core.planner import (
    BLOCKED,
    UNREACHED,
    Circle,
    GridConfig,
    ObstacleConfig,
    PlannerConfig,
    PlanningError,
    Rectangle,
    build_grid_map,
    descend,
    plan_path,
    polyline_length,
    segment_clearance,
    shortcut,
    wavefront,
)

PIPES = (Circle((-1.23, 2.0276), 0.1368, 'support_pipe'), Circle((-1.71, 2.0276), 0.1368, 'inspected_pipe'))
PAPER = PlannerConfig()


def dense_clearance(points, obstacles, step=1e-3) -> float:
    """Independent check: distance of densely sampled polyline points to the true surfaces."""
    best = np.inf
    for a, b in zip(points, points[1:]):
        a, b = np.asarray(a), np.asarray(b)
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        for u in np.linspace(0.0, 1.0, n):
            p = a + u * (b - a)
            best = min(best, min((o.distance(p) for o in obstacles), default=np.inf))
    return best


def test_a_cell_touched_only_at_its_corner_is_blocked():
    # Inflated circle reaches the corner (0.1, 0.1) of cell (0, 0) but not its centre (0.05, 0.05).
    c = Circle((0.17, 0.17), 0.05)
    grid = build_grid_map(GridConfig(origin=(0.0, 0.0), size=(0.3, 0.3), resolution=0.1), [c], 0.05)
    corner_distance = np.hypot(0.07, 0.07) - 0.05
    centre_distance = np.hypot(0.12, 0.12) - 0.05
    assert corner_distance < 0.05 < centre_distance
    assert grid.blocked[0, 0]
    far = build_grid_map(GridConfig(origin=(0.0, 0.0), size=(0.3, 0.3), resolution=0.1), [c], 0.045)
    assert not far.blocked[0, 0] and far.blocked[1, 1]


def test_rectangle_cells_blocked_by_gap_distance():
    r = Rectangle((0.2, 0.0), (0.3, 0.3))
    grid = build_grid_map(GridConfig(origin=(0.0, 0.0), size=(0.5, 0.3), resolution=0.1), [r], 0.05)
    assert grid.blocked[1:4, :].all()            # touching within 0.05 (cell 1 ends at y=0.2)
    assert not grid.blocked[0, :].any() and not grid.blocked[4, :].any()


@pytest.mark.parametrize('connectivity, metric', [(4, 1), (8, np.inf)])
def test_wavefront_is_ring_distance_on_a_free_grid(connectivity, metric):
    grid = build_grid_map(GridConfig(origin=(0.0, 0.0), size=(1.0, 0.7), resolution=0.1,
                                     connectivity=connectivity), [], 0.0)
    goal = (3, 2)
    pot = wavefront(grid, goal, connectivity)
    i, j = np.indices(grid.shape)
    d = np.stack([np.abs(i - goal[0]), np.abs(j - goal[1])])
    expected = d.sum(0) if metric == 1 else d.max(0)
    np.testing.assert_array_equal(pot, expected)


def test_descent_steps_down_one_per_cell_and_avoids_blocked_cells():
    cfg = PAPER
    grid = build_grid_map(cfg.grid, PIPES, cfg.inflation)
    goal = grid.cell_of(np.array([-1.71, 1.78]))
    pot = wavefront(grid, goal, 4)
    assert (pot[grid.blocked] == BLOCKED).all() and (pot[~grid.blocked] >= 0).all()
    cells = descend(grid, pot, grid.cell_of(np.array([-1.51, 2.37])), 4)
    values = [pot[c] for c in cells]
    assert values == list(range(values[0], -1, -1))
    assert not any(grid.blocked[c] for c in cells)
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in zip(cells, cells[1:]))


def test_paper_rack_goes_down_through_the_gap_in_three_waypoints():
    result = plan_path((-1.5085, 2.3700), (-1.71, 1.7808), PAPER, PIPES)
    assert len(result.waypoints) == 3      # as in the authors' run
    middle = result.waypoints[1]
    assert -1.71 < middle[0] < -1.23 and middle[1] < 2.0276 - 0.1368
    assert polyline_length(result.waypoints) <= polyline_length(result.raw)
    assert dense_clearance(result.waypoints, PIPES) > PAPER.inflation
    assert dense_clearance(result.raw, PIPES) > PAPER.inflation
    np.testing.assert_allclose(result.waypoints[0], (-1.5085, 2.3700))
    np.testing.assert_allclose(result.waypoints[-1], (-1.71, 1.7808))


def test_the_gap_is_open_for_any_grid_alignment():
    # Inflated gap 0.48 - 2 * 0.1743 = 0.1315 m > 2 cells: one free column whatever the offset.
    for shift in np.linspace(0.0, 0.05, 11):
        cfg = PlannerConfig(grid=GridConfig(origin=(-2.2 + shift, 1.3 + shift)))
        result = plan_path((-1.47, 2.40), (-1.47, 1.70), cfg, PIPES)
        assert len(result.waypoints) == 2     # straight down through the gap


def test_start_in_obstacle_names_point_position_and_obstacle():
    with pytest.raises(PlanningError, match=r'start point \(y=-1\.3000, z=2\.0276\).*inside obstacle '
                                            r'"support_pipe"'):
        plan_path((-1.30, 2.0276), (-1.71, 1.78), PAPER, PIPES)


def test_goal_outside_grid_raises():
    with pytest.raises(PlanningError, match=r'goal point \(y=-3\.0000, z=1\.7800\).*outside the grid'):
        plan_path((-1.51, 2.37), (-3.0, 1.78), PAPER, PIPES)


def test_start_in_blocked_cell_outside_inflation_raises():
    # Point just outside the inflated circle but its cell touches it.
    c = PIPES[0]
    p = np.array(c.center) + np.array([0.0, c.radius + PAPER.inflation + 0.002])
    with pytest.raises(PlanningError, match=r'start point.*blocked cell'):
        plan_path(p, (-1.71, 1.78), PAPER, PIPES)


def test_unreachable_goal_raises_no_path():
    wall = Rectangle((-2.3, 2.2), (-0.1, 2.25), 'wall')
    with pytest.raises(PlanningError, match=r'no path: start point .* goal point'):
        plan_path((-1.51, 2.37), (-1.71, 1.78), PAPER, PIPES + (wall,))


def test_shortcut_keeps_endpoints_and_blocked_corner():
    box = Rectangle((0.4, 0.0), (0.6, 0.6))
    pts = [np.array([0.0, 0.5]), np.array([0.0, 0.9]), np.array([1.0, 0.9]), np.array([1.0, 0.5])]
    out = shortcut(pts, [box], 0.05)
    # 0 -> 2 clears the box's corner (0.4, 0.6) by 0.0557 m; 0 -> 3 crosses the box.
    assert segment_clearance(pts[0], pts[2], [box]) == pytest.approx(0.06 / np.hypot(1.0, 0.4), abs=1e-9)
    assert segment_clearance(pts[0], pts[3], [box]) == 0.0
    assert [p.tolist() for p in out] == [pts[0].tolist(), pts[2].tolist(), pts[3].tolist()]
    assert dense_clearance(out, [box]) > 0.05
    assert polyline_length(out) <= polyline_length(pts)


def test_obstacle_config_builds_shapes():
    cfg = PlannerConfig(extra_obstacles={'b': ObstacleConfig('rectangle', lower=(0, 0), upper=(1, 1)),
                                         'a': ObstacleConfig('circle', center=(2, 2), radius=0.5)})
    obs = cfg.obstacles()
    assert [o.name for o in obs] == ['a', 'b']
    assert isinstance(obs[0], Circle) and isinstance(obs[1], Rectangle)
    with pytest.raises(ValueError):
        ObstacleConfig('circle').validate()


# ---- property-based ------------------------------------------------------------------------------

coord = st.floats(0.05, 0.95)
circles = st.lists(st.tuples(coord, coord, st.floats(0.03, 0.15)), min_size=3, max_size=10)
rects = st.lists(st.tuples(st.floats(0.0, 0.9), coord, st.floats(0.1, 1.0), st.floats(0.02, 0.08)),
                 min_size=1, max_size=4)
FIELD = GridConfig(origin=(0.0, 0.0), size=(1.0, 1.0), resolution=0.05)


def _field(cs, rs):
    return [Circle((y, z), r, f'c{k}') for k, (y, z, r) in enumerate(cs)] + \
        [Rectangle((y, z), (y + w, z + h), f'r{k}') for k, (y, z, w, h) in enumerate(rs)]


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(cs=circles, rs=rects, picks=st.tuples(st.integers(0, 10 ** 6), st.integers(0, 10 ** 6)),
       offsets=st.tuples(*[st.floats(-0.49, 0.49)] * 4), connectivity=st.sampled_from([4, 8]))
def test_random_fields_path_iff_free_connection_and_always_collision_free(cs, rs, picks, offsets,
                                                                          connectivity):
    obstacles = _field(cs, rs)
    cfg = PlannerConfig(grid=GridConfig(FIELD.origin, FIELD.size, FIELD.resolution, connectivity),
                        robot_radius=0.02, safety_margin=0.01)
    grid = build_grid_map(cfg.grid, obstacles, cfg.inflation)
    free = np.argwhere(~grid.blocked)
    assume(len(free) > 0)
    s_cell, g_cell = (tuple(free[k % len(free)]) for k in picks)
    # Any point of a free cell is a valid endpoint (the whole cell is clear of the inflated obstacles).
    start = grid.center(s_cell) + np.array(offsets[:2]) * grid.resolution
    goal = grid.center(g_cell) + np.array(offsets[2:]) * grid.resolution
    labels, _ = ndimage.label(~grid.blocked)   # 4-connected components of free cells
    connected4 = labels[s_cell] == labels[g_cell]
    try:
        result = plan_path(start, goal, cfg, obstacles)
    except PlanningError as exc:
        assert 'no path' in str(exc)
        assert not connected4
        return
    if connectivity == 4:
        assert connected4
    assert dense_clearance(result.waypoints, obstacles, step=2e-3) > cfg.inflation - 1e-9
    assert dense_clearance(result.raw, obstacles, step=2e-3) > cfg.inflation - 1e-9
    assert polyline_length(result.waypoints) <= polyline_length(result.raw) + 1e-12
    assert result.potential[s_cell] not in (UNREACHED, BLOCKED)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(a=st.tuples(st.floats(-1, 2), st.floats(-1, 2)), b=st.tuples(st.floats(-1, 2), st.floats(-1, 2)),
       r=st.tuples(coord, coord, st.floats(0.01, 0.5), st.floats(0.01, 0.5)))
def test_rectangle_segment_distance_matches_dense_sampling(a, b, r):
    rect = Rectangle((r[0], r[1]), (r[0] + r[2], r[1] + r[3]))
    a, b = np.array(a), np.array(b)
    exact = rect.segment_distance(a, b)
    sampled = min(rect.distance(a + u * (b - a)) for u in np.linspace(0, 1, 2001))
    assert exact <= sampled + 1e-12
    assert sampled - exact <= np.linalg.norm(b - a) / 2000 + 1e-9
