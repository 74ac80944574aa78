"""From the network's 125 outputs to ranked waypoint candidates (paper 5.1).

The paper's decoding: cells with an output above 0 are the waypoints, ordered so that the
last intermediate point is the one nearest the goal. The alternatives, tried in turn when
the first does not verify, are each of the best cells alone (``single_alternatives``: 6 on the
shipped 125-cell grid, the same share of a larger one), then
the best two and three cells by output (each set ordered the same way), then every cell
above a lower threshold. Each candidate is only a proposal: the pipeline realises and
verifies it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from .geometry import FloatArray
from .grid import Grid

WAYPOINT_THRESHOLD = 0.0  # an output above this marks a waypoint cell (targets are +1 / -1) [-]
LOOSE_THRESHOLD = -0.5  # the last alternative admits cells above this [-]
MAX_WAYPOINTS = 4  # candidates with more cells are not proposed [-]
SINGLE_ALTERNATIVES = 6  # best cells proposed one at a time after the first choice [-]
SHIPPED_CELLS = 125  # the grid SINGLE_ALTERNATIVES was set for (paper 4.2's 5x5x5) [-]


def single_alternatives(grid: Grid) -> int:
    """The best cells proposed one at a time on ``grid``: the shipped grid's share of its cells, never fewer.

    ``SINGLE_ALTERNATIVES`` of the shipped grid's 125, 12 of the 8x6x5 grid's 240 (measured there with its
    commissioned model, on 1,000 drawn scenarios: 98.8 % planned by the model alone against 98.1 % with 6).
    """
    return max(SINGLE_ALTERNATIVES, math.ceil(SINGLE_ALTERNATIVES * grid.size / SHIPPED_CELLS))


def order_for_goal(points: FloatArray, goal: FloatArray) -> FloatArray:
    """Waypoints [m] sorted by decreasing distance to the goal: the last is the nearest (paper 5.1)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    d = np.linalg.norm(pts - np.asarray(goal, dtype=float), axis=1)
    return np.asarray(pts[np.argsort(-d, kind="stable")])


def candidates(scores: FloatArray, goal: FloatArray, grid: Grid) -> Iterator[FloatArray]:
    """Ranked, distinct candidate waypoint sets (each (k, 3) [m]) from the network output (size,), lazily.

    The pipeline usually needs only the first; the others are built when it asks.
    Raises ``ValueError`` at once when ``scores`` has the wrong size.
    """
    s = np.asarray(scores, dtype=float).reshape(-1)
    if s.shape != (grid.size,):
        raise ValueError(f"scores: expected {grid.size} outputs, got {s.shape}")
    return _ranked(s, np.asarray(goal, dtype=float), grid)


def _ranked(s: FloatArray, goal: FloatArray, grid: Grid) -> Iterator[FloatArray]:
    seen: set[tuple[int, ...]] = set()
    yield from _distinct([np.flatnonzero(s > WAYPOINT_THRESHOLD)], seen, goal, grid)
    by_score = np.argsort(-s, kind="stable")
    sets = [by_score[k : k + 1] for k in range(single_alternatives(grid))]
    sets += [by_score[:k] for k in (2, 3)]
    sets.append(np.flatnonzero(s > LOOSE_THRESHOLD))
    yield from _distinct(sets, seen, goal, grid)


def _distinct(sets: list[np.ndarray], seen: set[tuple[int, ...]], goal: FloatArray, grid: Grid) -> Iterator[
    FloatArray
]:
    for cells in sets:
        key = tuple(sorted(int(c) for c in cells))
        if key in seen or len(key) > MAX_WAYPOINTS:
            continue
        seen.add(key)
        yield order_for_goal(grid.centres[list(key)], goal)


def decode(scores: FloatArray, goal: FloatArray, grid: Grid) -> list[FloatArray]:
    """All of ``candidates``, as a list."""
    return list(candidates(scores, goal, grid))
