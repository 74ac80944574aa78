"""The cell controller: the 100 Hz control task, replanning on human updates, protective stops.

Every tick it samples the active trajectory at the current time, writes the whole setpoint
block in one Modbus request (heartbeat +1; command sequence +1 when the setpoint changes)
and reads the feedback block. Every human update is checked against what is left of the
trajectory; when clearance would be lost it replans from the commanded position, velocity
and acceleration a little ahead (so the switch is continuous), with the learned planner
first and search behind it. When no safe trajectory exists it commands a protective stop
and resumes by itself as soon as one does.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import logging
import re
import time
from collections import Counter, deque
from dataclasses import dataclass, field

import numpy as np
from pymodbus.client import AsyncModbusTcpClient
from pymodbus.exceptions import ModbusException

from gateway import codec, tags
from gateway.client import tag_client
from gateway.tags import CommandMode, Status

from .core.envelope import SIGMA_FACTOR, Envelope, build_envelope, predicted_envelope
from .core.fusion import NodeFilter
from .core.geometry import FloatArray, closest_points_segments
from .core.kinematics import N_JOINTS, link_capsules
from .core.pipeline import PlanProblem, PlanResult, WaypointProposer, plan
from .core.ssm import ProtectiveSeparation, allowed_speed, protective_separation
from .core.trajectory import DEFAULT_MAX_ACCELERATION, Trajectory
from .metrics import METRICS
from .settings import Settings

log = logging.getLogger("spader.control")

REPLAN_LEAD_TICKS = 3  # a replan starts this many ticks ahead of now, on the old trajectory [-]
VELOCITY_SMOOTHING = 0.5  # weight of the newest sample in the keypoint velocity estimate [-]
MIN_JUMP_INTERVAL = 0.01  # samples closer in time are judged over this interval [s]
RESUME_PERIOD = 0.5  # a stopped move tries to resume by itself this often [s]
SHORTCUT_PERIOD = 0.25  # least time between two attempts to shorten a detour [s]
SHORTCUT_MARGIN = 0.03  # extra clearance a shortcut must keep [m]
SHORTCUT_GAIN = 0.3  # a shorter trajectory is adopted when it arrives this much earlier [s]
LATENESS_SAMPLES = 20000  # tick lateness samples kept for the statistics [-]
CHECK_PERIOD = 0.02  # sampling of the remaining trajectory in the clearance check [s]
STATS_PERIOD = 10  # ticks between two updates of the measured latencies used in T_r [-]
CREEP_SPEED = 0.03  # an arm allowed less than this stops (monitored standstill) rather than creeps [m/s]
TRACKING_BAND = 0.07  # the override aims this far inside S_p: the arm lags its setpoint by two or three scans [m]
EVENTS_KEPT = 1000  # the most recent events kept for the API; stops are also counted by reason [-]
HUMAN_STATS = 500  # human updates kept to measure the sensing latency [-]


@dataclass
class Move:
    """One commanded move and what happened to it."""

    id: int
    goal: FloatArray
    state: str = "planning"  # planning, moving, stopped, done, failed
    planner: str = "none"
    reason: str = ""
    replans: int = 0
    created: float = field(default_factory=time.time)
    finished: float | None = None


@dataclass
class Event:
    """A replan or stop: when, where the tool was, why, and the new waypoints."""

    t: float
    kind: str
    position: list[float]
    reason: str
    planner: str = "none"
    waypoints: list[list[float]] = field(default_factory=list)
    human: dict | None = None


class Controller:
    """State of the cell as the service sees it, and the control task."""

    def __init__(self, settings: Settings, model: WaypointProposer | None) -> None:
        self.settings = settings
        self.model = model
        self.mode = "idle"  # idle, moving, stopped
        self.envelope: Envelope = Envelope.empty()  # now and where the human is predicted to be soon
        self.envelope_now: Envelope = Envelope.empty()  # the latest measurement only
        self.human: dict | None = None
        self.human_time: float | None = None
        self.human_velocity: dict[str, np.ndarray] = {}
        self.filters: dict[str, NodeFilter] = {}  # one EKF per wearable node
        self.feedback: dict[str, float] | None = None
        self.commanded: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self.traj: Trajectory | None = None
        self.traj_t0 = 0.0  # monotonic time of trajectory time 0 [s]
        self.move: Move | None = None
        self.moves: dict[int, Move] = {}
        self.move_keys: dict[str, int] = {}  # Idempotency-Key of POST /v1/moves -> move id
        self.events: deque[Event] = deque(maxlen=EVENTS_KEPT)
        self.stop_counts: Counter[str] = Counter()  # protective stops by reason, numbers left out
        self.heartbeat = 0
        self.seq = 0
        self.last_setpoint: FloatArray | None = None
        self.last_stop_reason = ""
        self.separation = float("inf")
        self._ids = itertools.count(1)
        self._replanning = False
        self.connected = False
        self.wake = asyncio.Event()  # set by a human update: write the setpoint block now, not at the next tick
        self.lateness: deque[float] = deque(maxlen=LATENESS_SAMPLES)  # tick lateness [s]
        self.missed_ticks = 0
        self._last_shortcut = 0.0
        self.plc_seen = False
        self._last_resume = 0.0
        self.operator_hold = False  # an operator stop holds until an operator resume
        self._preview: tuple[int, list[list[float]]] = (0, [])
        self._last_scan = -1.0
        self._last_scan_change = time.monotonic()  # the PLC has written its feedback at least once
        # Speed and separation monitoring (ISO/TS 15066), updated every tick.
        self.envelope_body: Envelope = Envelope.empty()  # measured keypoints, not inflated: Z_d is added apart
        self.sensing_z = settings.sensing_uncertainty  # Z_d [m]
        self.ssm_params = settings.ssm
        self.override = 1.0  # speed override applied to the trajectory clock [-]
        self.ssm: ProtectiveSeparation | None = None  # S_p at the current speed and its terms
        self.ssm_rest = float("inf")  # S_p(0): standing still is safe above this separation [m]
        self.tool_separation = float("inf")  # commanded tool point to the (inflated) envelope [m]
        self.slowed = False
        self.stop_request: str | None = None  # a controlled stop under way: brake along the path, then stop
        self._last_sp_now: float | None = None
        self._scans: deque[tuple[float, int]] = deque(maxlen=256)  # (monotonic time, scan counter)
        self._scan_period = settings.plc_scan_period  # measured from the scan counter; configured until then [s]
        self._lateness_p99 = settings.tick_period  # measured; one period until measured [s]
        self._stats_countdown = 0
        self._last_tool: tuple[float, FloatArray] | None = None
        self._human_arrivals: deque[tuple[float, float]] = deque(maxlen=HUMAN_STATS)  # (age, interval) [s]
        self._last_arrival: float | None = None  # monotonic [s]
        self._human_arrival = 0.0  # monotonic time the latest human sample arrived [s]
        self._human_age0 = 0.0  # its age on arrival, its wall-clock stamp against ours [s]
        self._sensing_p99 = settings.human_max_age  # measured; the oldest accepted until measured [s]
        self.tool_speed = 0.0  # measured from the feedback [m/s]
        self.approach_direction: FloatArray | None = None  # arm's closest point -> human's, unit [-]

    # ------------------------------------------------------------------ inputs
    def set_human(self, keypoints: dict, sigma: dict | None, stamp: float) -> None:
        """Accept a validated human update [m]; the envelope covers the motion predicted from the track."""
        velocity: dict[str, np.ndarray] = {}
        prev, prev_t = (self.human or {}).get("keypoints"), self.human_time
        if prev is not None and prev_t is not None and stamp > prev_t:
            dt = stamp - prev_t
            for name, p in keypoints.items():
                if name in prev:
                    raw = (np.asarray(p) - np.asarray(prev[name])) / dt
                    old = self.human_velocity.get(name, raw)
                    velocity[name] = VELOCITY_SMOOTHING * raw + (1 - VELOCITY_SMOOTHING) * old
        self.human_velocity = velocity
        self.envelope = predicted_envelope(keypoints, velocity, sigma, self.settings.prediction_horizon)
        self.envelope_now = build_envelope(keypoints, sigma)
        self.envelope_body = build_envelope(keypoints, None)
        self.sensing_z = (SIGMA_FACTOR * max(sigma.values()) if sigma else self.settings.sensing_uncertainty)
        self.human = {"keypoints": keypoints, "sigma": sigma}
        self.human_time = stamp
        # From here on the sample ages on the monotonic clock: a step of the wall clock cannot hide stale data.
        arrival, self._human_arrival = time.time(), time.monotonic()
        self._human_age0 = max(arrival - stamp, 0.0)
        # A gap longer than the age limit is an outage (it stopped the arm as stale), not the sensing latency.
        if self._last_arrival is not None and self._human_arrival - self._last_arrival <= self.settings.human_max_age:
            self._human_arrivals.append((self._human_age0, self._human_arrival - self._last_arrival))
        self._last_arrival = self._human_arrival

    def human_age(self) -> float:
        """Age [s] of the latest human sample now: its age on arrival plus the monotonic time since."""
        return self._human_age0 + (time.monotonic() - self._human_arrival)

    def check_human(self, keypoints: dict, stamp: float, now: float) -> str | None:
        """Why a human sample cannot be trusted (naming the field), or None. Wall-clock times [s].

        Too old, from the future, out of order, or a keypoint that moved faster than a human
        can. A jump means the sensing is broken: it also stops the arm (the caller decides).
        """
        s = self.settings
        if stamp > now + s.future_tolerance:
            return f"timestamp: {stamp - now:.3f} s in the future (clock tolerance {s.future_tolerance:.3f} s)"
        if now - stamp > s.human_max_age:
            return f"timestamp: the sample is {now - stamp:.3f} s old, older than {s.human_max_age:.3f} s"
        prev, prev_t = (self.human or {}).get("keypoints"), self.human_time
        if prev is None or prev_t is None:
            return None
        if stamp <= prev_t:
            return f"timestamp: {stamp:.3f} is not after the previous sample's {prev_t:.3f}"
        dt = max(stamp - prev_t, MIN_JUMP_INTERVAL)
        for name, p in keypoints.items():
            if name in prev:
                speed = float(np.linalg.norm(np.asarray(p) - np.asarray(prev[name]))) / dt
                if speed > s.max_human_speed:
                    return (f"human.{name}: moved at {speed:.1f} m/s since the previous sample, faster than a "
                            f"human can ({s.max_human_speed:.1f} m/s)")
        return None

    def start_move(self, goal: FloatArray) -> Move:
        """Create a move to ``goal`` [m]; it is planned by ``replan``."""
        move = Move(next(self._ids), np.asarray(goal, dtype=float))
        self.moves[move.id] = move
        if self.move is not None and self.move.state in ("planning", "moving", "stopped"):
            self.move.state, self.move.reason = "failed", f"superseded by move {move.id}"
        self.move = move
        return move

    def set_nodes(self, nodes: dict, stamp: float) -> None:
        """Fuse raw node readings (EKF per node) into keypoints and their uncertainty, then as ``set_human``."""
        keypoints, sigma = {}, {}
        for name, reading in nodes.items():
            f = self.filters.setdefault(name, NodeFilter())
            f.step(stamp, reading["accel"], reading["rssi"])
            if not (np.all(np.isfinite(f.x)) and np.all(np.isfinite(f.P))):
                self.filters[name] = NodeFilter()  # diverged: start again from the prior, trust nothing
                raise ValueError(f"nodes.{name}: the readings do not fuse into a position")
            keypoints[name] = tuple(float(v) for v in f.position)
            sigma[name] = f.sigma
        self.set_human(keypoints, sigma, stamp)

    # ------------------------------------------------------------------ planning
    def _state_ahead(self, now: float) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """Commanded (p, v, a) a few ticks ahead and the monotonic time they belong to."""
        lead = REPLAN_LEAD_TICKS * self.settings.tick_period
        if self.traj is not None and self.mode == "moving":
            s = self.override
            t = now + lead * s - self.traj_t0
            if t < self.traj.duration:
                p, v, a = self.traj.at_time(t)
                return p, v * s, a * s * s, now + lead
        p = self.commanded[0] if self.commanded is not None else self._tool()
        return np.asarray(p), np.zeros(3), np.zeros(3), now

    def _tool(self) -> FloatArray:
        fb = self.feedback or {}
        return np.array([fb.get("tool_x", 0.3), fb.get("tool_y", 0.3), fb.get("tool_z", 0.3)])

    def path_preview(self) -> list[list[float]]:
        """About 60 points of the active trajectory [m] (for the live view), cached per trajectory."""
        if self.traj is None:
            return []
        if self._preview[0] != id(self.traj):
            p, _, _ = self.traj.at_time(np.linspace(0.0, self.traj.duration, 60))
            self._preview = (id(self.traj), np.round(p, 4).tolist())
        return self._preview[1]

    def needs_replan(self, now: float) -> bool:
        """True when what is left of the active trajectory would come closer than clearance."""
        if self.move is None or self.move.state in ("done", "failed") or self.operator_hold:
            return False
        if self.mode == "stopped" or self.move.state == "planning":
            return True
        if self.traj is None or self.envelope.is_empty:
            return False
        t_now = now - self.traj_t0
        if t_now >= self.traj.duration:
            return False
        t = np.arange(t_now, self.traj.duration, CHECK_PERIOD)
        p, _, _ = self.traj.at_time(t)
        return bool(np.min(self.envelope.distance(p)) < self.settings.clearance)

    def may_shorten(self, now: float) -> bool:
        """True when a detour is under way and a shorter way may have opened (checked at most every 0.25 s)."""
        if self.mode != "moving" or self.traj is None or self.move is None or self.move.planner == "direct":
            return False
        if now - self._last_shortcut < SHORTCUT_PERIOD or now - self.traj_t0 > self.traj.duration - 0.5:
            return False
        self._last_shortcut = now
        return True

    async def replan(self, reason: str, only_if_sooner: bool = False) -> PlanResult | None:
        """Plan from the commanded state ahead to the goal; adopt it, or stop; one at a time.

        ``only_if_sooner`` (the human has moved away, paper Fig. 15): adopt the new trajectory
        only if it reaches the goal at least ``SHORTCUT_GAIN`` earlier, and never stop for it.
        """
        if self._replanning or self.move is None:
            return None
        # Before planning, the most lenient first motion (a retreat); the plan's own direction is checked after.
        if self.mode != "moving" and not self.ssm_clear(np.zeros(3)):
            # Standing still is all that is safe: do not start (or resume) until the separation is back.
            why = (f"separation {self.separation:.3f} m too close to move off (S_p(0) {self.ssm_rest:.3f} m, "
                   "ISO/TS 15066)")
            if self.mode != "stopped":
                self.protective_stop(why)
            if self.move.state in ("planning", "moving"):
                self.move.state = "stopped"
            return None
        self._replanning = True
        try:
            now = time.monotonic()
            p, v, a, t_switch = self._state_ahead(now)
            # A shortcut is only worth taking with room to spare around the whole arm.
            clearance = self.settings.clearance + (SHORTCUT_MARGIN if only_if_sooner else 0.0)
            problem = PlanProblem(
                start=np.clip(p, self.settings.box_lo, self.settings.box_hi), goal=self.move.goal,
                envelope=self.envelope, clearance=clearance, start_velocity=v, start_acceleration=a,
            )
            t0 = time.perf_counter()
            result = await asyncio.to_thread(plan, problem, "auto", self.model)
            METRICS.plan_seconds.observe(time.perf_counter() - t0)
            move = self.move
            if self.operator_hold:  # the operator stopped the cell while this plan was being made
                return result
            if self.mode != "moving" and result.ok and result.trajectory is not None \
                    and not self.ssm_clear(self._initial_direction(result.trajectory)):
                # Moving off that way is not allowed yet; standing still is (checked above).
                if self.mode != "stopped":
                    self.protective_stop(f"separation {self.separation:.3f} m too close to move off that way "
                                         f"(S_p(0) {self.ssm_rest:.3f} m, ISO/TS 15066)")
                move.state = "stopped"
                return result
            if only_if_sooner:
                old_end = self.traj_t0 + self.traj.duration if self.traj is not None else float("inf")
                if not (result.ok and result.trajectory is not None
                        and t_switch + result.trajectory.duration < old_end - SHORTCUT_GAIN):
                    return result
            if result.ok and result.trajectory is not None:
                first = move.state == "planning"
                # Keep the commanded speed continuous: the override may have fallen while this plan was made.
                v_now = float(np.linalg.norm(self.commanded[1])) if self.commanded is not None else 0.0
                v_new = float(np.linalg.norm(result.trajectory.at_time(max(time.monotonic() - t_switch, 0.0))[1]))
                self.override = 1.0 if v_new < 1e-3 else min(1.0, v_now / v_new)
                self.traj, self.traj_t0 = result.trajectory, t_switch
                self.stop_request = None
                self.mode = "moving"
                move.state, move.planner = "moving", result.planner
                if not first:
                    move.replans += 1
                    METRICS.replans.inc()
                self.events.append(Event(time.time(), "plan" if first else "replan", p.tolist(), reason,
                                         result.planner, result.waypoints.tolist(), self.human))
                log.info("%s (%s): %s, %d waypoints, %.2f s", "plan" if first else "replan", reason,
                         result.planner, len(result.waypoints), result.trajectory.duration)
            elif self.mode == "moving" and self.traj is not None:
                # A controlled stop (ISO 10218 category 2): brake along the path at the monitored
                # deceleration, then hold; a plan that succeeds meanwhile takes over.
                self.stop_request = f"no safe trajectory: {result.reason}"
            else:
                self.protective_stop(f"no safe trajectory: {result.reason}")
                move.state = "stopped"
            self.wake.set()  # the new setpoints (or the stop) go out now
            return result
        finally:
            self._replanning = False

    @staticmethod
    def _initial_direction(traj: Trajectory) -> FloatArray:
        """Where a trajectory from rest heads first: its displacement over the first 0.2 s [m]."""
        p0, _, _ = traj.at_time(0.0)
        p1, _, _ = traj.at_time(min(0.2, traj.duration))
        return np.asarray(p1 - p0)

    def protective_stop(self, reason: str) -> None:
        """Hold the arm where it is now and remember why."""
        if self.mode != "stopped":
            METRICS.protective_stops.inc()
            self.events.append(Event(time.time(), "stop", self._tool().tolist(), reason, human=self.human))
            self.stop_counts[re.sub(r"-?\d+(\.\d+)?", "#", reason)] += 1
            log.warning("protective stop: %s", reason)
        if self.mode != "stopped" or not self.operator_hold:
            self.last_stop_reason = reason  # an operator stop keeps its reason until the operator resumes
        self.mode = "stopped"
        self.stop_request = None
        self.traj = None
        if self.move is not None and self.move.state in ("planning", "moving"):
            self.move.state = "stopped"
        self.commanded = (self._tool(), np.zeros(3), np.zeros(3))

    # ------------------------------------------------------------------ speed and separation monitoring
    def reaction_time(self) -> float:
        """T_r [s]: sensing latency, one control tick and its p99 lateness, two PLC scans.

        All measured: the sensing latency is the larger of the current data's age and the p99
        of (age on arrival + interval between updates) over the last updates; the lateness comes
        from the control task's own record, the scan period from the PLC's scan counter.
        """
        s = self.settings
        age = s.human_max_age if self.human_time is None else self.human_age()
        sensing = min(max(age, self._sensing_p99), s.human_max_age)
        return sensing + s.tick_period + self._lateness_p99 + 2 * self._scan_period

    def update_latencies(self) -> None:
        """Refresh the measured latencies T_r is made of: sensing p99, tick lateness p99, PLC scan period."""
        if len(self.lateness) >= STATS_PERIOD:
            recent = np.fromiter(itertools.islice(reversed(self.lateness), 2000), float)
            self._lateness_p99 = float(np.percentile(recent, 99))
        if len(self._human_arrivals) >= 20:
            x = np.array(self._human_arrivals)
            self._sensing_p99 = float(np.percentile(x[:, 0] + x[:, 1], 99))
        if len(self._scans) >= 2:
            (t0, n0), (t1, n1) = self._scans[0], self._scans[-1]
            counted = (n1 - n0) & 0xFFFF
            if counted > 0 and t1 - t0 > 0.2:
                self._scan_period = (t1 - t0) / counted

    def link_separation(self) -> float:
        """Minimum distance [m] between the arm's link capsules (from the feedback joints) and the human body.

        Also keeps ``approach_direction``, the unit vector from the arm's closest point to the human's.
        """
        fb = self.feedback
        self.approach_direction = None
        if self.envelope_body.is_empty:
            return float("inf")
        if fb is None or any(f"q{j}" not in fb for j in range(1, N_JOINTS + 1)):
            return float(self.envelope_body.distance(self._tool()))  # no joints known: the tool point only
        q = np.array([fb[f"q{j}"] for j in range(1, N_JOINTS + 1)])
        a, b, r = link_capsules(q)
        env = self.envelope_body
        s_, t_, d = closest_points_segments(a[:, None, :], b[:, None, :], env.a[None, :, :], env.b[None, :, :])
        gap = d - r[:, None] - env.radius[None, :]
        k, j = np.unravel_index(int(np.argmin(gap)), gap.shape)
        robot_pt = a[k] + s_[k, j] * (b[k] - a[k])
        human_pt = env.a[j] + t_[k, j] * (env.b[j] - env.a[j])
        towards = human_pt - robot_pt
        n = float(np.linalg.norm(towards))
        self.approach_direction = towards / n if n > 1e-9 else None
        return float(gap[k, j])

    def towards_human(self, velocity: FloatArray | None) -> float:
        """Share [0, 1] of ``velocity`` that points at the human (1 when the direction is unknown, 0 at rest)."""
        u = self.approach_direction
        if u is None or velocity is None:
            return 1.0
        speed = float(np.linalg.norm(velocity))
        return 0.0 if speed < 1e-9 else min(max(float(velocity @ u) / speed, 0.0), 1.0)

    def ssm_clear(self, direction: FloatArray | None = None) -> bool:
        """True when the arm may move off along ``direction`` (None: straight at the human).

        Standing still must be safe with ``ssm_resume_margin`` to spare, and the test that
        stops a moving arm (``_monitor``: the separation allows more than the creep speed)
        must pass with that margin too, scaled by the share of ``direction`` that points at
        the human: an arm that moves off away from the human gains separation as it goes,
        one that moves towards it must not stop again at once. Moving off straight away from
        the human is judged as ``_monitor`` judges a retreat.
        """
        self.separation = self.link_separation()
        t_r, p = self.reaction_time(), self.ssm_params
        self.ssm_rest = protective_separation(0.0, t_r, self.sensing_z, p).total
        margin = self.settings.ssm_resume_margin
        standing = self.separation >= self.ssm_rest + margin
        c = self.towards_human(direction)
        if c == 0.0:
            return standing and allowed_speed(self.separation, t_r, self.sensing_z, p, towards=0.0) >= CREEP_SPEED
        ahead = self.separation - TRACKING_BAND - margin * c
        return standing and allowed_speed(ahead, t_r, self.sensing_z, p) >= CREEP_SPEED

    def _monitor(self, now: float, dt: float) -> None:
        """S_p at the current speed, and the speed override that keeps the separation above it.

        The override slows the trajectory's clock: it falls at most as fast as the monitored
        stop's deceleration and rises at most at the planning acceleration. When even a
        standing arm is too close (separation under S_p(0)) the arm is stopped. The speed
        counts in full unless the arm retreats (then only its stopping time counts).
        """
        p = self.ssm_params
        self.separation = self.link_separation()
        t_r, z_d = self.reaction_time(), self.sensing_z
        v_cmd_vec = self.commanded[1] if self.commanded is not None else np.zeros(3)
        v_cmd = float(np.linalg.norm(v_cmd_vec))
        v_r = max(v_cmd, self.tool_speed)
        v_plan = self.traj.at_time(now - self.traj_t0)[1] if self.traj is not None else np.zeros(3)
        # Retreating (commanded and planned motion both away from the human's closest part): the arm's
        # own approach terms S_r, S_s and the tracking band are nil; the stopping time still counts.
        away = self.towards_human(v_cmd_vec) == 0.0 and self.towards_human(v_plan) == 0.0
        self.ssm = protective_separation(v_r, t_r, z_d, p, towards=0.0 if away else 1.0)
        self.ssm_rest = protective_separation(0.0, t_r, z_d, p).total
        if self.mode != "moving" or self.traj is None:
            return
        if self.separation < self.ssm_rest:
            self.protective_stop(f"separation {self.separation:.3f} m under S_p(0) {self.ssm_rest:.3f} m "
                                 "(ISO/TS 15066)")
            return
        band = 0.0 if away else TRACKING_BAND
        v_allowed = allowed_speed(self.separation - band, t_r, z_d, p, towards=0.0 if away else 1.0)
        if self.stop_request is not None:
            v_allowed = 0.0
            if v_cmd < CREEP_SPEED:
                self.protective_stop(self.stop_request)
                return
        if v_allowed < CREEP_SPEED:
            v_allowed = 0.0  # brake to a standstill rather than creep towards S_p(0)
            if v_cmd < CREEP_SPEED:
                self.protective_stop(f"separation {self.separation:.3f} m allows under {CREEP_SPEED:.2f} m/s "
                                     f"(S_p(0) {self.ssm_rest:.3f} m, ISO/TS 15066): monitored standstill")
                return
        v_traj = max(float(np.linalg.norm(v_plan)), 0.01)
        target = min(1.0, v_allowed / v_traj)
        down = p.stop_deceleration / v_traj * dt
        up = DEFAULT_MAX_ACCELERATION / v_traj * dt
        self.override = float(np.clip(target, self.override - down, self.override + up))
        self.override = min(max(self.override, 0.0), 1.0)
        self.traj_t0 += (1.0 - self.override) * dt  # the trajectory's clock runs at the override
        slowed = self.override < 0.99
        if slowed != self.slowed:
            self.slowed = slowed
            log.info("ssm: %s (separation %.3f m, S_p %.3f m, allowed %.3f m/s)",
                     "slowing" if slowed else "full speed again", self.separation, self.ssm.total, v_allowed)
            self.events.append(Event(time.time(), "slow" if slowed else "speed", self._tool().tolist(),
                                     f"separation {self.separation:.3f} m, S_p {self.ssm.total:.3f} m"))

    # ------------------------------------------------------------------ the control task
    def setpoint(self, now: float) -> tuple[dict[str, float], bool]:
        """The setpoint block for this tick, and whether it changed."""
        if self.commanded is None:
            self.commanded = (self._tool(), np.zeros(3), np.zeros(3))
        dt = 0.0 if self._last_sp_now is None else min(max(now - self._last_sp_now, 0.0), 0.1)
        self._last_sp_now = now
        if self.mode == "moving" and self.human_time is not None:
            age = self.human_age()
            if age > self.settings.human_max_age:
                self.protective_stop(f"human data stale: the last sample is {age:.3f} s old")
        self._monitor(now, dt)
        if self.mode == "moving" and self.traj is not None:
            t = now - self.traj_t0
            p, v, a = self.traj.at_time(t)
            o = self.override
            self.commanded = (p, v * o, a * o * o)
            if t >= self.traj.duration:
                fb = self.feedback or {}
                if int(fb.get("status", 0)) & Status.AT_TARGET and self.move is not None:
                    self.move.state, self.move.finished = "done", time.time()
                    self.mode, self.traj = "idle", None
                    self.commanded = (p, np.zeros(3), np.zeros(3))
        p, v, a = self.commanded
        self.tool_separation = (float(self.envelope_now.distance(p)) if not self.envelope_now.is_empty
                                else float("inf"))
        if self.mode == "moving" and self.tool_separation < self.settings.stop_distance:
            # Whatever the planner thought: the tool is now too close to the human as measured.
            self.protective_stop(f"tool separation {self.tool_separation:.3f} m under "
                                 f"{self.settings.stop_distance:.3f} m")
            p, v, a = self.commanded
        mode = {"moving": CommandMode.RUN, "stopped": CommandMode.PROTECTIVE_STOP}.get(self.mode, CommandMode.HOLD)
        changed = self.last_setpoint is None or not np.array_equal(self.last_setpoint, p)
        if changed:
            self.seq = (self.seq + 1) & 0xFFFF
            self.last_setpoint = np.array(p)
        override = self.override if self.mode == "moving" else 0.0
        block = {
            "heartbeat": self.heartbeat, "command_seq": self.seq, "command_mode": int(mode),
            "speed_override": override, "min_separation": min(self.separation, 10.0),
            "protective_separation": min(self.ssm.total if self.ssm is not None else 0.0, 10.0),
        }
        for name, vec in (("setpoint", p), ("setpoint_v", v), ("setpoint_a", a)):
            block.update({f"{name}_{ax}": float(vec[k]) for k, ax in enumerate("xyz")})
        return block, changed

    def lateness_stats(self) -> dict[str, float]:
        """Tick lateness p50, p99 and max [ms] over the kept samples, and the ticks missed."""
        if not self.lateness:
            return {"p50": 0.0, "p99": 0.0, "max": 0.0, "missed": float(self.missed_ticks), "samples": 0.0}
        x = np.array(self.lateness) * 1e3
        return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)), "max": float(x.max()),
                "missed": float(self.missed_ticks), "samples": float(len(x))}

    async def _write(self, client: AsyncModbusTcpClient) -> None:
        block, _ = self.setpoint(time.monotonic())
        await client.write_registers(tags.SETPOINT_HR, codec.encode_setpoints(block), device_id=tags.DEVICE_ID)
        METRICS.separation.set(min(self.separation, 10.0))
        METRICS.protective_separation.set(self.ssm.total if self.ssm is not None else 0.0)
        METRICS.speed_override.set(block["speed_override"])
        METRICS.heartbeat.set(self.heartbeat)

    async def _tick_io(self, client: AsyncModbusTcpClient) -> bool:
        """Read the feedback, advance the heartbeat, write the setpoints; False when the link is down."""
        try:
            if not client.connected:
                self.connected = await client.connect()
            if not client.connected:
                return False
            r = await client.read_input_registers(tags.FEEDBACK_IR, count=tags.FEEDBACK_COUNT,
                                                  device_id=tags.DEVICE_ID)
            if r.isError():
                return False
            fb = codec.decode_feedback(r.registers)
            # The mirror reads all zeros until the PLC's first scan: that is no robot state.
            if self.plc_seen or fb["scan_counter"] > 0:
                self.plc_seen = True
                self.feedback = fb
                now = time.monotonic()
                if fb["scan_counter"] != self._last_scan:
                    tool = np.array([fb["tool_x"], fb["tool_y"], fb["tool_z"]])
                    if self._last_tool is not None:  # on the PLC's clock: scans times the measured period
                        scans = (int(fb["scan_counter"]) - int(self._last_tool[0])) & 0xFFFF
                        elapsed = max(scans, 1) * min(self._scan_period, self.settings.tick_period)  # never slower
                        self.tool_speed = float(np.linalg.norm(tool - self._last_tool[1])) / elapsed
                    self._last_tool = (float(fb["scan_counter"]), tool)
                    self._scans.append((now, int(fb["scan_counter"])))
                    self._last_scan, self._last_scan_change = fb["scan_counter"], now
                elif now - self._last_scan_change > self.settings.plc_timeout:
                    return False  # the PLC has stopped scanning: its feedback is not the arm any more
            if self.feedback is not None:  # nothing is commanded before the arm's position is known
                self.heartbeat = (self.heartbeat + 1) & 0xFFFF
                await self._write(client)
            self.connected = True
            return True
        except (ModbusException, OSError) as exc:
            if self.connected:
                log.warning("controller link lost: %s", exc)
            self.connected = False
            return False

    async def run(self) -> None:
        """The control task: one tick every ``tick_period`` until cancelled.

        A tick reads the feedback, advances the heartbeat and writes the setpoint block.
        Between ticks, a human update wakes the task to write the block at once (same
        heartbeat), so a new separation or stop reaches the controller without waiting.
        One request is outstanding at a time on the one connection.
        """
        s = self.settings
        client = tag_client(s.gateway_host, s.gateway_port, s.source_address)
        next_t = time.monotonic()
        try:
            while True:
                now = time.monotonic()
                late = max(0.0, now - next_t)
                self.lateness.append(late)
                METRICS.tick_lateness.observe(late)
                self._stats_countdown -= 1
                if self._stats_countdown <= 0:
                    self._stats_countdown = STATS_PERIOD
                    self.update_latencies()
                link_ok = await self._tick_io(client)
                if not link_ok and self.mode == "moving":
                    stalled = client.connected and self.plc_seen
                    self.protective_stop("PLC not scanning" if stalled else "controller link lost")
                if link_ok and self.mode == "stopped" and self.move is not None and self.move.state == "stopped" \
                        and not self.operator_hold and now - self._last_resume > RESUME_PERIOD \
                        and self.ssm_clear(np.zeros(3)):
                    self._last_resume = now  # try to resume by itself, without waiting for a human update
                    asyncio.get_running_loop().create_task(self.replan("resume"), name="resume")
                METRICS.ticks.inc()
                next_t += s.tick_period
                if next_t < time.monotonic() - s.tick_period:  # missed ticks: do not try to catch up
                    self.missed_ticks += int((time.monotonic() - next_t) / s.tick_period)
                    next_t = time.monotonic()
                while (delay := next_t - time.monotonic()) > 0:
                    self.wake.clear()
                    with contextlib.suppress(TimeoutError):
                        await asyncio.wait_for(self.wake.wait(), timeout=delay)
                    if self.wake.is_set() and client.connected and self.feedback is not None:
                        with contextlib.suppress(ModbusException, OSError):
                            await self._write(client)
        finally:
            client.close()
