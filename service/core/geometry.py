"""Exact minimum distances between points, segments and capsules, vectorised over batches.

A segment is a pair of end points (a, b) [m]; a capsule is a segment with a radius [m]
(a sphere when a == b). Distances between capsules are surface to surface and are
negative when the capsules overlap.

The segment-segment routine is the common-perpendicular construction of the paper's
Fig. 10 (Lc1 n_c1 + Lmd n_md - Lc2 n_c2 = P_m2 - P_m1), solved in closed form with the
clamping of Ericson, *Real-Time Collision Detection* 5.1.9, so that parallel,
collinear and point-like segments are handled without a special path.
"""

from __future__ import annotations

import math

import numpy as np
from numba import guvectorize, njit
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

_EPS = 1e-12  # squared length below which a segment is treated as a point [m^2]


def vector_norm(v: ArrayLike) -> float:
    """Euclidean norm of one vector (3,): what ``np.linalg.norm`` computes, sqrt(v . v), without its dispatch."""
    x = np.asarray(v, dtype=float).ravel()
    return math.sqrt(float(x.dot(x)))


# Each distance is one scalar kernel (``_point_seg``, ``_seg_seg``, compiled and inlined where
# they are called), used by two kinds of callers. The generalised ufuncs broadcast over the
# leading axes like numpy arithmetic (the last axis is the 3 coordinates): one call on the
# few segments and capsules of a plan costs a few microseconds, where the same arithmetic as
# numpy array expressions costs tens (it is dispatch, not arithmetic). The set kernels below
# take one batch against all the capsules of a set (the envelope) and keep the least surface
# distance per item in one pass, with no (n, m) temporaries. All are compiled when this module
# is first imported, then loaded from numba's cache.


@njit(cache=True, inline="always")
def _point_seg(px, py, pz, ax, ay, az, bx, by, bz):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202, PLR0913
    """Distance [m] from the point p to the segment a-b."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    ab2 = abx * abx + aby * aby + abz * abz
    t = min(max((apx * abx + apy * aby + apz * abz) / ab2, 0.0), 1.0) if ab2 > _EPS else 0.0
    x, y, z = apx - t * abx, apy - t * aby, apz - t * abz
    return np.sqrt(x * x + y * y + z * z)


@njit(cache=True, inline="always")
def _seg_seg(p1x, p1y, p1z, q1x, q1y, q1z, p2x, p2y, p2z, q2x, q2y, q2z):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202, PLR0913
    """Closest points of segments p1-q1 and p2-q2: (s, t, d), points p1 + s (q1 - p1) and p2 + t (q2 - p2).

    General case: s from the common perpendicular, clamped; parallel segments (denom ~ 0) take
    s = 0 and let the t-clamping pick the closest pair; t outside [0, 1] is clamped and s
    recomputed for that end of the second segment.
    """
    d1x, d1y, d1z = q1x - p1x, q1y - p1y, q1z - p1z
    d2x, d2y, d2z = q2x - p2x, q2y - p2y, q2z - p2z
    rx, ry, rz = p1x - p2x, p1y - p2y, p1z - p2z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    if a <= _EPS or e <= _EPS:
        s = 0.0 if a <= _EPS else min(max(-c / a, 0.0), 1.0)
        t = 0.0 if e <= _EPS else (min(max(f / e, 0.0), 1.0) if a <= _EPS else 0.0)
    else:
        denom = a * e - b * b
        s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > _EPS * max(a * e, _EPS) else 0.0
        t = (b * s + f) / e
        if t < 0.0:
            s, t = min(max(-c / a, 0.0), 1.0), 0.0
        elif t > 1.0:
            s, t = min(max((b - c) / a, 0.0), 1.0), 1.0
    x = rx + s * d1x - t * d2x
    y = ry + s * d1y - t * d2y
    z = rz + s * d1z - t * d2z
    return s, t, np.sqrt(x * x + y * y + z * z)


@guvectorize(["void(float64[:], float64[:], float64[:], float64[:])"], "(k),(k),(k)->()", cache=True)
def _point_segment(p, a, b, out):  # type: ignore[no-untyped-def]  # noqa: ANN001
    out[0] = _point_seg(p[0], p[1], p[2], a[0], a[1], a[2], b[0], b[1], b[2])


@guvectorize(["void(float64[:], float64[:], float64[:], float64[:], float64[:], float64[:], float64[:])"],
             "(k),(k),(k),(k)->(),(),()", cache=True)
def _closest_points(p1, q1, p2, q2, s_out, t_out, d_out):  # type: ignore[no-untyped-def]  # noqa: ANN001
    s_out[0], t_out[0], d_out[0] = _seg_seg(p1[0], p1[1], p1[2], q1[0], q1[1], q1[2],
                                            p2[0], p2[1], p2[2], q2[0], q2[1], q2[2])


@njit(cache=True, inline="always")
def point_capsules_min(px, py, pz, a, b, r):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN201
    """Least surface distance [m] from the point (px, py, pz) to capsules ``a``-``b`` (m, 3), ``r`` (m,): compiled."""
    best = np.inf
    for j in range(a.shape[0]):
        best = min(best, _point_seg(px, py, pz, a[j, 0], a[j, 1], a[j, 2], b[j, 0], b[j, 1], b[j, 2]) - r[j])
    return best


@njit(cache=True, inline="always")
def segment_capsules_min(px, py, pz, qx, qy, qz, a, b, r):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN201, PLR0913
    """Least surface distance [m] from the segment p-q to capsules ``a``-``b`` (m, 3), ``r`` (m,): compiled."""
    best = np.inf
    for j in range(a.shape[0]):
        d = _seg_seg(px, py, pz, qx, qy, qz, a[j, 0], a[j, 1], a[j, 2], b[j, 0], b[j, 1], b[j, 2])[2] - r[j]
        best = min(best, d)
    return best


@njit("float64[:](float64[:, :], float64[:, :], float64[:, :], float64[:])", cache=True)
def _min_point_capsules(p, a, b, r):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202
    out = np.empty(p.shape[0])
    for i in range(p.shape[0]):
        out[i] = point_capsules_min(p[i, 0], p[i, 1], p[i, 2], a, b, r)
    return out


@njit("float64[:](float64[:, :], float64[:, :], float64[:, :], float64[:, :], float64[:])", cache=True)
def _min_segment_capsules(p, q, a, b, r):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202
    out = np.empty(p.shape[0])
    for i in range(p.shape[0]):
        out[i] = segment_capsules_min(p[i, 0], p[i, 1], p[i, 2], q[i, 0], q[i, 1], q[i, 2], a, b, r)
    return out


@njit("Tuple((float64[:], float64[:, :], float64[:, :]))(float64[:, :, :], float64[:, :, :], float64[:], "
      "float64[:, :], float64[:, :], float64[:])", cache=True)
def _nearest_capsule_pairs(a1, b1, r1, a2, b2, r2):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202
    n, k = a1.shape[0], a1.shape[1]
    gap = np.empty(n)
    first = np.zeros((n, 3))
    second = np.zeros((n, 3))
    for i in range(n):
        best, bs, bt, bk, bj = np.inf, 0.0, 0.0, 0, 0
        for u in range(k):
            for j in range(a2.shape[0]):
                s, t, d = _seg_seg(a1[i, u, 0], a1[i, u, 1], a1[i, u, 2], b1[i, u, 0], b1[i, u, 1], b1[i, u, 2],
                                   a2[j, 0], a2[j, 1], a2[j, 2], b2[j, 0], b2[j, 1], b2[j, 2])
                g = d - r1[u] - r2[j]
                if g < best:
                    best, bs, bt, bk, bj = g, s, t, u, j
        gap[i] = best
        for c in range(3):
            first[i, c] = a1[i, bk, c] + bs * (b1[i, bk, c] - a1[i, bk, c])
            second[i, c] = a2[bj, c] + bt * (b2[bj, c] - a2[bj, c])
    return gap, first, second


def min_point_capsule_distance(p: ArrayLike, a: FloatArray, b: FloatArray, r: FloatArray) -> FloatArray:
    """Least surface distance [m] from each point ``p`` (..., 3) to the capsules ``a``-``b`` (m, 3), radii ``r`` (m,).

    +inf with no capsule; negative inside one.
    """
    pts = np.asarray(p, dtype=float)
    out = _min_point_capsules(_rows(pts), _rows(a), _rows(b), _c(r))
    return out.reshape(pts.shape[:-1])


def min_segment_capsule_distance(p: ArrayLike, q: ArrayLike, a: FloatArray, b: FloatArray, r: FloatArray
                                 ) -> FloatArray:
    """Least surface distance [m] from each segment ``p``-``q`` (..., 3, broadcast) to the capsules (m, 3), ``r``."""
    pp, qq = np.broadcast_arrays(np.asarray(p, dtype=float), np.asarray(q, dtype=float))
    shape = pp.shape[:-1]
    out = _min_segment_capsules(_rows(pp), _rows(qq), _rows(a), _rows(b), _c(r))
    return out.reshape(shape)


def nearest_capsule_pairs(a1: FloatArray, b1: FloatArray, r1: FloatArray, a2: FloatArray, b2: FloatArray,
                          r2: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per set of capsules, the least surface distance [m] to the others and the closest points on both axes [m].

    n sets of k capsules (``a1``, ``b1`` (n, k, 3), radii ``r1`` (k,)) against m capsules (``a2``,
    ``b2`` (m, 3), ``r2`` (m,)): the distances (n,), the points on the sets' axes and on the others' (n, 3).

    Ties keep the first pair (capsule of the set, then of the others), as ``np.argmin`` would.
    """
    return _nearest_capsule_pairs(_c(a1), _c(b1), _c(r1), _rows(a2), _rows(b2), _c(r2))


_F64 = np.dtype(np.float64)


def kernel_array(x: ArrayLike) -> FloatArray:
    """``x`` as a C-contiguous, writeable float64 array, as the compiled kernels' typed signatures take it.

    Copied only if need be (a broadcast view, say); one that already is comes back as it is, at
    a fraction of what ``np.require`` costs.
    """
    if isinstance(x, np.ndarray) and x.dtype == _F64 and x.flags.c_contiguous and x.flags.writeable:
        return x
    return np.require(x, dtype=np.float64, requirements=["C", "W"])


_c = kernel_array


def _rows(x: ArrayLike) -> FloatArray:
    return _c(np.asarray(x, dtype=float).reshape(-1, 3))


def point_segment_distance(p: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Distance [m] from points ``p`` (..., 3) to segments ``a``-``b`` (..., 3), broadcast."""
    _three_d(p, a, b)
    return np.asarray(_point_segment(p, a, b))


def closest_points_segments(
    p1: ArrayLike, q1: ArrayLike, p2: ArrayLike, q2: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Parameters and distance of the closest points of segments p1-q1 and p2-q2.

    All inputs broadcast to (..., 3). Returns ``(s, t, d)``: the closest point on the
    first segment is ``p1 + s (q1 - p1)``, on the second ``p2 + t (q2 - p2)``, with
    ``s, t`` in [0, 1], and ``d`` [m] is their distance.
    """
    _three_d(p1, q1, p2, q2)
    s, t, d = _closest_points(p1, q1, p2, q2)
    return np.asarray(s), np.asarray(t), np.asarray(d)


def _three_d(*points: ArrayLike) -> None:
    """Raises ``ValueError`` unless every argument's last axis is the 3 coordinates (the kernels read three)."""
    for x in points:
        if np.shape(x)[-1:] != (3,):
            raise ValueError(f"points must have 3 coordinates on their last axis, got shape {np.shape(x)}")


def segment_segment_distance(p1: ArrayLike, q1: ArrayLike, p2: ArrayLike, q2: ArrayLike) -> FloatArray:
    """Minimum distance [m] between segments p1-q1 and p2-q2, broadcast over (..., 3)."""
    return closest_points_segments(p1, q1, p2, q2)[2]


def capsule_capsule_distance(
    a1: ArrayLike, b1: ArrayLike, r1: ArrayLike, a2: ArrayLike, b2: ArrayLike, r2: ArrayLike
) -> FloatArray:
    """Surface distance [m] between capsules (a1, b1, r1) and (a2, b2, r2); negative if they overlap."""
    return segment_segment_distance(a1, b1, a2, b2) - np.asarray(r1, float) - np.asarray(r2, float)


def point_capsule_distance(p: ArrayLike, a: ArrayLike, b: ArrayLike, r: ArrayLike) -> FloatArray:
    """Distance [m] from points to the surface of capsules (a, b, r); negative inside."""
    return point_segment_distance(p, a, b) - np.asarray(r, float)
