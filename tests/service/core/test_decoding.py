import numpy as np
import pytest

from service.core.decoding import SINGLE_ALTERNATIVES, decode, order_for_goal
from service.core.grid import DEFAULT_GRID


def _scores(cells_values):
    s = np.full(DEFAULT_GRID.size, -1.0)
    for ijk, v in cells_values.items():
        s[DEFAULT_GRID.flat_index(ijk)] = v
    return s


def test_paper_decoding_orders_the_last_waypoint_nearest_the_goal():
    goal = np.array([0.5, 0.4, 0.3])
    s = _scores({(1, 1, 3): 0.9, (5, 3, 3): 0.8, (3, 2, 3): 0.2})
    first = decode(s, goal, DEFAULT_GRID)[0]
    np.testing.assert_allclose(first, [[0.1, 0.1, 0.3], [0.3, 0.2, 0.3], [0.5, 0.3, 0.3]])
    d = np.linalg.norm(first - goal, axis=1)
    assert np.all(np.diff(d) < 0)


def test_alternatives_are_ranked_and_distinct():
    goal = np.array([0.5, 0.5, 0.5])
    s = _scores({(2, 2, 2): 0.7, (3, 3, 3): -0.2, (4, 4, 4): -0.4})
    cands = decode(s, goal, DEFAULT_GRID)
    keys = [tuple(map(tuple, np.round(c, 6))) for c in cands]
    assert len(keys) == len(set(keys))
    np.testing.assert_allclose(cands[0], [[0.2, 0.2, 0.2]])  # the positive cell
    # then the next best cells alone (the best alone is the first choice again), in score order
    singles = cands[1:SINGLE_ALTERNATIVES]
    assert all(len(c) == 1 for c in singles)
    np.testing.assert_allclose(singles[0], [[0.3, 0.3, 0.3]])
    np.testing.assert_allclose(singles[1], [[0.4, 0.4, 0.4]])
    two, three = cands[SINGLE_ALTERNATIVES], cands[SINGLE_ALTERNATIVES + 1]
    assert len(two) == 2 and len(three) == 3  # then the best two, three by score
    np.testing.assert_allclose(two[-1], [0.3, 0.3, 0.3])


def test_no_positive_cell_proposes_the_direct_path_first():
    cands = decode(np.full(DEFAULT_GRID.size, -0.9), np.array([0.3, 0.3, 0.3]), DEFAULT_GRID)
    assert cands[0].shape == (0, 3)
    assert all(len(c) >= 1 for c in cands[1:])


def test_wrong_number_of_outputs_is_an_error():
    with pytest.raises(ValueError, match="scores: expected 125 outputs"):
        decode(np.zeros(124), np.zeros(3), DEFAULT_GRID)


def test_order_for_goal_is_stable():
    pts = np.array([[0.1, 0.1, 0.1], [0.2, 0.2, 0.2]])
    np.testing.assert_allclose(order_for_goal(pts, np.array([0.1, 0.1, 0.1])), pts[::-1])


def test_a_larger_grid_gets_the_same_share_of_its_cells_as_single_alternatives():
    from service.core.decoding import single_alternatives
    from service.core.grid import DEFAULT_GRID, Grid

    assert single_alternatives(DEFAULT_GRID) == SINGLE_ALTERNATIVES == 6
    wide = Grid((8, 6, 5), 0.1, (-0.15, -0.15, 0.0))
    assert single_alternatives(wide) == 12
    scores = np.linspace(-0.9, -0.6, wide.size)  # no cell above 0: the first choice is the direct path
    cands = decode(scores, np.array([0.3, 0.3, 0.3]), wide)
    assert sum(len(c) == 1 for c in cands) == 12  # twelve single cells, then the pairs and the loose set
