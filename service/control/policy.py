"""When the controller asks for a plan, and what it asks: from rest, or ahead on the moving trajectory.

In motion, every new human estimate is checked against what is left of the trajectory
(the predicted envelope, every 20 ms of trajectory time); when clearance would be lost the
plan starts a few ticks ahead, from the trajectory's own (unscaled) state there, so the
switch is continuous whatever the speed override is. A detour is tried for a shortcut now
and then (paper Fig. 15). At rest, a start is tried at most every 50 ms, and a failed one
again only when the human data has changed or half a second has passed.

A move with alternatives is planned as a choice (``core.choice``): from rest every start
chooses again (the current goal kept unless it is blocked, has no plan that may start, or is
much slower), and in motion a new human estimate that blocks the current goal, or makes another
much better (the operator just left it: ``_better_goal``), asks for a choice ahead on the
trajectory, which switches to another goal only with a verified plan to it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from ..core.arm import ArmPath
from ..core.arm_plan import ArmProblem
from ..core.choice import STOPS_AT_ONCE, SWITCH_GAIN, MoveOff, blocking, initial_direction, time_bound
from ..core.envelope import Envelope
from ..core.geometry import FloatArray
from ..core.parts import Part, Payload
from ..core.pipeline import PlanProblem
from ..core.trajectory import Trajectory
from ..settings import Settings
from .clock import Now
from .follower import TrajectoryFollower
from .human import HumanEstimate
from .moves import Move, MoveState
from .replanner import PlanContext, PlanJob, PlanOutcome

REPLAN_LEAD_TICKS = 3  # a replan in motion starts this many ticks ahead on the current trajectory [-]
CHECK_PERIOD = 0.02  # sampling of the remaining trajectory in the clearance check [s]
SHORTCUT_PERIOD = 0.25  # least time between two attempts to shorten a detour [s]
SHORTCUT_MARGIN = 0.03  # extra clearance a shortcut must keep [m]
SHORTCUT_GAIN = 0.3  # a shorter trajectory is adopted when it arrives this much earlier [s]
SHORTCUT_MIN_LEFT = 0.5  # no shortcut is tried with less than this left of the trajectory [s]
START_INTERVAL = 0.1  # starts from rest are tried at most this often [s]
RETRY_PERIOD = 0.5  # a failed start is tried again this often when the human data has not changed [s]
START_SLACK = 0.005  # a plan from nearer than the clearance keeps this less than the start's distance [m]
REPLAN_BACKOFF = 0.1  # after a failed replan that left the path clear, the next is tried this much later [s]
GOAL_BLOCKED_PERIOD = 0.25  # least time between two choices in motion for a blocked goal [s]


class Action(Enum):
    """What the controller does with a finished plan."""

    DROP = "drop"  # made for a context that is no longer current, or a shortcut not worth it
    STOP = "stop"  # a protective stop with the reason
    WAIT = "wait"  # from rest: no start now; the move waits for the reason and is tried again
    BRAKE = "brake"  # in motion: brake along the path (a category 2 stop) unless a later plan takes over
    START = "start"  # from rest: follow the trajectory
    SWITCH = "switch"  # in motion: take the trajectory over at the switch time
    RETRY = "retry"  # in motion: the switch time has passed; ask again


@dataclass(frozen=True, eq=False)
class Decision:
    """The action for a finished plan, and its reason, trajectory and (whole-arm) arm path."""

    action: Action
    reason: str = ""
    trajectory: Trajectory | None = None
    arm: ArmPath | None = None
    index: int | None = None  # a choice's goal (a move with alternatives)
    switch: str = ""  # ... and why it replaces the current one


#: Builds the whole-arm part of a job from the joints [rad] and posture [rad] the arm starts with.
ArmFactory = Callable[[FloatArray, FloatArray], ArmProblem]


class ReplanPolicy:
    """The controller's planning requests and the bookkeeping that spaces them."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.fixed_path = settings.motion_policy != "spader"  # the comparison policies: the straight path only
        self._checked_version = 0  # the human estimate last checked against the moving trajectory
        self._last_shortcut = -np.inf  # monotonic [s]
        self._last_start = -np.inf  # monotonic [s]
        self._start_failed = False
        self._replan_after = -np.inf  # monotonic [s]: no human-update replan before this
        self._refused: tuple[FloatArray, float] | None = None  # the last start the monitor refused: direction, speed
        self._start_version = -1
        self._last_goal_check = -np.inf  # monotonic [s]: the last choice in motion for a blocked goal
        # the expected wait for the operator at each of a move's goals from a start [m] (the controller's reach model)
        self.penalties: Callable[[FloatArray, FloatArray], FloatArray | None] | None = None
        # the parts as they will be at a monotonic time [s] (a cell with a conveyor: the controller's PartsTracker)
        self.parts: Callable[[float], tuple[Part, ...]] | None = None
        self.exempt: frozenset[int] = frozenset()  # parts exempt from their clearance now (a pick's way down)
        self.payload: Payload | None = None  # the part the tool carries

    def _problem(self, start: FloatArray, goal: FloatArray, est: HumanEstimate, margin: float = 0.0,
                 v: FloatArray | None = None, a: FloatArray | None = None, at: float | None = None) -> PlanProblem:
        """The tool's planning problem; with ``parts``, against them as they will be at ``at`` (monotonic [s])."""
        s = self.settings
        envelope = Envelope.empty() if self.fixed_path else est.predicted  # a fixed path ignores the person
        start = np.clip(start, s.box_lo, s.box_hi)
        clearance = s.clearance + margin
        if not envelope.is_empty and margin == 0.0:
            # An arm that already stands nearer than the clearance plans a way that never comes nearer than
            # it stands (it moves away first), down to the stop distance; the monitor judges the motion.
            near = float(envelope.distance(start)) - START_SLACK
            if s.stop_distance <= near < clearance:
                clearance = near
        parts = tuple(p for p in (self.parts(at) if self.parts is not None and at is not None else ())
                      if p.id not in self.exempt)
        return PlanProblem(start=start, goal=goal, envelope=envelope,
                           clearance=clearance,
                           start_velocity=np.zeros(3) if v is None else v,
                           start_acceleration=np.zeros(3) if a is None else a,
                           parts=parts, part_clearance=s.part_clearance, part_stretch=s.part_stretch,
                           part_lag=s.part_lag, payload=self.payload, grid=s.grid)

    def _job(self, ctx: PlanContext, problem: PlanProblem, arm: ArmFactory | None, seed: FloatArray | None,
             posture: FloatArray | None, move: Move | None = None, move_off: MoveOff | None = None) -> PlanJob:
        """The job for ``problem``; for a ``move`` with alternatives, a choice among its goals."""
        whole = arm(seed, posture) if arm is not None and seed is not None and posture is not None else None
        if whole is not None and problem.parts:  # the links keep clear of the parts too
            whole = replace(whole, parts=problem.parts, part_clearance=problem.part_clearance,
                            part_stretch=problem.part_stretch, part_lag=problem.part_lag)
        if move is not None and move.alternatives and whole is not None:
            penalties = self.penalties(problem.start, move.goals) if self.penalties is not None else None
            return PlanJob(ctx, problem, whole, strategy="direct" if self.fixed_path else "auto", goals=move.goals,
                           current=move.goal_index if move.committed else None, move_off=move_off,
                           penalties=penalties)
        if self.fixed_path:
            return PlanJob(ctx, problem, strategy="direct")
        return PlanJob(ctx, problem, whole)

    def from_rest(self, move: Move, start: FloatArray, est: HumanEstimate, generation: int, now: Now,
                  arm: ArmFactory | None = None, joints: FloatArray | None = None,
                  move_off: MoveOff | None = None) -> PlanJob | None:
        """A plan for ``move`` from the standing arm at ``start`` [m], unless one was tried too recently.

        Whole-arm with ``arm``, from the arm's ``joints`` [rad] (its posture too, at rest). A plan
        the monitor refused (``move_off``) is not made again until the monitor would let that one
        move off, or ``RETRY_PERIOD`` has passed: the arm waits without planning at every update.
        A move with alternatives is a choice among them, the monitor's rule going with the job.
        """
        since = now.mono - self._last_start
        if since < START_INTERVAL or (self._start_failed and est.version == self._start_version
                                      and since < RETRY_PERIOD):
            return None
        if self._refused is not None and move_off is not None and since < RETRY_PERIOD and \
                move_off(*self._refused) is not None:
            return None
        self._last_start, self._start_version, self._refused = now.mono, est.version, None
        purpose = "new move" if move.state in (MoveState.PLANNING, MoveState.WAITING) else "resume"
        ctx = PlanContext(move.id, generation, purpose, now.mono, start=np.array(start, dtype=float),
                          parts_at=now.mono if self.parts is not None else None)
        return self._job(ctx, self._problem(start, move.goal, est, at=now.mono), arm, joints, joints, move,
                         move_off)

    def new_move(self) -> None:
        """A new move is tried at once, whatever was tried before."""
        self._last_start, self._start_failed, self._refused = -np.inf, False, None

    def in_motion(self, move: Move | None, follower: TrajectoryFollower, est: HumanEstimate, generation: int,
                  now: Now, braking: str | None, arm: ArmFactory | None = None,
                  joints: FloatArray | None = None) -> PlanJob | None:
        """A replan ahead when the human is in the way, a new move, a shortcut, or a blocked goal; else None.

        A blocked goal: the operator blocks the goal of a move with alternatives, and another may be
        chosen. ``joints`` [rad]: the arm's as fed back, where the trajectory has no arm planned along it. A
        fixed-path policy replans only for a new move or a blocked goal.
        """
        if move is None or follower.switch_pending:
            return None
        purpose = None
        new_sample = est.version != self._checked_version and now.mono >= self._replan_after
        if new_sample:
            self._checked_version = est.version
        if new_sample and not self.fixed_path:
            rest = follower.remaining_points(CHECK_PERIOD)
            blocked = len(rest) > 0 and float(np.min(est.predicted.distance(rest))) < self.settings.clearance
            if blocked or braking is not None:
                purpose = "human update"
        here = follower.joints_at(follower.tau)
        here = joints if here is None else here
        if purpose is None and new_sample and move.alternatives and arm is not None and here is not None and \
                now.mono - self._last_goal_check >= GOAL_BLOCKED_PERIOD:
            self._last_goal_check = now.mono
            if blocking(move.goal, arm(here, here)):
                purpose = "goal blocked"
            elif self._better_goal(move, follower):
                purpose = "better goal"
        if purpose is None and move.state is MoveState.PLANNING:
            purpose = "new move"
        shortcut_due = now.mono - self._last_shortcut >= SHORTCUT_PERIOD
        if (purpose is None and not self.fixed_path and move.planner != "direct" and shortcut_due
                and follower.remaining_time() > SHORTCUT_MIN_LEFT):
            self._last_shortcut, purpose = now.mono, "shortcut"
        if purpose is None:
            return None
        ahead = follower.ahead(REPLAN_LEAD_TICKS * self.settings.tick_period)
        if ahead is None:
            return None  # too near the end to switch: the monitor and the tool check keep watch
        p, v, a, tau = ahead
        at = now.mono + (tau - follower.tau)  # its t = 0 at the earliest: the arm at full speed until the switch
        ctx = PlanContext(move.id, generation, purpose, now.mono, traj_id=follower.traj_id, tau_switch=tau,
                          parts_at=at if self.parts is not None else None)
        problem = self._problem(p, move.goal, est, SHORTCUT_MARGIN if purpose == "shortcut" else 0.0, v, a, at)
        seed = follower.joints_at(tau)
        seed = joints if seed is None else seed
        posture = follower.arm.schedule.at(tau) if follower.arm is not None else seed
        job = self._job(ctx, problem, arm, seed, posture, None if purpose == "shortcut" else move)
        if purpose == "shortcut" and job.arm is not None:
            # a shortcut is the direct way or nothing: the detours' time law from a moving start is the costly part
            # of a plan (measured: 90 to 240 ms with them, 30 ms without), and a detour is no shortcut
            job = replace(job, arm=replace(job.arm, detours=(0.0,)))
        return job

    def _better_goal(self, move: Move, follower: TrajectoryFollower) -> bool:
        """True when another of ``move``'s goals may be worth turning to.

        By its least travel from here and what the operator's reach costs there (``penalties``), it is
        ``SWITCH_GAIN`` sooner than what is left to the current one. The choice asked for decides (it
        turns only for a verified plan predicted that much sooner).
        """
        if self.penalties is None or follower.traj is None:
            return False
        p, _, _ = follower.planned()
        extra = self.penalties(p, move.goals)
        if extra is None:
            return False
        here = PlanProblem(np.clip(p, self.settings.box_lo, self.settings.box_hi), move.goal)
        left = follower.remaining_time() + float(extra[move.goal_index])
        others = [time_bound(here, g) + float(e) for k, (g, e) in enumerate(zip(move.goals, extra, strict=True))
                  if k != move.goal_index]
        return bool(others) and min(others) < left - SWITCH_GAIN

    def _way_blocked(self, follower: TrajectoryFollower, measured: Envelope) -> bool:
        """True when the rest of the followed trajectory comes within the clearance of ``measured``."""
        rest = follower.remaining_points(CHECK_PERIOD)
        return len(rest) > 0 and not measured.is_empty and \
            float(np.min(measured.distance(rest))) < self.settings.clearance

    def judge(self, outcome: PlanOutcome, current: bool, follower: TrajectoryFollower,
              move_off: Callable[[FloatArray, float], str | None], measured: Envelope | None = None,
              now: float = 0.0) -> Decision:
        """What to do with a finished plan.

        ``current`` says whether its context still holds; ``move_off`` says why a standing arm
        may not move off in a direction [m] at a peak speed [m/s] (None: it may). A replan in motion that found no
        way brakes the arm only if the way it is on comes within the clearance of the operator
        as measured (``measured``; the replan was asked for where the operator is predicted to
        be): otherwise the arm goes on under the monitor and the tool check, and the replan is
        tried again ``REPLAN_BACKOFF`` later (``now``, monotonic [s]).
        """
        ctx, result = outcome.job.context, outcome.result
        if outcome.error is not None:
            return Decision(Action.STOP, f"planner failed: {outcome.error}")
        if not current or result is None:
            return Decision(Action.DROP)
        traj = result.trajectory
        # A program without planning follows its straight move with no arm plan (the PLC keeps its own posture).
        path = None if self.fixed_path else getattr(result, "path", None)
        index, switch = getattr(result, "index", None), getattr(result, "switch", "")
        if ctx.from_rest:
            why = None if traj is None else move_off(initial_direction(traj), traj.peaks()[0])
            if why is not None and traj is not None:
                self._refused = (initial_direction(traj), traj.peaks()[0])
            elif traj is None:
                why = f"no safe trajectory: {result.reason}"
            speed = getattr(result, "speed", None)
            if why is None and speed is not None and speed.stops_at is not None and speed.stops_at < STOPS_AT_ONCE:
                why = f"the monitor would stop it at once (a standstill predicted {speed.stops_at:.2f} s in)"
            self._start_failed = why is not None
            if why is not None:
                return Decision(Action.WAIT, why, index=index)
            return Decision(Action.START, trajectory=traj, arm=path, index=index, switch=switch)
        if traj is None:
            if ctx.purpose in ("shortcut", "goal blocked", "better goal"):
                return Decision(Action.DROP)  # the way on is the one it was: no other goal to switch to now
            if measured is not None and not self._way_blocked(follower, measured):
                self._replan_after = now + REPLAN_BACKOFF
                return Decision(Action.DROP, f"no safe trajectory: {result.reason}; the way on is clear")
            return Decision(Action.BRAKE, f"no safe trajectory: {result.reason}")
        if ctx.purpose == "shortcut" and follower.traj is not None and ctx.tau_switch is not None and \
                traj.duration >= follower.traj.duration - ctx.tau_switch - SHORTCUT_GAIN:
            return Decision(Action.DROP)  # a shortcut is taken only if it arrives SHORTCUT_GAIN earlier
        if ctx.purpose in ("goal blocked", "better goal") and index == outcome.job.current:
            return Decision(Action.DROP)  # no other goal is predicted sooner with a verified plan: go on
        if ctx.tau_switch is None or follower.tau > ctx.tau_switch:
            self._checked_version = -1  # check the trajectory against the human again at the next tick
            return Decision(Action.RETRY)
        return Decision(Action.SWITCH, trajectory=traj, arm=path, index=index, switch=switch)
