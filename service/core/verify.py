"""Continuous verification of a trajectory: clearance, workspace box and limits.

Nothing leaves the core without passing ``verify``. The trajectory is sampled so densely
that the tool moves at most ``MAX_STEP`` (1 mm) between checks. A distance is
1-Lipschitz, so the clearance anywhere between two samples is at least the smaller of
the two sampled values minus half the distance the tool can travel in that interval
(its speed there is at most the larger end speed plus peak acceleration times the
period); that bound, not the sampled minimum, is what must reach ``clearance``. Against
the box each coordinate is bounded by its chord: with |x''| <= a_peak, x(t) between two
samples dips at most a_peak h^2 / 8 below the smaller one (h the sampling period), which
lets a move start or end on a face of the box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .envelope import Envelope
from .geometry import FloatArray
from .trajectory import Trajectory

MAX_STEP = 0.001  # largest tool motion between two checked samples [m]
LIMIT_TOLERANCE = 1e-3  # relative slack on the speed and acceleration limits [-]
BOX_TOLERANCE = 1e-6  # numerical slack at the faces of the workspace box [m] (the controller allows 5 mm)
END_TOLERANCE = 1e-6  # allowed error of the end positions [m] and end velocities [m/s]


@dataclass(frozen=True)
class Verification:
    """Outcome of ``verify``: ``ok`` and, when not, ``reason``; measured figures in SI units."""

    ok: bool
    reason: str
    min_clearance: float  # smallest sampled distance to the envelope surface [m]
    clearance_bound: float  # guaranteed distance between the samples [m]
    peak_speed: float  # [m/s]
    peak_acceleration: float  # [m/s^2]


def verify(
    traj: Trajectory,
    envelope: Envelope,
    clearance: float,
    box_lo: FloatArray,
    box_hi: FloatArray,
    max_speed: float,
    max_acceleration: float,
    start: FloatArray | None = None,
    goal: FloatArray | None = None,
    start_velocity: FloatArray | None = None,
) -> Verification:
    """Check ``traj`` over its whole duration; see the module docstring for the bound used."""
    t_coarse = traj.sample_times(0.004)
    _, v_coarse, _ = traj.at_time(t_coarse)
    vpk_guess = max(float(np.linalg.norm(v_coarse, axis=1).max()), 1e-6)
    period = min(0.002, 0.5 * MAX_STEP / vpk_guess)
    t = traj.sample_times(period)
    p, v, a = traj.at_time(t)
    speed = np.linalg.norm(v, axis=1)
    vpk = float(speed.max())
    apk = float(np.linalg.norm(a, axis=1).max())
    # Half the farthest the tool can travel within each interval [m].
    half = 0.5 * (np.maximum(speed[1:], speed[:-1]) + apk * period) * period
    d = envelope.distance(p)
    dmin = float(d.min())
    bound = float(np.min(np.minimum(d[1:], d[:-1]) - half)) if len(d) > 1 else dmin
    dip = apk * period * period / 8  # deepest a coordinate can leave its chord between two samples [m]
    lo = np.minimum(p[1:], p[:-1]) - dip
    hi = np.maximum(p[1:], p[:-1]) + dip

    def result(ok: bool, reason: str) -> Verification:
        return Verification(ok, reason, dmin, bound, vpk, apk)

    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v)) and np.all(np.isfinite(a))):
        return result(False, "non-finite trajectory")
    if start is not None and np.linalg.norm(p[0] - start) > END_TOLERANCE:
        return result(False, "does not start at the start")
    if goal is not None and np.linalg.norm(p[-1] - goal) > END_TOLERANCE:
        return result(False, "does not end at the goal")
    v_start = np.zeros(3) if start_velocity is None else np.asarray(start_velocity, dtype=float)
    if np.linalg.norm(v[0] - v_start) > END_TOLERANCE:
        return result(False, "does not leave the start with the start velocity")
    if np.linalg.norm(v[-1]) > END_TOLERANCE:
        return result(False, "not at rest at the goal")
    if vpk > max_speed * (1 + LIMIT_TOLERANCE):
        return result(False, f"speed {vpk:.4f} m/s over the limit {max_speed:.4f} m/s")
    if apk > max_acceleration * (1 + LIMIT_TOLERANCE):
        return result(False, f"acceleration {apk:.4f} m/s^2 over the limit {max_acceleration:.4f} m/s^2")
    if np.any(lo < np.asarray(box_lo) - BOX_TOLERANCE) or np.any(hi > np.asarray(box_hi) + BOX_TOLERANCE):
        return result(False, "leaves the workspace box")
    if bound < clearance:
        return result(False, f"clearance {bound:.4f} m under {clearance:.4f} m")
    return result(True, "ok")
