"""Bernstein (Bezier) form of polynomial trajectory pieces, and certified bounds from it.

A polynomial piece of degree n on [0, T] is ``sum_k b_k B_k^n(t / T)`` with control
points ``b_k``. The piece lies in the convex hull of its control points, and halving it
(de Casteljau at 1/2) gives two control polygons that close in on the curve
quadratically. Every bound here follows from the hull property, so it holds over the
whole piece, not only at samples:

* the norm of a vector polynomial is at most the largest norm of its control points
  (a norm is convex), and a piece whose control points are all inside a box is inside it;
* a piece stays within ``max_k dist(b_k, [b_0, b_n])`` of its chord ``b_0``-``b_n`` (a
  capsule around the chord is convex), so its distance to the human envelope is at least
  the chord's distance less that radius.

Each bound is tightened by branch and bound: only the pieces whose bound does not yet
decide the question are halved, so a trajectory far from every limit costs one pass.
"""

from __future__ import annotations

from functools import cache
from math import comb

import numpy as np
from numba import njit

from .envelope import Envelope
from .geometry import FloatArray, kernel_array, point_segment_distance

MAX_DEPTH = 12  # halvings of a piece before a bound is given up on (it stays conservative: a refusal) [-]
MAX_PIECES = 4096  # open pieces per level before refinement stops (the bound stays conservative) [-]
PRESPLIT = 3  # halvings of every segment before the clearance bound is first taken (8 sub-pieces) [-]


def _to_bernstein(n: int) -> FloatArray:
    """Matrix from power coefficients in s = t / T to Bernstein control points, degree ``n``."""
    return np.array([[comb(k, j) / comb(n, j) if j <= k else 0.0 for j in range(n + 1)] for k in range(n + 1)])


def _left_half(n: int) -> FloatArray:
    """The de Casteljau matrix of the first half [0, 1/2] of a degree-``n`` piece."""
    return np.array([[comb(i, j) / 2.0**i if j <= i else 0.0 for j in range(n + 1)] for i in range(n + 1)])


@cache
def _matrices(n: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Power-to-Bernstein, left-half and right-half matrices of degree ``n`` (the right half mirrors the left)."""
    left = _left_half(n)
    return _to_bernstein(n), left, left[::-1, ::-1].copy()


def control_points(coeffs: FloatArray, T: FloatArray) -> FloatArray:
    """Control points (m, n+1, d) of pieces with power coefficients (m, n+1, d) in local time on [0, T] [s]."""
    c = np.asarray(coeffs, dtype=float)
    n = c.shape[1] - 1
    scaled = c * np.power(np.asarray(T, dtype=float)[:, None, None], np.arange(n + 1.0)[None, :, None])
    return np.asarray(np.einsum("kj,mjd->mkd", _matrices(n)[0], scaled))


def derivative(ctrl: FloatArray, T: FloatArray) -> FloatArray:
    """Control points (m, n, d) of the time derivative of pieces ``ctrl`` (m, n+1, d) lasting ``T`` [s]."""
    n = ctrl.shape[1] - 1
    return np.asarray(n * np.diff(ctrl, axis=1) / np.asarray(T, dtype=float)[:, None, None])


@cache
def _presplit_matrix(n: int, levels: int) -> FloatArray:
    """Stacked de Casteljau matrices (2^levels (n+1), n+1) of the 2^levels equal sub-pieces, in time order."""
    _, left, right = _matrices(n)
    mats = [np.eye(n + 1)]
    for _ in range(levels):
        mats = [h @ m for m in mats for h in (left, right)]
    return np.concatenate(mats)


def split(ctrl: FloatArray) -> FloatArray:
    """Both halves of every piece: (2m, n+1, d), all first halves, then all second halves."""
    _, left, right = _matrices(ctrl.shape[1] - 1)
    return np.concatenate([np.einsum("ij,mjd->mid", left, ctrl), np.einsum("ij,mjd->mid", right, ctrl)])


def presplit(ctrl: FloatArray, levels: int = PRESPLIT) -> FloatArray:
    """Every piece cut into 2^levels equal sub-pieces in one product: (m 2^levels, n+1, d), in time order."""
    n = ctrl.shape[1] - 1
    out = np.einsum("ij,mjd->mid", _presplit_matrix(n, levels), ctrl)
    return np.asarray(out.reshape(len(ctrl) * 2**levels, n + 1, ctrl.shape[2]))


def hull_radius(ctrl: FloatArray) -> FloatArray:
    """Largest distance [m] of each piece's control points (m, n+1, 3) from its chord: the curve stays within it."""
    return np.asarray(point_segment_distance(ctrl, ctrl[:, :1], ctrl[:, -1:]).max(axis=1))


def _ends(ctrl: FloatArray) -> FloatArray:
    """The curve points at both ends of every piece, (2m, d)."""
    return np.concatenate([ctrl[:, 0], ctrl[:, -1]])


def max_norm(ctrl: FloatArray, rtol: float = 1e-5, threshold: float | None = None) -> tuple[float, float]:
    """``(upper, reached)``: a certified bound on the largest norm over all pieces, and a norm the curve reaches.

    ``reached <= max <= upper``, and ``upper <= reached (1 + rtol)`` unless a piece needed
    more than ``MAX_DEPTH`` halvings (then ``upper`` is still a valid, looser bound).
    With a ``threshold`` it decides ``max <= threshold`` rather than measuring: a piece
    whose bound is under it is not refined, so ``upper`` is still a valid bound, and at
    most ``threshold`` whenever the maximum is under it by more than ``rtol``; it stops as
    soon as the curve reaches over the threshold.
    """
    c = np.ascontiguousarray(ctrl, dtype=float)
    if len(c) == 0:
        return 0.0, 0.0
    _, left, right = _matrices(c.shape[1] - 1)
    limit = -np.inf if threshold is None else float(threshold)
    upper, reached = _max_norm(c, left, right, float(rtol), limit, threshold is not None, MAX_DEPTH, MAX_PIECES)
    return float(upper), float(reached)


@njit("UniTuple(float64, 2)(float64[:, :, :], float64[:, :], float64[:, :], float64, float64, boolean, int64, int64)",
      cache=True)  # typed, so it is compiled (or loaded from numba's cache) at import, not in the first plan
def _max_norm(ctrl, left, right, rtol, limit, decide, max_depth, max_pieces):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202, PLR0913
    """The branch and bound of ``max_norm``, compiled: pieces level by level, halving the undecided ones.

    One loop over the pieces per level, where the numpy form took a dozen array
    operations a level; the verifier calls it for speed and acceleration of every candidate.
    """
    _, k, d = ctrl.shape
    pieces = ctrl
    norms = np.sqrt(np.sum(pieces * pieces, axis=2))
    reached = max(norms[:, 0].max(), norms[:, k - 1].max())
    settled = 0.0
    for _ in range(max_depth):
        upper = np.empty(len(pieces))
        for p in range(len(pieces)):
            upper[p] = norms[p].max()
        open_ = (upper > reached * (1.0 + rtol) + 1e-12) & (upper > limit)
        n_open = int(open_.sum())
        for p in range(len(pieces)):
            if not open_[p]:
                settled = max(settled, upper[p])
        if n_open == 0 or 2 * n_open > max_pieces or (decide and reached > limit):
            return max(settled, upper.max()), reached
        halves = np.zeros((2 * n_open, k, d))  # all first halves, then all second halves
        j = 0
        for p in range(len(pieces)):
            if open_[p]:
                for i in range(k):
                    for q in range(k):
                        for e in range(d):
                            halves[j, i, e] += left[i, q] * pieces[p, q, e]
                            halves[n_open + j, i, e] += right[i, q] * pieces[p, q, e]
                j += 1
        pieces = halves
        norms = np.sqrt(np.sum(pieces * pieces, axis=2))
        reached = max(reached, norms[:, k - 1].max())
    return max(settled, norms.max()), reached


@njit("UniTuple(float64, 2)(float64[:, :, :], float64[:], float64[:, :], float64[:, :], float64[:, :], float64[:, :], "
      "float64[:, :], float64, int64, int64)", cache=True)
def quintic_peaks_kernel(coeffs, T, to_bernstein, left4, right4, left3, right3, rtol, max_depth, max_pieces):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202, PLR0913, E501
    """``quintic_peaks``, compiled: each piece's control points, its derivatives', then ``_max_norm`` of both.

    Callable from other compiled code (``trajectory``'s fit) with ``bernstein_matrices()``.
    """
    m = coeffs.shape[0]
    vel = np.empty((m, 5, 3))
    acc = np.empty((m, 4, 3))
    pos = np.empty((6, 3))
    for s in range(m):
        pos[:] = 0.0
        for j in range(6):
            tj = T[s] ** j
            for k in range(j, 6):
                for e in range(3):
                    pos[k, e] += to_bernstein[k, j] * coeffs[s, j, e] * tj
        for k in range(5):
            for e in range(3):
                vel[s, k, e] = 5.0 * (pos[k + 1, e] - pos[k, e]) / T[s]
        for k in range(4):
            for e in range(3):
                acc[s, k, e] = 4.0 * (vel[s, k + 1, e] - vel[s, k, e]) / T[s]
    v = _max_norm(vel, left4, right4, rtol, -np.inf, False, max_depth, max_pieces)[0]
    a = _max_norm(acc, left3, right3, rtol, -np.inf, False, max_depth, max_pieces)[0]
    return v, a


def bernstein_matrices() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The matrices ``quintic_peaks_kernel`` takes: power-to-Bernstein of degree 5, left and right halves of 4 and 3."""
    _, left4, right4 = _matrices(4)
    _, left3, right3 = _matrices(3)
    return _matrices(5)[0], left4, right4, left3, right3


def quintic_peaks(coeffs: FloatArray, T: FloatArray, rtol: float = 1e-5) -> tuple[float, float]:
    """Certified peak speed and acceleration norm of quintic pieces (power coefficients (m, 6, 3) on [0, T] (m,)).

    What ``max_norm`` of ``derivative`` of ``control_points`` gives (the upper bounds), in one compiled call.
    """
    c = kernel_array(coeffs)
    t = kernel_array(T)
    return quintic_peaks_kernel(c, t, *bernstein_matrices(), float(rtol), MAX_DEPTH, MAX_PIECES)


def within_box(ctrl: FloatArray, lo: FloatArray, hi: FloatArray, tol: float) -> bool:
    """True when every piece is certified inside the box [lo - tol, hi + tol] [m]; False when not (or undecided)."""
    lo_t = np.asarray(lo, dtype=float) - tol
    hi_t = np.asarray(hi, dtype=float) + tol
    for _ in range(MAX_DEPTH):
        ends = _ends(ctrl)
        if np.any(ends < lo_t) or np.any(ends > hi_t):
            return False
        open_ = np.any((ctrl < lo_t) | (ctrl > hi_t), axis=(1, 2))
        if not open_.any():
            return True
        if 2 * int(open_.sum()) > MAX_PIECES:
            return False
        ctrl = split(ctrl[open_])
    return False


def clearance(ctrl: FloatArray, envelope: Envelope, threshold: float, atol: float = 1e-3) -> tuple[float, float]:
    """``(lower, reached)``: a certified lower bound on the distance [m] to the envelope surface, and one reached.

    ``lower`` holds over the whole of every piece; ``reached`` is the distance at a curve
    point. Pieces are halved until the bound decides ``distance >= threshold`` [m] either
    way and, while it holds, until ``lower`` is within ``atol`` [m] of ``reached``. An
    empty envelope gives ``(inf, inf)``.
    """
    if envelope.is_empty or len(ctrl) == 0:
        return float("inf"), float("inf")
    ctrl = presplit(ctrl)
    reached = float(envelope.distance(np.concatenate([ctrl[:1, 0], ctrl[:, -1]])).min())
    settled = float("inf")
    for depth in range(MAX_DEPTH + 1):
        a, b = ctrl[:, 0], ctrl[:, -1]
        lower = envelope.segment_distance(a, b) - hull_radius(ctrl)
        if depth:
            reached = min(reached, float(envelope.distance(b[: len(b) // 2]).min()))  # the new midpoints
        if reached < threshold:  # decided: the curve itself comes too close
            return min(settled, float(lower.min())), reached
        open_ = (lower < threshold) | (lower < reached - atol)
        settled = min(settled, float(lower[~open_].min(initial=np.inf)))
        if not open_.any():
            return settled, reached
        if depth == MAX_DEPTH or 2 * int(open_.sum()) > MAX_PIECES:
            break
        ctrl = split(ctrl[open_])
    return min(settled, float(lower[open_].min())), reached
