"""What the best order could do knowing the operator's future: the bound under issue 34's ratios.

For a bench of ``bench.collab`` (either kind of operator, his keypoints as played, and its task: the
goals in any order, each cycle visiting every goal once, each move offering the goals pending but
the one the arm stands at, the task's dwell after each), the most moves any choice of goals and
any timing could complete in the run, knowing where the operator will be at every instant. Every
leg is the straight line between its goals on the time law's closed-form profile
(``choice.time_bound``, a bound on this planner's moves), followed at the speed the monitor allows
there at that instant (``bench.reach_stall.leg_speeds``: the whole arm in the best elbow posture at
each point; under the creep speed no progress), the arm free to wait at a goal as long as it pays.
The moves are counted the same way with nobody in the cell, and the ratio of the two bounds what a
choice of goals on straight legs could reach. A second count lets each leg also go through any one
cell centre of the grid, its segments at the speed the monitor allows the tool alone (the most it
could allow any link) with no ramp, never sooner than the time law over the detour's length: a
looser bound, on what any planner's detours could add.

Both know his future and stop and start at no cost (no braking, no move-off rule's margin, no
replanning). Each leg's earliest arrival for every start time is computed once (a later start is
never let arrive sooner than an earlier one that waits for it), and a search over (goal, goals
pending) keeps the earliest time each state is reached after each move.

    python -m bench.oracle [--variants y+:1,x+:2,x-:3,y+:4] [--seconds 90] [--doc docs/benchmarks.md]
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit
from tqdm import tqdm

from bench.doc import write_between
from bench.reach_stall import STEP, VARIANTS, Floor, add_bench_arguments, bench_arguments, leg_speeds
from service.core.choice import time_bound
from service.core.pipeline import PlanProblem
from service.core.ssm import CREEP_SPEED
from service.core.trajectory import MAX_SPEED_CAP
from service.settings import Settings
from simulator.scenarios import COLLAB_DWELL, COLLAB_SECONDS, Scenario, collab, production

SAMPLES = 17  # points along each leg [-]
VIA_SAMPLES = 9  # points along each segment of a detour [-]
BEGIN, END = "<!-- oracle:begin -->", "<!-- oracle:end -->"
# bench.collab's two kinds of operator
KINDS: dict[str, Callable[[int, str, float], Scenario]] = {"production": production, "stress": collab}
DEFAULT_FLOOR = Floor()  # the last make bench's T_r and update band (bench.reach_stall.Floor)


@njit(cache=True)
def _arrivals(v: np.ndarray, duration: float, length: float, dt: float, creep: float) -> np.ndarray:
    """For every start step: the time [s] a leg started then arrives, along ``v`` (steps, samples) [m/s].

    The leg's progress follows the time law's quintic profile s(u) = 10u^3 - 15u^4 + 6u^5 over
    ``duration``, its time stretched wherever the speed allowed is under the profile's; where that is
    under ``creep`` too (the monitor's standstill), it does not advance. inf: it does not arrive within
    the run.
    """
    steps, samples = v.shape
    out = np.full(steps, np.inf)
    for k0 in range(steps):
        u, k = 0.0, k0
        while k < steps:
            s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
            at = int(round(s * (samples - 1)))
            allowed = v[k, at]
            nominal = length * 30.0 * u * u * (1.0 - u) * (1.0 - u) / duration
            if allowed > 0.0 and nominal <= allowed:  # the profile is slower than allowed (near its ends): on
                u += dt / duration
            elif allowed >= creep:  # slowed to what is allowed
                u += dt / duration * allowed / nominal
            k += 1
            if u >= 1.0:
                out[k0] = k * dt
                break
    # a later start never arrives sooner than an earlier one that waits for it
    for k0 in range(steps - 2, -1, -1):
        out[k0] = min(out[k0], out[k0 + 1])
    return out


@njit(cache=True)
def _cruise(v: np.ndarray, length: float, dt: float, creep: float, cap: float) -> np.ndarray:
    """For every start step: the time [s] a detour's segment started then arrives, along ``v`` (steps, samples).

    At the speed allowed, at most ``cap``, from the first instant to the last (no ramp: a detour's
    segments are taken at their best); under ``creep`` it does not advance. Later starts never sooner.
    """
    steps, samples = v.shape
    out = np.full(steps, np.inf)
    for k0 in range(steps):
        s, k = 0.0, k0
        while k < steps:
            at = int(round(min(s / length, 1.0) * (samples - 1))) if length > 0.0 else 0
            allowed = v[k, at]
            if allowed >= creep:
                s += min(allowed, cap) * dt
            k += 1
            if s >= length:
                out[k0] = k * dt
                break
    for k0 in range(steps - 2, -1, -1):
        out[k0] = min(out[k0], out[k0 + 1])
    return out


def _time_law(a: np.ndarray, b: np.ndarray, length: float) -> float:
    """The time law's least time [s] from rest to rest over ``length`` [m], straight along a to b."""
    heading = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
    return time_bound(PlanProblem(a, a + heading * length), a + heading * length)


def _detours(sc: Scenario, nodes: np.ndarray, n: int, horizon: float, measured: bool, floor: Floor,
             steps: int) -> dict[tuple[int, int], np.ndarray]:
    """For every leg (a, b): the earliest arrival through one via point, for a start at each step [s].

    The via points are the grid's cell centres; each segment at the speed the monitor allows the
    tool alone there (the most it could allow any link), with no ramp and no stop at the via point,
    and never sooner than the time law from rest to rest over the detour's length, straight (no path
    of that length is faster).
    """
    settings = Settings()
    vias = settings.grid.centres
    u = np.linspace(0.0, 1.0, VIA_SAMPLES)
    first = np.stack([nodes[a] + u[:, None] * (w - nodes[a]) for a in range(len(nodes)) for w in vias])
    second = np.stack([w + u[:, None] * (nodes[b] - w) for w in vias for b in range(n)])
    speeds = leg_speeds(sc, np.concatenate([first, second]), horizon, measured, floor, settings, whole_arm=False,
                        dtype=np.float32)
    cap = MAX_SPEED_CAP
    to_via = np.empty((len(nodes), len(vias), steps))
    for a in range(len(nodes)):
        for m, w in enumerate(vias):
            seg = a * len(vias) + m
            to_via[a, m] = _cruise(np.ascontiguousarray(speeds[:, seg], dtype=np.float64),
                                   float(np.linalg.norm(w - nodes[a])), STEP, CREEP_SPEED, cap)[:steps]
    from_via = np.empty((len(vias), n, steps + 1))
    from_via[..., -1] = np.inf  # a start past the run
    for m, w in enumerate(vias):
        for b in range(n):
            seg = len(first) + m * n + b
            from_via[m, b, :-1] = _cruise(np.ascontiguousarray(speeds[:, seg], dtype=np.float64),
                                          float(np.linalg.norm(nodes[b] - w)), STEP, CREEP_SPEED, cap)[:steps]
    out = {}
    start = np.arange(steps) * STEP
    for a in range(len(nodes)):
        for b in range(n):
            if a == b:
                continue
            at_via = to_via[a]  # (vias, steps)
            k = np.minimum(np.ceil(np.where(np.isfinite(at_via), at_via, horizon + 1.0) / STEP - 1e-9),
                           steps).astype(int)
            arrived = np.take_along_axis(from_via[:, b], k, axis=1)  # (vias, steps)
            # and never sooner than the time law from rest to rest over the detour's length, straight
            lengths = np.linalg.norm(vias - nodes[a], axis=1) + np.linalg.norm(nodes[b] - vias, axis=1)
            least = np.array([_time_law(nodes[a], nodes[b], float(x)) for x in lengths])
            out[a, b] = np.min(np.maximum(arrived, start[None, :] + least[:, None]), axis=0)
    return out


@dataclass(frozen=True)
class Bound:
    """One bench: the most moves done knowing his future, on straight legs and with detours, and with nobody."""

    name: str
    straight: int
    detours: int
    absent: int

    @property
    def ratio(self) -> float:
        """The bound on the ratio to operator-absent on straight legs [-]."""
        return self.straight / self.absent if self.absent else math.nan

    @property
    def ratio_detours(self) -> float:
        """The bound on the ratio to operator-absent with detours through a via point [-]."""
        return self.detours / self.absent if self.absent else math.nan


def arrival_tables(seconds: float, side: str, seed: int, measured: bool, floor: Floor = DEFAULT_FLOOR,
                   whole_arm: bool = True, nobody: bool = False, kind: str = "production", detours: bool = True
                   ) -> tuple[Scenario, dict[tuple[int, int], np.ndarray], dict[tuple[int, int], np.ndarray]]:
    """The bench's scenario and, for every leg (from node a to goal b; the start is node ``len(goals)``), the
    earliest arrival [s] for a start at each ``STEP`` of the run (``nobody``: the cell empty): straight, and
    with ``detours`` through a via point where that is sooner (``_detours``; else the straight ones again)."""
    sc = KINDS[kind](seed, side, seconds)
    goals = np.array(sc.goals, float)
    nodes = np.vstack([goals, np.array(sc.start, float)[None]])  # the start is the last node
    pairs = [(a, b) for a in range(len(nodes)) for b in range(len(goals)) if a != b]
    u = np.linspace(0.0, 1.0, SAMPLES)
    points = np.stack([nodes[a] + u[:, None] * (nodes[b] - nodes[a]) for a, b in pairs])
    horizon = sc.move_at + seconds
    if nobody:
        speeds = np.full((int(horizon / STEP) + 1, len(pairs), SAMPLES), np.inf)
    else:
        speeds = leg_speeds(sc, points, horizon, measured, floor, whole_arm=whole_arm)
    straight = {}
    for leg, (a, b) in enumerate(pairs):
        d = time_bound(PlanProblem(nodes[a], nodes[b]), nodes[b])
        length = float(np.linalg.norm(nodes[b] - nodes[a]))
        straight[a, b] = _arrivals(np.ascontiguousarray(speeds[:, leg]), d, length, STEP, CREEP_SPEED)
    if not detours or nobody:
        return sc, straight, straight
    via = _detours(sc, nodes, len(goals), horizon, measured, floor, len(speeds))
    either = {key: np.minimum.accumulate(np.minimum(table, via[key])[::-1])[::-1]  # a later start never sooner
              for key, table in straight.items()}
    return sc, straight, either


def most_moves(seconds: float, side: str, seed: int, measured: bool, floor: Floor = DEFAULT_FLOOR,
               whole_arm: bool = True, nobody: bool = False, kind: str = "production") -> tuple[int, int]:
    """The most moves any order and timing completes in ``seconds`` of the bench (``nobody``: the cell empty):
    on straight legs, and with detours."""
    sc, straight, either = arrival_tables(seconds, side, seed, measured, floor, whole_arm, nobody, kind)
    first, horizon = sc.move_at, sc.move_at + seconds
    return search(straight, len(sc.goals), first, horizon), search(either, len(sc.goals), first, horizon)


def search(arrive: dict[tuple[int, int], np.ndarray], n: int, first: float, horizon: float) -> int:
    """The most moves done by ``horizon`` [s], the first sent at ``first`` [s], among ``n`` goals in any order.

    Each cycle visits every goal once; each move goes to a goal pending in it but the one the arm stands
    at, and the next is sent the task's dwell after it arrives. After each move, the earliest time each
    (goal the arm stands at, goals pending) is reached: with arrivals that a later start never beats,
    any later one could only do less.
    """
    everything = (1 << n) - 1
    layer = {(n, everything): first}  # (where the arm stands, goals pending) -> the earliest time
    done = 0
    while layer:
        following: dict[tuple[int, int], float] = {}
        for (at, pending), t in layer.items():
            k = int(math.ceil(t / STEP - 1e-9))
            for b in range(n):
                if not pending >> b & 1 or b == at:
                    continue
                table = arrive[at, b]
                if k >= len(table) or float(table[k]) > horizon:
                    continue
                key = (b, pending & ~(1 << b) or everything)
                sent = float(table[k]) + COLLAB_DWELL
                if sent < following.get(key, np.inf):
                    following[key] = sent
        if not following:
            break
        done += 1
        layer = following
    return done


def bound(seconds: float, side: str, seed: int, measured: bool, floor: Floor = DEFAULT_FLOOR, whole_arm: bool = True,
          kind: str = "production") -> Bound:
    """The bench's bound: the most moves with the operator (straight legs, detours), without him."""
    straight, detours = most_moves(seconds, side, seed, measured, floor, whole_arm, kind=kind)
    return Bound(f"{side}-{seed}", straight, detours, most_moves(seconds, side, seed, measured, floor, whole_arm,
                                                                nobody=True, kind=kind)[0])


def measure(seconds: float = COLLAB_SECONDS, variants: tuple[tuple[str, int], ...] = VARIANTS,
            floor: Floor = DEFAULT_FLOOR, kinds: tuple[str, ...] = tuple(KINDS)) -> list[tuple[str, str, Bound]]:
    """Every bench of each kind of operator under both human speeds: (the kind, the human speed, its ``Bound``).

    The benches are computed in a process each, as many at once as the machine has cores.
    """
    cases = [(kind, m, side, seed) for kind in kinds for m in (False, True) for side, seed in variants]
    with ProcessPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        futures = [pool.submit(bound, seconds, side, seed, m, floor, True, kind) for kind, m, side, seed in cases]
        bounds = [f.result() for f in tqdm(futures, desc="oracle", unit="bench")]
    return [(kind, "measured" if m else "ISO 13855", b) for (kind, m, _, _), b in zip(cases, bounds, strict=True)]


def section(rows: list[tuple[str, str, Bound]], seconds: float, floor: Floor = DEFAULT_FLOOR) -> list[str]:
    """The markdown section: one row per kind of operator, human speed and bench, and the mean bounds of each."""
    lines = [BEGIN, "", "### The best order knowing his future (`bench/oracle.py`)", "",
             f"Each bench of the runs above, {seconds:.0f} s, the operator's keypoints as played, the task of those "
             f"runs in any order (dwell {COLLAB_DWELL} s): the most moves any choice of goals and any timing "
             "completes, knowing where he will be at every instant, stops and starts free (T_r "
             f"{floor.reaction_time:.3f} s, update band {floor.update_interval:.3f} s). **Straight**: each leg on the "
             "time law's profile at the speed the monitor allows the whole arm there then (the best elbow posture at "
             "each point). **Detours**: also through any one cell centre of the grid, each segment at the speed the "
             "monitor allows the tool alone, with no ramp, never sooner than the time law over the detour's length "
             "(a real detour's whole arm, ramps and turns can only take longer). The same count with the cell empty, "
             "and the ratios: what a choice of goals on straight legs could reach at most, and a looser bound on what "
             "any planner could.", "",
             "| operator | human speed | bench | moves, straight | moves, detours | moves, cell empty | "
             "ratio to absent at most, straight | with detours |", "|---|---|---|---:|---:|---:|---:|---:|"]
    for kind, speed, r in rows:
        lines.append(f"| {kind} | {speed} | {r.name} | {r.straight} | {r.detours} | {r.absent} | {r.ratio:.2f} | "
                     f"{r.ratio_detours:.2f} |")
    for kind, speed in dict.fromkeys((k, sp) for k, sp, _ in rows):
        mine = [r for k, sp, r in rows if (k, sp) == (kind, speed)]
        lines.append(f"\nMean over the benches, the {kind} operator, {speed} human speed: the ratio to absent at most "
                     f"{np.mean([r.ratio for r in mine]):.2f} on straight legs, "
                     f"{np.mean([r.ratio_detours for r in mine]):.2f} with detours.")
    return [*lines, "", END]


def write_section(doc: Path, lines: list[str]) -> None:
    """Put the section into ``doc`` between its markers (appended when it has none)."""
    write_between(doc, BEGIN, END, "\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bench_arguments(ap)
    ap.add_argument("--kinds", default=",".join(KINDS), help="production, stress")
    args = ap.parse_args(argv)
    variants, floor = bench_arguments(args)
    lines = section(measure(args.seconds, variants, floor, tuple(args.kinds.split(","))), args.seconds, floor)
    if args.doc is not None:
        write_section(args.doc, lines)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
