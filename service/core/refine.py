"""A proposed waypoint's place within its cell, fitted to the continuous scene.

The network proposes cells (paper 5.1), and the decoding puts each waypoint at its cell's
centre. The grid marks a cell as an obstacle only when its centre lies in the inflated
envelope, and the start and the goal need not stand at their centres, so a proposal that
is right on the grid can still pass too near the person on the continuous scene. Its
refinement keeps the proposal's cells and moves one waypoint at a time over a lattice
within its own cell (``CELL_LATTICE``: quarter-pitch steps, at most half a pitch from the
centre, so it stays in the cell the network chose); a proposal with no waypoint (the
direct move) gets one in the cell where the straight line comes nearest the person. The
moves whose polylines keep the clearance come shortest first; each is only a proposal,
realised and verified by the pipeline as any other.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np

from .geometry import FloatArray

CELL_LATTICE = (-0.5, -0.25, 0.0, 0.25, 0.5)  # a waypoint's offsets from its cell's centre, per axis [pitch]
LINE_SAMPLES = 21  # points of the straight move where its nearest approach to the person is sought [-]


def _offsets(pitch: float) -> FloatArray:
    """The lattice's moves within a cell (n, 3) [m], the centre itself left out."""
    grid = np.array(list(itertools.product(CELL_LATTICE, repeat=3))) * pitch
    return np.asarray(grid[np.any(grid != 0.0, axis=1)])


def in_cell_moves(start: FloatArray, goal: FloatArray, waypoints: FloatArray, pitch: float, lo: FloatArray,
                  hi: FloatArray, clear: Callable[[list[FloatArray]], list[bool]]) -> list[FloatArray]:
    """Waypoint sets (each (k, 3) [m]) with one waypoint of ``waypoints`` moved within its cell; shortest first.

    ``clear(candidates) -> list[bool]`` screens the polylines start-waypoints-goal (the
    pipeline's clearance screen); only the clear ones are returned. ``lo``, ``hi``: the box [m].
    The direct move (no waypoint) is given one, in the cell of its nearest approach (``nearest``).
    """
    wps = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    s, g = np.asarray(start, float), np.asarray(goal, float)
    moves: list[FloatArray] = []
    for k in range(len(wps)):
        for p in np.clip(wps[k] + _offsets(pitch), lo, hi):
            w = wps.copy()
            w[k] = p
            moves.append(w)
    keep = [w for w, ok in zip(moves, clear(moves), strict=True) if ok]
    lengths = [float(np.linalg.norm(np.diff(np.vstack([s, w, g]), axis=0), axis=1).sum()) for w in keep]
    return [keep[i] for i in np.argsort(lengths, kind="stable")]


def nearest(start: FloatArray, goal: FloatArray, distance: Callable[[FloatArray], FloatArray],
            centre_of: Callable[[FloatArray], FloatArray]) -> FloatArray:
    """The centre [m] of the cell where the straight move start-goal comes nearest the person, as (1, 3).

    ``distance(points) -> distances`` [m] to the envelope; ``centre_of(point)`` the centre of its cell [m].
    """
    s, g = np.asarray(start, float), np.asarray(goal, float)
    line = s + np.linspace(0.0, 1.0, LINE_SAMPLES)[:, None] * (g - s)
    p = line[int(np.argmin(distance(line)))]
    return np.asarray(centre_of(p), float).reshape(1, 3)
