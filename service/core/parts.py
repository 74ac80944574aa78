"""Parts as obstacles with known motion, and the certified space-time clearance of a trajectory to them.

A part is an axis-aligned box riding a belt: at time t of the trajectory its centre is
``center + velocity * t``, until it reaches ``stops_at`` (the indexing station), where it stays.
Parts are not people: they get their own clearance (``part_clearance``), and the separation
monitoring's rules are unchanged by them.

``parts_clearance`` bounds the distance from the tool point, or from a box the tool carries
(``Payload``: Minkowski, the part's box grown by the payload's), to each part over the whole of
a trajectory, in space *and* time; with a ``stretch`` and a ``lag``, for every timing that
reaches the trajectory's time tau between tau and stretch tau + lag (a monitor that slows the
arm makes it late against a moving part: the part is then anywhere on its track over that window).
Relative to the part (or to the box that holds its track over the window), the tool's path is
again polynomial on each piece, once the pieces are cut where the part stops: a quintic less a
line, beside the box's half edges, linear. Its Bernstein control points hold it (the hull property,
as in ``bernstein``), so the distance of their bounding box to the box at its largest is a lower
bound over the piece. Pieces are halved only where that bound is undecided, and a curve point under
the clearance refuses at once. So a trajectory the bound admits keeps the clearance at every
instant, not only at samples.

Pure numpy, SI units.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import bernstein
from .envelope import Envelope
from .geometry import FloatArray
from .trajectory import Trajectory

DEFAULT_PART_CLEARANCE = 0.02  # the least distance from the tool (or its payload) to a part's box [m]
ON_TRACK_TOLERANCE = 1e-3  # ``stops_at`` must lie this close to the part's line of motion [m]


@dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class Part:
    """A box of ``size`` [m] (edges along the cell's axes) at ``center`` [m] at t = 0, moving at ``velocity`` [m/s].

    With ``stops_at`` [m] (on its line of motion, ahead of it) it stops there once reached; without,
    it moves on at ``velocity``. A part at rest has a zero velocity.
    """

    id: int
    center: FloatArray
    size: FloatArray
    velocity: FloatArray = field(default_factory=lambda: np.zeros(3))
    stops_at: FloatArray | None = None

    @cached_property
    def half(self) -> FloatArray:
        """Half its edges [m]."""
        return np.asarray(self.size, float) / 2.0

    @cached_property
    def stop_time(self) -> float:
        """When it comes to rest [s] (0: at rest already; inf: it never stops)."""
        v = np.asarray(self.velocity, float)
        speed2 = float(v @ v)
        if speed2 == 0.0:
            return 0.0
        if self.stops_at is None:
            return float("inf")
        return max(0.0, float((np.asarray(self.stops_at, float) - np.asarray(self.center, float)) @ v) / speed2)

    def center_at(self, t: FloatArray | float) -> FloatArray:
        """Its centre [m] at times ``t`` [s] ((n,) gives (n, 3))."""
        tt = np.minimum(np.asarray(t, float), self.stop_time)
        return np.asarray(self.center, float) + np.multiply.outer(tt, np.asarray(self.velocity, float))

    def velocity_at(self, t: float) -> FloatArray:
        """Its velocity [m/s] at time ``t`` [s]."""
        return np.asarray(self.velocity, float) if t < self.stop_time else np.zeros(3)

    def after(self, t: float) -> Part:
        """The same part ``t`` [s] later: what it is at the start of a trajectory that begins then."""
        moving = t < self.stop_time
        return Part(self.id, self.center_at(t), self.size, self.velocity if moving else np.zeros(3),
                    self.stops_at if moving else None)

    def rest_center(self) -> FloatArray | None:
        """Where it comes to rest [m] (None: it never does)."""
        return None if not np.isfinite(self.stop_time) else self.center_at(self.stop_time)

    def distance(self, points: FloatArray, t: FloatArray | float, grow: FloatArray | None = None) -> FloatArray:
        """The distance [m] of ``points`` (n, 3) [m] at times ``t`` [s] to its box (grown by ``grow`` half-edges)."""
        half = self.half if grow is None else self.half + grow
        return box_distance(np.asarray(points, float) - self.center_at(t), half)

    def swept(self, until: float, grow: float = 0.0, since: float = 0.0) -> Envelope:
        """A capsule holding it from ``since`` to ``until`` [s]: its centre's track, its circumradius + ``grow`` [m]."""
        a = self.center_at(since)
        b = self.center_at(until)
        r = float(np.linalg.norm(self.half)) + grow
        return Envelope(a[None], b[None], np.array([r]), (f"part {self.id}",))


@dataclass(frozen=True, eq=False)
class Payload:
    """A box the tool carries: ``size`` [m] (edges along the cell's axes), its centre at the tool point + ``offset``."""

    size: FloatArray
    offset: FloatArray = field(default_factory=lambda: np.zeros(3))

    @cached_property
    def half(self) -> FloatArray:
        """Half its edges [m]."""
        return np.asarray(self.size, float) / 2.0

    @property
    def radius(self) -> float:
        """The radius [m] of the sphere about the tool point that holds it."""
        return float(np.linalg.norm(np.abs(np.asarray(self.offset, float)) + self.half))


@dataclass(frozen=True)
class PartsClearance:
    """The least distance over a trajectory to the parts: ``bound`` certified [m], ``reached`` at a curve point [m]."""

    bound: float  # inf: no parts
    reached: float
    part: int | None  # the id of the part with the least bound


def box_distance(rel: FloatArray, half: FloatArray) -> FloatArray:
    """The distance [m] of points ``rel`` (..., 3) [m], relative to a box's centre, to the box of ``half`` edges."""
    gap = np.maximum(np.abs(rel) - half, 0.0)
    return np.asarray(np.sqrt(np.sum(gap * gap, axis=-1)))


def _hull_box_distance(ctrl: FloatArray) -> FloatArray:
    """A lower bound [m] of each piece's distance to its box, from control points (m, n+1, 6).

    The first three coordinates are the tool relative to the box's centre, the last three the box's
    half edges: the bounding box of the first against the largest of the second.
    """
    lo, hi = ctrl[:, :, :3].min(axis=1), ctrl[:, :, :3].max(axis=1)
    half = ctrl[:, :, 3:].max(axis=1)
    gap = np.maximum(np.maximum(lo - half, -half - hi), 0.0)
    return np.asarray(np.sqrt(np.sum(gap * gap, axis=-1)))


def _taylor_shift(coeffs: FloatArray, s: float) -> FloatArray:
    """Power coefficients (n+1, d) of ``u -> p(s + u)`` from those of ``p`` (n+1, d)."""
    c = np.array(coeffs, float)
    n = len(c) - 1
    for i in range(n):  # synthetic division, repeated: Horner's shift
        for j in range(n - 1, i - 1, -1):
            c[j] += s * c[j + 1]
    return c


def _cut(coeffs: FloatArray, t0: FloatArray, T: FloatArray, at: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The pieces (power coefficients, starts, durations [s]) with the one holding time ``at`` [s] cut in two there."""
    inside = np.flatnonzero((t0 < at - 1e-12) & (t0 + T > at + 1e-12))
    if not len(inside):
        return coeffs, t0, T
    i = int(inside[0])
    s = at - t0[i]
    second = _taylor_shift(coeffs[i], s)
    return (np.concatenate([coeffs[: i + 1], second[None], coeffs[i + 1:]]),
            np.concatenate([t0[: i + 1], [at], t0[i + 1:]]), np.concatenate([T[:i], [s, T[i] - s], T[i + 1:]]))


def _relative_pieces(traj: Trajectory, part: Part, offset: FloatArray, half: FloatArray, stretch: float,
                     lag: float) -> tuple[FloatArray, FloatArray]:
    """The tool (+ ``offset``) relative to where ``part`` may be, and that region's half edges: (m, n+1, 6), (m,).

    At the trajectory's time tau the tool may be there at any time from tau to ``stretch`` tau + ``lag``
    [s] (the monitor slows it at most that much), so the part may be anywhere it is over that window:
    in the box around both ends of its track then (the part's own box grown by the track's extent),
    whose centre and half edges are linear in tau on every piece once the pieces are cut where
    either end of the window reaches the part's stop. The first three coordinates are the tool less
    that box's centre, the last three its half edges (``half``: the part's, grown by a payload's).
    """
    coeffs, t0, T = np.asarray(traj.coeffs, float), np.asarray(traj.t0, float), np.asarray(traj.T, float)
    ts = part.stop_time
    if np.isfinite(ts):
        for at in sorted({ts, (ts - lag) / stretch}):
            coeffs, t0, T = _cut(coeffs, t0, T, at)
    m, n1 = coeffs.shape[0], coeffs.shape[1]
    v = np.asarray(part.velocity, float)
    c0 = np.asarray(part.center, float)
    rest = part.center_at(ts) if np.isfinite(ts) else c0
    mid = t0 + 0.5 * T
    a_moves, b_moves = mid < ts, stretch * mid + lag < ts
    a0 = np.where(a_moves[:, None], c0 + np.outer(t0, v), rest)  # the window's start: the part at tau
    a1 = np.where(a_moves[:, None], v, 0.0)
    b0 = np.where(b_moves[:, None], c0 + np.outer(stretch * t0 + lag, v), rest)  # its end: at stretch tau + lag
    b1 = np.where(b_moves[:, None], stretch * v, 0.0)
    e0, e1 = b0 - a0, b1 - a1
    sign = np.sign(e0 + e1 * (0.5 * T)[:, None])  # the track's extent keeps its sign on a piece
    out = np.zeros((m, n1, 6))
    out[:, :, :3] = coeffs
    out[:, 0, :3] -= 0.5 * (a0 + b0) - np.asarray(offset, float)
    out[:, 1, :3] -= 0.5 * (a1 + b1)
    out[:, 0, 3:] = half + 0.5 * sign * e0
    out[:, 1, 3:] = 0.5 * sign * e1
    return out, T


def part_clearance(traj: Trajectory, part: Part, threshold: float, payload: Payload | None = None,
                   atol: float = 1e-3, stretch: float = 1.0, lag: float = 0.0) -> tuple[float, float]:
    """``(lower, reached)`` to one part [m]: a bound over the whole trajectory, and a distance the tool reaches.

    With ``stretch`` >= 1 and ``lag`` >= 0 [s], the bound holds for every timing that reaches the
    trajectory's point of time tau no sooner than tau and no later than ``stretch`` tau + ``lag``
    (``_relative_pieces``); ``reached`` is then the distance to the box that holds the part's track
    over that window. Halving goes on until the bound decides ``distance >= threshold`` [m] either way
    and, while it holds, until ``lower`` is within ``atol`` [m] of ``reached`` (as ``bernstein.clearance``).
    """
    offset = np.zeros(3) if payload is None else np.asarray(payload.offset, float)
    half = part.half if payload is None else part.half + payload.half
    rel, T = _relative_pieces(traj, part, offset, half, max(stretch, 1.0), max(lag, 0.0))
    ctrl = bernstein.presplit(bernstein.control_points(rel, T))
    if not np.all(np.isfinite(ctrl)):
        return -float("inf"), -float("inf")  # nothing is certified of a motion that is not finite: refused

    def at_ends(points: FloatArray) -> float:
        return float(box_distance(points[:, :3], points[:, 3:]).min())

    reached = at_ends(np.concatenate([ctrl[:1, 0], ctrl[:, -1]]))
    settled = float("inf")
    lower = np.zeros(0)
    open_ = np.zeros(0, bool)
    for depth in range(bernstein.MAX_DEPTH + 1):
        lower = _hull_box_distance(ctrl)
        if depth:
            reached = min(reached, at_ends(ctrl[: len(ctrl) // 2, -1]))  # the new midpoints
        if reached < threshold:  # decided: the curve itself comes too close
            return min(settled, float(lower.min())), reached
        open_ = (lower < threshold) | (lower < reached - atol)
        settled = min(settled, float(lower[~open_].min(initial=np.inf)))
        if not open_.any():
            return settled, reached
        if depth == bernstein.MAX_DEPTH or 2 * int(open_.sum()) > bernstein.MAX_PIECES:
            break
        ctrl = bernstein.split(ctrl[open_])
    return min(settled, float(lower[open_].min())), reached


def parts_clearance(traj: Trajectory, parts: Sequence[Part], threshold: float, payload: Payload | None = None,
                    stretch: float = 1.0, lag: float = 0.0) -> PartsClearance:
    """The least certified distance [m] from the tool (or ``payload``) to any of ``parts`` over ``traj``.

    ``stretch`` and ``lag``: for every timing the monitor may impose (``part_clearance``). Stops at the
    first part whose bound falls under ``threshold`` [m] (the trajectory is refused then).
    """
    best = PartsClearance(float("inf"), float("inf"), None)
    for part in parts:
        lower, reached = part_clearance(traj, part, threshold, payload, stretch=stretch, lag=lag)
        if lower < best.bound:
            best = PartsClearance(lower, min(reached, best.reached), part.id)
        else:
            best = PartsClearance(best.bound, min(reached, best.reached), best.part)
        if lower < threshold:
            break
    return best


def screen_parts(traj: Trajectory, parts: Sequence[Part], times: FloatArray, payload: Payload | None = None) -> \
        tuple[float, int | None]:
    """The least distance [m] to a part the tool (or ``payload``) reaches at ``times`` [s], and that part's id."""
    if not parts:
        return float("inf"), None
    points = traj.at_time(times)[0] + (0.0 if payload is None else np.asarray(payload.offset, float))
    grow = None if payload is None else payload.half
    d = [(float(p.distance(points, times, grow).min()), p.id) for p in parts]
    return min(d, key=lambda x: x[0])


def swept_envelope(parts: Sequence[Part], until: float, grow: float = 0.0, since: float = 0.0) -> Envelope:
    """Capsules holding every part from ``since`` to ``until`` [s], grown by ``grow`` [m].

    For the lattice search (the whole move), and for the links between two samples of the arm.
    """
    if not parts:
        return Envelope.empty()
    caps = [p.swept(until, grow, since) for p in parts]
    return Envelope(np.concatenate([c.a for c in caps]), np.concatenate([c.b for c in caps]),
                    np.concatenate([c.radius for c in caps]), tuple(n for c in caps for n in c.names))
