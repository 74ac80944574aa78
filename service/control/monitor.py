"""Speed and separation monitoring as pure decisions (ISO/TS 15066, ``core.ssm``).

``evaluate`` turns the arm's separation from the operator and its speeds into a verdict:
S_p at the current speed, S_p(0) of the standing arm and the largest speed the separation
allows. ``next_override`` is the speed override that keeps the arm under it, rate-limited,
and says when the arm must stop. ``may_move_off`` is the start and resume rule. Nothing
here keeps state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.geometry import FloatArray
from ..core.kinematics import moving_link_capsules
from ..core.separation import ArmSeparation
from ..core.ssm import (
    CRAWL_SPEED,
    CREEP_SPEED,
    ProtectiveSeparation,
    SsmParameters,
    allowed_speed,
    brakes_to_standstill,
    protective_separation,
    shares_towards,
    standstill_speed,
)
from ..core.trajectory import DEFAULT_MAX_ACCELERATION, MAX_SPEED_CAP
from .human import HumanEstimate

__all__ = ["CRAWL_SPEED", "CREEP_SPEED", "RESUME_FACTOR", "MoveOffRule", "SsmMonitor", "SsmVerdict",
           "measured_speed", "share_towards"]

RESUME_FACTOR = 2.0  # a standing arm moves off only if allowed this many times the speed it would stop under [-]


def measured_speed(est: HumanEstimate, joints: FloatArray) -> float | None:
    """The operator's monitored directed speed [m/s]: the fastest keypoint's speed towards the arm at ``joints``.

    For each tracked keypoint, the largest component of its velocity along the direction to any
    of the arm's moving link capsules (ISO/TS 15066 5.5.4.2.3: the directed speed); a keypoint
    moving away from every link counts 0. The envelope's parts move with their keypoints (the
    hand sphere with its wrist: a hand flexing within it does not change the distance measured to
    it), so this is how fast the measured separation can close. 0 with nobody in the cell; None
    (the ISO 13855 constants then) while a keypoint's velocity is not yet known, its first sample.
    """
    if est.keypoints is None:
        return 0.0
    if any(name not in est.velocity for name in est.keypoints):
        return None
    a, b, _ = moving_link_capsules(np.asarray(joints, dtype=float))
    fastest = 0.0
    for name, x in est.keypoints.items():
        v = est.velocity[name]
        p = np.asarray(x, dtype=float)
        ab = b - a
        s = np.clip(np.sum((p - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-12), 0.0, 1.0)
        to_arm = a + s[:, None] * ab - p  # from the keypoint to the nearest point of each link's axis
        u = to_arm / np.maximum(np.linalg.norm(to_arm, axis=1, keepdims=True), 1e-9)
        fastest = max(fastest, float(np.max(u @ v)))
    return max(fastest, 0.0)


def share_towards(direction: FloatArray | None, velocity: FloatArray | None) -> float:
    """Share [0, 1] of ``velocity`` that points along ``direction`` (1 when unknown, 0 at rest)."""
    if direction is None or velocity is None:
        return 1.0
    return float(shares_towards(direction, velocity))


@dataclass(frozen=True, eq=False)
class SsmVerdict:
    """What the separation allows now."""

    separation: ArmSeparation
    s_p: ProtectiveSeparation  # at the current speed, in the operator's direction
    s_p_rest: float  # S_p(0): standing still is safe above this separation [m]
    allowed_speed: float  # the largest tool speed the separation allows [m/s]
    retreating: bool  # commanded and planned motion both point away from the operator
    reaction_time: float  # T_r it was judged with [s]
    sensing_z: float  # Z_d [m]
    update_band: float  # how much the operator may close until the next update [m]
    measured_speed: float | None = None  # the operator's monitored speed it was judged with [m/s]
    s_p_full: float = 0.0  # S_p at the speed cap, straight at the operator: the stop-only policy's limit [m]

    @property
    def too_close(self) -> bool:
        """Even a standing arm is too close: stop at once."""
        return self.separation.distance < self.s_p_rest


class SsmMonitor:
    """The monitor's parameters and its three decisions."""

    def __init__(self, params: SsmParameters, resume_margin: float, stop_only: bool = False) -> None:
        self.params = params
        self.resume_margin = resume_margin  # a stopped arm moves off only this far above S_p(0) [m]
        # For comparison: no speed scaling, a protective stop whenever the separation is under S_p at full speed.
        self.stop_only = stop_only

    def evaluate(self, separation: ArmSeparation, v_cmd: FloatArray, v_plan: FloatArray, reaction_time: float,
                 sensing_z: float, update_interval: float = 0.0, measured_speed: float | None = None,
                 v_closest: FloatArray | None = None) -> SsmVerdict:
        """The verdict for the commanded and planned velocities [m/s], with T_r [s] and Z_d [m].

        The separation is known only at each human update: until the next, ``update_interval``
        [s] later (the p99 of the measured intervals), the operator may come closer by the ISO
        13855 speed times that interval, so the allowed speed is the one for the separation
        less that much. Checked at every update, the arm then keeps to S_p between them too.

        The separation is measured from the joints the PLC reports, and T_r includes the arm's
        response (from a command to the motion it shows in the feedback): the commanded speed
        is then the robot speed of S_p. S_r and S_s take the share of it directed at the
        operator's closest part (the largest of the commanded, the planned and, given
        ``v_closest``, the arm's closest point's planned motion's: a tool moving away while the
        elbow nearest the operator closes in is no retreat), so S_p is continuous as the
        direction turns; the stopping time takes the whole speed. With ``measured_speed`` [m/s]
        the operator's monitored speed bounds S_h (``core.ssm``).
        """
        u, p = separation.direction, self.params
        v_r = float(np.linalg.norm(v_cmd))
        c = max(share_towards(u, v_cmd), share_towards(u, v_plan),
                share_towards(u, v_closest) if v_closest is not None else 0.0)
        away = c == 0.0
        m = measured_speed
        s_p = protective_separation(v_r, reaction_time, sensing_z, p, towards=c, measured_speed=m)
        rest = protective_separation(0.0, reaction_time, sensing_z, p, measured_speed=m).total
        band = (p.human_speed_near if m is None else m + p.human_acceleration * update_interval) * update_interval
        v_ok = allowed_speed(separation.distance - band, reaction_time, sensing_z, p, towards=c, measured_speed=m)
        full = protective_separation(MAX_SPEED_CAP, reaction_time, sensing_z, p, measured_speed=m).total
        return SsmVerdict(separation, s_p, rest, v_ok, away, reaction_time, sensing_z, band, m, full)

    def may_move_off(self, verdict: SsmVerdict, direction: FloatArray | None, peak_speed: float = np.inf) -> bool:
        """True when a standing arm may move off along ``direction`` [m] on a trajectory of ``peak_speed`` [m/s].

        ``direction`` None or zero: a retreat. The speed the monitor will allow (``evaluate``'s,
        update band included, weighted by the share of the motion that points at the operator)
        must be ``RESUME_FACTOR`` times the speed under which a moving arm stops
        (``ssm.standstill_speed``), or the trajectory's own peak speed when that is less (the last
        centimetres to a goal): a hysteresis in speed, so an arm that moves off does not stop again
        at once unless the operator comes nearer (no stop-and-go). A motion with a share towards the
        operator also needs standing to be safe with ``resume_margin`` to spare. A motion with none
        needs neither the margin nor the creep speed: it does not close the separation, so the slack
        it starts with only grows as it goes and S_p(v) keeps within it (ISO/TS 15066 5.5.4: any
        speed whose S_p fits). Without that, an arm stopped where the resting operator's hands then
        stayed within S_p(0) + margin + band never moved off, not even away.
        """
        v, d = verdict, verdict.separation.distance
        if self.stop_only:
            return d >= v.s_p_full + v.update_band + self.resume_margin
        c = share_towards(v.separation.direction, np.zeros(3) if direction is None else direction)
        if d < v.s_p_rest + (self.resume_margin if c > 0.0 else 0.0):
            return False  # too close to stand, whatever the trajectory's peak speed (even none)
        allowed = allowed_speed(d - v.update_band, v.reaction_time, v.sensing_z, self.params, towards=c,
                                measured_speed=v.measured_speed)
        return allowed >= min(RESUME_FACTOR * float(standstill_speed(c)), peak_speed)

    def move_off_refusal(self, verdict: SsmVerdict, direction: FloatArray | None, peak_speed: float = np.inf
                         ) -> str | None:
        """Why a standing arm may not move off along ``direction`` (None: a retreat) at ``peak_speed``, or None."""
        if self.may_move_off(verdict, direction, peak_speed):
            return None
        what = "too close to move off" + (" that way" if direction is not None else "")
        return (f"separation {verdict.separation.distance:.3f} m {what} (S_p(0) {verdict.s_p_rest:.3f} m, "
                "ISO/TS 15066)")

    def next_override(self, override: float, verdict: SsmVerdict, planned_speed: float, commanded_speed: float,
                      dt: float, braking: str | None) -> tuple[float, str | None]:
        """The override after ``dt`` [s], and the reason to stop now (None: keep going).

        It falls at most as fast as the monitored stop decelerates and rises at most at the
        planning acceleration. Allowed less than the creep speed (the crawl speed for a motion
        with no share towards the operator: ``ssm.brakes_to_standstill``), or braking for
        ``braking``, the arm brakes and stops once slower than the creep speed; but a trajectory
        that is itself slower than what is allowed (the last centimetres before its goal) goes on.
        """
        if self.stop_only:  # full speed, or a protective stop at once
            d = verdict.separation.distance
            if d < verdict.s_p_full + verdict.update_band:
                return override, (f"separation {d:.3f} m under S_p at full speed {verdict.s_p_full:.3f} m "
                                  "(stop-only)")
            return (override, braking) if braking is not None and commanded_speed < CREEP_SPEED else (1.0, None)
        v_allowed = verdict.allowed_speed
        if braking is not None:
            v_allowed = 0.0
            if commanded_speed < CREEP_SPEED:
                return override, braking
        towards = 0.0 if verdict.retreating else 1.0
        if brakes_to_standstill(v_allowed, planned_speed, towards):
            v_allowed = 0.0  # brake to a standstill rather than creep towards S_p(0)
            if commanded_speed < CREEP_SPEED:
                floor = float(standstill_speed(towards))
                return override, (f"separation {verdict.separation.distance:.3f} m allows under {floor:.2f} m/s "
                                  f"(S_p(0) {verdict.s_p_rest:.3f} m, ISO/TS 15066): monitored standstill")
        v_traj = max(planned_speed, 0.01)
        target = min(1.0, v_allowed / v_traj)
        down = self.params.stop_deceleration / v_traj * dt
        up = DEFAULT_MAX_ACCELERATION / v_traj * dt
        return float(min(max(target, override - down, 0.0), override + up, 1.0)), None


@dataclass(frozen=True, eq=False)
class MoveOffRule:
    """The monitor's move-off rule for one verdict, as a callable a plan job carries to the planner (it pickles).

    ``rule(direction, peak_speed)`` is ``SsmMonitor.move_off_refusal``: why a standing arm may not
    move off along ``direction`` [m] at up to ``peak_speed`` [m/s], or None.
    """

    monitor: SsmMonitor
    verdict: SsmVerdict

    def __call__(self, direction: FloatArray | None, peak_speed: float = np.inf) -> str | None:
        """Why the arm may not move off that way, or None."""
        return self.monitor.move_off_refusal(self.verdict, direction, peak_speed)
