import numpy as np

from service.core.cellpath import cell_path
from service.core.envelope import build_envelope
from service.core.grid import DEFAULT_GRID
from service.core.pipeline import PlanProblem, realise

REACH = {"head": [0.3, 0.3, 0.62], "left_wrist": [0.3, 0.32, 0.2], "right_wrist": [0.3, 0.28, 0.2]}


def test_clear_cell_needs_no_waypoint():
    p = cell_path(np.array([0.1, 0.1, 0.1]), np.array([0.5, 0.5, 0.5]), build_envelope(None), 0.05, DEFAULT_GRID)
    assert p is not None and p.cells == ()


def test_blocked_move_gets_the_fewest_cells_and_they_realise():
    env = build_envelope(REACH)
    start, goal = np.array([0.1, 0.3, 0.2]), np.array([0.5, 0.3, 0.2])
    p = cell_path(start, goal, env, 0.05, DEFAULT_GRID)
    assert p is not None and len(p.cells) >= 1
    pts = np.vstack([start, [DEFAULT_GRID.centre(c) for c in p.cells], goal])
    assert env.segment_distance(pts[:-1], pts[1:]).min() >= 0.05
    assert realise(PlanProblem(start, goal, env), pts[1:-1]) is not None
    # fewest: no single clear cell exists when the label has two or more
    if len(p.cells) >= 2:
        for c in DEFAULT_GRID.centres:
            legs = env.segment_distance(np.array([start, c]), np.array([c, goal]))
            assert legs.min() < 0.055


def test_start_in_envelope_has_no_label():
    env = build_envelope(REACH)
    assert cell_path(np.array([0.3, 0.3, 0.2]), np.array([0.5, 0.3, 0.2]), env, 0.05, DEFAULT_GRID) is None
