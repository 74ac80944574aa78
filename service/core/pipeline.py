"""The planner pipeline: ``plan(problem) -> PlanResult``, verified or failed with a reason.

Strategies: ``direct`` (no waypoint), ``search`` (the exact lattice planner), ``mlp`` (a
learned waypoint proposer, passed in by the caller) and ``auto``, which tries direct,
then mlp when a proposer is given, then search. Every candidate goes through the same
realisation: a quintic trajectory through its waypoints, pruning of waypoints that are
not needed, least-squares shortening, and continuous verification. Only a verified
trajectory is ever returned. The model alone (``mlp`` forced), with no search behind it,
tries its proposals once more with their waypoints moved within their cells (``core.refine``).

Parts with known motion (``core.parts``) are verified in space and time: the trajectory keeps
``part_clearance`` from each at every instant. The lattice search, which knows no time, keeps
clear of each part's track over the move (a capsule around it), so what it finds verifies; a
carried ``payload`` grows the clearance to the person by the sphere that holds it.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from enum import IntEnum
from functools import cached_property, partial

import numpy as np

from . import refine
from .envelope import DEFAULT_CLEARANCE, Envelope
from .geometry import FloatArray, vector_norm
from .grid import DEFAULT_GRID, Grid
from .parts import DEFAULT_PART_CLEARANCE, Part, Payload, swept_envelope
from .search import search_path
from .smoothing import SHORTENING_WEIGHTS, shorten
from .trajectory import (
    DEFAULT_MAX_ACCELERATION,
    MAX_SPEED_CAP,
    RAMP_PEAK_FACTOR,
    Trajectory,
    from_knots,
    via_points,
)
from .verify import Verification, verify

AUTO_MLP_CANDIDATES = 2  # learned proposals tried by auto before search (forced mlp tries all) [-]
REFINED_TRIES = 3  # refined moves of one proposal realised by the model alone, shortest first [-]
CORNER_SPEEDS = (0.6, 0.0)  # corner-speed shares tried through waypoints, smooth first [-]
STRATEGIES = ("auto", "direct", "search", "mlp")


class PlanStatus(IntEnum):
    """Stable outcome codes of ``plan`` (the ``status`` of the `spader plan` contract, lower-cased)."""

    OK = 0
    INVALID_INPUT = 1
    START_IN_ENVELOPE = 2
    GOAL_IN_ENVELOPE = 3
    NO_SAFE_PATH = 4
    MODEL_UNAVAILABLE = 5
    START_IN_PART = 6
    GOAL_IN_PART = 7


@dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class PlanProblem:
    """A planning request in SI units: tool start and goal [m], the human, limits and clearance."""

    start: FloatArray
    goal: FloatArray
    envelope: Envelope = field(default_factory=Envelope.empty)
    clearance: float = DEFAULT_CLEARANCE  # [m]
    max_speed: float = MAX_SPEED_CAP  # [m/s]
    max_acceleration: float = DEFAULT_MAX_ACCELERATION  # [m/s^2]
    grid: Grid = DEFAULT_GRID
    start_velocity: FloatArray = field(default_factory=lambda: np.zeros(3))  # replanning from motion [m/s]
    start_acceleration: FloatArray = field(default_factory=lambda: np.zeros(3))  # [m/s^2]
    parts: tuple[Part, ...] = ()  # boxes with known motion, from the trajectory's t = 0
    part_clearance: float = DEFAULT_PART_CLEARANCE  # the least distance from the tool (or payload) to a part [m]
    payload: Payload | None = None  # a box the tool carries
    # every timing that reaches the trajectory's time tau by part_stretch tau + part_lag is clear of the parts too
    part_stretch: float = 1.0  # [-]
    part_lag: float = 0.0  # [s]


@dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class PlanResult:
    """Outcome of ``plan``; ``trajectory`` is set only when ``status`` is OK (and it is verified)."""

    status: PlanStatus
    reason: str
    planner: str  # "direct", "search", "mlp" or "none"
    trajectory: Trajectory | None = None
    waypoints: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))  # final waypoints [m]
    proposed_waypoints: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))  # [m]
    verification: Verification | None = None
    path_length: float = float("nan")  # [m]
    unoptimized_length: Callable[[], float] | None = field(default=None, repr=False, compare=False)  # when asked
    timings_us: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when a verified trajectory was found."""
        return self.status == PlanStatus.OK

    @cached_property
    def path_length_unoptimized(self) -> float:
        """Path length [m] through the proposed waypoints, before pruning and shortening.

        Reported only, so it is computed when first asked, not while planning: it takes
        building a trajectory the plan does not use.
        """
        return float("nan") if self.unoptimized_length is None else self.unoptimized_length()


#: A learned proposer: ranked candidate waypoint sets (each (k, 3) [m]) for a problem.
WaypointProposer = Callable[[PlanProblem], Iterable[FloatArray]]


@dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class Realised:
    """A verified trajectory for one waypoint proposal, after pruning and shortening."""

    trajectory: Trajectory
    verification: Verification
    waypoints: FloatArray
    path_length: float
    unoptimized_length: Callable[[], float]  # path length [m] of the proposal itself, when asked


class _Timer:
    def __init__(self) -> None:
        self.us: dict[str, float] = {}

    def add(self, name: str, since: float) -> float:
        now = time.perf_counter()
        self.us[name] = self.us.get(name, 0.0) + (now - since) * 1e6
        return now


def _polyline(problem: PlanProblem, waypoints: FloatArray) -> FloatArray:
    """Start, ``waypoints`` (k, 3) and goal [m], in order."""
    return np.vstack([problem.start, np.asarray(waypoints, dtype=float).reshape(-1, 3), problem.goal])


def _check(problem: PlanProblem, waypoints: FloatArray, corner_speed: float) -> tuple[
    Trajectory, Verification
]:
    pts = _polyline(problem, waypoints)
    traj = via_points(
        pts, problem.max_speed, problem.max_acceleration, corner_speed, problem.start_velocity,
        problem.start_acceleration,
    )
    return traj, _verify(problem, traj)


def _verify(problem: PlanProblem, traj: Trajectory) -> Verification:
    """``verify`` with everything ``problem`` asks of a trajectory."""
    return verify(
        traj, problem.envelope, problem.clearance, problem.grid.box_lo, problem.grid.box_hi,
        problem.max_speed, problem.max_acceleration, problem.start, problem.goal, problem.start_velocity,
        problem.parts, problem.part_clearance, problem.payload, problem.part_stretch, problem.part_lag,
    )


SWEEP_SLACK = 2.0  # the lattice search keeps clear of the parts' tracks over this many straight moves' time [-]
SWEEP_EXTRA = 1.0  # and this much more [s]


def obstacle_envelope(problem: PlanProblem) -> Envelope:
    """What the lattice search and the network's grid keep clear of.

    The person's envelope and each part's track over the move, grown to the part clearance (and
    the carried part's size).
    """
    if not problem.parts:
        return problem.envelope
    until = SWEEP_SLACK * vector_norm(problem.goal - problem.start) / problem.max_speed + SWEEP_EXTRA
    grow = max(0.0, problem.part_clearance + (problem.payload.radius if problem.payload else 0.0) - problem.clearance)
    swept = swept_envelope(problem.parts, until, grow)
    env = problem.envelope
    if env.is_empty:
        return swept
    return Envelope(np.concatenate([env.a, swept.a]), np.concatenate([env.b, swept.b]),
                    np.concatenate([env.radius, swept.radius]), env.names + swept.names)


def _part_at(problem: PlanProblem, point: FloatArray, t: float | None) -> tuple[float, int | None]:
    """The least distance [m] from the tool (or payload) at ``point`` [m] to a part at time ``t`` [s] (None: at rest).

    With ``t`` None only the parts that come to rest count, where they rest: the goal a part will stand on.
    """
    best: tuple[float, int | None] = (float("inf"), None)
    pay = problem.payload
    q = np.asarray(point, float)[None] + (0.0 if pay is None else pay.offset)
    for part in problem.parts:
        when = t if t is not None else part.stop_time
        if not np.isfinite(when):
            continue
        d = float(part.distance(q, when, None if pay is None else pay.half)[0])
        if d < best[0]:
            best = (d, part.id)
    return best


class _Checks:
    """``_check`` once per polyline and corner speed within one plan: the same trajectory is never built twice.

    The direct path is tried by ``auto`` first, then often proposed again by the model, and
    pruning a proposal's one waypoint comes back to it too; ``_check`` is a pure function of its
    arguments, so a repeat returns what the first call did. A polyline without corners takes no
    corner speed: its trajectory is the same at every one.
    """

    def __init__(self, problem: PlanProblem) -> None:
        self.problem = problem
        self._done: dict[tuple[bytes, float], tuple[Trajectory, Verification]] = {}

    def __call__(self, waypoints: FloatArray, corner_speed: float) -> tuple[Trajectory, Verification]:
        wps = np.ascontiguousarray(waypoints, dtype=float).reshape(-1, 3)
        key = (wps.tobytes(), corner_speed if len(wps) else -1.0)
        if key not in self._done:
            self._done[key] = _check(self.problem, wps, corner_speed)
        return self._done[key]


def _refined(problem: PlanProblem, waypoints: FloatArray) -> list[FloatArray]:
    """``core.refine.in_cell_moves`` of a proposal that did not verify (the direct move: from its nearest cell)."""
    g = problem.grid
    wps = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    if len(wps) == 0:
        if problem.envelope.is_empty:
            return []
        wps = refine.nearest(problem.start, problem.goal, problem.envelope.distance,
                             lambda p: g.centre(g.cell_of(p)))
    return refine.in_cell_moves(problem.start, problem.goal, wps, g.pitch, g.box_lo, g.box_hi,
                                partial(_polylines_clear, problem))


def _polyline_clear(problem: PlanProblem, waypoints: FloatArray) -> bool:
    """``_polylines_clear`` for one candidate (k, 3) [m]: one distance call on its segments."""
    if problem.envelope.is_empty:
        return True
    pts = _polyline(problem, waypoints)
    return bool(problem.envelope.segment_distance(pts[:-1], pts[1:]).min() >= problem.clearance)


def _polylines_clear(problem: PlanProblem, candidates: list[FloatArray]) -> list[bool]:
    """Whether each polyline start-waypoints-goal keeps the clearance: a cheap screen before a trajectory is built.

    With ``corner_speed`` 0 the trajectory is exactly this polyline, so a polyline that
    fails cannot verify; a faster trajectory only cuts its corners by a few centimetres.
    Screening only ever drops a candidate, it never lets one through unverified. One
    vectorised distance call serves all ``candidates`` (each (k, 3) [m]).
    """
    if problem.envelope.is_empty or not candidates:
        return [True] * len(candidates)
    polylines = [_polyline(problem, w) for w in candidates]
    a = np.concatenate([p[:-1] for p in polylines])
    b = np.concatenate([p[1:] for p in polylines])
    d = problem.envelope.segment_distance(a, b)
    ends = np.cumsum([len(p) - 1 for p in polylines])
    return [bool(seg.min() >= problem.clearance) for seg in np.split(d, ends[:-1])]


def realise(problem: PlanProblem, waypoints: FloatArray, checks: _Checks | None = None) -> Realised | None:
    """The shortest verified trajectory through (a pruned, shortened version of) ``waypoints``, or None.

    Smooth corners first (``CORNER_SPEEDS``; the straight line has no corner: one); see
    ``_realise_at`` for one corner speed. ``checks``: the trajectories ``plan`` built already.
    """
    wps = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    if not _polyline_clear(problem, wps):
        return None
    checks = _Checks(problem) if checks is None else checks
    for corner in CORNER_SPEEDS if len(wps) else CORNER_SPEEDS[:1]:
        r = _realise_at(problem, wps, corner, checks)
        if r is not None:
            return r
    return None


def _realise_at(problem: PlanProblem, proposed: FloatArray, corner: float, checks: _Checks) -> Realised | None:
    """Prune, then shorten, then verify, at one corner speed; None when nothing through ``proposed`` verifies.

    Prune: drop each waypoint whose removal still verifies (paper Fig. 15). Shorten: the
    least-squares ladder, whose lowest weight (the shortest path) is tried first; usually
    it verifies and is the only trajectory checked. Otherwise the unshortened waypoints
    must verify (else this corner speed fails, as the ladder lies between them and the
    blocked straight line), and the shortest rung that verifies, if any, is kept.
    """
    wps, kept = proposed, None
    k = 0
    while k < len(wps):
        fewer = np.delete(wps, k, axis=0)
        if _polyline_clear(problem, fewer):
            traj, ver = checks(fewer, corner)
            if ver.ok:
                wps, kept = fewer, (traj, ver)
                continue
        k += 1
    ladder = [shorten(problem.start, wps, problem.goal, w) for w in SHORTENING_WEIGHTS] if len(wps) else []
    rungs = [q for q, clear in zip(ladder, _polylines_clear(problem, ladder), strict=True) if clear][::-1]
    best = None
    if rungs:
        traj, ver = checks(rungs[0], corner)
        if ver.ok:
            best = (traj, ver, rungs[0])
    if best is None:
        if kept is None:
            kept = checks(wps, corner)
            if not kept[1].ok:
                return None
        best = (*kept, wps)
        base_length = kept[0].path_length()
        for q in rungs[1:]:
            traj, ver = checks(q, corner)
            if ver.ok:
                if traj.path_length() < base_length:
                    best = (traj, ver, q)
                break
    traj, ver, final = best
    length = traj.path_length()
    if final is proposed:
        unoptimized = partial(float, length)
    else:
        unoptimized = partial(_geometry_length, problem, proposed, corner, length)
    return Realised(traj, ver, final, length, unoptimized)


def _geometry_length(problem: PlanProblem, waypoints: FloatArray, corner: float, at_least: float) -> float:
    """Path length [m] of the (unchecked) trajectory through ``waypoints``: what pruning and shortening saved.

    At least ``at_least`` [m], the optimised length: pruning and shortening do not lengthen a path.
    """
    return max(at_least, via_points(_polyline(problem, waypoints), problem.max_speed, problem.max_acceleration, corner,
                                    problem.start_velocity, problem.start_acceleration, fit=False).path_length())


def _failure(status: PlanStatus, reason: str, timer: _Timer, t_start: float) -> PlanResult:
    timer.add("total", t_start)
    return PlanResult(status, reason, "none", timings_us=timer.us)


def plan(problem: PlanProblem, strategy: str = "auto", proposer: WaypointProposer | None = None,
         refined: bool = True) -> PlanResult:
    """Plan a verified trajectory for ``problem`` with ``strategy`` (see module docstring).

    ``refined``: the model alone (``mlp``), when none of its proposals verifies, tries them again with
    their waypoints moved within their cells (``core.refine``); a caller with other options may skip it.
    """
    timer = _Timer()
    t_start = t = time.perf_counter()
    if strategy not in STRATEGIES:
        return _failure(PlanStatus.INVALID_INPUT, f"planner: unknown strategy {strategy!r}", timer, t_start)
    g = problem.grid
    for name in ("start", "goal"):
        p = getattr(problem, name)
        if not (np.shape(p) == (3,) and np.all(np.isfinite(p)) and g.contains(p)):
            return _failure(PlanStatus.INVALID_INPUT, f"{name}: outside the workspace box", timer, t_start)
    if not 0 < problem.max_speed <= MAX_SPEED_CAP:
        return _failure(PlanStatus.INVALID_INPUT, f"max_speed: must be in (0, {MAX_SPEED_CAP}] m/s", timer, t_start)
    if not problem.max_acceleration > 0 or not problem.clearance >= 0:
        return _failure(PlanStatus.INVALID_INPUT, "max_acceleration and clearance must be positive", timer, t_start)
    if problem.payload is not None:  # the person keeps his clearance from the carried box: from its sphere
        problem = replace(problem, clearance=problem.clearance + problem.payload.radius)
    env = problem.envelope
    d_start = float(env.distance(problem.start))
    d_goal = float(env.distance(problem.goal))
    t = timer.add("check", t)
    if d_start < problem.clearance:
        return _failure(
            PlanStatus.START_IN_ENVELOPE,
            f"start is {d_start:.3f} m from the human envelope, under the clearance {problem.clearance:.3f} m",
            timer, t_start,
        )
    if d_goal < problem.clearance:
        return _failure(
            PlanStatus.GOAL_IN_ENVELOPE,
            f"goal is {d_goal:.3f} m from the human envelope, under the clearance {problem.clearance:.3f} m",
            timer, t_start,
        )
    for name, status, when in (("start", PlanStatus.START_IN_PART, 0.0), ("goal", PlanStatus.GOAL_IN_PART, None)):
        d_part, part_id = _part_at(problem, getattr(problem, name), when)
        if d_part < problem.part_clearance:
            at = "at the start" if when is not None else "where it comes to rest"
            return _failure(status, f"{name} is {d_part:.3f} m from part {part_id} {at}, under the part clearance "
                                    f"{problem.part_clearance:.3f} m", timer, t_start)
    if strategy == "mlp" and proposer is None:
        return _failure(PlanStatus.MODEL_UNAVAILABLE, "planner mlp: no waypoint model is loaded", timer, t_start)

    def done(planner: str, r: Realised, proposed: FloatArray) -> PlanResult:
        timer.add("total", t_start)
        return PlanResult(
            PlanStatus.OK, "ok", planner, r.trajectory, r.waypoints, proposed, r.verification,
            r.path_length, r.unoptimized_length, timer.us,
        )

    empty = np.zeros((0, 3))
    checks = _Checks(problem)
    if strategy in ("auto", "direct"):
        r = realise(problem, empty, checks)
        t = timer.add("direct", t)
        if r is not None:
            return done("direct", r, empty)
        if strategy == "direct":
            return _failure(PlanStatus.NO_SAFE_PATH, "direct path is not safe", timer, t_start)
    if strategy in ("auto", "mlp") and proposer is not None:
        candidates = proposer(problem)
        if strategy == "auto":
            candidates = itertools.islice(candidates, AUTO_MLP_CANDIDATES)
        tried = []
        for candidate in candidates:
            r = realise(problem, candidate, checks)
            if r is not None:
                timer.add("mlp", t)
                return done("mlp", r, np.asarray(candidate).reshape(-1, 3))
            tried.append(np.asarray(candidate).reshape(-1, 3))
        t = timer.add("mlp", t)
        if strategy == "mlp":
            # the model alone has no search behind it: its cells again, each waypoint's place refined (core.refine)
            for candidate in tried if refined else []:
                for moved in _refined(problem, candidate)[:REFINED_TRIES]:
                    r = realise(problem, moved, checks)
                    if r is not None:
                        timer.add("refine", t)
                        return done("mlp", r, candidate)
            timer.add("refine", t)
            return _failure(PlanStatus.NO_SAFE_PATH, "no waypoint proposal of the model verified", timer, t_start)
    found = search_path(problem.start, problem.goal, obstacle_envelope(problem), problem.clearance, problem.grid)
    t = timer.add("search", t)
    r = realise(problem, found.waypoints, checks) if found.waypoints is not None else None
    t = timer.add("realise", t)
    if r is not None and found.waypoints is not None:
        return done("search", r, found.waypoints)
    if _moving(problem):
        braked = _after_braking(problem, strategy, proposer)
        if braked is not None:
            timer.add("braking", t)
            timer.add("total", t_start)
            return replace(braked, timings_us=timer.us)
    reason = found.reason if found.waypoints is None else "searched path did not verify as a trajectory"
    return _failure(PlanStatus.NO_SAFE_PATH, reason, timer, t_start)


def _moving(problem: PlanProblem) -> bool:
    return vector_norm(problem.start_velocity) > 1e-9 or vector_norm(problem.start_acceleration) > 1e-9


def _after_braking(problem: PlanProblem, strategy: str, proposer: WaypointProposer | None) -> PlanResult | None:
    """Brake to rest along the current motion, then plan from there; the whole is verified.

    The fallback of a replan in motion, when no trajectory can turn away from the state
    the tool is in: velocity and acceleration stay continuous, and the tool stops on its
    way rather than in a protective stop.
    """
    v0 = np.asarray(problem.start_velocity, dtype=float)
    a0 = np.asarray(problem.start_acceleration, dtype=float)
    zero = np.zeros(3)
    # Velocity cubic in time from (v0, a0) to rest over T: it stops at p0 + v0 T / 2 + a0 T^2 / 12.
    t_brake = max(RAMP_PEAK_FACTOR * vector_norm(v0) / problem.max_acceleration, 0.05)
    brake = None
    for _ in range(8):
        p_stop = problem.start + 0.5 * v0 * t_brake + a0 * t_brake**2 / 12
        candidate = from_knots([(problem.start, v0, a0), (p_stop, zero, zero)], [t_brake])
        vpk, apk = candidate.peaks()
        if vpk <= problem.max_speed and apk <= problem.max_acceleration:
            brake = candidate
            break
        t_brake *= 1.25
    if brake is None or not problem.grid.contains(p_stop):
        return None
    # from where it stops, the parts as they are then (``plan`` grows the clearance by the payload again: as posed)
    posed = problem.clearance - (problem.payload.radius if problem.payload is not None else 0.0)
    rest = replace(problem, start=p_stop, start_velocity=zero, start_acceleration=zero, clearance=posed,
                   parts=tuple(p.after(t_brake) for p in problem.parts))
    inner = plan(rest, strategy, proposer)
    if not inner.ok or inner.trajectory is None:
        return None
    whole = brake.then(inner.trajectory)
    ver = _verify(problem, whole)
    if not ver.ok:
        return None
    return replace(inner, trajectory=whole, verification=ver, reason="ok (braked to rest first)",
                   waypoints=np.vstack([p_stop, inner.waypoints]),
                   path_length=whole.path_length(), unoptimized_length=inner.unoptimized_length)
