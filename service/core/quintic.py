"""Quintic polynomials of paper 3.2 and 4.4, from position, velocity and acceleration at both ends.

``u(t) = a0 + a1 t + a2 t^2 + a3 t^3 + a4 t^4 + a5 t^5`` with t in [0, T] [s] local to the
segment. Coefficients are arrays of shape (6, ...) so that one call serves all three axes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .geometry import FloatArray


def quintic_coefficients(
    u0: ArrayLike, v0: ArrayLike, a0: ArrayLike, u1: ArrayLike, v1: ArrayLike, a1: ArrayLike,
    T: float | ArrayLike,
) -> FloatArray:
    """Closed form of eq. (4) for duration ``T`` [s]: coefficients (6, ...) of the segment.

    ``T`` may be an array broadcasting against the end values (many segments in one call).

    The paper prints a4 with ``(3 a0 - a1) T^2``; the correct term is ``(3 a0 - 2 a1) T^2``
    (the matrix form, ``quintic_coefficients_matrix``, is the test oracle).
    """
    u0, v0, a0, u1, v1, a1 = (np.asarray(x, dtype=float) for x in (u0, v0, a0, u1, v1, a1))
    d = np.asarray(T, dtype=float)
    if not (d > 0).all():
        raise ValueError(f"T: segment duration must be > 0 s, got {d.min()}")
    h = u1 - u0
    d2 = d * d
    d3 = d2 * d
    out = np.empty((6, *np.broadcast_shapes(h.shape, v0.shape, v1.shape, a0.shape, a1.shape, d.shape)))
    out[0], out[1], out[2] = u0, v0, 0.5 * a0
    out[3] = (20 * h - (8 * v1 + 12 * v0) * d - (3 * a0 - a1) * d2) / (2 * d3)
    out[4] = (-30 * h + (14 * v1 + 16 * v0) * d + (3 * a0 - 2 * a1) * d2) / (2 * d3 * d)
    out[5] = (12 * h - 6 * (v1 + v0) * d - (a0 - a1) * d2) / (2 * d3 * d2)
    return out


def boundary_matrix(ti: float, tj: float) -> FloatArray:
    """The 6x6 matrix of paper 4.4 mapping coefficients to (u_i, u_j, u'_i, u'_j, u''_i, u''_j)."""

    def rows(t: float) -> tuple[list[float], list[float], list[float]]:
        return (
            [1, t, t**2, t**3, t**4, t**5],
            [0, 1, 2 * t, 3 * t**2, 4 * t**3, 5 * t**4],
            [0, 0, 2, 6 * t, 12 * t**2, 20 * t**3],
        )

    pi, vi, ai = rows(ti)
    pj, vj, aj = rows(tj)
    return np.array([pi, pj, vi, vj, ai, aj], dtype=float)


def quintic_coefficients_matrix(
    u0: ArrayLike, v0: ArrayLike, a0: ArrayLike, u1: ArrayLike, v1: ArrayLike, a1: ArrayLike, T: float
) -> FloatArray:
    """The same coefficients as ``quintic_coefficients`` by solving the 6x6 system of paper 4.4."""
    rhs = np.stack(np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (u0, u1, v0, v1, a0, a1))))
    shape = rhs.shape
    sol = np.linalg.solve(boundary_matrix(0.0, T), rhs.reshape(6, -1))
    return np.asarray(sol.reshape(shape))


def evaluate(coeffs: FloatArray, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Position, velocity and acceleration of quintic ``coeffs`` (6, ...) at local times ``t``.

    ``t`` broadcasts against the trailing shape of ``coeffs`` after a leading sample axis:
    with coeffs (6, 3) and t (n,), the results are (n, 3).
    """
    c = np.asarray(coeffs, dtype=float)
    t = np.asarray(t, dtype=float)[..., None] if c.ndim > 1 else np.asarray(t, dtype=float)
    p = ((((c[5] * t + c[4]) * t + c[3]) * t + c[2]) * t + c[1]) * t + c[0]
    v = (((5 * c[5] * t + 4 * c[4]) * t + 3 * c[3]) * t + 2 * c[2]) * t + c[1]
    a = ((20 * c[5] * t + 12 * c[4]) * t + 6 * c[3]) * t + 2 * c[2]
    return p, v, a
