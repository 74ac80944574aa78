import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from service.core.smoothing import polyline_length, shorten

coord = st.floats(0.05, 0.55)
pt = st.tuples(coord, coord, coord).map(np.array)


@given(pt, st.lists(pt, min_size=1, max_size=4), pt, st.floats(0.01, 100.0))
def test_shortening_never_lengthens_and_keeps_the_ends(start, wps, goal, weight):
    w = np.array(wps)
    q = shorten(start, w, goal, weight)
    assert q.shape == w.shape
    before = polyline_length(np.vstack([start, w, goal]))
    after = polyline_length(np.vstack([start, q, goal]))
    assert after <= before + 1e-9
    # the KKT solution satisfies its optimality condition: gradient zero at interior knots
    full = np.vstack([start, q, goal])
    grad = 2 * (2 * full[1:-1] - full[:-2] - full[2:]) + 2 * weight * (q - w)
    np.testing.assert_allclose(grad, 0.0, atol=1e-8)


def test_weight_walks_from_the_proposal_to_the_straight_line():
    start, goal = np.array([0.1, 0.1, 0.5]), np.array([0.5, 0.4, 0.3])
    w = np.array([[0.5, 0.3, 0.3]])
    near = shorten(start, w, goal, 1e6)
    far = shorten(start, w, goal, 1e-9)
    np.testing.assert_allclose(near, w, atol=1e-5)
    np.testing.assert_allclose(far[0], (start + goal) / 2, atol=1e-6)


def test_no_waypoints():
    assert shorten(np.zeros(3), np.zeros((0, 3)), np.ones(3), 1.0).shape == (0, 3)
    assert polyline_length(np.array([[0, 0, 0], [3, 4, 0]])) == pytest.approx(5.0)
