"""Exact search planner: the shortest collision-free tool path on a fine lattice.

The workspace box is covered by a lattice four times finer than the grid (0.025 m for the
default grid), kept half a lattice pitch inside the box faces. Lattice nodes farther than
``clearance + margin`` from the envelope are free; an edge of the 26-neighbourhood is kept
when its whole segment is that far (exact segment-capsule distances, only computed for
edges the Lipschitz bound cannot clear). Start and goal join the lattice through visible
segments to nearby free nodes. A* (compiled; node distances and edge checks made lazily,
for what it reaches only) gives the shortest lattice path, and greedy string pulling with
exact visibility reduces it to its turning points. The path is complete at the lattice
resolution, so a blockage of the coarse grid never yields a false "no path".
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from .envelope import Envelope
from .geometry import FloatArray, kernel_array, point_capsules_min, segment_capsules_min
from .grid import Grid

LATTICE_DIVISIONS = 4  # lattice pitch = grid pitch / LATTICE_DIVISIONS [-]
SEARCH_MARGIN = 0.01  # extra clearance of the searched path, room for smoothing [m]
CONNECT_RADIUS_PITCHES = 2.5  # start and goal join lattice nodes within this many pitches [-]


@dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class Lattice:
    """Nodes (n, 3) [m] of the search lattice, in C order over its ``counts`` (3,) per axis; its ``pitch`` [m].

    Its edges join each node to its 26 neighbours, those inside the lattice.
    """

    nodes: FloatArray
    pitch: float
    counts: np.ndarray


@lru_cache(maxsize=8)
def build_lattice(grid: Grid) -> Lattice:
    """The search lattice of ``grid`` (cached: built once per grid geometry)."""
    pitch = grid.pitch / LATTICE_DIVISIONS
    counts = np.rint((grid.box_hi - grid.box_lo) / pitch).astype(np.int64)  # nodes per axis
    axes = [grid.box_lo[d] + pitch * (0.5 + np.arange(counts[d])) for d in range(3)]
    nodes = np.ascontiguousarray(np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3))
    return Lattice(nodes, pitch, counts)


@dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class SearchResult:
    """Turning points between start and goal (k, 3) [m], or ``None`` when no path exists."""

    waypoints: FloatArray | None
    length: float  # length of the polyline start-waypoints-goal [m], inf without a path
    reason: str


def _required(d_a: FloatArray | float, d_b: FloatArray | float, clearance: float, margin: float) -> FloatArray:
    """Clearance a segment must keep: clearance + margin, or less near an end that is itself closer."""
    return np.asarray(np.maximum(clearance, np.minimum(clearance + margin, np.minimum(d_a, d_b))))


def search_path(
    start: FloatArray,
    goal: FloatArray,
    envelope: Envelope,
    clearance: float,
    grid: Grid,
    margin: float = SEARCH_MARGIN,
) -> SearchResult:
    """The shortest path from ``start`` to ``goal`` [m] keeping ``clearance`` (+ ``margin``) [m]."""
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    d_start = float(envelope.distance(start))
    d_goal = float(envelope.distance(goal))
    if min(d_start, d_goal) < clearance:
        return SearchResult(None, np.inf, "start or goal inside the inflated envelope")
    if envelope.segment_distance(start, goal) >= _required(d_start, d_goal, clearance, margin):
        return SearchResult(np.zeros((0, 3)), float(np.linalg.norm(goal - start)), "direct")

    chain = lattice_path(start, goal, envelope, clearance, grid, margin)
    if chain is None:
        return SearchResult(None, np.inf, "no safe path at the lattice resolution")
    pts = string_pull(chain[0], chain[1], envelope, clearance, margin)
    total = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    return SearchResult(pts[1:-1], total, "search")


def lattice_path(start: FloatArray, goal: FloatArray, envelope: Envelope, clearance: float, grid: Grid,
                 margin: float = SEARCH_MARGIN) -> tuple[FloatArray, FloatArray] | None:
    """The shortest lattice path start, nodes..., goal [m] and each point's distance to the envelope [m], or None.

    The graph of the module docstring, searched by A* (``_astar``) with the node distances and
    edge checks made lazily; ``start`` and ``goal`` keep ``clearance`` (``search_path`` checks).
    """
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    d_start = float(envelope.distance(start))
    d_goal = float(envelope.distance(goal))
    lat = build_lattice(grid)
    need = clearance + margin
    n = len(lat.nodes)
    d_node = np.full(n, np.nan)  # the lazy A* fills in the nodes it reaches
    # Start (node n) and goal (node n + 1) join free nodes they can see.
    radius = CONNECT_RADIUS_PITCHES * lat.pitch
    joins = []
    for p, dp in ((start, d_start), (goal, d_goal)):
        near = np.flatnonzero(np.linalg.norm(lat.nodes - p, axis=1) <= radius)
        d_near = envelope.distance(lat.nodes[near])
        d_node[near] = d_near
        near, d_near = near[d_near >= need], d_near[d_near >= need]
        seg_d = envelope.segment_distance(np.broadcast_to(p, (len(near), 3)), lat.nodes[near])
        near = near[seg_d >= _required(np.full(len(near), dp), d_near, clearance, margin)]
        joins.append((near.astype(np.int64), np.linalg.norm(lat.nodes[near] - p, axis=1)))
    goal_join = np.full(n, np.inf)
    goal_join[joins[1][0]] = joins[1][1]
    c = [kernel_array(x) for x in (goal, envelope.a, envelope.b, envelope.radius)]
    pred = _astar(lat.nodes, lat.counts, lat.pitch, d_node, need, joins[0][0], joins[0][1], goal_join, *c)
    if pred[n + 1] < 0:
        return None
    chain = [n + 1]
    while chain[-1] != n:
        chain.append(int(pred[chain[-1]]))
    chain.reverse()
    all_nodes = np.vstack([lat.nodes, start, goal])
    all_d = np.concatenate([d_node, [d_start, d_goal]])
    return all_nodes[chain], all_d[chain]


@njit("int64[:](float64[:, :], int64[:], float64, float64[:], float64, int64[:], float64[:], float64[:], float64[:], "
      "float64[:, :], float64[:, :], float64[:])", cache=True)  # typed: compiled at import, or loaded from the cache
def _astar(nodes, counts, pitch, d_node, need, start_join, start_w, goal_join, goal, a, b, r):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202, PLR0913, E501
    """A* over the lattice from node n (the start) to node n + 1 (the goal): the predecessors (n + 2,), -1 if none.

    The graph is the one the module describes (``counts`` nodes per axis, in C order). A node
    is free when ``d_node`` (NaN: not yet computed, then computed here) is at least ``need``;
    a 26-neighbour edge between free nodes is kept when ``min(d) - length / 2 >= need`` or its
    exact segment distance is. The start joins ``start_join`` (weights ``start_w``); a node
    joins the goal where ``goal_join`` is finite. Node distances and edge checks are made only
    for what the search reaches; the straight-line distance to the goal (consistent: edge
    weights are their lengths) guides it, so the path is as short as Dijkstra's on the whole graph.
    """
    n = nodes.shape[0]
    nx, ny, nz = counts[0], counts[1], counts[2]
    g = np.full(n + 2, np.inf)
    pred = np.full(n + 2, -1, dtype=np.int64)
    closed = np.zeros(n + 2, dtype=np.bool_)
    heap = [(0.0, n)]
    g[n] = 0.0
    while heap:
        _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = True
        if u == n + 1:
            break
        if u == n:
            for k in range(start_join.shape[0]):
                v = start_join[k]
                if start_w[k] < g[v]:
                    g[v] = start_w[k]
                    pred[v] = n
                    h = np.sqrt(np.sum((nodes[v] - goal) ** 2))
                    heapq.heappush(heap, (g[v] + h, v))
            continue
        if goal_join[u] < np.inf and g[u] + goal_join[u] < g[n + 1]:
            g[n + 1] = g[u] + goal_join[u]
            pred[n + 1] = u
            heapq.heappush(heap, (g[n + 1], n + 1))
        iz = u % nz
        iy = (u // nz) % ny
        ix = u // (ny * nz)
        du = d_node[u]
        for ox in range(-1, 2):
            jx = ix + ox
            if jx < 0 or jx >= nx:
                continue
            for oy in range(-1, 2):
                jy = iy + oy
                if jy < 0 or jy >= ny:
                    continue
                for oz in range(-1, 2):
                    jz = iz + oz
                    if jz < 0 or jz >= nz or (ox == 0 and oy == 0 and oz == 0):
                        continue
                    v = (jx * ny + jy) * nz + jz
                    if closed[v]:
                        continue
                    if np.isnan(d_node[v]):
                        d_node[v] = point_capsules_min(nodes[v, 0], nodes[v, 1], nodes[v, 2], a, b, r)
                    dv = d_node[v]
                    if dv < need:
                        continue
                    length = pitch * np.sqrt(ox * ox + oy * oy + oz * oz)
                    w = g[u] + length
                    if w >= g[v]:
                        continue
                    if min(du, dv) - 0.5 * length < need and segment_capsules_min(
                            nodes[u, 0], nodes[u, 1], nodes[u, 2], nodes[v, 0], nodes[v, 1], nodes[v, 2],
                            a, b, r) < need:
                        continue
                    g[v] = w
                    pred[v] = u
                    h = np.sqrt(np.sum((nodes[v] - goal) ** 2))
                    heapq.heappush(heap, (w + h, v))
    return pred


def string_pull(
    path: FloatArray, path_d: FloatArray, envelope: Envelope, clearance: float, margin: float
) -> FloatArray:
    """Greedy shortcutting of a feasible polyline: from each kept point, jump to the farthest visible one."""
    out = [0]
    i = 0
    last = len(path) - 1
    while i < last:
        cand = np.arange(last, i, -1)
        seg_d = envelope.segment_distance(np.broadcast_to(path[i], (len(cand), 3)), path[cand])
        ok = seg_d >= _required(np.full(len(cand), path_d[i]), path_d[cand], clearance, margin)
        # The next lattice point is always visible (it was an edge); take the farthest that is.
        j = int(cand[np.argmax(ok)]) if np.any(ok) else i + 1
        out.append(j)
        i = j
    return np.asarray(path[out])
