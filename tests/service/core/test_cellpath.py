import numpy as np
import pytest

from service.core.cellpath import BLOCK_RADIUS_FACTOR, centres, grid_path
from service.core.envelope import build_envelope
from service.core.geometry import point_segment_distance
from service.core.grid import DEFAULT_GRID as G
from service.core.pipeline import PlanProblem, realise

REACH = {"head": [0.3, 0.3, 0.62], "left_wrist": [0.3, 0.32, 0.2], "right_wrist": [0.3, 0.28, 0.2]}
RADIUS = BLOCK_RADIUS_FACTOR * G.pitch


def _grid(start, goal, obstacles=()):
    x = np.zeros(G.size)
    for c in obstacles:
        x[G.flat_index(c)] = 1.0
    x[G.flat_index(start)] = 0.5
    x[G.flat_index(goal)] = -0.5
    return x


def _clear(points, obstacle_centres):
    a, b = points[:-1, None, :], points[1:, None, :]
    return bool(np.all(point_segment_distance(obstacle_centres[None, :, :], a, b) >= RADIUS))


def test_empty_cell_needs_no_waypoint():
    p = grid_path(_grid((1, 1, 1), (5, 5, 5)), G)
    assert p is not None and p.cells == ()
    assert p.length == pytest.approx(np.sqrt(3) * 0.4)


def test_a_post_between_start_and_goal_is_passed_over_by_one_clear_cell():
    post = [(3, 3, k) for k in (1, 2, 3)]
    p = grid_path(_grid((1, 3, 2), (5, 3, 2), post), G)
    assert p is not None and len(p.cells) == 1
    pts = np.vstack([G.centre((1, 3, 2)), centres(G, p), G.centre((5, 3, 2))])
    obst = np.array([G.centre(c) for c in post])
    assert _clear(pts, obst)
    # brute force: no clear cell is shorter, and among equally short ones none is higher
    s, g = pts[0], pts[-1]
    best = None
    for c in G.centres:
        if _clear(np.array([s, c, g]), obst) and not any(np.allclose(c, o) for o in obst):
            key = (round(np.linalg.norm(c - s) + np.linalg.norm(g - c), 9), -c[2])
            best = key if best is None else min(best, key)
    assert best is not None
    assert best == (round(p.length, 9), -pts[1][2])


def test_two_waypoints_only_when_no_single_cell_is_clear():
    wall = [(3, j, k) for j in range(1, 6) for k in range(1, 5)]
    start, goal = (1, 3, 1), (5, 3, 1)
    p = grid_path(_grid(start, goal, wall), G)
    assert p is not None and len(p.cells) == 2
    obst = np.array([G.centre(c) for c in wall])
    s, g = G.centre(start), G.centre(goal)
    for c in G.centres:
        assert not _clear(np.array([s, c, g]), obst) or any(np.allclose(c, o) for o in obst)


def test_a_closed_wall_has_no_label():
    wall = [(3, j, k) for j in range(1, 6) for k in range(1, 6)]
    assert grid_path(_grid((1, 3, 1), (5, 3, 1), wall), G) is None


def test_the_label_of_an_operator_scene_realises_on_the_continuous_scene():
    env = build_envelope(REACH)
    start, goal = np.array([0.1, 0.3, 0.2]), np.array([0.5, 0.3, 0.2])
    p = grid_path(G.encode(start, goal, env, 0.05), G)
    assert p is not None and len(p.cells) >= 1
    assert realise(PlanProblem(start, goal, env), centres(G, p)) is not None


def test_a_grid_without_one_start_and_one_goal_is_an_error():
    with pytest.raises(ValueError, match="encoding"):
        grid_path(np.zeros(G.size), G)
