import numpy as np
import pytest

from service.core.envelope import build_envelope
from service.core.grid import DEFAULT_GRID
from service.core.search import build_lattice, search_path
from service.core.smoothing import polyline_length

# An operator reaching down into the middle of the cell with both hands.
WALL = {"head": [0.3, 0.3, 0.62], "left_wrist": [0.3, 0.32, 0.2], "right_wrist": [0.3, 0.28, 0.2]}


def test_lattice_is_finer_than_the_grid_and_inside_the_box():
    lat = build_lattice(DEFAULT_GRID)
    assert lat.pitch == pytest.approx(0.025)
    assert len(lat.nodes) == 20**3
    assert lat.nodes.min() > DEFAULT_GRID.box_lo[0] and lat.nodes.max() < DEFAULT_GRID.box_hi[0]
    assert len(lat.edge_i) == len(lat.edge_j) == len(lat.edge_len)


def test_search_goes_around_and_every_leg_keeps_clearance():
    env = build_envelope(WALL)
    start, goal = np.array([0.1, 0.3, 0.2]), np.array([0.5, 0.3, 0.2])
    res = search_path(start, goal, env, 0.05, DEFAULT_GRID)
    assert res.waypoints is not None and len(res.waypoints) >= 1
    pts = np.vstack([start, res.waypoints, goal])
    legs = env.segment_distance(pts[:-1], pts[1:])
    assert legs.min() >= 0.05 - 1e-9
    assert res.length == pytest.approx(polyline_length(pts))
    assert res.length < 1.3 * (0.4 + 2 * 0.1)  # not a wild detour


def test_search_reports_no_path_when_the_goal_is_walled_in():
    # The goal sits in a pocket closed by head and both arms around it.
    env = build_envelope({"head": [0.5, 0.5, 0.5], "left_wrist": [0.5, 0.5, 0.5], "right_wrist": [0.5, 0.5, 0.5],
                          "left_shoulder": [0.5, 0.5, 0.5], "right_shoulder": [0.5, 0.5, 0.5]}, {"head": 0.2})
    res = search_path(np.array([0.1, 0.1, 0.1]), np.array([0.5, 0.5, 0.5]), env, 0.05, DEFAULT_GRID)
    assert res.waypoints is None


def test_direct_when_nothing_is_in_the_way():
    res = search_path(np.array([0.1, 0.1, 0.1]), np.array([0.5, 0.5, 0.5]), build_envelope(None), 0.05, DEFAULT_GRID)
    assert res.waypoints is not None and len(res.waypoints) == 0
