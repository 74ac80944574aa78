"""The fewest grid-cell waypoints that route the tool around the human: the network's label.

A visibility graph joins start, goal and every free cell centre of the grid with straight
segments that keep ``clearance + margin`` [m] from the envelope (exact segment-capsule
distances). The label is the path of fewest hops, then shortest length, found by Dijkstra
with a hop cost larger than any path in the box; ties are broken by scipy's deterministic
order. Such a polyline is always realisable: stopping at each waypoint follows it exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.sparse.csgraph import dijkstra

from .envelope import Envelope
from .geometry import FloatArray
from .grid import Grid

LABEL_MARGIN = 0.005  # extra clearance of labelled segments [m]
HOP_COST = 100.0  # cost of one more waypoint, above any path length in the cell [m]


@dataclass(frozen=True)
class CellPath:
    """Waypoint cells (1-based ijk, in path order) and the polyline length [m] through their centres."""

    cells: tuple[tuple[int, int, int], ...]
    length: float


@lru_cache(maxsize=8)
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    i, j = np.triu_indices(n, k=1)
    return i, j


def cell_path(
    start: FloatArray, goal: FloatArray, envelope: Envelope, clearance: float, grid: Grid,
    margin: float = LABEL_MARGIN,
) -> CellPath | None:
    """Fewest-waypoint, then shortest, collision-free polyline through cell centres; None if none exists."""
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    nodes = np.vstack([start, goal, grid.centres])  # 0 start, 1 goal, 2.. cells
    d_node = envelope.distance(nodes)
    need = clearance + margin
    usable = d_node >= need
    usable[:2] = d_node[:2] >= clearance
    idx = np.flatnonzero(usable)
    if len(idx) < 2 or idx[0] != 0 or idx[1] != 1:
        return None
    pi, pj = _pairs(len(idx))
    a, b = idx[pi], idx[pj]
    # Segments may come closer than clearance + margin only towards an end that is itself closer.
    required = np.maximum(clearance, np.minimum(need, np.minimum(d_node[a], d_node[b])))
    clear = envelope.segment_distance(nodes[a], nodes[b]) >= required
    a, b = a[clear], b[clear]
    lengths = np.linalg.norm(nodes[a] - nodes[b], axis=1)
    n = len(nodes)
    graph = np.zeros((n, n))
    w = HOP_COST + lengths
    graph[a, b] = w
    graph[b, a] = w
    dist, pred = dijkstra(graph, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        return None
    chain = [1]
    while chain[-1] != 0:
        chain.append(int(pred[chain[-1]]))
    chain.reverse()
    flat = [k - 2 for k in chain[1:-1]]
    cells = tuple(tuple(int(v) for v in np.unravel_index(f, grid.shape)) for f in flat)
    cells_1 = tuple((i + 1, j + 1, k + 1) for i, j, k in cells)
    pts = nodes[chain]
    return CellPath(cells_1, float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))))
