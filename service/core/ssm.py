"""Speed and separation monitoring (ISO/TS 15066, 5.5.4): the protective separation distance.

    S_p = S_h + S_r + S_s + C + Z_d + Z_r

* S_h = v_h (T_r + T_s): the human's motion while the robot reacts and stops. v_h is the
  ISO 13855 approach speed, chosen by the distance it gives, not by the current separation:
  S_p with 2.0 m/s; if that exceeds 0.5 m, S_p with 1.6 m/s, but never under 0.5 m (S_h
  then takes up the difference). S_p is so continuous in the robot's speed: a separation
  crossing 0.5 m does not make it jump while the arm is at speed;
* S_r = c v_r T_r: the robot's motion towards the human during the reaction time T_r
  (sensing, control loop, and the arm's response from a command to its motion, measured by
  the caller). ISO/TS 15066 takes
  the robot's speed in the direction of the operator: c in [0, 1] is the share of the speed
  v_r that points at the human (1 unless the arm is known to move away);
* S_s = c v_r^2 / (2 a_s), T_s = v_r / a_s: stopping along the path at the constant
  deceleration a_s that the service's speed override applies (the stop law assumed here);
  the stopping time, which the human's approach lasts, takes the whole speed;
* C: intrusion distance, the part of the body beyond what the envelope models;
* Z_d: the human position uncertainty (3 sigma of the sensing); Z_r: the robot's.

With a monitored human speed (ISO/TS 15066 5.5.4.2.3: the measured speed may replace the
ISO 13855 constants), the person moves at most at the measured speed ``v_m`` plus what a
bounded acceleration ``a_h`` adds over the time the robot needs: S_h = v_m T + a_h T^2 / 2
with T = T_r + T_s. It replaces the constants both ways: less while the person stands or
works slowly, more while they move faster than the constants assume.

``allowed_speed`` inverts S_p(v_r) <= separation for the largest robot speed.
``brakes_to_standstill`` is the monitor's stop law at low speed, which the monitor and the
planner's speed prediction share. Pure functions, SI units.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

# The intrusion distance: the part of the body the envelope does not model. The service's monitored
# envelope has a hand sphere at each wrist whose radius and C together reach as far as the largest hand
# (``envelope.hand_sphere_radius``); C also covers the arm capsules' fit to a real forearm. Configurable.
DEFAULT_INTRUSION = 0.05  # C [m]
CREEP_SPEED = 0.03  # a motion towards the operator allowed less than this brakes to a monitored standstill [m/s]
CRAWL_SPEED = 0.01  # a motion with no share towards the operator brakes only when allowed less than this [m/s]


@dataclass(frozen=True)
class SsmParameters:
    """The documented parameters of the separation monitoring."""

    human_speed: float = 1.6  # ISO 13855 approach speed once S_p would exceed ``near_distance`` [m/s]
    human_speed_near: float = 2.0  # ISO 13855 approach speed while S_p stays within ``near_distance`` [m/s]
    near_distance: float = 0.5  # ISO 13855's 500 mm: the bound between the two speeds and the floor of S_p [m]
    stop_deceleration: float = 2.0  # a_s: deceleration of the tool in a monitored stop [m/s^2]
    intrusion: float = DEFAULT_INTRUSION  # C [m]
    robot_uncertainty: float = 0.005  # Z_r: joint feedback and link model [m]
    human_acceleration: float = 10.0  # a_h: the bound on the person's acceleration with a measured speed [m/s^2]


@dataclass(frozen=True)
class ProtectiveSeparation:
    """S_p and its terms [m], with the times and speeds they came from."""

    s_h: float
    s_r: float
    s_s: float
    c: float
    z_d: float
    z_r: float
    reaction_time: float  # T_r [s]
    stopping_time: float  # T_s [s]
    human_speed: float  # v_h [m/s]
    robot_speed: float  # v_r [m/s]
    towards: float = 1.0  # share of v_r directed at the human [-]

    @property
    def total(self) -> float:
        """S_p [m]."""
        return self.s_h + self.s_r + self.s_s + self.c + self.z_d + self.z_r

    def as_dict(self) -> dict[str, float]:
        """The terms, S_p and the inputs, rounded for a report [m, s, m/s]."""
        keys = ("s_h", "s_r", "s_s", "c", "z_d", "z_r", "reaction_time", "stopping_time", "human_speed",
                "robot_speed", "towards")
        out = {k: round(float(getattr(self, k)), 4) for k in keys}
        out["s_p"] = round(self.total, 4)
        return out


def _terms(v_h: float, v_r: float, c: float, reaction_time: float, sensing_uncertainty: float,
           p: SsmParameters) -> ProtectiveSeparation:
    t_s = v_r / p.stop_deceleration
    return ProtectiveSeparation(
        s_h=v_h * (reaction_time + t_s), s_r=c * v_r * reaction_time, s_s=c * v_r * v_r / (2 * p.stop_deceleration),
        c=p.intrusion, z_d=sensing_uncertainty, z_r=p.robot_uncertainty,
        reaction_time=reaction_time, stopping_time=t_s, human_speed=v_h, robot_speed=v_r, towards=c,
    )


def protective_separation(robot_speed: float, reaction_time: float, sensing_uncertainty: float, p: SsmParameters,
                          towards: float = 1.0, measured_speed: float | None = None) -> ProtectiveSeparation:
    """S_p for a robot moving at ``robot_speed`` [m/s], ``towards`` of it at the human, with T_r [s] and Z_d [m].

    The ISO 13855 rule: with ``human_speed_near`` while S_p is at most ``near_distance``,
    else with ``human_speed`` and at least ``near_distance``. With ``measured_speed`` [m/s]
    the person's monitored speed and ``human_acceleration`` bound S_h instead.
    """
    v_r = max(float(robot_speed), 0.0)
    c = min(max(float(towards), 0.0), 1.0)
    iso = _iso(v_r, c, reaction_time, sensing_uncertainty, p)
    if measured_speed is None:
        return iso
    t = reaction_time + v_r / p.stop_deceleration
    s_h = max(float(measured_speed), 0.0) * t + 0.5 * p.human_acceleration * t * t
    v_h = s_h / t if t > 0 else 0.0  # the mean speed over T it assumes
    return dataclasses.replace(iso, s_h=s_h, human_speed=v_h)


def _iso(v_r: float, c: float, reaction_time: float, sensing_uncertainty: float, p: SsmParameters
         ) -> ProtectiveSeparation:
    near = _terms(p.human_speed_near, v_r, c, reaction_time, sensing_uncertainty, p)
    if near.total <= p.near_distance:
        return near
    far = _terms(p.human_speed, v_r, c, reaction_time, sensing_uncertainty, p)
    floor = p.near_distance - far.total
    return far if floor <= 0.0 else dataclasses.replace(far, s_h=far.s_h + floor)


def allowed_speed(separation: float, reaction_time: float, sensing_uncertainty: float, p: SsmParameters,
                  towards: float = 1.0, measured_speed: float | None = None) -> float:
    """The largest robot speed [m/s] with S_p <= ``separation`` [m]; 0 when even standing still is too close.

    S_p(v) is continuous and increasing in v, so the set of allowed speeds is [0, v*]. Under
    ``near_distance`` S_p is the 2.0 m/s distance; from it on, the 1.6 m/s one (or its floor,
    which only lowers S_p below the separation). Either is the quadratic
    S_p(v) = c v^2 / (2 a) + (v_h / a + c T_r) v + v_h T_r + C + Z_d + Z_r (c = ``towards``),
    and v* its positive root.
    """
    if not math.isfinite(separation):
        return math.inf
    if measured_speed is None:
        return _iso_allowed(separation, reaction_time, sensing_uncertainty, p, towards)
    # S_p(v) with S_h = v_m T + a_h T^2 / 2, T = T_r + v / a: a quadratic in v again.
    a, a_h, v_m = p.stop_deceleration, p.human_acceleration, max(float(measured_speed), 0.0)
    c = min(max(float(towards), 0.0), 1.0)
    slack = separation - (v_m * reaction_time + 0.5 * a_h * reaction_time**2 + p.intrusion + sensing_uncertainty
                          + p.robot_uncertainty)
    if slack <= 0.0:
        return 0.0
    qa = c / (2 * a) + a_h / (2 * a * a)
    qb = v_m / a + a_h * reaction_time / a + c * reaction_time
    return (-qb + math.sqrt(qb * qb + 4 * qa * slack)) / (2 * qa)


def _iso_allowed(separation: float, reaction_time: float, sensing_uncertainty: float, p: SsmParameters,
                 towards: float) -> float:
    v_h = p.human_speed_near if separation < p.near_distance else p.human_speed
    a = p.stop_deceleration
    slack = separation - (v_h * reaction_time + p.intrusion + sensing_uncertainty + p.robot_uncertainty)
    if slack <= 0.0:
        return 0.0
    c = min(max(float(towards), 0.0), 1.0)
    qa, qb = c / (2 * a), v_h / a + c * reaction_time
    if qa < 1e-12:
        return slack / qb
    return (-qb + math.sqrt(qb * qb + 4 * qa * slack)) / (2 * qa)


def allowed_speeds(separation: ArrayLike, reaction_time: float, sensing_uncertainty: float, p: SsmParameters,
                   towards: ArrayLike = 1.0, measured_speed: float | None = None) -> NDArray[np.float64]:
    """``allowed_speed`` for many separations [m] (and shares ``towards``) at once, in array operations [m/s].

    The same formulas, operation for operation (a test holds the two equal); the whole-arm speed
    prediction asks it at every sample of every candidate.
    """
    sep = np.asarray(separation, dtype=float)
    c = np.broadcast_to(np.clip(np.asarray(towards, dtype=float), 0.0, 1.0), sep.shape)
    a = p.stop_deceleration
    if measured_speed is None:
        v_h = np.where(sep < p.near_distance, p.human_speed_near, p.human_speed)
        slack = sep - (v_h * reaction_time + p.intrusion + sensing_uncertainty + p.robot_uncertainty)
        qa, qb = c / (2 * a), v_h / a + c * reaction_time
    else:
        a_h, v_m = p.human_acceleration, max(float(measured_speed), 0.0)
        slack = sep - (v_m * reaction_time + 0.5 * a_h * reaction_time**2 + p.intrusion + sensing_uncertainty
                       + p.robot_uncertainty)
        qa = c / (2 * a) + a_h / (2 * a * a)
        qb = np.full(sep.shape, v_m / a + a_h * reaction_time / a) + c * reaction_time
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.where(qa < 1e-12, slack / qb, (-qb + np.sqrt(qb * qb + 4 * qa * slack)) / (2 * qa))
    out = np.where(slack <= 0.0, 0.0, root)
    return np.asarray(np.where(np.isfinite(sep), out, np.inf))


def shares_towards(direction: ArrayLike, velocity: ArrayLike) -> NDArray[np.float64]:
    """Share [0, 1] of each ``velocity`` [m/s] (..., 3) along its unit ``direction`` (..., 3) to the operator.

    0 at rest (under 1e-9 m/s) and for a motion square to or away from the operator: the weight
    of S_r and S_s, as the monitor and the planner's speed prediction take it.
    """
    v, d = np.asarray(velocity, dtype=float), np.asarray(direction, dtype=float)
    speed = np.linalg.norm(v, axis=-1)
    share = np.clip(np.sum(v * d, axis=-1) / np.maximum(speed, 1e-9), 0.0, 1.0)
    return np.where(speed < 1e-9, 0.0, share)


def standstill_speed(towards: ArrayLike) -> NDArray[np.float64]:
    """The allowed speed [m/s] under which a motion ``towards`` [-] of which points at the operator stops.

    ``CREEP_SPEED`` for a motion that closes the separation, ``CRAWL_SPEED`` for one with no share
    towards the operator (``towards`` 0): moving away does not close the gap, so the speed allowed
    does not fall as the arm goes (straight away, the slack and so the speed allowed grow with the
    time constant v_h / a_s, 1 s by default), and crawling out is safe wherever S_p(v) fits.
    """
    return np.where(np.asarray(towards, dtype=float) > 0.0, CREEP_SPEED, CRAWL_SPEED)


def brakes_to_standstill(allowed: ArrayLike, speed: ArrayLike, towards: ArrayLike) -> NDArray[np.bool_]:
    """Where the monitor brakes a motion at ``speed`` [m/s] to a standstill rather than slow it to ``allowed``.

    Allowed [m/s] less than ``standstill_speed(towards)`` while the motion is faster than what is
    allowed: an arm is not left creeping towards S_p(0). A trajectory already slower than what is allowed (the
    last centimetres before its goal) goes on.
    """
    allowed = np.asarray(allowed, dtype=float)
    return np.asarray((allowed < standstill_speed(towards)) & (np.asarray(speed, dtype=float) > allowed))
