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
from numba import guvectorize
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

_EPS = 1e-12  # squared length below which a segment is treated as a point [m^2]


def vector_norm(v: ArrayLike) -> float:
    """Euclidean norm of one vector (3,): what ``np.linalg.norm`` computes, sqrt(v . v), without its dispatch."""
    x = np.asarray(v, dtype=float).ravel()
    return math.sqrt(float(x.dot(x)))


# The two kernels are numpy generalised ufuncs compiled by numba: they broadcast over the
# leading axes like numpy arithmetic (the last axis is the 3 coordinates), and one call on
# the few segments and capsules of a plan costs a few microseconds, where the same
# arithmetic as numpy array expressions costs tens (it is dispatch, not arithmetic). They
# are compiled when this module is first imported, then loaded from numba's cache.


@guvectorize(["void(float64[:], float64[:], float64[:], float64[:])"], "(k),(k),(k)->()", cache=True)
def _point_segment(p, a, b, out):  # type: ignore[no-untyped-def]  # noqa: ANN001
    ab2 = 0.0
    apab = 0.0
    for i in range(p.shape[0]):
        ab = b[i] - a[i]
        ab2 += ab * ab
        apab += (p[i] - a[i]) * ab
    t = min(max(apab / ab2, 0.0), 1.0) if ab2 > _EPS else 0.0
    d2 = 0.0
    for i in range(p.shape[0]):
        diff = (p[i] - a[i]) - t * (b[i] - a[i])
        d2 += diff * diff
    out[0] = np.sqrt(d2)


@guvectorize(["void(float64[:], float64[:], float64[:], float64[:], float64[:], float64[:], float64[:])"],
             "(k),(k),(k),(k)->(),(),()", cache=True)
def _closest_points(p1, q1, p2, q2, s_out, t_out, d_out):  # type: ignore[no-untyped-def]  # noqa: ANN001
    a = e = f = c = b = 0.0
    for i in range(p1.shape[0]):
        d1, d2, r = q1[i] - p1[i], q2[i] - p2[i], p1[i] - p2[i]
        a += d1 * d1
        e += d2 * d2
        f += d2 * r
        c += d1 * r
        b += d1 * d2
    if a <= _EPS or e <= _EPS:  # degenerate segments (points)
        s = 0.0 if a <= _EPS else min(max(-c / a, 0.0), 1.0)
        t = 0.0 if e <= _EPS else (min(max(f / e, 0.0), 1.0) if a <= _EPS else 0.0)
    else:
        # General case: s from the common perpendicular, clamped; parallel segments
        # (denom ~ 0) take s = 0 and let the t-clamping below pick the closest pair.
        denom = a * e - b * b
        s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > _EPS * max(a * e, _EPS) else 0.0
        t = (b * s + f) / e
        # t outside [0, 1]: clamp it and recompute s for that end of the second segment.
        if t < 0.0:
            s, t = min(max(-c / a, 0.0), 1.0), 0.0
        elif t > 1.0:
            s, t = min(max((b - c) / a, 0.0), 1.0), 1.0
    d2 = 0.0
    for i in range(p1.shape[0]):
        diff = (p1[i] - p2[i]) + s * (q1[i] - p1[i]) - t * (q2[i] - p2[i])
        d2 += diff * diff
    s_out[0], t_out[0], d_out[0] = s, t, np.sqrt(d2)


def point_segment_distance(p: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Distance [m] from points ``p`` (..., 3) to segments ``a``-``b`` (..., 3), broadcast."""
    return np.asarray(_point_segment(p, a, b))


def closest_points_segments(
    p1: ArrayLike, q1: ArrayLike, p2: ArrayLike, q2: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Parameters and distance of the closest points of segments p1-q1 and p2-q2.

    All inputs broadcast to (..., 3). Returns ``(s, t, d)``: the closest point on the
    first segment is ``p1 + s (q1 - p1)``, on the second ``p2 + t (q2 - p2)``, with
    ``s, t`` in [0, 1], and ``d`` [m] is their distance.
    """
    s, t, d = _closest_points(p1, q1, p2, q2)
    return np.asarray(s), np.asarray(t), np.asarray(d)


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
