import numpy as np
import pytest

from service.core.envelope import build_envelope
from service.core.grid import DEFAULT_GRID, Grid


def test_paper_cell_numbering_and_box():
    g = DEFAULT_GRID
    assert g.size == 125
    assert g.cell_of(np.array([0.1, 0.1, 0.5])) == (1, 1, 5)
    np.testing.assert_allclose(g.centre((1, 1, 5)), [0.1, 0.1, 0.5])
    np.testing.assert_allclose(g.box_lo, [0.05] * 3)
    np.testing.assert_allclose(g.box_hi, [0.55] * 3)
    # flat order is C order over (i, j, k), k fastest
    assert g.flat_index((1, 1, 1)) == 0
    assert g.flat_index((1, 1, 2)) == 1
    assert g.flat_index((2, 1, 1)) == 25
    np.testing.assert_allclose(g.centres[g.flat_index((3, 4, 2))], [0.3, 0.4, 0.2])


def test_encoding_values():
    env = build_envelope({"head": [0.3, 0.3, 0.6], "left_wrist": [0.3, 0.4, 0.3], "right_wrist": [0.3, 0.2, 0.3]})
    x = DEFAULT_GRID.encode(np.array([0.1, 0.1, 0.5]), np.array([0.5, 0.4, 0.3]), env, 0.05)
    assert x[DEFAULT_GRID.flat_index((1, 1, 5))] == 0.5
    assert x[DEFAULT_GRID.flat_index((5, 4, 3))] == -0.5
    assert set(np.unique(x)) <= {-0.5, 0.0, 0.5, 1.0}
    # the whole arm marks cells, not only the keypoint cells
    blocked = {tuple(int(v) for v in np.rint(c / 0.1)) for c in DEFAULT_GRID.centres[x == 1.0]}
    assert (3, 3, 3) in blocked and (3, 3, 5) in blocked
    y = DEFAULT_GRID.encode_waypoints([(5, 3, 3)])
    assert y.sum() == -123.0 and y[DEFAULT_GRID.flat_index((5, 3, 3))] == 1.0


def test_configurable_geometry():
    g = Grid(shape=(4, 6, 3), pitch=0.05, origin=(1.0, 0.0, 0.0))
    assert g.size == 72
    np.testing.assert_allclose(g.box_lo, [1.025, 0.025, 0.025])
    np.testing.assert_allclose(g.box_hi, [1.225, 0.325, 0.175])
    assert g.contains(np.array([1.1, 0.3, 0.1])) and not g.contains(np.array([0.9, 0.1, 0.1]))
    with pytest.raises(ValueError, match="pitch"):
        Grid(pitch=0.0)
