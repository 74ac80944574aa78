"""The cell controller as a deterministic tick: ``tick(now, inputs) -> outputs``, the clock passed in.

Every tick takes what the I/O loop read (the PLC's feedback, finished plans, the tick's
lateness), decides, and returns the setpoint block to write and at most one plan to start.
The routes report human samples, moves and operator stops through its methods, with the
time. Nothing here reads a clock or does I/O, so every race is a unit test.

Modes: ``IDLE`` holds the arm (no move), ``MOVING`` follows a verified trajectory under the
speed and separation monitor, ``STOPPED`` is a protective stop. Every way out of a fault
ends in ``STOPPED``; a move starts (or resumes) only through ``_start``, which asks for a
plan from rest once the link is up, the human data is fresh and trusted, a stop has been on
the wire for two PLC scans and the monitor lets the arm move off. A finished plan is
adopted only if the context it was made in (move, generation, trajectory) is still current.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from enum import Enum

import numpy as np

from gateway.blocks import Feedback, PartsBlock, SetpointBlock
from gateway.tags import CommandMode, GripperCommand, GripperStatus, PartState, Status

from ..core.arm_plan import ArmProblem
from ..core.choice import blocking_distance, time_bound
from ..core.geometry import FloatArray
from ..core.parts import Payload
from ..core.pipeline import PlanProblem
from ..core.reach import ReachModel
from ..core.separation import arm_separation
from ..settings import Settings
from .clock import Now
from .conformance import PostureWatch
from .events import Event, EventLog
from .follower import Pva, TrajectoryFollower
from .handling import GRIP_TIMEOUT, Handling, Kind, Phase
from .human import HumanEstimate, HumanSample, HumanTracker, Presence, RejectedSample, TrackerSettings
from .latency import LatencyBudget
from .monitor import MoveOffRule, SsmMonitor, SsmVerdict, measured_speed
from .moves import Move, MoveRegistry, MoveState, Source
from .parts import LatenessGuard, PartsTracker
from .plan_times import PlanTimes
from .policy import Action, ReplanPolicy
from .replanner import PlanContext, PlanJob, PlanOutcome
from .robot import Link, RobotObserver
from .stops import StopLatch

log = logging.getLogger("spader.control")

MAX_DT = 0.1  # a tick advances the trajectory by at most this, however late it is [s]
STATS_PERIOD = 10  # ticks between two refreshes of the measured latencies in T_r [-]
PLAN_TIMEOUT = 1.0  # a plan not back by then is a planner failure [s]
STRAIGHT_PATH_STEP = 0.005  # the stop-for-parts policy samples the straight path this finely [m]


class Mode(Enum):
    """The controller's state machine."""

    IDLE = "idle"
    MOVING = "moving"
    STOPPED = "stopped"


WIRE_MODE = {Mode.IDLE: CommandMode.HOLD, Mode.MOVING: CommandMode.RUN, Mode.STOPPED: CommandMode.PROTECTIVE_STOP}


class HandlingRefused(RuntimeError):
    """A pick of a part that is not standing ready, or a place with nothing held: ``part not ready: ...``."""


class WrongSource(RuntimeError):
    """A move from the source the cell does not take its moves from (``Settings.move_source``); nothing changed."""


@dataclass(frozen=True, eq=False)
class TickInputs:
    """What the I/O loop brings to one tick."""

    feedback: Feedback | None = None  # the block read this tick (None: no answer)
    link_up: bool = False  # the gateway answered
    read: bool = True  # False for a tick between periods: no read was made, the link's state stands
    plans: tuple[PlanOutcome, ...] = ()  # plans finished since the last tick
    lateness: float | None = None  # how late this periodic tick started [s] (None: a tick between periods)
    missed: int = 0  # ticks skipped before it [-]
    parts: PartsBlock | None = None  # the parts block read this tick (a cell with a conveyor; None: none read)


@dataclass(frozen=True, eq=False)
class TickOutputs:
    """What the I/O loop does after a tick: write ``setpoint`` (None: nothing yet) and start ``plan``."""

    setpoint: SetpointBlock | None
    plan: PlanJob | None = None


class Controller:
    """The cell's decisions; its parts each own one concern (tracker, moves, follower, monitor, latency...)."""

    def __init__(self, settings: Settings) -> None:
        s = self.settings = settings
        self.tracker = HumanTracker(TrackerSettings(
            s.human_max_age, s.future_tolerance, s.max_human_speed, s.prediction_horizon, s.sensing_uncertainty,
            s.hand_radius))
        self.moves = MoveRegistry()
        self.follower = TrajectoryFollower()
        self.monitor = SsmMonitor(s.ssm, s.ssm_resume_margin, stop_only=s.motion_policy == "stop-only")
        self.latency = LatencyBudget(s.tick_period, s.plc_scan_period, s.human_max_age)
        self.robot = RobotObserver(s.plc_timeout)
        self.policy = ReplanPolicy(s)
        self.reach = ReachModel()  # where and when the operator reaches, for the choice among goals
        self.parts = PartsTracker(s.parts_max_age) if s.parts else None  # a cell with a conveyor
        self.posture_watch = PostureWatch()  # the controller holds the posture sent, as the verification assumed
        # id of a trajectory taken -> the time its t = 0 was verified for (None: no part moved, any timing holds)
        self._anchors: dict[int, float | None] = {}
        self.gripper = GripperCommand.KEEP  # what the setpoint block asks of the gripper (a level, once set)
        self.payload: Payload | None = None  # the part the tool carries (a pick confirmed, until it is placed)
        self.payload_part: int | None = None  # ... its id
        if self.parts is not None:
            self.policy.parts = self.parts.parts
        if s.reach_model:
            self.policy.penalties = self._penalties
        self.log = EventLog()
        self.stops = StopLatch(self.log)
        self.mode = Mode.IDLE
        self.link = Link.DOWN
        self.verdict: SsmVerdict | None = None  # the monitor's latest
        self.reaction_time = 0.0  # T_r of the latest tick [s]
        self.measured_speed: float | None = None  # the operator's monitored speed, when the monitor uses it [m/s]
        self.commanded: Pva | None = None  # (p, v, a) last commanded, once the arm is known
        self.generation = 0  # +1 on every change that makes a plan in flight out of date
        self.last_tick: float | None = None  # monotonic [s]
        self._in_flight: PlanContext | None = None
        self.plan_times = PlanTimes()
        self._braking: str | None = None  # a controlled stop under way: brake along the path, then stop
        self._traj_move = 0  # the move the followed trajectory belongs to
        self._processed = 0  # the human estimate the last tick acted on
        self._ticks = 0

    @property
    def last_stop_reason(self) -> str:
        """Why the arm last stopped."""
        return self.stops.last_reason

    # ------------------------------------------------------------------ what the routes report
    def report_human(self, sample: HumanSample, now: Now) -> HumanEstimate:
        """A human sample; raises ``RejectedSample`` (nothing changed). A sensing fault stops a moving arm at once."""
        try:
            est = self.tracker.accept(sample, now)
        except RejectedSample as exc:
            if exc.sensing_fault and self.mode is Mode.MOVING:
                self._protective_stop(f"human sensing fault: {exc.problem}", now)
            raise
        self.latency.record_arrival(est.age_on_arrival, est.received)
        # where he is (not where his motion leads: a fast reach's track sweeps past where the hand stops)
        self.reach.observe(now.mono, est.body if est.presence is Presence.PRESENT else None)
        return est

    def _penalties(self, start: FloatArray, goals: FloatArray) -> FloatArray:
        """What going to each of ``goals`` (k, 3) [m] now costs in waiting for the operator beyond the usual [s].

        From the reach model (``ReachModel.excess``), for the time an arm setting off from ``start`` would spend
        there: its least travel (``choice.time_bound``) and its stay (``Settings.choice_stay``); visits by the
        blocking distance of now.
        """
        problem = PlanProblem(np.clip(start, self.settings.box_lo, self.settings.box_hi), goals[0])
        # the monitor stops an arm as the hand sets off, a prediction horizon before it arrives: that much sooner too
        lead = self.settings.prediction_horizon
        horizons = np.array([time_bound(problem, g) for g in goals]) + self.settings.choice_stay + lead
        blocking = blocking_distance(self._arm_problem(np.zeros(7), np.zeros(7)))
        return self.reach.excesses(goals, blocking, horizons, self.last_tick if self.last_tick is not None else 0.0)

    def request_move(self, goals: FloatArray, key: str | None, now: Now, source: Source = Source.HTTP,
                     handling: Handling | None = None) -> Move:
        """A move to ``goals`` [m] ((3,): one goal; (k, 3): any of them), or the one a request with its key made.

        ``key`` is the request's Idempotency-Key. Raises ``WrongSource`` (nothing changed) when the
        cell takes its moves from another source: one source at a time, a running job is never
        superseded from the other. The first choice among alternatives is provisional (the soonest by
        the time bound from where the arm is); the planner chooses when the move starts.
        """
        if source.value != self.settings.move_source:
            raise WrongSource(f"move_source: the cell takes its moves from {self.settings.move_source}, not from "
                              f"{source.value} (SPADER_MOVE_SOURCE)")
        earlier = self.moves.by_key(key)
        if earlier is not None:
            return earlier
        goals = np.asarray(goals, dtype=float).reshape(-1, 3) if handling is None else handling.hovers
        move, old = self.moves.create(goals, key, now.wall, source, self._provisional(goals), handling)
        if old is not None:
            self.moves.finish(old, MoveState.FAILED, f"superseded by move {move.id}", now.wall)
        self.generation += 1  # a plan in flight was for the old move
        self.policy.new_move()
        return move

    def pick(self, part: int, key: str | None, now: Now, source: Source = Source.HTTP) -> Move:
        """A move that picks ``part`` (its id in the parts block), standing at the pick station or placed.

        Raises ``HandlingRefused`` when the part is not known to stand there (nothing changed).
        """
        earlier = self.moves.by_key(key)
        if earlier is not None:
            return earlier
        block = self.parts.block if self.parts is not None else None
        record = next((r for r in (block.parts if block is not None else ()) if r.id == part), None)
        if record is None or record.state not in (PartState.AT_PICK, PartState.PLACED) or np.any(record.velocity):
            state = "unknown" if record is None else record.state.name.lower()
            raise HandlingRefused(f"part not ready: part {part} is {state}, not standing at the pick station")
        if self.payload is not None:
            raise HandlingRefused(f"part not ready: the gripper holds a part already (to pick {part})")
        grasp = np.asarray(record.center, float) + np.array([0.0, 0.0, float(record.size[2]) / 2])
        return self.request_move(grasp, key, now, source, Handling(Kind.PICK, grasp[None], part))

    def place(self, goals: FloatArray, key: str | None, now: Now, source: Source = Source.HTTP) -> Move:
        """A move that places the part the gripper holds with the tool at one of ``goals`` (k, 3) [m].

        Raises ``HandlingRefused`` when nothing is held (nothing changed).
        """
        earlier = self.moves.by_key(key)
        if earlier is not None:
            return earlier
        if self.payload is None:
            raise HandlingRefused("part not ready: the gripper holds no part to place")
        targets = np.asarray(goals, dtype=float).reshape(-1, 3)
        return self.request_move(targets, key, now, source, Handling(Kind.PLACE, targets, self.payload_part))

    def _provisional(self, goals: FloatArray) -> int:
        """The goal to show until the planner has chosen: the soonest by the time bound from the commanded point."""
        if len(goals) == 1 or self.commanded is None:
            return 0
        here = np.clip(self.commanded[0], self.settings.box_lo, self.settings.box_hi)
        problem = PlanProblem(here, goals[0])
        return int(np.argmin([time_bound(problem, g) for g in goals]))

    def cancel_move(self, reason: str, now: Now) -> Move | None:
        """End the active move as failed (``reason``): a moving arm stops where it is (a protective stop)."""
        move = self.moves.active
        if move is None:
            return None
        if self.mode is Mode.MOVING:
            self._protective_stop(reason, now)
        self.moves.finish(move, MoveState.FAILED, reason, now.wall)
        self.generation += 1
        return move

    def operator_stop(self, now: Now) -> None:
        """The operator's protective stop: it holds until ``operator_resume``, whatever else happens."""
        self._protective_stop("operator stop", now, operator=True)

    def operator_resume(self) -> None:
        """Release an operator stop; a stopped move resumes through the start rule, an idle arm holds."""
        self.stops.operator_hold = False
        if self.mode is Mode.STOPPED and self.moves.active is None:
            self.mode = Mode.IDLE

    # ------------------------------------------------------------------ the tick
    def tick(self, now: Now, inputs: TickInputs) -> TickOutputs:
        """One control step at ``now``: observe, adopt finished plans, monitor, follow or start, command."""
        dt = 0.0 if self.last_tick is None else min(max(now.mono - self.last_tick, 0.0), MAX_DT)
        self.last_tick = now.mono
        if inputs.lateness is not None:
            self.latency.record_tick(inputs.lateness, inputs.missed)
        if inputs.read:
            self.link = self.robot.observe(inputs.feedback, inputs.link_up, now.mono)
        if self.parts is not None:
            self.parts.take(inputs.parts, now.mono)
        fb = self.robot.feedback
        if self.robot.new_scan and fb is not None:
            self.latency.record_scan(now.mono, fb.scan_counter)
            if self.mode is Mode.STOPPED:
                self.stops.scanned(fb)
            elif self.mode is Mode.MOVING:
                self.latency.record_motion(now.mono, fb.tool)
        self._ticks += 1
        if self._ticks % STATS_PERIOD == 0:
            self.latency.refresh()
            self.latency.publish(self.tracker.estimate.age(now.mono))
        for outcome in inputs.plans:
            self._take_plan(outcome, now)
        if fb is not None:
            self._grip(now, fb)
        active = self.moves.active
        self.policy.exempt = active.handling.exempt() if active is not None and active.handling else frozenset()
        self.policy.payload = self.payload
        if fb is None:  # nothing is commanded before the arm's position is known
            self.moves.wait("robot state unknown: the PLC has not scanned yet" if inputs.link_up else self.link.value)
            return TickOutputs(None)
        if self.commanded is None:
            self.commanded = (fb.tool, np.zeros(3), np.zeros(3))
        if self._in_flight is not None and now.mono - self._in_flight.requested > PLAN_TIMEOUT:
            self._in_flight = None
            self._protective_stop(f"planner failed: no answer within {PLAN_TIMEOUT:.1f} s", now)
        human_problem = self.tracker.problem(now.mono) or (
            self.parts.problem(now.mono) if self.parts is not None else None)
        est = self.tracker.estimate
        if est.version != self._processed:  # the first tick that acts on this sample: how long it waited
            self._processed = est.version
            self.latency.record_processing(now.mono - est.received)
        self.reaction_time = self.latency.reaction_time(est.age(now.mono))
        self.measured_speed = measured_speed(est, fb.joints) if self.settings.measured_human_speed else None
        carried = None if self.payload is None else (fb.tool + self.payload.offset,
                                                     float(np.linalg.norm(self.payload.half)))
        separation = arm_separation(fb.joints, est.body, carried)  # the part carried is the arm's too
        v_cmd, v_plan, v_closest = self.follower.monitored_velocities(self.commanded, separation)
        self.verdict = self.monitor.evaluate(separation, v_cmd, v_plan, self.reaction_time, est.sensing_z,
                                             self.latency.interval_p99, self.measured_speed, v_closest)
        job = None
        if self.mode is Mode.MOVING:
            self._follow(now, dt, human_problem, fb, float(np.linalg.norm(v_plan)))
        if self._in_flight is None:
            if self.mode is Mode.MOVING:
                job = self.policy.in_motion(self.moves.active, self.follower, est, self.generation, now, self._braking,
                                            self._arm_problem, fb.joints)
            else:
                job = self._start(now, human_problem)
        if job is not None:
            self._in_flight = job.context
        setpoint = self._setpoint()
        self.posture_watch.sent(setpoint.posture if self.mode is Mode.MOVING else None)
        return TickOutputs(setpoint, job)

    def _arm_problem(self, seed: FloatArray, posture: FloatArray) -> ArmProblem:
        """The whole-arm part of a plan from joints ``seed`` [rad] holding ``posture`` [rad], as the monitor sees."""
        est, v = self.tracker.estimate, self.verdict
        return ArmProblem(seed=np.asarray(seed, float), posture=np.asarray(posture, float), body=est.predicted,
                          reaction_time=self.reaction_time, sensing_z=est.sensing_z,
                          band=v.update_band if v is not None else 0.0, params=self.settings.ssm,
                          measured_speed=self.measured_speed, budget=self.settings.plan_budget)

    def _follow(self, now: Now, dt: float, human_problem: str | None, fb: Feedback, planned_speed: float) -> None:
        """Advance the moving arm under the monitor; stop it on any fault, end the move at its goal."""
        v, f = self.verdict, self.follower
        assert v is not None and self.commanded is not None
        fault = (self.link.value if self.link is not Link.UP else human_problem) or (
            f"separation {v.separation.distance:.3f} m under S_p(0) {v.s_p_rest:.3f} m (ISO/TS 15066)"
            if v.too_close else None) or self._late_against_parts(now) or \
            self.posture_watch.check(fb.joints, fb.tool, now.mono)
        override, fault = (f.override, fault) if fault is not None else self.monitor.next_override(
            f.override, v, planned_speed, float(np.linalg.norm(self.commanded[1])), dt, self._braking)
        if fault is not None:
            self._protective_stop(fault, now)
            return
        f.override = override
        self.log.speed(override < 0.99, now.wall, self.commanded[0], v.separation.distance, v.s_p.total)
        f.advance(dt)
        self.commanded = f.commanded()
        p = self.commanded[0]
        self.latency.record_command(now.mono, p)
        measured = self.tracker.estimate.measured
        tool_separation = float(measured.distance(p)) if not measured.is_empty else float("inf")
        if tool_separation < self.settings.stop_distance:  # whatever the planner thought
            self._protective_stop(f"tool separation {tool_separation:.3f} m under "
                                  f"{self.settings.stop_distance:.3f} m", now)
        elif f.finished and fb.status & Status.AT_TARGET:
            move = self.moves.active
            if move is not None and move.id == self._traj_move:
                if move.handling is not None and move.handling.phase is not Phase.RETREAT:
                    self._next_phase(move, now)
                else:
                    self.moves.finish(move, MoveState.DONE, "", now.wall)
            self.mode, self.commanded = Mode.IDLE, (p, np.zeros(3), np.zeros(3))
            self._end_motion()

    def _late_against_parts(self, now: Now) -> str | None:
        """Why the moving arm must stop for the parts (None: it need not).

        Slowed past the timing its trajectory was verified for, or a part in the way of the rest of it
        (one that came on, moved up the queue, or left its predicted motion).
        """
        f = self.follower
        if self.parts is None or f.traj is None:
            return None
        if id(f.traj) not in self._anchors:
            return "no trajectory verified against the parts"
        s = self.settings
        in_way = self._part_in_the_way(now)
        if in_way is not None:
            return in_way
        anchor = self._anchors[id(f.traj)]
        if anchor is None:
            return None
        late = LatenessGuard(s.part_stretch, s.part_lag, anchor).late(now.mono, f.tau)
        if late is None:
            return None
        return (f"late against the parts: the arm is {late:.2f} s past the timing its trajectory was verified for "
                f"(up to {s.part_stretch:g} tau + {s.part_lag:g} s)")

    def _part_in_the_way(self, now: Now) -> str | None:
        """Why a part is in the way of the rest of the trajectory (None: none is).

        Each part as the last block has it, moving on as it predicts, against the rest of the
        trajectory at the times the arm will be there at full speed, under half the part clearance:
        a sampled check, the verification's back-up.
        """
        assert self.parts is not None
        f = self.follower
        if f.traj is None or f.tau >= f.traj.duration:
            return None
        step = 0.02  # [s] of trajectory time
        taus = np.arange(f.tau, f.traj.duration, step)
        points = f.traj.at_time(taus)[0]
        exempt = self.policy.exempt
        payload = self.payload
        if payload is not None:
            points = points + payload.offset
        grow = None if payload is None else payload.half
        limit = self.settings.part_clearance / 2  # under half the clearance planned for: it was not planned so
        for part in self.parts.parts(now.mono):
            if part.id in exempt:
                continue
            d = part.distance(points, taus - f.tau, grow)
            if float(d.min()) < limit:
                return (f"part {part.id} in the way: {float(d.min()):.3f} m from the rest of the trajectory "
                        f"(under {limit:.3f} m)")
        return None

    def _next_phase(self, move: Move, now: Now) -> None:
        """A handling move at the goal of its phase: the next phase's goals, or the gripper's turn."""
        h = move.handling
        assert h is not None
        if h.phase is Phase.APPROACH:
            h.chosen = move.goal_index  # the slot it chose (a place), or the one hover (a pick)
        goals = h.next_goals()
        h.history.append(h.phase.value)
        if goals is None:  # at the gripper's point: it acts, the arm holds
            h.gripping_since = now.mono
            self.gripper = h.gripper
            return
        self.moves.next_phase(move, goals)
        self.generation += 1
        self.policy.new_move()

    def _grip(self, now: Now, fb: Feedback) -> None:
        """The gripper's turn in a handling move: confirmed, the retreat; not confirmed in time, the move fails."""
        move = self.moves.active
        h = move.handling if move is not None else None
        if move is None or h is None or h.phase is not Phase.GRIP or h.gripping_since is None:
            return
        waited = now.mono - h.gripping_since
        if h.kind is Kind.PICK:
            if fb.gripper & GripperStatus.GRASPED and fb.gripper_part == h.part:
                self.payload, self.payload_part = self._carried(fb), h.part
                self._retreat(move, now)
            elif fb.gripper & GripperStatus.EMPTY or waited > GRIP_TIMEOUT:
                why = ("the gripper closed on nothing" if fb.gripper & GripperStatus.EMPTY
                       else f"no confirmation within {GRIP_TIMEOUT:.1f} s")
                self.gripper = GripperCommand.OPEN
                self.moves.finish(move, MoveState.FAILED, f"grasp not confirmed: part {h.part}: {why}", now.wall)
        elif not fb.gripper & GripperStatus.CLOSED:
            self.payload, self.payload_part = None, None
            self._retreat(move, now)
        elif waited > GRIP_TIMEOUT:
            self.moves.finish(move, MoveState.FAILED, f"release not confirmed within {GRIP_TIMEOUT:.1f} s", now.wall)

    def _retreat(self, move: Move, now: Now) -> None:
        h = move.handling
        assert h is not None
        self.moves.next_phase(move, h.retreat())
        h.history.append(h.phase.value)
        self.generation += 1
        self.policy.new_move()

    def _carried(self, fb: Feedback) -> Payload:
        """The part the gripper holds as the planner's payload: its box, its centre from the tool point."""
        block = self.parts.block if self.parts is not None else None
        held = next((r for r in (block.parts if block is not None else ()) if r.id == fb.gripper_part), None)
        if held is None or held.state is not PartState.CARRIED:
            size = held.size if held is not None else np.full(3, 0.05)
            return Payload(np.asarray(size, float), np.array([0.0, 0.0, -float(size[2]) / 2]))
        return Payload(np.asarray(held.size, float), np.asarray(held.center, float) - fb.tool)

    def _start(self, now: Now, human_problem: str | None) -> PlanJob | None:
        """A plan from rest for the active move, or None with the move waiting for the reason named."""
        move = self.moves.active
        if move is None or (self.mode is Mode.STOPPED and not self.stops.on_the_wire):
            return None
        if move.handling is not None and move.handling.phase is Phase.GRIP:
            return None  # the gripper's turn: the arm holds
        why = ("operator stop: the arm holds until POST /v1/resume" if self.stops.operator_hold
               else self.link.value if self.link is not Link.UP else human_problem) or self._move_off(None) \
            or self._part_on_the_straight_path(move.goal, now)
        if why is not None:
            self.moves.wait(why)
            return None
        assert self.commanded is not None
        fb = self.robot.feedback
        assert self.verdict is not None
        return self.policy.from_rest(move, self.commanded[0], self.tracker.estimate, self.generation, now,
                                     self._arm_problem, fb.joints if fb is not None else None,
                                     MoveOffRule(self.monitor, self.verdict))

    def _part_on_the_straight_path(self, goal: FloatArray, now: Now) -> str | None:
        """The stop-for-parts policy's wait: a part within its clearance of the straight way to ``goal`` (None: none).

        The parts as they stand now, not as they will move (the comparison's rule); the part a pick
        goes down to and a placed one on the way up are exempt. Other policies never wait for this.
        """
        if self.settings.motion_policy != "stop-for-parts" or self.parts is None or self.commanded is None:
            return None
        start = np.asarray(self.commanded[0], float)
        n = max(2, int(np.ceil(float(np.linalg.norm(np.asarray(goal) - start)) / STRAIGHT_PATH_STEP)) + 1)
        points = start + np.linspace(0.0, 1.0, n)[:, None] * (np.asarray(goal, float) - start)
        payload = self.payload
        if payload is not None:
            points = points + payload.offset
        grow = None if payload is None else payload.half
        for part in self.parts.parts(now.mono):
            if part.id in self.policy.exempt:
                continue
            d = float(part.distance(points, 0.0, grow).min())
            if d < self.settings.part_clearance:
                return f"part {part.id} on the straight path: {d:.3f} m (stop for parts)"
        return None

    def _move_off(self, direction: FloatArray | None, peak_speed: float = np.inf) -> str | None:
        """Why a standing arm may not move off along ``direction`` [m] (None: a retreat) at up to ``peak_speed``."""
        assert self.verdict is not None
        return self.monitor.move_off_refusal(self.verdict, direction, peak_speed)

    # ------------------------------------------------------------------ plans, stops, the wire
    def _take_plan(self, outcome: PlanOutcome, now: Now) -> None:
        """Adopt a finished plan if its context is still current; a planner error is a protective stop."""
        ctx = outcome.job.context
        if self._in_flight is ctx:
            self._in_flight = None
        self.plan_times.record(outcome)
        move = self.moves.active
        current = (move is not None and move.id == ctx.move_id and ctx.generation == self.generation
                   and (self.mode is not Mode.MOVING if ctx.from_rest
                        else self.mode is Mode.MOVING and self.follower.traj_id == ctx.traj_id))
        d = self.policy.judge(outcome, current, self.follower, self._move_off, self.tracker.estimate.measured,
                              now.mono)
        if d.action is Action.STOP:
            self._protective_stop(d.reason, now)
        elif d.action is Action.WAIT:
            if move is not None and current:
                self.moves.wait(d.reason)
                if d.index is not None and not move.committed:
                    move.choose(d.index, "", now.wall)  # the planner's choice so far: no switch, the arm stands
        elif d.action is Action.BRAKE:
            self._braking = d.reason
        elif d.action in (Action.START, Action.SWITCH):
            result, traj = outcome.result, d.trajectory
            assert move is not None and result is not None and traj is not None
            if d.action is Action.START:
                self.follower.start(traj, d.arm)
                self.mode = Mode.MOVING
                self._anchors = {}
            else:
                self.follower.schedule(traj, ctx.tau_switch or 0.0, d.arm)
            if ctx.parts_at is not None:  # what the parts were verified for: the guard's anchor
                if self.follower.traj is not None:
                    self._anchors = {k: v for k, v in self._anchors.items() if k == id(self.follower.traj)}
                moving = any(np.any(p.velocity) for p in outcome.job.problem.parts)
                self._anchors[id(traj)] = ctx.parts_at if moving else None
            if d.index is not None:  # a choice among the move's goals: a change of a committed move's is a switch
                switch = move.choose(d.index, d.switch or "chosen again", now.wall)
                if switch is not None:
                    self.log.add(Event(now.wall, "switch", np.asarray(ctx.start if ctx.start is not None else
                                                                      outcome.job.problem.start).tolist(),
                                       f"goal {switch.from_index} -> {switch.to_index}: {switch.reason}",
                                       result.planner, result.waypoints.tolist(), self.tracker.estimate.as_dict()))
                    log.info("switch (%s): goal %d -> %d: %s", ctx.purpose, switch.from_index, switch.to_index,
                             switch.reason)
            first = self.moves.moving(move, result.planner)
            self._braking, self._traj_move = None, move.id
            self.generation += 1
            kind = "plan" if first else "replan"
            start = ctx.start if ctx.start is not None else outcome.job.problem.start
            self.log.add(Event(now.wall, kind, np.asarray(start).tolist(), ctx.purpose, result.planner,
                               result.waypoints.tolist(), self.tracker.estimate.as_dict()))
            log.info("%s (%s): %s, %d waypoints, %.2f s", kind, ctx.purpose, result.planner, len(result.waypoints),
                     traj.duration)

    def _protective_stop(self, reason: str, now: Now, operator: bool = False) -> None:
        """Hold the arm where it is now and say why; plans in flight are out of date."""
        fb = self.robot.feedback
        self.stops.engage(reason, self.mode is Mode.STOPPED, now.wall,
                          (fb.tool if fb is not None else np.zeros(3)).tolist(), self.tracker.estimate.as_dict(),
                          operator)
        self.mode, self._braking = Mode.STOPPED, None
        self._end_motion()
        self.moves.stopped(reason)
        if fb is not None:
            self.commanded = (fb.tool, np.zeros(3), np.zeros(3))

    def _end_motion(self) -> None:
        self.follower.clear()
        self.latency.motion_ended()
        self.generation += 1

    def _setpoint(self) -> SetpointBlock:
        assert self.commanded is not None and self.verdict is not None
        return setpoint_block(self.mode, self.commanded, self.follower, self.verdict, self.robot.feedback,
                              self.gripper)


def setpoint_block(mode: Mode, commanded: Pva, follower: TrajectoryFollower, verdict: SsmVerdict,
                   feedback: Feedback | None, gripper: GripperCommand = GripperCommand.KEEP) -> SetpointBlock:
    """The block on the wire: mode, the commanded tool point, override, separation, S_p, and the posture."""
    p, v, a = commanded
    moving = mode is Mode.MOVING
    override = follower.override if moving else 0.0
    # The posture the PLC's IK holds: the planned one while moving (zeros without one: it keeps its own).
    posture = follower.posture() if moving else (feedback.joints if feedback is not None else None)
    return SetpointBlock(WIRE_MODE[mode], p, v, a, override, verdict.separation.distance, verdict.s_p.total,
                         posture if posture is not None else np.zeros(7), gripper=gripper)
