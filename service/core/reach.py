"""Where and when the operator reaches: learned online from what the tracker saw, for the choice among goals.

A goal the operator's envelope comes within the blocking distance of (``choice.blocking``) is
*visited*: an arm there then stands in his way and cannot move off until he leaves. An operator at
work visits the same places again and again, in a rhythm of his own (a part placed in a fixture,
his own work at the bench, the next part). ``ReachModel`` keeps the last ``HISTORY`` of the
envelope's samples and, for a goal, the visits it would have seen there: their start and end times.
From the gaps between one visit's end and the next one's start it estimates (``risk``) the chance
that a new visit starts within the time an arm going there now would spend there (travel, and its
stay), given how long ago the last one ended (the empirical hazard of the gaps seen, beside a prior of
``PRIOR_GAPS``: a place the operator came to once he may come back to within seconds). ``penalty``
prices it: that chance times the time a visit keeps the arm waiting (the visits' mean length, and
the arm's own restart). A goal never visited costs nothing; one visited before with no gap as long as
now since the last is overdue, at ``OVERDUE`` at most.

``usual`` is the same at a moment drawn at random over the history (the chance a window of the
horizon's length overlaps a visit), and ``excess`` the penalty now less the usual one: what going
there now costs beyond what going there at all costs. The choice adds the excess to each
alternative's predicted time (``core.choice``): it reaches for a place the operator comes to right
after he has left it (cheaper than usual: a negative excess), saves the places he never comes to for
when he is due back, and does the work elsewhere then. Pure numpy, SI units, times on any one
monotonic clock [s].
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .envelope import Envelope
from .geometry import FloatArray
from .kinematics import LINK_RADII

HISTORY = 120.0  # the samples kept [s]
SAMPLE_PERIOD = 0.05  # a sample is kept at most this often [s]
# What is assumed of a goal visited once before its rhythm is seen: that the operator comes back within seconds.
# These gaps count as so many seen ones, beside those seen there (after a few visits the goal's own rhythm rules).
PRIOR_GAPS = (2.0, 4.0, 6.0, 8.0, 10.0)  # [s]
OVERDUE = 0.9  # the chance of a visit when every gap seen was shorter than the time since the last [-]
RESTART = 1.0  # what a visit costs beyond its own length: the arm's stop on the wire, the move-off rule, a plan [s]
GOAL_KEY = 1e-3  # goals this close share their timeline [m]


@dataclass(frozen=True)
class Visits:
    """A goal's visits by the operator in the history: their start and end times [s] (an open one ends at now)."""

    starts: FloatArray
    ends: FloatArray
    open: bool  # a visit is under way now

    @property
    def gaps(self) -> FloatArray:
        """The time from each visit's end to the next one's start [s]."""
        return self.starts[1:] - self.ends[:-1]

    @property
    def mean_length(self) -> float:
        """The visits' mean length [s] (0 without any)."""
        return float(np.mean(self.ends - self.starts)) if len(self.starts) else 0.0


class ReachModel:
    """The operator's recent envelopes, and from them each goal's visits, risk and penalty.

    Each goal asked about keeps its distance series (the envelope's least distance to it at every
    sample kept), filled in from the history when first asked, then one sample at a time; up to
    ``GOALS_KEPT`` goals, the least recently asked forgotten first.
    """

    GOALS_KEPT = 64

    def __init__(self, history: float = HISTORY, period: float = SAMPLE_PERIOD) -> None:
        self.history = history
        self.period = period
        self._samples: deque[tuple[float, FloatArray, FloatArray, FloatArray]] = deque()  # (t, a, b, radius)
        self._series: dict[tuple[int, int, int], deque[float]] = {}  # goal key -> distance [m] per sample
        self._last = -np.inf

    def observe(self, t: float, envelope: Envelope | None) -> None:
        """The operator's envelope at ``t`` [s] (None or empty: nobody in the cell); kept every ``period``."""
        if t - self._last < self.period:
            return
        self._last = t
        if envelope is None or envelope.is_empty:
            sample = (t, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
        else:
            sample = (t, np.asarray(envelope.a), np.asarray(envelope.b), np.asarray(envelope.radius))
        self._samples.append(sample)
        if self._series:
            keys = list(self._series)
            d = _distances(np.array(keys, dtype=float) * GOAL_KEY, sample[1], sample[2], sample[3])
            for key, dist in zip(keys, d, strict=True):
                self._series[key].append(float(dist))
        while self._samples and self._samples[0][0] < t - self.history:
            self._samples.popleft()
            for series in self._series.values():
                series.popleft()

    @property
    def span(self) -> float:
        """How much time the history covers [s]."""
        return self._samples[-1][0] - self._samples[0][0] if len(self._samples) > 1 else 0.0

    def _distances_of(self, goal: FloatArray) -> FloatArray:
        """The envelope's least distance [m] to ``goal`` at every sample kept (inf with nobody)."""
        kx, ky, kz = (int(v) for v in np.round(np.asarray(goal, dtype=float) / GOAL_KEY))
        key = (kx, ky, kz)
        series = self._series.pop(key, None)  # re-inserted last: the most recently asked
        if series is None:
            g = np.array(key, dtype=float)[None] * GOAL_KEY
            series = deque(float(_distances(g, a, b, r)[0]) for _, a, b, r in self._samples)
            while len(self._series) >= self.GOALS_KEPT:
                self._series.pop(next(iter(self._series)))
        self._series[key] = series
        return np.fromiter(series, dtype=float, count=len(series))

    def visits(self, goal: FloatArray, blocking: float) -> Visits:
        """The visits of ``goal`` [m]: the samples where the envelope was within ``blocking`` [m] of the arm there.

        The arm at the goal is taken as the flange capsule around it (the tool's distance less its radius).
        """
        if not self._samples:
            return Visits(np.zeros(0), np.zeros(0), False)
        t = np.fromiter((s[0] for s in self._samples), dtype=float, count=len(self._samples))
        near = self._distances_of(goal) - float(LINK_RADII[-1]) < blocking
        edges = np.diff(np.concatenate([[0], near.astype(int), [0]]))
        first = np.flatnonzero(edges == 1)
        last = np.flatnonzero(edges == -1) - 1
        return Visits(t[first], t[last], bool(near[-1]))

    def risk(self, goal: FloatArray, blocking: float, horizon: float, now: float) -> float:
        """The chance [0, 1] that a visit of ``goal`` starts within ``horizon`` [s] of ``now`` [s]."""
        return _risk(self.visits(goal, blocking), horizon, now)

    def penalty(self, goal: FloatArray, blocking: float, horizon: float, now: float) -> float:
        """The expected wait [s] for the operator at ``goal``, for an arm there from ``now`` for ``horizon`` [s]."""
        v = self.visits(goal, blocking)
        p = _risk(v, horizon, now)
        return p * (v.mean_length + RESTART) if p > 0.0 else 0.0

    def usual(self, goal: FloatArray, blocking: float, horizon: float) -> float:
        """The penalty [s] at a moment drawn at random: the chance that a window of ``horizon`` [s] overlaps a visit.

        The visits' rate (their count over the span, or with one visit seen, one per the prior's mean gap
        and visit) times the window, and the share of time visited, times the wait a visit costs.
        """
        v = self.visits(goal, blocking)
        if len(v.starts) == 0 or self.span <= 0.0:
            return 0.0
        length = v.mean_length
        if len(v.gaps) == 0:
            rate = 1.0 / (float(np.mean(PRIOR_GAPS)) + length)
        else:
            rate = len(v.starts) / max(self.span, float(v.ends[-1] - v.starts[0]), 1e-9)
        overlap = min(rate * (horizon + length), 1.0)
        return overlap * (length + RESTART)

    def excess(self, goal: FloatArray, blocking: float, horizon: float, now: float) -> float:
        """``penalty`` now less ``usual`` [s]: negative where now is a better time than most to be there."""
        return self.penalty(goal, blocking, horizon, now) - self.usual(goal, blocking, horizon)

    def penalties(self, goals: FloatArray, blocking: float, horizons: FloatArray, now: float) -> FloatArray:
        """``penalty`` of each of ``goals`` (k, 3) [m], each with its own ``horizons`` (k,) [s]."""
        return np.array([self.penalty(g, blocking, float(h), now) for g, h in zip(np.asarray(goals, float),
                                                                                   horizons, strict=True)])

    def excesses(self, goals: FloatArray, blocking: float, horizons: FloatArray, now: float) -> FloatArray:
        """``excess`` of each of ``goals`` (k, 3) [m], each with its own ``horizons`` (k,) [s]."""
        return np.array([self.excess(g, blocking, float(h), now) for g, h in zip(np.asarray(goals, float),
                                                                                  horizons, strict=True)])


def _risk(v: Visits, horizon: float, now: float) -> float:
    """The empirical hazard of a visit starting within ``horizon`` [s] of ``now`` [s].

    Of the gaps (seen, and ``PRIOR_GAPS``) longer than the time since the last visit, the share that
    end within ``horizon`` more: 1 while a visit is under way, 0 before any visit, ``OVERDUE`` past them all.
    """
    if v.open:
        return 1.0
    if len(v.starts) == 0:
        return 0.0
    gaps = np.concatenate([v.gaps, PRIOR_GAPS])
    since = now - float(v.ends[-1])
    longer = gaps[gaps > since]
    if len(longer) == 0:
        return OVERDUE
    return float(np.mean(longer <= since + horizon))


def _distances(goals: FloatArray, a: FloatArray, b: FloatArray, r: FloatArray) -> FloatArray:
    """The least distance [m] of each of ``goals`` (k, 3) to the capsules (a, b, r) of one sample (inf: none)."""
    if len(r) == 0:
        return np.full(len(goals), np.inf)
    ab = b - a  # (m, 3)
    rel = goals[:, None, :] - a[None]  # (k, m, 3)
    s = np.clip(np.sum(rel * ab[None], axis=2) / np.maximum(np.sum(ab * ab, axis=1), 1e-12)[None], 0.0, 1.0)
    d = np.linalg.norm(rel - s[..., None] * ab[None], axis=2) - r[None]
    return np.asarray(d.min(axis=1))


