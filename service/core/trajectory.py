"""Piecewise-quintic Cartesian trajectories of the tool and the time law that builds them.

A ``Trajectory`` is a sequence of quintic segments (paper eq. 5) joined with equal
position, velocity and acceleration (eq. 6). ``via_points`` builds one through start,
waypoints and goal, at rest at both ends, so that the Cartesian speed stays at or under
``max_speed`` [m/s] and the acceleration norm at or under ``max_acceleration`` [m/s^2]:

* each edge of the polyline gets a ramp, an optional cruise at constant speed and a ramp,
  each ramp a quintic whose velocity follows a smoothstep (peak acceleration
  1.5 dv / T), so long moves cruise at the speed cap instead of the 1.875x slower
  single rest-to-rest quintic;
* at an interior waypoint the tool passes with a velocity along the bisector of the two
  edges, slower the sharper the turn (``corner_speed=0`` stops at every waypoint, and the
  path is then exactly the polyline);
* a final uniform time scaling makes the limits hold exactly; the peaks it scales by are
  certified bounds over the whole trajectory (``bernstein.max_norm``), not samples.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from . import bernstein
from .bernstein import quintic_peaks_kernel
from .geometry import FloatArray, kernel_array, vector_norm
from .quintic import coefficients_into

MAX_SPEED_CAP = 0.25  # ISO 10218-1 reduced speed, hard cap of the tool speed [m/s]
DEFAULT_MAX_ACCELERATION = 0.5  # default bound of the acceleration norm [m/s^2]
FIT_TOLERANCE = 1e-4  # fit_from_state: done when the peaks are within this share over the limits [-]
FIT_AIM = 1.0 - 5e-4  # ... aiming its steps this far under them [-]
FIT_STEPS = 8  # ... trajectories built at most [-]
FIT_MAX_STEP = 1.5  # ... one step changes log k by at most this [-]
FIT_K_MIN, FIT_K_MAX = 0.2, 20.0  # ... the time scalings it tries [-]
HEADROOM = 0.92  # share of the speed and acceleration limits a plan from rest uses, so a replan in motion
# can still turn or brake within the limits (a replan itself may use them all) [-]
RAMP_PEAK_FACTOR = 1.5  # peak acceleration of a smoothstep ramp = 1.5 dv / T [-]
PEAK_RTOL = 1e-5  # relative tightness of the certified peak bounds [-]
_GAUSS_S, _GAUSS_W = np.polynomial.legendre.leggauss(16)  # path-length quadrature on [-1, 1] per segment
_DERIV1 = np.arange(1.0, 6.0)  # d/dt t^i = i t^(i-1), i = 1..5
STATIONARY_DURATION = 0.01  # duration of a move whose start is its goal [s]


@njit("UniTuple(float64[:, :], 3)(float64[:], float64[:], float64[:, :, :], float64[:], float64)", cache=True)
def _evaluate(t0, T, coeffs, t, duration):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202
    """Position, velocity, acceleration (n, 3) at times ``t`` (n,) clamped to [0, duration], compiled (Horner)."""
    n, m = t.shape[0], T.shape[0]
    p, v, a = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    for i in range(n):
        ti = min(max(t[i], 0.0), duration)
        k = np.searchsorted(t0, ti, side="right") - 1
        k = min(max(k, 0), m - 1)
        x = ti - t0[k]
        for e in range(3):
            c0, c1, c2, c3, c4, c5 = coeffs[k, 0, e], coeffs[k, 1, e], coeffs[k, 2, e], coeffs[k, 3, e], \
                coeffs[k, 4, e], coeffs[k, 5, e]
            p[i, e] = ((((c5 * x + c4) * x + c3) * x + c2) * x + c1) * x + c0
            v[i, e] = (((5.0 * c5 * x + 4.0 * c4) * x + 3.0 * c3) * x + 2.0 * c2) * x + c1
            a[i, e] = ((20.0 * c5 * x + 12.0 * c4) * x + 6.0 * c3) * x + 2.0 * c2
    return p, v, a


@dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class Trajectory:
    """Quintic segments [m, s]: segment i spans ``[t0[i], t0[i] + T[i]]`` with ``coeffs[i]`` (6, 3).

    Coefficients are in local time (t - t0[i]). ``duration`` [s] is the sum of ``T``.
    """

    t0: FloatArray
    T: FloatArray
    coeffs: FloatArray

    @property
    def duration(self) -> float:
        """Total duration [s]."""
        return float(self.t0[-1] + self.T[-1])

    def at_time(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position [m], velocity [m/s], acceleration [m/s^2] at times ``t`` [s] (clamped to the span).

        A scalar ``t`` gives arrays of shape (3,); an array of n times gives (n, 3).
        """
        if isinstance(t, float | int):
            return self._at(float(t))
        tt = np.asarray(t, dtype=float)
        scalar = tt.ndim == 0
        flat = kernel_array(np.atleast_1d(tt).reshape(-1))
        t0, T, coeffs = (kernel_array(x) for x in (self.t0, self.T, self.coeffs))
        p, v, a = _evaluate(t0, T, coeffs, flat, self.duration)
        if scalar:
            return p[0], v[0], a[0]
        return p, v, a

    def _at(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``at_time`` for one time: Horner's scheme on the segment's six coefficients (the control loop's path)."""
        t = min(max(t, 0.0), self.duration)
        k = min(max(bisect.bisect_right(self.t0.tolist(), t) - 1, 0), len(self.T) - 1)
        x = t - float(self.t0[k])
        c = self.coeffs[k]
        p = c[5] * x + c[4]
        v = 5.0 * c[5] * x + 4.0 * c[4]
        a = 20.0 * c[5] * x + 12.0 * c[4]
        p = (p * x + c[3]) * x
        v = (v * x + 3.0 * c[3]) * x
        a = a * x + 6.0 * c[3]
        p = (p + c[2]) * x + c[1]
        v = (v + 2.0 * c[2]) * x + c[1]
        a = a * x + 2.0 * c[2]
        return p * x + c[0], v, a

    def sample_times(self, period: float) -> FloatArray:
        """Times [s] every ``period`` from 0, with ``duration`` itself as the last time."""
        n = int(np.floor(self.duration / period + 1e-9))
        t = np.arange(n + 1, dtype=float) * period
        if self.duration - t[-1] > 1e-9:
            t = np.append(t, self.duration)
        return np.asarray(t, dtype=float)

    def then(self, other: Trajectory) -> Trajectory:
        """The trajectory followed by ``other`` (which should start where and how it ends)."""
        return Trajectory(np.concatenate([self.t0, other.t0 + self.duration]), np.concatenate([self.T, other.T]),
                          np.concatenate([self.coeffs, other.coeffs]))

    def scaled(self, k: float) -> Trajectory:
        """The same path run ``k`` times slower (k > 1) or faster (k < 1)."""
        powers = np.power(float(k), -np.arange(6.0))
        return Trajectory(self.t0 * k, self.T * k, self.coeffs * powers[None, :, None])

    def control_points(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Bernstein control points of position (m, 6, 3), velocity (m, 5, 3) and acceleration (m, 4, 3)."""
        pos = bernstein.control_points(self.coeffs, self.T)
        vel = bernstein.derivative(pos, self.T)
        return pos, vel, bernstein.derivative(vel, self.T)

    def peaks(self) -> tuple[float, float]:
        """Peak speed [m/s] and peak acceleration norm [m/s^2]: certified upper bounds, tight to ``PEAK_RTOL``."""
        return bernstein.quintic_peaks(self.coeffs, self.T, PEAK_RTOL)

    def path_length(self) -> float:
        """Length [m] of the tool path: the speed integrated by 16-point Gauss-Legendre per segment."""
        half = 0.5 * self.T
        local = half[:, None] * (_GAUSS_S[None, :] + 1.0)  # (m, 16) local times
        P = np.power(local[..., None], np.arange(5.0))  # (m, 16, 5)
        vc = self.coeffs[:, 1:] * _DERIV1[None, :, None]  # (m, 5, 3) velocity coefficients
        v = np.einsum("mkj,mjd->mkd", P, vc)
        return float(np.sum(half[:, None] * _GAUSS_W[None, :] * np.linalg.norm(v, axis=-1)))

    def segments_table(self) -> list[dict[str, object]]:
        """Segments as plain data: time span [s] and coefficients per axis (x, y, z)."""
        return [
            {
                "t0": float(t0),
                "t1": float(t0 + T),
                "x": c[:, 0].tolist(),
                "y": c[:, 1].tolist(),
                "z": c[:, 2].tolist(),
            }
            for t0, T, c in zip(self.t0, self.T, self.coeffs, strict=True)
        ]


def _ramp_time(dv: float, max_acceleration: float) -> float:
    return RAMP_PEAK_FACTOR * dv / max_acceleration


@njit("float64(float64[:])", cache=True)
def _norm3(x):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202
    return math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])


@njit("float64[:](float64[:], float64[:], float64, float64, float64, float64)", cache=True)
def _corner_speeds(lengths, cos_turns, vmax, amax, corner_speed, start_speed):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202, PLR0913
    """Speed [m/s] at each of n points: ``start_speed`` at the start, 0 at the goal, slower at sharper turns.

    ``lengths`` (n - 1,) [m] are the edges'; ``cos_turns`` (n,) the cosine of the turn at each
    interior point. Each speed is reachable from both neighbours; the start speed is given and
    never lowered.
    """
    n = lengths.shape[0] + 1
    speeds = np.zeros(n)
    speeds[0] = start_speed
    for i in range(1, n - 1):
        cos_turn = min(max(cos_turns[i], -1.0), 1.0)
        speeds[i] = corner_speed * vmax * max(0.0, (1.0 + cos_turn) / 2.0)
    k = RAMP_PEAK_FACTOR / (2 * amax)
    for i in range(1, n):  # forward: reachable from the previous point
        speeds[i] = min(speeds[i], math.sqrt(speeds[i - 1] ** 2 + lengths[i - 1] / k))
    for i in range(n - 2, 0, -1):  # backward: can still slow down for the next point
        speeds[i] = min(speeds[i], math.sqrt(speeds[i + 1] ** 2 + lengths[i] / k))
    return speeds


@njit("Tuple((float64[:, :], float64[:, :], float64[:]))(float64[:, :], float64[:], float64, float64, float64)",
      cache=True)  # one compiled pass over the edges, where the same arithmetic in Python took most of a plan's check
def _polyline_knots(pts, v0, corner_speed, vmax, amax):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202
    """Knots (positions, velocities (K, 3)) and the durations of the pieces between them (K - 1,) through ``pts``.

    The first knot is the start with velocity ``v0``; along each edge a ramp, a cruise at
    the speed cap where the edge is long enough, and a ramp (``via_points``).
    """
    n = pts.shape[0]
    dirs = np.empty((n - 1, 3))
    lengths = np.empty(n - 1)
    for i in range(n - 1):
        e = pts[i + 1] - pts[i]
        lengths[i] = _norm3(e)
        dirs[i] = e / lengths[i]
    cos_turns = np.zeros(n)
    for i in range(1, n - 1):
        cos_turns[i] = dirs[i - 1, 0] * dirs[i, 0] + dirs[i - 1, 1] * dirs[i, 1] + dirs[i - 1, 2] * dirs[i, 2]
    speeds = _corner_speeds(lengths, cos_turns, vmax, amax, corner_speed, _norm3(v0))
    vel = np.zeros((n, 3))
    vel[0] = v0
    for i in range(1, n - 1):  # through a waypoint along the bisector of its edges
        bis = dirs[i - 1] + dirs[i]
        nb = _norm3(bis)
        if nb > 1e-9:
            vel[i] = speeds[i] * bis / nb
    kp = np.empty((3 * n - 2, 3))
    kv = np.empty((3 * n - 2, 3))
    dur = np.empty(3 * n - 3)
    kp[0], kv[0] = pts[0], v0
    j = 1
    k = RAMP_PEAK_FACTOR / (2 * amax)  # ramp distance = k * |w^2 - u^2|
    for i in range(n - 1):
        s0, s1, e, length = speeds[i], speeds[i + 1], dirs[i], lengths[i]
        # Cruise speed: as fast as the cap allows while both ramps fit in the edge.
        vc = min(vmax, math.sqrt(max((length / k + s0**2 + s1**2) / 2, 0.0)))
        vc = max(vc, s0, s1)
        d1 = k * (vc**2 - s0**2)
        d2 = k * (vc**2 - s1**2)
        t1 = RAMP_PEAK_FACTOR * max(vc - s0, _norm3(vc * e - vel[i])) / amax
        t2 = RAMP_PEAK_FACTOR * max(vc - s1, _norm3(vc * e - vel[i + 1])) / amax
        cruise = length - d1 - d2
        if cruise > 1e-9 and vc > 1e-9:
            kp[j], kv[j], dur[j - 1] = pts[i] + d1 * e, vc * e, t1
            kp[j + 1], kv[j + 1], dur[j] = pts[i + 1] - d2 * e, vc * e, cruise / vc
            kp[j + 2], kv[j + 2], dur[j + 1] = pts[i + 1], vel[i + 1], t2
            j += 3
        else:
            # The two ramps meet: one piece from the edge's start to its end taking both ramp times.
            kp[j], kv[j], dur[j - 1] = pts[i + 1], vel[i + 1], max(t1 + t2, length / max(vc, 1e-9), 1e-6)
            j += 1
    return kp[:j].copy(), kv[:j].copy(), dur[: j - 1].copy()


def dedupe(points: ArrayLike, tol: float = 1e-9) -> FloatArray:
    """The points [m] without consecutive duplicates (within ``tol`` [m]); the exact ends are kept."""
    pts = np.asarray(points, dtype=float)
    keep = [pts[0]]
    for p in pts[1:]:
        if vector_norm(p - keep[-1]) > tol:
            keep.append(p)
    if len(keep) > 1:
        keep[-1] = pts[-1]
    else:
        keep.append(pts[-1])
    return np.array(keep)


def from_knots(knots: Sequence[tuple[FloatArray, FloatArray, FloatArray]], durations: Sequence[float] | FloatArray) -> (
    Trajectory
):
    """Trajectory through knots (p, v, a) [m, m/s, m/s^2] with the given piece durations [s]."""
    if len(durations) != len(knots) - 1:
        raise ValueError("durations: need one duration per piece between consecutive knots")
    p, v, a = (np.array([k[i] for k in knots], dtype=float) for i in range(3))
    return _pieces(p, v, a, np.asarray(durations, dtype=float))


def _pieces(p: FloatArray, v: FloatArray, a: FloatArray, T: FloatArray) -> Trajectory:
    """``from_knots`` with the knots as arrays: positions, velocities, accelerations (K, 3), durations (K - 1,) [s]."""
    if not (T > 0).all():
        raise ValueError(f"T: segment duration must be > 0 s, got {T.min()}")
    p, v, a = kernel_array(p), kernel_array(v), kernel_array(a)
    m = len(T)
    out = np.empty((6, 3 * m))  # the kernel's flat form of quintic_coefficients, every axis of every piece at once
    coefficients_into(p[:-1].reshape(-1), v[:-1].reshape(-1), a[:-1].reshape(-1), p[1:].reshape(-1),
                      v[1:].reshape(-1), a[1:].reshape(-1), np.repeat(T, 3), out)
    t0 = np.concatenate([[0.0], np.cumsum(T)[:-1]])
    return Trajectory(t0, T, np.moveaxis(out.reshape(6, m, 3), 0, 1))


def via_points(
    points: ArrayLike,
    max_speed: float = MAX_SPEED_CAP,
    max_acceleration: float = DEFAULT_MAX_ACCELERATION,
    corner_speed: float = 0.6,
    start_velocity: ArrayLike | None = None,
    start_acceleration: ArrayLike | None = None,
    fit: bool = True,
) -> Trajectory:
    """Trajectory through ``points`` (n >= 2, 3) [m] within the speed and acceleration limits, at rest at the goal.

    From rest it uses ``HEADROOM`` of each limit, leaving a replan in motion room to turn.

    ``corner_speed`` in [0, 1] is the share of ``max_speed`` kept through a straight-on
    waypoint; 0 stops at every waypoint. The start is at rest unless ``start_velocity``
    [m/s] and ``start_acceleration`` [m/s^2] are given: then the trajectory leaves the start
    with exactly that state, which is how a replan continues the motion in progress
    (velocity and acceleration continuous across the switch).

    ``fit=False`` skips the final timing to the limits: from rest the same path, not yet
    timed; in motion nearly the same. For a cheap path length, never for motion.
    """
    pts = dedupe(points)
    zero = np.zeros(3)
    v0 = zero if start_velocity is None else np.asarray(start_velocity, dtype=float)
    a0 = zero if start_acceleration is None else np.asarray(start_acceleration, dtype=float)
    moving = vector_norm(v0) > 1e-12 or vector_norm(a0) > 1e-12
    if not 0.0 <= corner_speed <= 1.0:
        raise ValueError(f"corner_speed: must be within [0, 1], got {corner_speed}")
    stationary = vector_norm(pts[-1] - pts[0]) < 1e-9 and len(pts) == 2
    if stationary:  # start equals goal: one segment that comes to rest there
        t = max(STATIONARY_DURATION, _ramp_time(vector_norm(v0), max_acceleration) * 2)
        kp, kv, durations = np.array([pts[0], pts[0]]), np.array([v0, zero]), np.array([t])
    else:
        if not moving:
            max_speed, max_acceleration = HEADROOM * max_speed, HEADROOM * max_acceleration
        kp, kv, durations = _polyline_knots(pts, kernel_array(v0), float(corner_speed), float(max_speed),
                                            float(max_acceleration))
    ka = np.zeros_like(kp)
    ka[0] = a0
    if moving and (fit or stationary):
        return fit_from_state(kp, kv, ka, durations, max_speed, max_acceleration)
    traj = _pieces(kp, kv, ka, durations)
    return fit_limits(traj, max_speed, max_acceleration) if fit and not stationary else traj


def fit_limits(traj: Trajectory, max_speed: float, max_acceleration: float) -> Trajectory:
    """The trajectory uniformly time-scaled so its peaks meet the limits (slower or faster).

    The certified peaks scale exactly (speed by 1/k, acceleration by 1/k^2), so one
    measurement suffices; a hair of margin covers rounding.
    """
    vpk, apk = traj.peaks()
    k = max(vpk / max_speed, np.sqrt(apk / max_acceleration))
    return traj.scaled(k * (1 + 1e-6)) if k > 0 else traj


def fit_from_state(
    p: FloatArray, v: FloatArray, a: FloatArray, durations: FloatArray, max_speed: float, max_acceleration: float,
) -> Trajectory:
    """Like ``fit_limits`` for the knots ``p``, ``v``, ``a`` (K, 3) and ``durations`` (K - 1,) [s], the first fixed.

    The first knot's velocity and acceleration stay as given.

    Time-scaling by k multiplies every duration by k and divides the other knots' velocities
    by k (accelerations by k^2): the pieces after the first are then the k = 1 ones time-scaled
    (their peaks scale as 1/k and 1/k^2, measured once), and only the first piece, from the fixed
    start, changes otherwise, so the peaks no longer scale as 1/k. The peak ratio r(k) (the
    larger of speed and square-root acceleration over their limits) is driven to the limit by
    secant steps on log r against log k, which also go faster (k < 1) where slowing down makes
    the fixed start's first piece worse; each step builds and bounds the first piece only. Done at
    r <= 1 + FIT_TOLERANCE, usually in two or three steps; otherwise the k with the least r after
    ``FIT_STEPS`` (verification, which allows 1e-3, decides).
    """
    T0 = np.asarray(durations, dtype=float)
    p, v, a = kernel_array(p), kernel_array(v), kernel_array(a)
    rest = _pieces(p[1:], v[1:], a[1:], T0[1:]) if len(p) > 2 else None  # the pieces after the first, at k = 1
    r_rest = 0.0
    if rest is not None:
        vpk, apk = rest.peaks()
        r_rest = max(vpk / max_speed, float(np.sqrt(apk / max_acceleration)))  # at k: r_rest / k

    to_b, l4, r4, l3, r3 = bernstein.bernstein_matrices()
    lk = _fit_log_scaling(p[0], v[0], a[0], p[1], v[1], a[1], float(T0[0]), r_rest,
                          float(max_speed), float(max_acceleration), to_b, l4, r4, l3, r3)
    k = float(np.exp(lk))
    first = np.empty((6, 3))
    coefficients_into(p[0], v[0], a[0], p[1], v[1] / k, a[1] / k**2, np.full(3, T0[0] * k), first)
    piece = Trajectory(np.zeros(1), T0[:1] * k, first[None])
    return piece if rest is None else piece.then(rest.scaled(k))


_FIT_SIGNATURE = "float64[:], " * 6 + "float64, " * 4  # the ends (3,) each; t, r_rest, vmax, amax
_MATRICES = "float64[:, :], float64[:, :], float64[:, :], float64[:, :], float64[:, :]"


@njit(f"float64({_FIT_SIGNATURE}float64, {_MATRICES})", cache=True)
def _first_ratio(p0, v0, a0, p1, v1, a1, t, k, r_rest, vmax, amax, to_b, l4, r4, l3, r3):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202, PLR0913, E501
    """The peak ratio of the fit at time scaling ``k``: its first piece's, or the rest's ``r_rest / k``."""
    out = np.empty((6, 3))
    coefficients_into(p0, v0, a0, p1, v1 / k, a1 / (k * k), np.full(3, t * k), out)
    vpk, apk = quintic_peaks_kernel(out.reshape(1, 6, 3), np.full(1, t * k), to_b, l4, r4, l3, r3, PEAK_RTOL,
                                    bernstein.MAX_DEPTH, bernstein.MAX_PIECES)
    return max(vpk / vmax, np.sqrt(apk / amax), r_rest / k)


@njit(f"float64({_FIT_SIGNATURE}{_MATRICES})", cache=True)
def _fit_log_scaling(p0, v0, a0, p1, v1, a1, t, r_rest, vmax, amax, to_b, l4, r4, l3, r3):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202, PLR0913, E501
    """``fit_from_state``'s secant steps, compiled: log k of the time scaling chosen."""
    r = _first_ratio(p0, v0, a0, p1, v1, a1, t, 1.0, r_rest, vmax, amax, to_b, l4, r4, l3, r3)
    best_r, best_lk = r, 0.0
    lk, lr = 0.0, np.log(r)
    slope = -1.0  # d log r / d log k of a plain time scaling: -1 (speed) to -2 (acceleration); then measured
    for _ in range(FIT_STEPS - 1):
        if r <= 1 + FIT_TOLERANCE:
            return lk
        step = min(max((np.log(FIT_AIM) - lr) / slope, -FIT_MAX_STEP), FIT_MAX_STEP)
        lk_next = min(max(lk + step, np.log(FIT_K_MIN)), np.log(FIT_K_MAX))
        if lk_next == lk:
            break
        r = _first_ratio(p0, v0, a0, p1, v1, a1, t, np.exp(lk_next), r_rest, vmax, amax, to_b, l4, r4, l3, r3)
        if r < best_r:
            best_r, best_lk = r, lk_next
        lr_next = np.log(r)
        slope = (lr_next - lr) / (lk_next - lk)
        lk, lr = lk_next, lr_next
        if abs(slope) < 1e-6:
            break
    return best_lk  # none met the limits: the least r
