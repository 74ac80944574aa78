"""The whole arm along a planned tool trajectory: its joints, its clearance from the person, the speed allowed.

* Joints: the core IK (``ik.solve``) at samples of the trajectory, its redundancy held to a
  posture that blends from the one the arm starts in to the one chosen for the move
  (``PostureSchedule``); the PLC emulator solves the same IK for the same tool setpoint and
  posture every scan, so this is what the arm does.
* Clearance: every moving link's capsule (not the fixed base) against the envelope at every
  sample; between samples a bound on how far any point of the arm can move (each joint's
  change times the largest distance of the arm beyond it from its axis), halving an interval
  where the bound does not decide, as the tool's verification does with its Bernstein pieces. The bound assumes each
  joint moves monotonically across the smallest interval (1 cm of tool travel or less).
* Speed: the speed the separation monitoring will allow at each sample (``ssm.allowed_speeds``
  for the predicted separation, in the direction the arm's closest point moves), and so the
  speed override the monitor will apply and the predicted time to the goal.
* Posture: ``choose_posture`` picks, among a few postures of the elbow, the one that keeps the
  arm farthest from the envelope along the path and at the goal (redundancy resolution away
  from the person).

Pure functions, SI units.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from . import ik
from .envelope import Envelope
from .geometry import FloatArray, nearest_capsule_pairs, segment_segment_distance
from .kinematics import (
    LINK_CAPSULES,
    LINK_RADII,
    N_JOINTS,
    link_capsules,
    link_frames,
    moving_link_capsules,
    tool_position,
)
from .ssm import SsmParameters, allowed_speeds, brakes_to_standstill, shares_towards
from .trajectory import Trajectory

HOME_POSTURE = np.array([0.0, 0.5, 0.0, -1.5, 0.0, 1.0, 0.0])  # the posture of the plain IK [rad]
ELBOW_SWIVELS = (-1.5, -0.75, 0.0, 0.75, 1.5)  # postures tried: joint 3 (the elbow's swivel) offsets [rad]
SAMPLE_TRAVEL = 0.02  # tool travel between two samples at most (the certification halves where it must) [m]
# ... and the change of the tool's velocity: what is read off the samples as a velocity (a link's, the closest
# point's) is their difference over the interval, so the interval must not hide the tool's braking or turning
# (a link's own velocity can still change faster than the tool's within one interval)
SAMPLE_VELOCITY_CHANGE = 0.04  # [m/s]
MAX_HALVINGS = 4  # an interval is halved at most this often before its bound stands [-]
IK_TOLERANCE = 1e-3  # a sample the IK cannot bring within this of the path is unreachable [m]
# How far the flange's capsule's axis is from the tool point (the flange frame's origin) at most [m].
_FLANGE_AXIS_OFFSET = max(float(np.linalg.norm(LINK_CAPSULES[-1][0])), float(np.linalg.norm(LINK_CAPSULES[-1][1])))
CHOICE_POINTS = 3  # points of the path (and the goal) at which postures are compared [-]
# The fastest a posture blends in, on any joint, at the blend's peak: a short move must not swing the elbow (a 2.2 rad
# swivel over a 0.2 s replan swept it at 1.2 m/s beside a 0.03 m/s tool). Under every iiwa joint's rated speed.
MAX_POSTURE_RATE = 1.0  # [rad/s]


def reach_shortfall(target: FloatArray) -> float:
    """How far the flange stays from ``target`` [m] at best within the joint limits (0: reachable).

    Most of the box is reachable; its strip next to the arm's base (y under 0.1 m) partly is not:
    the arm folds there with joints 4 and 6 at their limits.
    """
    t = np.asarray(target, dtype=float)
    err = ik.solve(t, HOME_POSTURE, HOME_POSTURE)[1]
    if err > IK_TOLERANCE:  # tried once more from a folded arm
        folded = HOME_POSTURE + np.array([0.0, 0.3, 0.0, -0.5, 0.0, 0.9, 0.0])
        err = min(err, ik.solve(t, folded, folded)[1])
    return 0.0 if err <= IK_TOLERANCE else float(err)


def posture_within_rate(start: FloatArray, end: FloatArray, duration: float) -> FloatArray:
    """``end`` [rad], each joint drawn towards ``start``: the blend over ``duration`` [s] within ``MAX_POSTURE_RATE``.

    ``PostureSchedule``'s smoothstep changes fastest half-way, at 1.5 x the change / the duration.
    """
    s, e = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    most = MAX_POSTURE_RATE * max(float(duration), 0.0) / 1.5
    return np.asarray(s + np.clip(e - s, -most, most))


def _smoothstep(x: FloatArray) -> FloatArray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass(frozen=True, eq=False)
class PostureSchedule:
    """The posture held along a trajectory: ``start`` at time 0, blending to ``end`` by ``duration`` [rad, s]."""

    start: FloatArray
    end: FloatArray
    duration: float

    def at(self, tau: FloatArray | float) -> FloatArray:
        """Posture(s) at trajectory time(s) ``tau`` [s]: (7,) or (n, 7)."""
        w = _smoothstep(np.asarray(tau, dtype=float) / max(self.duration, 1e-9))
        return np.asarray(self.start + np.multiply.outer(w, self.end - self.start))

    @staticmethod
    def hold(posture: FloatArray) -> PostureSchedule:
        """The same posture all along."""
        p = np.asarray(posture, dtype=float)
        return PostureSchedule(p, p, 1.0)


@dataclass(frozen=True, eq=False)
class ArmPath:
    """The arm along a trajectory: samples of trajectory time, joints, separation; the certified bound."""

    tau: FloatArray  # (n,) [s]
    q: FloatArray  # (n, 7) [rad]
    separation: FloatArray  # (n,) least distance of the link capsules to the envelope [m]
    bound: float  # least separation over the whole trajectory, certified between the samples [m]
    ik_error: float  # the largest distance of a sample's flange from the path [m]
    schedule: PostureSchedule
    certified: bool = True  # False: ``bound`` is the samples' least separation only (``predict(certify=False)``)

    @property
    def reachable(self) -> bool:
        """True when the IK brought every sample onto the path."""
        return self.ik_error <= IK_TOLERANCE

    def joints_at(self, tau: float) -> FloatArray:
        """Joints at trajectory time ``tau`` [s], interpolated between samples [rad]."""
        return np.array([np.interp(tau, self.tau, self.q[:, j]) for j in range(N_JOINTS)])


def solved_joints(traj: Trajectory, path: ArmPath, tau: float, seed: FloatArray | None = None) -> FloatArray:
    """The joints [rad] at trajectory time ``tau`` [s] as the PLC emulator's IK puts them.

    ``ik.solve`` at the tool's point with the posture ``path`` holds then, seeded from ``seed``
    (default: the samples' joints interpolated there). Between samples the interpolated joints
    are a chord of the arm's motion; their difference over a short time under-estimates how
    fast a link moves where the IK turns it faster than the tool (measured over 210 recorded
    plans against the IK every 4 ms: by up to 0.42 m/s at a link's end, p99 0.24 m/s).
    """
    p, _, _ = traj.at_time(np.array([float(tau)]))
    start = path.joints_at(tau) if seed is None else np.asarray(seed, dtype=float)
    return ik.solve(p[0], start, path.schedule.at(float(tau)))[0]


def _separations(q: FloatArray, envelope: Envelope) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per configuration (n, 7): the least moving link-to-envelope distance [m], the closest robot and human points."""
    a, b, r = moving_link_capsules(q)
    if envelope.is_empty:
        n = len(q)
        return np.full(n, np.inf), np.zeros((n, 3)), np.zeros((n, 3))
    return nearest_capsule_pairs(a, b, r, envelope.a, envelope.b, envelope.radius)


def _reach(q: FloatArray) -> FloatArray:
    """Per configuration (n, 7) and joint: the farthest any point of the arm beyond that joint is from its axis [m]."""
    origins, rotations = link_frames(q)
    a, b, r = link_capsules(q)
    out = np.zeros((len(q), N_JOINTS))
    for j in range(N_JOINTS):
        o = origins[:, j + 1, None, :]
        z = rotations[:, j + 1, None, :, 2]
        pts = np.concatenate([a[:, j + 1:], b[:, j + 1:]], axis=1) - o  # the links moved by joint j
        radial = pts - np.sum(pts * z, axis=-1, keepdims=True) * z
        rr = np.concatenate([r[j + 1:], r[j + 1:]])
        out[:, j] = np.max(np.linalg.norm(radial, axis=-1) + rr[None, :], axis=1)
    return out


def sample_times(traj: Trajectory) -> FloatArray:
    """Trajectory times [s] at most ``SAMPLE_TRAVEL`` of tool travel and ``SAMPLE_VELOCITY_CHANGE`` apart, both ends.

    Spaced by what the tool does, not by the clock: a trajectory that crawls past a person for
    twenty seconds needs as many samples as its travel and its changes of velocity, not as
    its duration at its top speed. Both are measured along a fine grid of times (at most a
    quarter of ``SAMPLE_TRAVEL`` apart at the top speed) and the samples cut them evenly.
    """
    v_max = max(float(np.max(np.linalg.norm(traj.at_time(np.linspace(0, traj.duration, 64))[1], axis=1))), 1e-3)
    fine = np.linspace(0.0, traj.duration, 4 * max(int(np.ceil(traj.duration * v_max / SAMPLE_TRAVEL)), 1) + 1)
    p, v, _ = traj.at_time(fine)
    step = np.maximum(np.linalg.norm(np.diff(p, axis=0), axis=1) / SAMPLE_TRAVEL,
                      np.linalg.norm(np.diff(v, axis=0), axis=1) / SAMPLE_VELOCITY_CHANGE)
    cost = np.concatenate([[0.0], np.cumsum(step)])
    n = max(int(np.ceil(cost[-1] - 1e-9)), 1) + 1
    tau = np.interp(np.linspace(0.0, cost[-1], n), cost, fine)
    tau[0], tau[-1] = 0.0, traj.duration
    return tau


def predict(traj: Trajectory, seed: FloatArray, schedule: PostureSchedule, envelope: Envelope,
            clearance: float = 0.0, certify: bool = True) -> ArmPath:
    """The arm along ``traj`` from joints ``seed`` [rad], holding ``schedule``; certified against ``clearance`` [m].

    ``bound`` is the least separation over the trajectory as far as the bound had to be refined
    to decide ``clearance``: when it is at least ``clearance`` the whole arm keeps it. A sample
    under ``clearance`` decides at once. ``certify=False``: the samples only (``bound`` is then
    their least separation, not a bound between them); ``certified`` finishes the job.
    """
    tau = sample_times(traj)
    p, _, _ = traj.at_time(tau)
    q, err = ik.solve_path(p, seed, schedule.at(tau))
    sep, _, _ = _separations(q, envelope)
    path = ArmPath(tau, q, sep, float(np.min(sep)), err, schedule, certified=envelope.is_empty)
    return certified(path, traj, envelope, clearance) if certify else path


def certified(path: ArmPath, traj: Trajectory, envelope: Envelope, clearance: float = 0.0) -> ArmPath:
    """``path`` (of ``traj``) with its ``bound`` certified between the samples against ``clearance`` [m]."""
    if path.certified or float(np.min(path.separation)) < clearance:
        return replace(path, certified=True)
    bound = _certify(traj, path.tau, path.q, path.separation, path.schedule, envelope, clearance)
    return replace(path, bound=min(float(np.min(path.separation)), bound), certified=True)


def _certify(traj: Trajectory, tau: FloatArray, q: FloatArray, sep: FloatArray, schedule: PostureSchedule,
             envelope: Envelope, clearance: float) -> float:
    """A lower bound of the separation between the samples [m].

    The intervals that do not decide are halved, all of a level at once, at most
    ``MAX_HALVINGS`` times; each configuration's reach is computed once.
    """
    # intervals as (tau, q, separation, reach) at both ends
    reach = _reach(q)
    t0, t1, q0, q1, s0, s1, r0, r1 = tau[:-1], tau[1:], q[:-1], q[1:], sep[:-1], sep[1:], reach[:-1], reach[1:]
    worst = float("inf")
    for depth in range(MAX_HALVINGS + 1):
        low = 0.5 * (s0 + s1 - np.sum(np.abs(q1 - q0) * np.maximum(r0, r1), axis=1))
        undecided = low < clearance
        if depth == MAX_HALVINGS or not undecided.any():
            return min(worst, float(np.min(low)))
        if (~undecided).any():
            worst = min(worst, float(np.min(low[~undecided])))
        t0, t1, q0, q1, s0, s1, r0, r1 = (x[undecided] for x in (t0, t1, q0, q1, s0, s1, r0, r1))
        tm = 0.5 * (t0 + t1)
        pm, _, _ = traj.at_time(tm)
        qm = ik.solve_many(pm, q0, schedule.at(tm))[0]
        sm, _, _ = _separations(qm, envelope)
        rm = _reach(qm)
        worst = min(worst, float(np.min(sm)))
        if worst < clearance:
            return worst
        t0, t1 = np.concatenate([t0, tm]), np.concatenate([tm, t1])
        q0, q1 = np.concatenate([q0, qm]), np.concatenate([qm, q1])
        s0, s1 = np.concatenate([s0, sm]), np.concatenate([sm, s1])
        r0, r1 = np.concatenate([r0, rm]), np.concatenate([rm, r1])
    return worst


#: Capsules (a, b (n, m, 3) [m], radii (n, m) [m]) holding every place the obstacles may be over each of n
#: windows of trajectory time from ``t0`` (n,) to ``t1`` (n,) [s].
ObstacleTracks = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray, FloatArray]]


def window_separations(q0: FloatArray, q1: FloatArray, a: FloatArray, b: FloatArray, r: FloatArray) -> FloatArray:
    """The least moving link distance [m] to each window's capsules (a, b (n, m, 3), r (n, m)) at both ends (n, 2)."""
    n = len(q0)
    la, lb, lr = moving_link_capsules(np.concatenate([q0, q1]))  # (2n, 7, 3): the window's starts, then its ends
    la, lb = la.reshape(2, n, -1, 3).swapaxes(0, 1), lb.reshape(2, n, -1, 3).swapaxes(0, 1)  # (n, 2, 7, 3)
    d = segment_segment_distance(la[:, :, :, None, :], lb[:, :, :, None, :], a[:, None, None, :, :],
                                 b[:, None, None, :, :])  # (n, 2, 7 links, m)
    return np.asarray((d - lr[None, None, :, None] - r[:, None, None, :]).min(axis=(2, 3)))


def obstacle_bound(path: ArmPath, traj: Trajectory, obstacles: ObstacleTracks, clearance: float) -> float:
    """The least distance [m] of the moving links along ``path`` (of ``traj``) to obstacles that move.

    ``obstacles(t0, t1)``: capsules holding every place the obstacles may be while the arm is between
    trajectory times ``t0`` and ``t1`` [s], for many windows at once (for parts on a belt, each
    part's track over that window, stretched as the monitor may stretch it:
    ``core.arm_plan.part_tracks``). Within a window the obstacles are then a static set, and the link
    separation is bounded as the person's is (``_certify``: the joints' motion times each joint's
    reach); windows that do not decide are halved, each half with its own, smaller set, all the
    windows of a halving at once. Decided against ``clearance`` [m]: a sample under it answers at once.
    """
    worst = float("inf")
    reach = _reach(path.q)
    t0, t1 = np.asarray(path.tau[:-1], float), np.asarray(path.tau[1:], float)
    q0, q1, r0, r1 = path.q[:-1], path.q[1:], reach[:-1], reach[1:]
    for depth in range(MAX_HALVINGS + 1):
        if not len(t0):
            return worst
        a, b, r = obstacles(t0, t1)
        if a.shape[1] == 0:
            return worst
        s = window_separations(q0, q1, a, b, r)
        worst = min(worst, float(s.min()))
        if worst < clearance:
            return worst  # a sample itself is too close
        low = 0.5 * (s[:, 0] + s[:, 1] - np.sum(np.abs(q1 - q0) * np.maximum(r0, r1), axis=1))
        undecided = low < clearance
        if not undecided.any():
            return worst
        if depth == MAX_HALVINGS:
            return min(worst, float(low[undecided].min()))
        t0, t1, q0, q1, r0, r1 = (x[undecided] for x in (t0, t1, q0, q1, r0, r1))
        tm = 0.5 * (t0 + t1)
        pm, _, _ = traj.at_time(tm)
        qm = ik.solve_many(pm, q0, path.schedule.at(tm))[0]
        rm = _reach(qm)
        t0, t1 = np.concatenate([t0, tm]), np.concatenate([tm, t1])
        q0, q1 = np.concatenate([q0, qm]), np.concatenate([qm, q1])
        r0, r1 = np.concatenate([r0, rm]), np.concatenate([rm, r1])
    return worst


@dataclass(frozen=True)
class SpeedPrediction:
    """What the monitor will allow along a trajectory, if the person stays where predicted."""

    duration: float  # predicted time to the goal at the override the monitor will set [s] (inf: it stops)
    stops_at: float | None  # trajectory time [s] of the first predicted monitored standstill, None if none
    least_override: float  # [-]


def predict_speed(traj: Trajectory, path: ArmPath, envelope: Envelope, reaction_time: float, sensing_z: float,
                  params: SsmParameters, band: float = 0.0, measured_speed: float | None = None) -> SpeedPrediction:
    """The override the monitor will apply along ``path`` and the time it takes.

    At each sample: the separation less ``band`` (what the person can close between two
    updates), the share of the motion towards the person's closest part (the larger of the
    tool's and the arm's closest point's, as the monitor takes it), the speed
    allowed (``ssm.allowed_speeds``), and the override = allowed / the arm's fastest relevant
    speed (the tool's, or the closest point's when it is faster), capped at 1.
    """
    if envelope.is_empty:
        return SpeedPrediction(traj.duration, None, 1.0)
    _, v, _ = traj.at_time(path.tau)
    v_tool = np.linalg.norm(v, axis=1)
    _, robot, human = _separations(path.q, envelope)
    dt = np.maximum(np.diff(path.tau), 1e-9)
    v_pt = np.vstack([np.diff(robot, axis=0) / dt[:, None], np.zeros((1, 3))])
    u = human - robot
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-9)
    # the monitor's share (``SsmMonitor.evaluate``): the tool's or the closest point's, whichever is the larger
    towards = np.maximum(shares_towards(u, v_pt), shares_towards(u, v))
    v_r = np.maximum(v_tool, np.linalg.norm(v_pt, axis=1))
    return _prediction(path.tau, path.separation - band, towards, v_r, reaction_time, sensing_z, params,
                       measured_speed)


def _prediction(tau: FloatArray, separation: FloatArray, towards: FloatArray, v_r: FloatArray, reaction_time: float,
                sensing_z: float, params: SsmParameters, measured_speed: float | None) -> SpeedPrediction:
    """The monitor's override and the time to the goal at trajectory times ``tau`` (n,) [s]; inf if it stops.

    At each sample the speed allowed for ``separation`` [m] with ``towards`` [-] of the motion at the
    person, and the override = allowed / ``v_r`` [m/s], capped at 1. It stops where the monitor
    would brake to a standstill (``ssm.brakes_to_standstill``: a motion away crawls on).
    """
    allowed = allowed_speeds(separation, reaction_time, sensing_z, params, towards, measured_speed)
    slowed = v_r > allowed
    override = np.ones(len(tau))
    np.divide(allowed, v_r, out=override, where=slowed)
    stops = np.flatnonzero(brakes_to_standstill(allowed[:-1], v_r[:-1], towards[:-1]))  # the goal itself is no stop
    stops_at = float(tau[stops[0]]) if len(stops) else None
    if stops_at is not None:
        return SpeedPrediction(float("inf"), stops_at, float(np.min(override)))
    mean = 0.5 * (override[:-1] + override[1:])
    duration = float(np.sum(np.maximum(np.diff(tau), 1e-9) / np.maximum(mean, 1e-3)))
    return SpeedPrediction(duration, None, float(np.min(override)))


def least_duration(traj: Trajectory, envelope: Envelope, reaction_time: float, sensing_z: float,
                   params: SsmParameters, band: float = 0.0, measured_speed: float | None = None) -> float:
    """A lower bound of ``predict_speed(traj, ...)``'s duration [s] from the tool alone, without the arm's IK.

    At ``predict``'s samples, the arm's separation is at most the flange's capsule's (the tool's
    distance to the envelope, less that capsule's radius, plus how far its axis is off the tool
    point), the speed allowed is at most that separation's with nothing of the motion towards
    the person, and the override at most that over the tool's own speed: each sample's override
    is at least as large as the prediction's, so the time is no longer (inf where it stops too).
    """
    if envelope.is_empty:
        return traj.duration
    tau = sample_times(traj)
    p, v, _ = traj.at_time(tau)
    v_tool = np.linalg.norm(v, axis=1)
    most = envelope.distance(p) + _FLANGE_AXIS_OFFSET - LINK_RADII[-1]
    return _prediction(tau, most - band, np.zeros(len(tau)), v_tool, reaction_time, sensing_z, params,
                       measured_speed).duration


def elbow_postures() -> FloatArray:
    """The postures tried (m, 7) [rad]: ``HOME_POSTURE``, joint 3 swivelled by ``ELBOW_SWIVELS``, the plain first."""
    ends = np.tile(HOME_POSTURE, (len(ELBOW_SWIVELS), 1))
    ends[:, 2] += sorted(ELBOW_SWIVELS, key=abs)  # the plain posture first: ties keep it
    return ends


def choose_posture(traj: Trajectory, seed: FloatArray, start_posture: FloatArray, envelope: Envelope) -> FloatArray:
    """The posture for the end of ``traj`` that keeps the arm farthest from ``envelope`` [rad].

    Each of the elbow postures (``HOME_POSTURE`` with joint 3 swivelled by ``ELBOW_SWIVELS``),
    as far as the trajectory's duration lets it blend in from ``start_posture``
    (``posture_within_rate``), is blended in along the trajectory; the arm is solved at a few
    points of it and at the goal, and the posture whose least link separation there is largest
    wins (the plain ``HOME_POSTURE`` on a tie, and always with nobody in the cell).
    """
    start = np.asarray(start_posture, float)
    if envelope.is_empty:
        return posture_within_rate(start, HOME_POSTURE, traj.duration)
    tau = np.linspace(0.0, traj.duration, CHOICE_POINTS + 1)[1:]
    p, _, _ = traj.at_time(tau)
    ends = np.stack([posture_within_rate(start, end, traj.duration) for end in elbow_postures()])
    postures = np.stack([PostureSchedule(start, end, traj.duration).at(tau) for end in ends])  # (m, n, 7)
    # every posture's path at once, point by point, each point seeded from that posture's point before
    q = np.empty((len(ends), len(tau), N_JOINTS))
    joints = np.tile(np.asarray(seed, float), (len(ends), 1))
    for k in range(len(tau)):
        joints = ik.solve_many(np.tile(p[k], (len(ends), 1)), joints, postures[:, k])[0]
        q[:, k] = joints
    flat = q.reshape(-1, N_JOINTS)
    err = np.linalg.norm(tool_position(flat).reshape(q.shape[0], -1, 3) - p[None], axis=2).max(axis=1)
    sep = _separations(flat, envelope)[0].reshape(q.shape[0], -1).min(axis=1)
    best, best_sep = ends[0].copy(), -np.inf
    for end, e, d in zip(ends, err, sep, strict=True):
        if e <= IK_TOLERANCE and d > best_sep + 1e-3:
            best, best_sep = end, float(d)
    return best


def standing_posture(q: FloatArray, envelope: Envelope) -> tuple[FloatArray, float]:
    """The joints [rad] that keep the flange where it is at ``q`` (7,) with the moving links farthest from ``envelope``.

    The elbow postures of ``choose_posture`` (joint 3 swivelled by ``ELBOW_SWIVELS``), each solved
    from ``q`` at the same flange point, and ``q`` itself: the one whose least moving-link
    separation is largest, and that separation [m] (``q`` on a tie; inf with nobody). What pulling
    its links back would give an arm that stands still, at the same tool position.
    """
    q = np.asarray(q, float)
    if envelope.is_empty:
        return q.copy(), float("inf")
    tool = tool_position(q[None])[0]
    ends = elbow_postures()
    solved = ik.solve_many(np.tile(tool, (len(ends), 1)), np.tile(q, (len(ends), 1)), ends)[0]
    reached = np.linalg.norm(tool_position(solved) - tool, axis=1) <= IK_TOLERANCE
    options = np.vstack([q[None], solved[reached]])
    sep = _separations(options, envelope)[0]
    best = int(np.argmax(sep)) if float(np.max(sep)) > float(sep[0]) + 1e-3 else 0
    return options[best].copy(), float(sep[best])
