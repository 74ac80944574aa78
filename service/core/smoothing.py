"""Least-squares shortening of a waypoint path (paper 4.5, eq. 7), with the ends held exact.

The paper fits polynomial coefficients to trajectory points with the normal equations
``theta = (H^T H)^-1 H^T Y``. Here the unknowns are the knot positions ``q_0..q_{m+1}``
through which the quintic trajectory is built, and the fit is constrained:

    minimise   sum_k |q_{k+1} - q_k|^2  +  w * sum_{k interior} |q_k - w_k|^2
    subject to q_0 = start,  q_{m+1} = goal

The first term shortens the path (it is least for evenly spaced points on the straight
line), the second keeps the proposal ``w_k``; the equality constraints are solved
together with the fit through the KKT system rather than by the unconstrained normal
equations. Velocity and acceleration at start and goal stay exactly zero because every
trajectory is built at rest at both ends. Lowering ``w`` walks the waypoints from the
proposal towards the straight line; the planner keeps the lowest ``w`` whose trajectory
still verifies, so a waypoint may be left behind where clearance still holds (Fig. 15).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .geometry import FloatArray

SHORTENING_WEIGHTS = (64.0, 8.0, 2.0, 0.5, 0.125)  # the w ladder tried, from the proposal down [-]


def shorten(start: FloatArray, waypoints: FloatArray, goal: FloatArray, weight: float) -> FloatArray:
    """Waypoints (m, 3) [m] of the constrained least-squares problem above for one ``weight``."""
    w_pts = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    if len(w_pts) == 0:
        return w_pts
    knots = np.vstack([np.asarray(start, float), w_pts, np.asarray(goal, float)])
    return np.asarray(_solution_operator(len(w_pts), float(weight)) @ knots)


@lru_cache(maxsize=64)  # the planner uses a few (m, weight); tests use many
def _solution_operator(m: int, weight: float) -> FloatArray:
    """The (m, m + 2) matrix from (start, waypoints, goal) to the shortened waypoints, for ``m`` waypoints.

    The KKT system's matrix depends only on ``m`` and ``weight`` and its right-hand side is
    linear in the points, so its solution is one matrix, solved for once and reused.
    """
    n = m + 2  # knots including start and goal
    # Least-squares rows H q ~ Y: differences of consecutive knots, then the fidelity rows.
    diff = np.zeros((n - 1, n))
    diff[np.arange(n - 1), np.arange(n - 1)] = -1.0
    diff[np.arange(n - 1), np.arange(1, n)] = 1.0
    fid = np.zeros((m, n))
    fid[np.arange(m), np.arange(1, m + 1)] = np.sqrt(weight)
    H = np.vstack([diff, fid])
    # Equality constraints C q = c: the ends are fixed.
    C = np.zeros((2, n))
    C[0, 0] = 1.0
    C[1, -1] = 1.0
    kkt = np.block([[2 * H.T @ H, C.T], [C, np.zeros((2, 2))]])
    # Right-hand side [2 H^T Y; c] with Y = [0; sqrt(w) waypoints] and c = [start; goal], as a
    # matrix on the stacked points (start, waypoints, goal).
    rhs = np.zeros((n + 2, n))
    rhs[:n, 1 : m + 1] = 2 * np.sqrt(weight) * fid.T
    rhs[n, 0] = 1.0
    rhs[n + 1, n - 1] = 1.0
    op = np.linalg.solve(kkt, rhs)[1 : n - 1]
    op.setflags(write=False)
    return op


def polyline_length(points: FloatArray) -> float:
    """Length [m] of the polyline through ``points`` (n, 3)."""
    pts = np.asarray(points, dtype=float)
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
