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


def point_segment_distance(p: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Distance [m] from points ``p`` (..., 3) to segments ``a``-``b`` (..., 3), broadcast."""
    p, a, b = (np.asarray(x, dtype=float) for x in (p, a, b))
    ab = b - a
    ab2 = np.einsum("...i,...i->...", ab, ab)
    t = np.einsum("...i,...i->...", p - a, ab) / np.where(ab2 > _EPS, ab2, 1.0)
    t = np.clip(np.where(ab2 > _EPS, t, 0.0), 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.asarray(np.linalg.norm(p - closest, axis=-1))


def closest_points_segments(
    p1: ArrayLike, q1: ArrayLike, p2: ArrayLike, q2: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Parameters and distance of the closest points of segments p1-q1 and p2-q2.

    All inputs broadcast to (..., 3). Returns ``(s, t, d)``: the closest point on the
    first segment is ``p1 + s (q1 - p1)``, on the second ``p2 + t (q2 - p2)``, with
    ``s, t`` in [0, 1], and ``d`` [m] is their distance.
    """
    p1, q1, p2, q2 = (np.asarray(x, dtype=float) for x in (p1, q1, p2, q2))
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    shape = np.broadcast_shapes(a.shape, e.shape)
    a, e, f, c, b = (np.broadcast_to(x, shape) for x in (a, e, f, c, b))

    a_pt = a <= _EPS
    e_pt = e <= _EPS
    safe_a = np.where(a_pt, 1.0, a)
    safe_e = np.where(e_pt, 1.0, e)
    denom = a * e - b * b
    # General case: s from the common perpendicular, clamped; parallel segments
    # (denom ~ 0) take s = 0 and let the t-clamping below pick the closest pair.
    parallel = denom <= _EPS * np.maximum(a * e, _EPS)
    s = np.where(parallel, 0.0, (b * f - c * e) / np.where(parallel, 1.0, denom))
    s = np.clip(s, 0.0, 1.0)
    t = (b * s + f) / safe_e
    # t outside [0, 1]: clamp it and recompute s for that end of the second segment.
    t_lo = t < 0.0
    t_hi = t > 1.0
    s = np.where(t_lo, np.clip(-c / safe_a, 0.0, 1.0), s)
    s = np.where(t_hi, np.clip((b - c) / safe_a, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    # Degenerate segments (points).
    s = np.where(a_pt, 0.0, s)
    t = np.where(a_pt & ~e_pt, np.clip(f / safe_e, 0.0, 1.0), t)
    s = np.where(e_pt & ~a_pt, np.clip(-c / safe_a, 0.0, 1.0), s)
    t = np.where(e_pt, 0.0, t)
    c1 = p1 + s[..., None] * d1
    c2 = p2 + t[..., None] * d2
    return s, t, np.asarray(np.linalg.norm(c1 - c2, axis=-1))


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
