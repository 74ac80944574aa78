"""Following the active trajectory on its own clock, slowed by the speed override.

The trajectory time ``tau`` advances by ``override`` times the real time, so the path stays
the verified one at any speed. A replanned trajectory takes over at a trajectory time
agreed when it was requested (``schedule``): it was planned from the unscaled state there,
so position, velocity and acceleration stay continuous whatever the override is then.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..core.arm import ArmPath, solved_joints
from ..core.geometry import FloatArray
from ..core.kinematics import link_capsules
from ..core.separation import ArmSeparation
from ..core.trajectory import Trajectory

Pva = tuple[FloatArray, FloatArray, FloatArray]
LINK_VELOCITY_STEP = 0.01  # trajectory time over which a link's predicted velocity is taken [s]


class MonitoredMotion(NamedTuple):
    """The velocities [m/s] the monitor judges a moving arm by."""

    commanded: FloatArray  # as commanded (the override applied): the robot speed of S_p
    planned: FloatArray  # unscaled: the trajectory's own, for its direction and speed
    closest: FloatArray | None  # the closest point's planned velocity, None with the tool alone planned


class TrajectoryFollower:
    """The trajectory, its clock ``tau`` [s], the override [0, 1] and a switch scheduled ahead."""

    def __init__(self) -> None:
        self.traj: Trajectory | None = None
        self.arm: ArmPath | None = None  # the arm predicted along it (its posture schedule), if planned whole-arm
        self.tau = 0.0
        self.override = 1.0
        self.traj_id = 0  # +1 per trajectory taken, so a plan made on another one is recognised
        self._pending: tuple[Trajectory, float, ArmPath | None] | None = None

    @property
    def active(self) -> bool:
        """True while a trajectory is followed."""
        return self.traj is not None

    @property
    def switch_pending(self) -> bool:
        """True while a replanned trajectory waits for its switch time."""
        return self._pending is not None

    @property
    def finished(self) -> bool:
        """True once the clock has reached the end of the trajectory."""
        return self.traj is not None and self._pending is None and self.tau >= self.traj.duration

    def start(self, traj: Trajectory, arm: ArmPath | None = None) -> None:
        """Follow ``traj`` from its start (the arm at rest there), the arm along ``arm``."""
        self.traj, self.arm, self.tau, self.override, self._pending = traj, arm, 0.0, 1.0, None
        self.traj_id += 1

    def schedule(self, traj: Trajectory, tau_switch: float, arm: ArmPath | None = None) -> bool:
        """Switch to ``traj`` (and ``arm``) when the clock reaches ``tau_switch`` [s]; False if it has passed."""
        if self.traj is None or self.tau > tau_switch:
            return False
        self._pending = (traj, tau_switch, arm)
        return True

    def clear(self) -> None:
        """Drop the trajectory (the arm stops)."""
        self.traj, self.arm, self._pending = None, None, None

    def posture(self) -> FloatArray | None:
        """The posture [rad] the arm's redundancy is held to now, if the trajectory was planned whole-arm."""
        return None if self.arm is None else self.arm.schedule.at(self.tau)

    def joints_at(self, tau: float) -> FloatArray | None:
        """The predicted joints [rad] at trajectory time ``tau`` [s], if planned whole-arm."""
        return None if self.arm is None else self.arm.joints_at(tau)

    def link_velocity(self, link: int, point: FloatArray, scaled: bool = True) -> FloatArray | None:
        """Predicted velocity [m/s] of ``point`` [m] on the arm's ``link`` now, at the override; None without an arm.

        The arm is solved as the PLC solves it (``arm.solved_joints``) now and ``LINK_VELOCITY_STEP``
        of trajectory time ahead (from the first); the point keeps its place along the link's segment.
        ``scaled`` False: the planned velocity, at full speed (its direction even at override 0).
        """
        if self.arm is None or self.traj is None:
            return None
        t0 = min(self.tau, self.traj.duration)
        t1 = min(t0 + LINK_VELOCITY_STEP, self.traj.duration)
        if t1 <= t0:
            return np.zeros(3)  # at the end of the trajectory: at rest
        q0 = solved_joints(self.traj, self.arm, t0)
        q1 = solved_joints(self.traj, self.arm, t1, seed=q0)
        a, b, _ = link_capsules(np.stack([q0, q1]))
        d = b[0, link] - a[0, link]
        s = float(np.clip((point - a[0, link]) @ d / max(float(d @ d), 1e-12), 0.0, 1.0))
        moved = (a[1, link] + s * (b[1, link] - a[1, link])) - (a[0, link] + s * d)
        return np.asarray(moved / (t1 - t0) * (self.override if scaled else 1.0))

    def advance(self, dt: float) -> None:
        """Run the clock ``dt`` [s] of real time at the override; take a scheduled trajectory on time."""
        if self.traj is None:
            return
        self.tau += dt * self.override
        if self._pending is not None and self.tau >= self._pending[1]:
            traj, at, arm = self._pending
            self.traj, self.arm, self.tau, self._pending = traj, arm, self.tau - at, None
            self.traj_id += 1

    def planned(self) -> Pva:
        """Unscaled (p, v, a) of the trajectory at the clock [m, m/s, m/s^2]."""
        assert self.traj is not None
        return self.traj.at_time(self.tau)

    def commanded(self) -> Pva:
        """(p, v, a) as commanded: velocity and acceleration scaled by the override."""
        p, v, a = self.planned()
        o = self.override
        return p, v * o, a * o * o

    def ahead(self, lead: float) -> tuple[FloatArray, FloatArray, FloatArray, float] | None:
        """Unscaled (p, v, a) and trajectory time ``lead`` [s] of real time ahead at full speed; None at the end.

        The clock never runs faster than real time, so it cannot have passed that point when a
        plan made from it arrives within ``lead``.
        """
        if self.traj is None or self._pending is not None:
            return None
        tau = self.tau + lead
        if tau >= self.traj.duration:
            return None
        p, v, a = self.traj.at_time(tau)
        return p, v, a, tau

    def remaining_points(self, step: float) -> FloatArray:
        """Positions [m] every ``step`` [s] of trajectory time from the clock to the end."""
        if self.traj is None or self.tau >= self.traj.duration:
            return np.zeros((0, 3))
        p, _, _ = self.traj.at_time(np.arange(self.tau, self.traj.duration, step))
        return p

    def remaining_time(self) -> float:
        """Trajectory time [s] left at full speed."""
        return 0.0 if self.traj is None else max(self.traj.duration - self.tau, 0.0)

    def monitored_velocities(self, commanded: Pva | None, separation: ArmSeparation) -> MonitoredMotion:
        """The commanded and the planned (unscaled) velocity [m/s] the monitor judges, and the closest point's.

        The tool's (``commanded``'s); or, when the whole arm is planned, the closest link's where it
        moves faster (an elbow can outrun the tool). The closest point's planned velocity comes
        with them either way (None with the tool alone planned): whether the motion has a share
        towards the operator is the tool's and that point's to say together. Zero while nothing
        is followed.
        """
        if not self.active or commanded is None:
            return MonitoredMotion(np.zeros(3), np.zeros(3), None)
        v_cmd, v_plan = commanded[1], self.planned()[1]
        if separation.robot_point is not None and separation.link >= 0:
            planned = self.link_velocity(separation.link, separation.robot_point, scaled=False)
            if planned is not None:
                if float(np.linalg.norm(planned)) * self.override > float(np.linalg.norm(v_cmd)):
                    return MonitoredMotion(planned * self.override, planned, planned)
                return MonitoredMotion(v_cmd, v_plan, planned)
        return MonitoredMotion(v_cmd, v_plan, None)
