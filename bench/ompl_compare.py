"""Planning against OMPL's RRTConnect on the same scenarios with the same validity checker.

The checker is the contract's: inside the workspace box and at least ``clearance`` from the
default human envelope. OMPL checks motions by sampling states along them (resolution set
to about 1 mm); our search checks segments exactly. Both paths are then checked exactly
segment by segment, so "verified" means the same thing for both. Geometric paths only
(the trajectory, smoothing and verification of ``plan`` are timed in the planning table).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from service.core.envelope import DEFAULT_CLEARANCE, Envelope, build_envelope
from service.core.grid import DEFAULT_GRID
from service.core.search import search_path

RESOLUTION_M = 0.001  # OMPL motion checking step [m]
TIME_LIMIT = 1.0  # OMPL solve time limit per query [s]


def _length(points: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def _exactly_valid(points: np.ndarray, env: Envelope, clearance: float) -> bool:
    lo, hi = DEFAULT_GRID.box_lo, DEFAULT_GRID.box_hi
    inside = bool(np.all(points >= lo - 1e-9) and np.all(points <= hi + 1e-9))
    return inside and bool(np.all(env.segment_distance(points[:-1], points[1:]) >= clearance - 1e-9))


def rrt_connect(start: np.ndarray, goal: np.ndarray, env: Envelope, clearance: float) -> tuple[
        np.ndarray | None, float]:
    """OMPL RRTConnect and its standard simplification; (path (n, 3) or None, seconds)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_WARN)
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for k in range(3):
        bounds.setLow(k, float(DEFAULT_GRID.box_lo[k]))
        bounds.setHigh(k, float(DEFAULT_GRID.box_hi[k]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)

    def valid(s) -> bool:  # noqa: ANN001
        return bool(env.distance(np.array([s[0], s[1], s[2]])) >= clearance)

    ss.setStateValidityChecker(ob.StateValidityCheckerFn(valid))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(RESOLUTION_M / space.getMaximumExtent())
    a, b = ob.State(space), ob.State(space)
    for k in range(3):
        a[k], b[k] = float(start[k]), float(goal[k])
    ss.setStartAndGoalStates(a, b)
    ss.setPlanner(og.RRTConnect(si))
    t0 = time.perf_counter()
    solved = ss.solve(TIME_LIMIT)
    if not solved or not ss.haveExactSolutionPath():
        return None, time.perf_counter() - t0
    ss.simplifySolution()
    path = ss.getSolutionPath()
    points = np.array([[path.getState(i)[k] for k in range(3)] for i in range(path.getStateCount())])
    return points, time.perf_counter() - t0


def compare(scenarios: list[dict], seeds: int = 3, clearance: float = DEFAULT_CLEARANCE) -> dict:
    """Success, exact validity, path length and p50/p99 time of both planners on ``scenarios``."""
    rows: dict[str, dict[str, list]] = {"search": {"t": [], "len": [], "ok": [], "valid": []},
                                        "ompl RRTConnect": {"t": [], "len": [], "ok": [], "valid": []}}
    from ompl import util as ou

    ou.RNG.setSeed(1)  # once, before any sampling: the run is repeatable
    search_path(np.array([0.05] * 3), np.array([0.45] * 3), Envelope.empty(), clearance, DEFAULT_GRID)  # warm up
    for sc in scenarios:
        env = build_envelope(sc["human"])
        start, goal = np.array(sc["start"]), np.array(sc["goal"])
        t0 = time.perf_counter()
        res = search_path(start, goal, env, clearance, DEFAULT_GRID)
        dt = time.perf_counter() - t0
        r = rows["search"]
        r["t"].append(dt)
        pts = None if res.waypoints is None else np.vstack([start, res.waypoints, goal])
        r["ok"].append(pts is not None)
        r["valid"].append(pts is not None and _exactly_valid(pts, env, clearance))
        r["len"].append(_length(pts) if pts is not None else np.nan)
        for _ in range(seeds):
            pts, dt = rrt_connect(start, goal, env, clearance)
            r = rows["ompl RRTConnect"]
            r["t"].append(dt)
            r["ok"].append(pts is not None)
            r["valid"].append(pts is not None and _exactly_valid(pts, env, clearance))
            r["len"].append(_length(pts) if pts is not None else np.nan)
    out = {}
    for name, r in rows.items():
        t = np.array(r["t"]) * 1e3
        lengths = np.array(r["len"])
        out[name] = {"n": len(t), "ok": float(np.mean(r["ok"])), "valid": float(np.mean(r["valid"])),
                     "p50_ms": float(np.percentile(t, 50)), "p99_ms": float(np.percentile(t, 99)),
                     "mean_length_m": float(np.nanmean(lengths))}
    ompl_mean = np.reshape(rows["ompl RRTConnect"]["len"], (-1, seeds)).mean(axis=1)
    both = [(s, o) for s, o in zip(rows["search"]["len"], ompl_mean, strict=True) if np.isfinite(s) and np.isfinite(o)]
    out["length_ratio"] = float(np.median([o / s for s, o in both if s > 0])) if both else float("nan")
    return out


def compare_in_subprocess(scenarios_path: Path, seeds: int = 3) -> dict:
    """``compare`` in a child process: OMPL's Python bindings may crash at interpreter exit."""
    out = subprocess.run([sys.executable, "-m", "bench.ompl_compare", str(scenarios_path), str(seeds)],
                         capture_output=True, text=True, check=True, timeout=1800)
    return json.loads(out.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    with open(sys.argv[1]) as f:
        scen = [json.loads(line) for line in f if line.strip()]
    print(json.dumps(compare(scen, int(sys.argv[2]))), flush=True)
    os._exit(0)  # skip the bindings' teardown
