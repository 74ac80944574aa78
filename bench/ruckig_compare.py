"""Our rest-to-rest time law against Ruckig's time-optimal jerk-limited trajectories on the same moves.

Per-axis limits are the Cartesian caps scaled along the direction of motion (so the Cartesian
cap holds for Ruckig too); Ruckig's jerk limit is the peak jerk our own trajectory reaches.
"""

from __future__ import annotations

import time

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

from service.core.trajectory import DEFAULT_MAX_ACCELERATION, MAX_SPEED_CAP, via_points


def _peak_jerk(traj) -> float:  # noqa: ANN001
    t = np.linspace(0.0, traj.duration, 4000)
    _, _, a = traj.at_time(t)
    return float(np.max(np.linalg.norm(np.diff(a, axis=0), axis=1) / np.diff(t)))


def compare(moves: list[tuple[np.ndarray, np.ndarray]]) -> dict:
    """Duration ratios (ours / Ruckig) and computation times [us] over ``moves``."""
    ratios, ours_us, ruckig_us, lengths = [], [], [], []
    otg, out = Ruckig(3), Trajectory(3)
    for p0, p1 in moves:
        d = p1 - p0
        length = float(np.linalg.norm(d))
        if length < 0.05:
            continue
        t0 = time.perf_counter()
        traj = via_points([p0, p1])
        ours_us.append((time.perf_counter() - t0) * 1e6)
        u = np.maximum(np.abs(d) / length, 1e-6)
        inp = InputParameter(3)
        inp.current_position, inp.target_position = p0.tolist(), p1.tolist()
        inp.current_velocity = inp.current_acceleration = [0.0, 0.0, 0.0]
        inp.target_velocity = inp.target_acceleration = [0.0, 0.0, 0.0]
        inp.max_velocity = (MAX_SPEED_CAP * u).tolist()
        inp.max_acceleration = (DEFAULT_MAX_ACCELERATION * u).tolist()
        inp.max_jerk = (_peak_jerk(traj) * u).tolist()
        t0 = time.perf_counter()
        res = otg.calculate(inp, out)
        ruckig_us.append((time.perf_counter() - t0) * 1e6)
        if res != Result.Working:
            continue
        ratios.append(traj.duration / out.duration)
        lengths.append(length)
    r, L = np.array(ratios), np.array(lengths)
    long = r[L >= 0.3] if np.any(L >= 0.3) else r
    return {"moves": len(r), "ratio_median": float(np.median(r)), "ratio_max": float(r.max()),
            "ratio_long_median": float(np.median(long)), "ours_us_p50": float(np.median(ours_us)),
            "ruckig_us_p50": float(np.median(ruckig_us))}
