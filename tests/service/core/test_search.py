from itertools import product

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from service.core.envelope import Envelope, build_envelope
from service.core.grid import DEFAULT_GRID
from service.core.search import SEARCH_MARGIN, _required, build_lattice, lattice_path, search_path
from service.core.smoothing import polyline_length

# An operator reaching down into the middle of the cell with both hands.
WALL = {"head": [0.3, 0.3, 0.62], "left_wrist": [0.3, 0.32, 0.2], "right_wrist": [0.3, 0.28, 0.2]}


def test_lattice_is_finer_than_the_grid_and_inside_the_box():
    lat = build_lattice(DEFAULT_GRID)
    assert lat.pitch == pytest.approx(0.025)
    assert len(lat.nodes) == 20**3
    assert lat.nodes.min() > DEFAULT_GRID.box_lo[0] and lat.nodes.max() < DEFAULT_GRID.box_hi[0]
    assert tuple(lat.counts) == (20, 20, 20)
    np.testing.assert_allclose(lat.nodes[1] - lat.nodes[0], [0.0, 0.0, 0.025])  # C order: z fastest


def _dijkstra_length(start, goal, envelope, clearance, grid, margin=SEARCH_MARGIN):
    """The oracle: the module's graph built whole (every node distance, every edge) and scipy's Dijkstra on it."""
    lat = build_lattice(grid)
    index = np.arange(len(lat.nodes)).reshape(tuple(lat.counts))
    need = clearance + margin
    d = envelope.distance(lat.nodes)
    rows, cols, weights = [], [], []
    for o in (o for o in product((-1, 0, 1), repeat=3) if o > (0, 0, 0)):
        src = tuple(slice(max(0, -k), c - max(0, k)) for k, c in zip(o, lat.counts, strict=True))
        dst = tuple(slice(max(0, k), c - max(0, -k)) for k, c in zip(o, lat.counts, strict=True))
        i, j = index[src].ravel(), index[dst].ravel()
        ok = (d[i] >= need) & (d[j] >= need)
        ok[ok] = envelope.segment_distance(lat.nodes[i[ok]], lat.nodes[j[ok]]) >= need
        rows.append(i[ok])
        cols.append(j[ok])
        weights.append(np.full(ok.sum(), lat.pitch * np.linalg.norm(o)))
    n = len(lat.nodes)
    for k, p in enumerate((start, goal)):
        near = np.flatnonzero((np.linalg.norm(lat.nodes - p, axis=1) <= 2.5 * lat.pitch) & (d >= need))
        seen = envelope.segment_distance(np.broadcast_to(p, (len(near), 3)), lat.nodes[near]) >= _required(
            np.full(len(near), envelope.distance(p)), d[near], clearance, margin)
        rows.append(np.full(seen.sum(), n + k))
        cols.append(near[seen])
        weights.append(np.linalg.norm(lat.nodes[near[seen]] - p, axis=1))
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n + 2, n + 2))
    return dijkstra(graph.tocsr(), directed=False, indices=n)[n + 1]


def test_the_lazy_search_finds_paths_as_short_as_dijkstra_on_the_whole_graph():
    """Random operators, starts and goals: A*'s lattice path is as long as the oracle's shortest (or both have none)."""
    rng = np.random.default_rng(3)
    found = 0
    for _ in range(25):
        head = rng.uniform([0.0, 0.0, 0.55], [0.6, 0.6, 0.62])
        person = build_envelope({"head": head, "left_wrist": rng.uniform(0.0, 0.6, 3),
                                 "right_wrist": rng.uniform(0.0, 0.6, 3)})
        start, goal = rng.uniform(0.02, 0.58, 3), rng.uniform(0.02, 0.58, 3)
        clearance = float(rng.uniform(0.02, 0.12))
        if min(person.distance(start), person.distance(goal)) < clearance:
            continue
        chain = lattice_path(start, goal, person, clearance, DEFAULT_GRID)
        oracle = _dijkstra_length(start, goal, person, clearance, DEFAULT_GRID)
        if chain is None:
            assert not np.isfinite(oracle)
            continue
        found += 1
        np.testing.assert_allclose(polyline_length(chain[0]), oracle, rtol=1e-9)
        np.testing.assert_allclose(chain[1], person.distance(chain[0]))  # each point's distance, as computed
        legs = person.segment_distance(chain[0][:-1], chain[0][1:])
        assert legs[1:-1].min(initial=np.inf) >= clearance + SEARCH_MARGIN - 1e-12  # the lattice legs: the margin too
    assert found >= 10
    # and a goal in a corner pocket that a ball closes off: neither finds a path
    c = np.array([[0.45, 0.45, 0.45]])
    ball = Envelope(c, c.copy(), np.array([0.17]), ("ball",))
    start, goal = np.array([0.1, 0.1, 0.1]), np.array([0.59, 0.59, 0.59])
    assert ball.distance(goal) >= 0.05
    assert lattice_path(start, goal, ball, 0.05, DEFAULT_GRID) is None
    assert not np.isfinite(_dijkstra_length(start, goal, ball, 0.05, DEFAULT_GRID))
    assert search_path(start, goal, ball, 0.05, DEFAULT_GRID).reason == "no safe path at the lattice resolution"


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
