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

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

_EPS = 1e-12  # squared length below which a segment is treated as a point [m^2]


def _components(*xs: ArrayLike) -> list[FloatArray]:
    """(..., 3) inputs as component-first views (3, ...) of equal rank, which broadcast against each other.

    Only leading unit axes are added (no copy, no explicit broadcast): the arithmetic
    broadcasts, which matters for the small batches of the verifier.
    """
    arrs = [np.asarray(x, dtype=float) for x in xs]
    nd = max(a.ndim for a in arrs)
    out = []
    for a in arrs:
        if a.ndim < nd:
            a = a.reshape((1,) * (nd - a.ndim) + a.shape)
        out.append(a.transpose((nd - 1, *range(nd - 1))))
    return out


def _dot(u: FloatArray, v: FloatArray) -> FloatArray:
    """Dot product of component-first vectors (3, ...): faster than einsum on (..., 3)."""
    return np.asarray(u[0] * v[0] + u[1] * v[1] + u[2] * v[2])


def point_segment_distance(p: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Distance [m] from points ``p`` (..., 3) to segments ``a``-``b`` (..., 3), broadcast."""
    p, a, b = _components(p, a, b)
    ab = b - a
    ap = p - a
    ab2 = _dot(ab, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(_dot(ap, ab) / ab2, 0.0, 1.0)
    t = np.where(ab2 > _EPS, t, 0.0)
    diff = ap - t * ab
    return np.sqrt(_dot(diff, diff))


def closest_points_segments(
    p1: ArrayLike, q1: ArrayLike, p2: ArrayLike, q2: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Parameters and distance of the closest points of segments p1-q1 and p2-q2.

    All inputs broadcast to (..., 3). Returns ``(s, t, d)``: the closest point on the
    first segment is ``p1 + s (q1 - p1)``, on the second ``p2 + t (q2 - p2)``, with
    ``s, t`` in [0, 1], and ``d`` [m] is their distance.
    """
    p1, q1, p2, q2 = _components(p1, q1, p2, q2)
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    f = _dot(d2, r)
    c = _dot(d1, r)
    b = _dot(d1, d2)
    with np.errstate(divide="ignore", invalid="ignore"):
        # General case: s from the common perpendicular, clamped; parallel segments
        # (denom ~ 0) take s = 0 and let the t-clamping below pick the closest pair.
        denom = a * e - b * b
        s = np.where(denom > _EPS * np.maximum(a * e, _EPS), np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = (b * s + f) / e
        # t outside [0, 1]: clamp it and recompute s for that end of the second segment.
        s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
        t = np.clip(t, 0.0, 1.0)
        a_pt = a <= _EPS
        e_pt = e <= _EPS
        if np.any(a_pt) or np.any(e_pt):  # degenerate segments (points)
            s = np.where(a_pt, 0.0, np.where(e_pt, np.clip(-c / a, 0.0, 1.0), s))
            t = np.where(e_pt, 0.0, np.where(a_pt, np.clip(f / e, 0.0, 1.0), t))
    diff = r + s * d1 - t * d2
    return np.asarray(s), np.asarray(t), np.sqrt(_dot(diff, diff))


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
