"""Planning that knows the monitor: whole-arm verified candidates ranked by the time they will take.

The tool's planner (``pipeline.plan``: direct, the learned proposals, search) makes a candidate
at the requested clearance and, when that one would be slowed by the separation monitoring,
the learned proposals others at larger clearances (detours farther from the person, each from
the first ``DETOUR_PROPOSALS`` proposals; the search, slower, is the first candidate's fallback
only; when the first finds no plan, none is asked for, as a detour keeps the requested
clearance too); a detour whose clearance the first
candidate keeps itself is not asked for (the proposals would give that path back), nor one cut
(by the ends' own distance from the person) to a clearance already planned for, and a
candidate whose trajectory was judged before is not judged again, and none is asked for once the time
spent and the longest candidate so far would not fit in ``ArmProblem.budget`` (an anytime rule: the
first candidate is always planned; the clock is ``ArmProblem.clock``, and the time spent counts from
``ArmProblem.sent``, when the caller sent the job, so the way to a planner process is spent too).
Each gets the posture that keeps the arm farthest from the person (``arm.choose_posture``), its whole arm is
predicted at samples (``arm.predict``: no link nearer than ``link_clearance``, every sample reachable), and
the monitor's override along it is predicted (``arm.predict_speed``). The candidate that reaches
the goal soonest wins: a detour that keeps moving beats a short path that stops. If every
candidate stops somewhere, the one that gets farthest before it does. A detour that could not
arrive sooner even at the speed its tool's separation allows (``arm.least_duration``, no IK) is
not predicted at all. The winner's whole arm is certified between the samples too
(``arm.certified``); one that fails gives way to the next. Nothing unverified wins.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .arm import (
    ArmPath,
    ObstacleTracks,
    PostureSchedule,
    SpeedPrediction,
    certified,
    choose_posture,
    least_duration,
    obstacle_bound,
    predict,
    predict_speed,
    window_separations,
)
from .envelope import Envelope
from .geometry import FloatArray
from .parts import DEFAULT_PART_CLEARANCE, Part
from .pipeline import PlanProblem, PlanResult, WaypointProposer, plan
from .ssm import SsmParameters

DETOURS = (0.0, 0.08, 0.16)  # extra tool clearance of the candidates [m]
DETOUR_PROPOSALS = 2  # the learned proposals a detour tries (as ``auto`` before its search; a detour has no search) [-]
DETOUR_WORTH = 0.15  # detours are tried when the monitor is predicted to make a candidate this much slower [-]
# No link of a planned arm touches the person (certified); how near it may come while moving is the monitor's
# to say (S_p, at least 0.14 m standing here), and the speed prediction counts where it would stop the arm.
LINK_CLEARANCE = 0.0  # [m]
OVER_BUDGET = "not planned: over the"  # the verdict of a detour the budget cut begins so [-]
PART_START_SLACK = 0.002  # links that stand nearer a part than its clearance plan this much less than they stand [m]
PART_START_FLOOR = 0.005  # ... down to this [m]


@dataclass(frozen=True, eq=False)
class ArmProblem:
    """What whole-arm planning needs beyond the tool's problem."""

    seed: FloatArray  # joints at the start [rad]
    posture: FloatArray  # the posture the arm holds at the start [rad]
    body: Envelope  # the monitored person (hands included), for the links and the monitor
    reaction_time: float  # T_r [s]
    sensing_z: float  # Z_d [m]
    band: float = 0.0  # what the person can close between two updates [m]
    measured_speed: float | None = None  # the person's monitored speed [m/s] (None: the ISO 13855 speeds)
    params: SsmParameters = field(default_factory=SsmParameters)
    link_clearance: float = LINK_CLEARANCE  # [m]
    detours: tuple[float, ...] = DETOURS  # [m]
    budget: float = math.inf  # the planning time a detour must fit in, with the time spent [s]
    clock: Callable[[], float] = time.perf_counter  # [s]
    # When the job left the caller, on ``clock`` [s]: the budget counts from then, the way to the planner
    # included (None: from the planner's start). ``time.perf_counter`` is CLOCK_MONOTONIC on Linux, one
    # clock for the service and its planner process.
    sent: float | None = None
    # Parts with known motion (``core.parts``), from the trajectory's t = 0: between two samples of the arm at
    # trajectory times t0 and t1, every link keeps ``part_clearance`` from each part's track over [t0, stretch t1 +
    # lag] (the monitor may make the arm that late), certified as for the person (the tool is verified in space-time).
    parts: tuple[Part, ...] = ()
    part_clearance: float = DEFAULT_PART_CLEARANCE  # [m]
    part_stretch: float = 1.0  # [-]
    part_lag: float = 0.0  # [s]


@dataclass(frozen=True, eq=False)
class Candidate:
    """One candidate as it was judged."""

    detour: float  # extra clearance [m]
    planner: str
    duration: float  # the trajectory's own [s]
    predicted: float  # at the monitor's predicted override [s] (inf: it stops)
    stops_at: float | None  # [s]
    link_bound: float  # certified least link separation [m]
    verdict: str  # "chosen", "slower", "links too close", "unreachable", "no plan: ..."


@dataclass(frozen=True, eq=False)
class ArmPlan:
    """The chosen plan: the tool's result, the arm along it and the posture it holds, and what was compared."""

    result: PlanResult
    path: ArmPath | None = None
    speed: SpeedPrediction | None = None
    candidates: tuple[Candidate, ...] = ()

    @property
    def ok(self) -> bool:
        """True when a candidate was verified, tool and arm."""
        return self.result.ok and self.path is not None

    @property
    def budget_cut(self) -> bool:
        """True when the planning budget cut a detour (``ArmProblem.budget``)."""
        return any(c.verdict.startswith(OVER_BUDGET) for c in self.candidates)

    @property
    def trajectory(self):  # noqa: ANN201 - the tool's Trajectory, or None
        """The tool's trajectory when ok."""
        return self.result.trajectory if self.ok else None

    @property
    def reason(self) -> str:
        """Why no candidate was chosen, or "ok"."""
        if self.ok:
            return self.result.reason
        verdicts = [c.verdict for c in self.candidates]
        return "; ".join(dict.fromkeys(verdicts)) if verdicts else self.result.reason

    @property
    def planner(self) -> str:
        """Who made the chosen tool path."""
        return self.result.planner

    @property
    def waypoints(self) -> FloatArray:
        """The chosen path's waypoints [m]."""
        return self.result.waypoints

    @property
    def posture(self) -> PostureSchedule | None:
        """The posture schedule of the chosen plan."""
        return None if self.path is None else self.path.schedule


def _first_proposals(proposer: WaypointProposer | None) -> WaypointProposer | None:
    """``proposer`` cut to its first ``DETOUR_PROPOSALS`` proposals."""
    if proposer is None:
        return None
    return lambda problem: itertools.islice(proposer(problem), DETOUR_PROPOSALS)


def progress(c: tuple[Candidate, PlanResult, ArmPath, SpeedPrediction]) -> tuple[float, float]:
    """Sort key: finite predicted time first and shortest; then, for plans that stop, the farthest stop."""
    cand = c[0]
    if np.isfinite(cand.predicted):
        return (0.0, cand.predicted)
    return (1.0, -(cand.stops_at or 0.0) / max(cand.duration, 1e-9))


#: A judged candidate before its certification: what it was judged as, its tool plan, arm and predicted speed.
Judged = tuple[Candidate, PlanResult, ArmPath, SpeedPrediction]


@dataclass(frozen=True, eq=False)
class Judgement:
    """Every candidate of one problem as judged (the judged ones not yet certified between samples)."""

    judged: list[Judged]  # ranked by ``progress``, best first
    rejected: list[Candidate]
    first: PlanResult | None  # the first candidate's tool plan (its reason when nothing planned)

    @property
    def best(self) -> Judged | None:
        """The candidate predicted to arrive soonest (not yet certified), if any."""
        return self.judged[0] if self.judged else None


def plan_arm(problem: PlanProblem, arm: ArmProblem, proposer: WaypointProposer | None = None) -> ArmPlan:
    """The candidate that reaches the goal soonest under the monitor, tool and whole arm verified."""
    return certify_best(judge_arm(problem, arm, proposer), arm)


def judge_arm(problem: PlanProblem, arm: ArmProblem, proposer: WaypointProposer | None = None) -> Judgement:
    """Plan and judge the candidates of ``problem`` (the module docstring's rules), none yet certified."""
    judged: list[Judged] = []
    rejected: list[Candidate] = []
    first: PlanResult | None = None
    seen: list[bytes] = []
    asked: list[float] = []  # the clearances planned for [m]
    # a detour keeps farther from the person along the way, but the ends are where they are
    ends = min(float(problem.envelope.distance(problem.start)), float(problem.envelope.distance(problem.goal)))
    began = arm.clock()
    longest, last = 0.0, began  # the longest candidate so far, and when the last one began [s]
    since = began if arm.sent is None else min(arm.sent, began)  # the budget's start [s]
    for detour in arm.detours:
        clearance = problem.clearance + detour
        now = arm.clock()
        longest, last = max(longest, now - last), now
        if detour > 0.0:
            clearance = min(clearance, ends - 1e-3)
            if clearance <= problem.clearance + 0.02:
                break  # no room for a detour worth the name
            if any(abs(clearance - c) < 1e-6 for c in asked):
                continue  # cut to the same clearance as the detour before it: the same problem, planned already
        if detour > 0.0 and proposer is None:
            break  # detours come from the learned proposals (the search is the first candidate's fallback only)
        if detour > 0.0 and first is not None and first.verification is not None and \
                first.verification.clearance_bound >= clearance:
            continue  # the first candidate keeps this clearance itself: no path farther from the person to ask for
        if detour > 0.0 and (now - since) + longest > arm.budget:
            rejected.append(Candidate(detour, "none", 0.0, float("inf"), None, float("-inf"),
                                      f"{OVER_BUDGET} {arm.budget * 1e3:.0f} ms budget"))
            break  # another candidate would take the plan past its budget: the ones judged are ranked
        asked.append(clearance)
        result = plan(replace(problem, clearance=clearance), "auto" if detour == 0.0 else "mlp",
                      proposer if detour == 0.0 else _first_proposals(proposer), refined=False)
        first = first if first is not None else result
        if not result.ok or result.trajectory is None:
            rejected.append(Candidate(detour, "none", 0.0, float("inf"), None, float("-inf"),
                                      f"no plan: {result.reason}"))
            if detour == 0.0:
                # Larger clearances cannot do better: a detour keeps the requested clearance too, and the tool's
                # planner found no path at it with everything it has (direct, the proposals, the search, braking
                # first). Detours are for a path the monitor slows less, not for a path at all (in 553 jobs recorded
                # in the collaborative cell, none of the 151 the first candidate failed had a detour that planned).
                break
            continue
        traj = result.trajectory
        # The same trajectory as a candidate before (a detour's learned proposal is often the direct path itself,
        # when it keeps the larger clearance too): the same arm and the same time, so it is not judged again.
        key = np.round(traj.T, 9).tobytes() + np.round(traj.coeffs, 9).tobytes()
        if key in seen:
            continue
        seen.append(key)
        soonest = min((c[0].predicted for c in judged), default=float("inf"))
        if np.isfinite(soonest) and least_duration(traj, arm.body, arm.reaction_time, arm.sensing_z, arm.params,
                                                   arm.band, arm.measured_speed) >= soonest:
            # even as fast as its tool's separation could allow, it arrives no sooner than one already judged
            rejected.append(Candidate(detour, result.planner, traj.duration, float("inf"), None, float("-inf"),
                                      "slower at best"))
            continue
        end = choose_posture(traj, arm.seed, arm.posture, arm.body)
        path = predict(traj, arm.seed, PostureSchedule(arm.posture, end, traj.duration), arm.body, arm.link_clearance,
                       certify=False)  # only the candidate that wins needs its bound between the samples
        verdict = "" if path.reachable else "unreachable"
        if not verdict and path.bound < arm.link_clearance:
            verdict = f"links too close ({path.bound:.3f} m)"
        if verdict:
            rejected.append(Candidate(detour, result.planner, traj.duration, float("inf"), None, path.bound, verdict))
            continue
        speed = predict_speed(traj, path, arm.body, arm.reaction_time, arm.sensing_z, arm.params, arm.band,
                              arm.measured_speed)
        judged.append((Candidate(detour, result.planner, traj.duration, speed.duration, speed.stops_at, path.bound,
                                 ""), result, path, speed))
        if speed.stops_at is None and speed.duration <= traj.duration * (1.0 + DETOUR_WORTH):
            break  # the monitor will hardly slow this one: a detour, longer, would not arrive sooner
    judged.sort(key=progress)
    return Judgement(judged, rejected, first)


def judge_direct(problem: PlanProblem, arm: ArmProblem) -> Judgement:
    """The straight move to the goal as a program without planning would run it, judged under the monitor.

    No path around the person and no posture: the tool's straight trajectory (planned against
    ``problem``'s envelope, which a fixed-path program leaves empty), the arm along it as the PLC's
    IK holds the posture it starts in, and the override the monitor will set along it (``arm.body``).
    Its links are not kept from the person: the monitor stops it where it must. Only an unreachable
    path is refused.
    """
    result = plan(problem, "direct")
    if not result.ok or result.trajectory is None:
        return Judgement([], [Candidate(0.0, "none", 0.0, float("inf"), None, float("-inf"),
                                        f"no plan: {result.reason}")], result)
    traj = result.trajectory
    path = predict(traj, arm.seed, PostureSchedule(arm.posture, arm.posture, traj.duration), arm.body, certify=False)
    if not path.reachable:
        return Judgement([], [Candidate(0.0, result.planner, traj.duration, float("inf"), None, path.bound,
                                        "unreachable")], result)
    speed = predict_speed(traj, path, arm.body, arm.reaction_time, arm.sensing_z, arm.params, arm.band,
                          arm.measured_speed)
    cand = Candidate(0.0, result.planner, traj.duration, speed.duration, speed.stops_at, path.bound, "")
    return Judgement([(cand, result, replace(path, certified=True), speed)], [], result)


def certify_best(j: Judgement, arm: ArmProblem) -> ArmPlan:
    """The best of ``j``'s candidates whose whole arm certifies between the samples too; nothing unverified wins."""
    ranked: list[Candidate] = []
    rejected = list(j.rejected)
    best = None
    for cand, result, path, speed in j.judged:  # the fastest whose whole arm certifies between the samples too
        if best is not None:
            ranked.append(replace(cand, verdict="slower"))
            continue
        assert result.trajectory is not None
        path = certified(path, result.trajectory, arm.body, arm.link_clearance)
        if path.bound < arm.link_clearance:
            rejected.append(replace(cand, link_bound=path.bound, verdict=f"links too close ({path.bound:.3f} m)"))
            continue
        if arm.parts:
            clearance = parts_clearance_from(path, arm)
            to_parts = obstacle_bound(path, result.trajectory, part_tracks(arm), clearance)
            if to_parts < clearance:
                rejected.append(replace(cand, link_bound=path.bound,
                                        verdict=f"links too close to a part's track ({to_parts:.3f} m)"))
                continue
        best = (replace(cand, link_bound=path.bound, verdict="chosen"), result, path, speed)
        ranked.append(best[0])
    if best is None:
        first = j.first
        return ArmPlan(first if first is not None and not first.ok else _failed(first), None, None,
                       tuple(rejected))
    return ArmPlan(best[1], best[2], best[3], tuple(ranked + rejected))


def parts_clearance_from(path: ArmPath, arm: ArmProblem) -> float:
    """The links' clearance to the parts [m] for a plan along ``path``.

    ``arm.part_clearance``; for links that already stand nearer a part (over a part just put down,
    say), ``PART_START_SLACK`` less than they stand, down to ``PART_START_FLOOR``: the arm may move
    away, never nearer than it stands.
    """
    a, b, r = part_tracks(arm)(np.zeros(1), np.zeros(1))
    at_start = float(window_separations(path.q[:1], path.q[:1], a, b, r).min())
    if at_start >= arm.part_clearance + PART_START_SLACK:
        return arm.part_clearance
    return max(PART_START_FLOOR, min(arm.part_clearance, at_start - PART_START_SLACK))


def part_tracks(arm: ArmProblem) -> ObstacleTracks:
    """Where ``arm``'s parts may be while the arm is between trajectory times t0 and t1 [s] (its stretched window).

    Each part's track from t0 to ``part_stretch`` t1 + ``part_lag``, a capsule of its circumradius.
    """
    def tracks(t0: FloatArray, t1: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        until = arm.part_stretch * t1 + arm.part_lag
        a = np.stack([p.center_at(t0) for p in arm.parts], axis=1).reshape(len(t0), len(arm.parts), 3)
        b = np.stack([p.center_at(until) for p in arm.parts], axis=1).reshape(len(t0), len(arm.parts), 3)
        r = np.broadcast_to(np.array([float(np.linalg.norm(p.half)) for p in arm.parts]), (len(t0), len(arm.parts)))
        return a, b, np.ascontiguousarray(r)

    return tracks


def _failed(result: PlanResult | None) -> PlanResult:
    """A tool plan that verified but whose arm did not: the plan is refused."""
    from .pipeline import PlanStatus

    reason = "the whole arm does not verify along any candidate"
    return PlanResult(PlanStatus.NO_SAFE_PATH, reason, "none", timings_us=result.timings_us if result else {})
