"""Quintic polynomials of paper 3.2 and 4.4, from position, velocity and acceleration at both ends.

``u(t) = a0 + a1 t + a2 t^2 + a3 t^3 + a4 t^4 + a5 t^5`` with t in [0, T] [s] local to the
segment. Coefficients are arrays of shape (6, ...) so that one call serves all three axes.
"""

from __future__ import annotations

import numpy as np
from numba import njit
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
    ends = [np.asarray(x, dtype=np.float64) for x in (u0, v0, a0, u1, v1, a1, T)]
    shape = np.broadcast_shapes(*(x.shape for x in ends))
    flat = [x.reshape(-1) if x.shape == shape and x.flags.c_contiguous and x.flags.writeable
            else np.broadcast_to(x, shape).flatten() for x in ends]
    if not (flat[6] > 0).all():
        raise ValueError(f"T: segment duration must be > 0 s, got {flat[6].min()}")
    out = np.empty((6, flat[0].size))
    coefficients_into(flat[0], flat[1], flat[2], flat[3], flat[4], flat[5], flat[6], out)
    return out.reshape((6, *shape))


@njit("void(float64[:], float64[:], float64[:], float64[:], float64[:], float64[:], float64[:], float64[:, :])",
      cache=True)  # compiled at import (or loaded from numba's cache): one pass, where numpy took forty operations
def coefficients_into(u0, v0, a0, u1, v1, a1, d, out):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202, PLR0913
    """The closed form of ``quintic_coefficients`` for each element of the flattened ends, into ``out`` (6, n).

    Compiled; callable from other compiled code (``trajectory``'s fit).
    """
    for i in range(u0.shape[0]):
        h, t = u1[i] - u0[i], d[i]
        t2 = t * t
        t3 = t2 * t
        out[0, i], out[1, i], out[2, i] = u0[i], v0[i], 0.5 * a0[i]
        out[3, i] = (20 * h - (8 * v1[i] + 12 * v0[i]) * t - (3 * a0[i] - a1[i]) * t2) / (2 * t3)
        out[4, i] = (-30 * h + (14 * v1[i] + 16 * v0[i]) * t + (3 * a0[i] - 2 * a1[i]) * t2) / (2 * t3 * t)
        out[5, i] = (12 * h - 6 * (v1[i] + v0[i]) * t - (a0[i] - a1[i]) * t2) / (2 * t3 * t2)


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
