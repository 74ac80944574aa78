"""What no choice of goal can win back: the time the production operator's reaches stall every leg of the task.

For a bench of the production operator (issue 34; the scenario's keypoints as played, no sensing
noise), every ``STEP``: his envelope (the hand spheres), and for every straight leg between two
goals of the task, ``LEG_SAMPLES`` points along it, the speed the monitor allows the tool there:
the separation less the update band, the benchmark's T_r and Z_d, and the human speed of the
policy (the ISO 13855 constants, or the monitored one: the fastest keypoint's speed directed at
the legs). The tool's alone (the flange capsule: the largest separation the arm could have there,
the speed the most the monitor could allow; ``leg_speeds`` also gives the whole arm's, as the
monitor takes it, for ``bench.oracle``). An instant is *stalled* when every
leg has a point where that is under the creep speed: the arm, whatever goal it goes to and
whatever the order, cannot go on straight past it until he has gone.

The estimate of the ratio to operator-absent: over each stalled stretch the arm can at most
stand out the standing part of one move (its dwell and its start, the absent run's ``stand``),
and the rest of the stretch is lost to every policy that follows legs between the task's goals:
``1 - sum(max(0, R_i - stand)) / D``. A detour around him, or a part of a leg where he allows
the speed, is not counted: this is an estimate of what the choice of goal can do, not a proof.

    python -m bench.reach_stall [--variants y+:1,x+:2,x-:3,y+:4] [--seconds 90] [--doc docs/benchmarks.md]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.doc import write_between
from service.core import ik
from service.core.arm import HOME_POSTURE, IK_TOLERANCE, _separations, elbow_postures
from service.core.envelope import build_envelope
from service.core.kinematics import LINK_RADII, tool_position
from service.core.ssm import CREEP_SPEED, allowed_speeds
from service.core.trajectory import MAX_SPEED_CAP
from service.settings import Settings
from simulator.scenarios import COLLAB_SECONDS, Scenario, production

STEP = 0.05  # [s]
LEG_SAMPLES = 9  # points along each leg [-]
SLOWED = 0.99  # a rate under this is slowed [-]
KEYPOINTS = ("head", "left_wrist", "right_wrist")
VARIANTS = (("y+", 1), ("x+", 2), ("x-", 3), ("y+", 4))  # bench.collab's production benches
BEGIN, END = "<!-- reach-stall:begin -->", "<!-- reach-stall:end -->"


@dataclass(frozen=True)
class Floor:
    """What the estimate takes from the benchmark's runs: the monitor's T_r and update interval, the standing time.

    The defaults are the production runs of the ``make bench`` of 2026-12-24 (SPADER, any order: T_r
    0.048 s, the updates' p99 interval 0.015 s; operator absent, any order: 90 s less the 40 moves'
    70.5 s, over 40); ``from_collab`` takes them from the runs just made.
    """

    reaction_time: float = 0.048  # [s]
    update_interval: float = 0.015  # [s]
    stand: float = 0.49  # the standing part of a move (its dwell and its start), operator absent [s]

    @classmethod
    def from_collab(cls, production: dict[str, dict[str, dict]]) -> Floor:
        """From ``bench.collab``'s production reports (bench -> policy key -> report): the medians over the benches."""
        absent = [r["absent-any"] for r in production.values() if "absent-any" in r]
        spader = [r["spader-any"]["reaction_time_s"] for r in production.values()
                  if r.get("spader-any", {}).get("reaction_time_s")]
        if not absent or not spader:
            return cls()
        stand = [(r["task_seconds"] - sum(m["seconds"] for m in r["moves"])) / len(r["moves"]) for r in absent
                 if r["moves"]]
        return cls(float(np.median([t["reaction_time"] for t in spader])),
                   float(np.median([t["update_interval"] for t in spader])),
                   float(np.median(stand)) if stand else cls.stand)


@dataclass(frozen=True)
class Stall:
    """One bench: the share of the run stalled, its stretches, the time lost to every choice and the estimate."""

    name: str
    slowed_share: float  # of the run, no leg at full speed [-]
    slowed_rate: float  # the best leg's mean rate then [-]
    stretches: int
    lost: float  # [s]
    estimate: float  # of the ratio to operator-absent, at most [-]


def leg_joints(points: np.ndarray) -> np.ndarray:
    """The arm along every leg's points (legs, samples, 3) [m] in each elbow posture: (postures, legs, samples, 7).

    Each leg solved point by point from its first goal (itself solved from ``HOME_POSTURE``), the posture
    held along it; a point the IK cannot reach within ``IK_TOLERANCE`` is nan (that posture cannot take
    the leg).
    """
    ends = elbow_postures()
    out = np.full((len(ends), *points.shape[:2], 7), np.nan)
    for m, posture in enumerate(ends):
        for leg in range(points.shape[0]):
            seed, _ = ik.solve(points[leg, 0], HOME_POSTURE, posture)
            q, _ = ik.solve_path(points[leg], seed, np.tile(posture, (points.shape[1], 1)))
            err = np.linalg.norm(tool_position(q) - points[leg], axis=1)
            out[m, leg] = np.where((err <= IK_TOLERANCE)[:, None], q, np.nan)
    return out


def legs_of(goals: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every straight leg between two of ``goals`` (n, 3) [m]: the pairs (i, j), i < j, their points
    (legs, ``LEG_SAMPLES``, 3) from goal i to goal j, and their lengths [m]."""
    i, j = np.triu_indices(len(goals), k=1)
    u = np.linspace(0.0, 1.0, LEG_SAMPLES)
    points = goals[i][:, None] + u[None, :, None] * (goals[j] - goals[i])[:, None]
    return np.stack([i, j], axis=1), points, np.linalg.norm(goals[j] - goals[i], axis=1)


def leg_speeds(sc: Scenario, points: np.ndarray, seconds: float, measured: bool, floor: Floor = Floor(),
               settings: Settings | None = None, whole_arm: bool = False, dtype: type = np.float64) -> np.ndarray:
    """The tool speed the monitor allows at each of ``points`` (legs, samples, 3) every ``STEP`` of ``sc``'s
    operator (``STEP``s, legs, samples) [m/s], at most the speed cap.

    ``whole_arm``: by the least separation of the moving links, the best of the elbow postures at each
    point (a posture the IK cannot take the leg in counts as no way: 0); else by the tool's alone.
    """
    s = settings or Settings()
    p = s.ssm
    joints = leg_joints(points) if whole_arm else None
    reached = None if joints is None else ~np.isnan(joints[..., 0])  # (postures, legs, samples)
    flat = None if joints is None else np.nan_to_num(joints).reshape(-1, 7)
    times = np.arange(0.0, seconds, STEP)
    out = np.full((len(times), *points.shape[:2]), MAX_SPEED_CAP, dtype=dtype)
    previous = None
    for n, t in enumerate(times):
        pose = sc.human_at(float(t))
        if pose is None:
            previous = None
            continue
        env = build_envelope(pose, hand_radius=s.hand_radius)
        if flat is None:
            near = points.reshape(-1, 3)
            d = np.asarray(env.distance(near), float) - float(LINK_RADII[-1])
        else:
            d, near, _ = _separations(flat, env)
        if measured and previous is not None:  # the monitor's: the fastest keypoint's speed directed at the arm
            speed = float(np.max(_directed_speed(pose, previous, near)))
            band = (speed + p.human_acceleration * floor.update_interval) * floor.update_interval
            v = allowed_speeds(d - band, floor.reaction_time, s.sensing_uncertainty, p, measured_speed=speed)
        else:
            v = allowed_speeds(d - p.human_speed_near * floor.update_interval, floor.reaction_time,
                               s.sensing_uncertainty, p)
        v = np.minimum(v, MAX_SPEED_CAP)
        if reached is None:
            out[n] = v.reshape(points.shape[:2])
        else:
            out[n] = np.max(np.where(reached, v.reshape(reached.shape), 0.0), axis=0)
        previous = pose
    return out


def progress(seconds: float, side: str, seed: int, measured: bool, floor: Floor = Floor(),
             settings: Settings | None = None) -> np.ndarray:
    """Per ``STEP`` of the bench's run: the best rate [0, 1] of progress of any leg between the task's goals.

    A leg's rate: its time at the speed cap over its time at the speeds the monitor allows along it
    (0 where that is under the creep speed anywhere), the tool alone's.
    """
    sc = production(seed, side, seconds)
    _, points, length = legs_of(np.array(sc.goals, float))
    v = leg_speeds(sc, points, seconds, measured, floor, settings)
    with np.errstate(divide="ignore"):
        slowed = np.where(np.any(v < CREEP_SPEED, axis=2), np.inf, np.mean(1.0 / v, axis=2)) * length
    return np.asarray(np.max(length / MAX_SPEED_CAP / slowed, axis=1))


def _directed_speed(pose: dict, previous: dict, points: np.ndarray) -> np.ndarray:
    """The fastest keypoint's speed directed at each of ``points`` [m/s] (0: all move away)."""
    best = np.zeros(len(points))
    for k in KEYPOINTS:
        x, v = np.asarray(pose[k], float), (np.asarray(pose[k], float) - np.asarray(previous[k], float)) / STEP
        to = points - x
        best = np.maximum(best, (to @ v) / np.maximum(np.linalg.norm(to, axis=1), 1e-9))
    return best


def stall(seconds: float, side: str, seed: int, measured: bool, floor: Floor = Floor()) -> Stall:
    """The bench's stalled stretches and the estimate they give."""
    rate = progress(seconds, side, seed, measured, floor)
    slowed = rate < SLOWED
    edges = np.diff(np.concatenate([[0], slowed.astype(int), [0]]))
    begins, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    lost = float(sum(max(float(np.sum(1.0 - rate[b:e])) * STEP - floor.stand, 0.0)
                     for b, e in zip(begins, ends, strict=True)))
    return Stall(f"{side}-{seed}", float(slowed.mean()), float(np.mean(rate[slowed])) if slowed.any() else 1.0,
                 len(begins), lost, 1.0 - lost / seconds)


def measure(seconds: float = COLLAB_SECONDS, variants: tuple[tuple[str, int], ...] = VARIANTS,
            floor: Floor = Floor()) -> list[tuple[str, Stall]]:
    """Every bench under both human speeds: (the human speed, its ``Stall``)."""
    return [("measured" if m else "ISO 13855", stall(seconds, side, seed, m, floor)) for m in (False, True)
            for side, seed in variants]


def section(rows: list[tuple[str, Stall]], seconds: float, floor: Floor = Floor()) -> list[str]:
    """The markdown section: one row per bench and human speed, and the mean estimate of each."""
    lines = [BEGIN, "", "### What no choice of goal can win back (`bench/reach_stall.py`)", "",
             f"The production operator's benches, {seconds:.0f} s each, his keypoints as played: every {STEP} s, for "
             "every straight leg between two goals of the task, the speed the monitor allows the tool along it "
             f"(T_r {floor.reaction_time:.3f} s and the update band of {floor.update_interval:.3f} s of the production "
             "runs, SPADER with any order; the tool alone: the most it could allow), and of all the "
             "legs the best rate of progress (its time at the cap over its time at those speeds). Over each stretch "
             "where no leg is at full speed the arm may stand out one move's standing part "
             f"({floor.stand:.2f} s, the operator-absent runs) and loses the rest whatever goal it goes to: the "
             "estimate of the ratio to operator-absent is 1 - that loss / the run. It takes the arm to be always on "
             "the best leg and counts no detour, so it is an estimate of what the choice can do, not a proof.", "",
             "| human speed | bench | share of the run no leg at full speed | best leg's rate then | stretches | "
             "lost to every choice [s] | ratio to absent at most |", "|---|---|---:|---:|---:|---:|---:|"]
    for speed, r in rows:
        lines.append(f"| {speed} | {r.name} | {r.slowed_share:.2f} | {r.slowed_rate:.2f} | {r.stretches} | "
                     f"{r.lost:.1f} | {r.estimate:.2f} |")
    for speed in dict.fromkeys(sp for sp, _ in rows):
        mean = float(np.mean([r.estimate for sp, r in rows if sp == speed]))
        lines.append(f"\nMean over the benches, {speed} human speed: the ratio to absent at most {mean:.2f}.")
    return [*lines, "", END]


def write_section(doc: Path, lines: list[str]) -> None:
    """Put the section into ``doc`` between its markers (appended when it has none)."""
    write_between(doc, BEGIN, END, "\n".join(lines) + "\n")


def add_bench_arguments(ap: argparse.ArgumentParser) -> None:
    """The benches, the run's length, the doc to write and the collaborative runs to take the floor from."""
    ap.add_argument("--variants", default=",".join(f"{s}:{n}" for s, n in VARIANTS), help="side:seed,...")
    ap.add_argument("--seconds", type=float, default=COLLAB_SECONDS)
    ap.add_argument("--doc", type=Path, help="write the section into this markdown file")
    ap.add_argument("--collab", type=Path, help="bench.collab's collab.json: T_r, the band and the standing time "
                    "from its production runs (default: those of the make bench of 2026-12-24)")


def bench_arguments(args: argparse.Namespace) -> tuple[tuple[tuple[str, int], ...], Floor]:
    """The benches (side, seed) and the floor that ``add_bench_arguments``'s options name."""
    variants = tuple((v.split(":")[0], int(v.split(":")[1])) for v in args.variants.split(","))
    floor = Floor()
    if args.collab is not None:
        floor = Floor.from_collab(json.loads(args.collab.read_text())["results"].get("production", {}))
    return variants, floor


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bench_arguments(ap)
    args = ap.parse_args(argv)
    variants, floor = bench_arguments(args)
    lines = section(measure(args.seconds, variants, floor), args.seconds, floor)
    if args.doc is not None:
        write_section(args.doc, lines)
    print("\n".join(lines))
    return 0



if __name__ == "__main__":
    raise SystemExit(main())
