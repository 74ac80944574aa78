"""Continuous verification of a trajectory: clearance, workspace box and limits.

Nothing leaves the core without passing ``verify``. Every check is certified over the
whole trajectory, not at samples: each quintic segment is put in Bernstein form and
bounded through the convex hull of its control points, halving segments only where the
bound is not yet decisive (``bernstein``). So:

* the distance to the human envelope is bounded below by the chord of each (sub)segment
  less the radius of the capsule around the chord that holds its control points; that
  bound, not a sampled minimum, is what must reach ``clearance``;
* the tool is inside the box when every control point is (which lets a move start or
  end on a face of the box);
* before any bound, the curve is measured at a few times inside every piece
  (``SCREEN_SHARES``): a point under the clearance is a true violation, which every bound
  would confirm, so the trajectory is refused at once. Most candidates a replan in motion
  refuses fail so; the screen only ever refuses, it never lets a trajectory through;
* the peak speed and acceleration are upper bounds, refined only until they decide the
  limit: a figure under the limit is a bound, not the peak itself (``Trajectory.peaks``
  measures that);
* with ``parts`` (boxes with known motion, ``core.parts``), the tool, or the box it carries,
  keeps ``part_clearance`` from each at every time of the trajectory: a space-time bound, the
  same hull property on the tool's motion relative to the part's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import bernstein
from .envelope import Envelope
from .geometry import FloatArray, vector_norm
from .parts import DEFAULT_PART_CLEARANCE, Part, Payload, parts_clearance, screen_parts
from .trajectory import PEAK_RTOL, Trajectory

LIMIT_TOLERANCE = 1e-3  # relative slack on the speed and acceleration limits [-]
BOX_TOLERANCE = 1e-6  # numerical slack at the faces of the workspace box [m] (the controller allows 5 mm)
END_TOLERANCE = 1e-6  # allowed error of the end positions [m] and end velocities [m/s]
CLEARANCE_REPORT_TOLERANCE = 1e-3  # the reported min_clearance is within this of the certified bound [m]
SCREEN_SHARES = np.array([0.25, 0.5, 0.75])  # shares of each piece's duration where the curve is measured first [-]


@dataclass(frozen=True)
class Verification:
    """Outcome of ``verify``: ``ok`` and, when not, ``reason``; measured figures in SI units."""

    ok: bool
    reason: str
    min_clearance: float  # a distance to the envelope surface the tool reaches, at most the bound + 1 mm [m]
    clearance_bound: float  # guaranteed distance to the envelope surface over the whole trajectory [m]
    peak_speed: float  # upper bound, refined until it decides the limit [m/s]
    peak_acceleration: float  # upper bound, refined until it decides the limit [m/s^2]
    part_bound: float = float("inf")  # guaranteed distance to the nearest part over the trajectory [m] (inf: none)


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
    parts: Sequence[Part] = (),
    part_clearance: float = DEFAULT_PART_CLEARANCE,
    payload: Payload | None = None,
    part_stretch: float = 1.0,
    part_lag: float = 0.0,
) -> Verification:
    """Check ``traj`` over its whole duration; see the module docstring for the bounds used."""
    nan = float("nan")
    if not (np.all(np.isfinite(traj.coeffs)) and np.all(np.isfinite(traj.T)) and np.all(traj.T > 0)):
        return Verification(False, "non-finite trajectory", nan, nan, nan, nan)
    if not envelope.is_empty:
        screened = screen(traj, envelope)
        if screened < clearance:
            return Verification(False, f"clearance {screened:.4f} m under {clearance:.4f} m (reached)", screened, nan,
                                nan, nan)
    if parts:
        times = (traj.t0[:, None] + traj.T[:, None] * SCREEN_SHARES[None, :]).reshape(-1)
        near, part = screen_parts(traj, parts, times, payload)
        if near < part_clearance:
            return Verification(False, f"part {part}: clearance {near:.4f} m under {part_clearance:.4f} m (reached)",
                                nan, nan, nan, nan, near)
    pos, vel, acc = traj.control_points()
    p0, p1, v0, v1 = pos[0, 0], pos[-1, -1], vel[0, 0], vel[-1, -1]
    ends: list[tuple[bool, str]] = [
        (start is None or vector_norm(p0 - start) <= END_TOLERANCE, "does not start at the start"),
        (goal is None or vector_norm(p1 - goal) <= END_TOLERANCE, "does not end at the goal"),
        (vector_norm(v0 - (np.zeros(3) if start_velocity is None else np.asarray(start_velocity, float)))
         <= END_TOLERANCE, "does not leave the start with the start velocity"),
        (vector_norm(v1) <= END_TOLERANCE, "not at rest at the goal"),
    ]
    for ok, reason in ends:
        if not ok:
            return Verification(False, reason, nan, nan, nan, nan)
    v_limit, a_limit = max_speed * (1 + LIMIT_TOLERANCE), max_acceleration * (1 + LIMIT_TOLERANCE)
    vpk = bernstein.max_norm(vel, PEAK_RTOL, v_limit)[0]
    apk = bernstein.max_norm(acc, PEAK_RTOL, a_limit)[0]
    if vpk > v_limit:
        return Verification(False, f"speed {vpk:.4f} m/s over the limit {max_speed:.4f} m/s", nan, nan, vpk, apk)
    if apk > a_limit:
        return Verification(False, f"acceleration {apk:.4f} m/s^2 over the limit {max_acceleration:.4f} m/s^2", nan,
                            nan, vpk, apk)
    if not bernstein.within_box(pos, box_lo, box_hi, BOX_TOLERANCE):
        return Verification(False, "leaves the workspace box", nan, nan, vpk, apk)
    bound, reached = bernstein.clearance(pos, envelope, clearance, CLEARANCE_REPORT_TOLERANCE)
    if bound < clearance:
        return Verification(False, f"clearance {bound:.4f} m under {clearance:.4f} m", reached, bound, vpk, apk)
    to_parts = parts_clearance(traj, parts, part_clearance, payload, part_stretch, part_lag) if parts else None
    if to_parts is not None and to_parts.bound < part_clearance:
        return Verification(False, f"part {to_parts.part}: clearance {to_parts.bound:.4f} m under "
                                   f"{part_clearance:.4f} m", reached, bound, vpk, apk, to_parts.bound)
    return Verification(True, "ok", reached, bound, vpk, apk, float("inf") if to_parts is None else to_parts.bound)


def screen(traj: Trajectory, envelope: Envelope) -> float:
    """The least distance [m] from the envelope's surface the curve reaches at ``SCREEN_SHARES`` of every piece.

    A distance the tool does reach, so an upper bound on the least one, never a guarantee.
    """
    times = (traj.t0[:, None] + traj.T[:, None] * SCREEN_SHARES[None, :]).reshape(-1)
    return float(envelope.distance(traj.at_time(times)[0]).min())
