"""Where the arm is when the production operator reaches: in his way at his reaches' starts, or not.

For a run of the production operator (``bench.collab``'s records: ``plc.jsonl``, ``operator.jsonl``,
``report.json``, ``t0``): his reaches (a wrist within ``MARGIN`` of the fixture's box) and, every
``STEP`` while he is out of it before a reach, whether the arm stands in his way: its moving links within
``IN_WAY`` of his envelope at the middle of his next reach (his hand in the fixture). A choice
of goals that timed its work at his fixture into his gaps would be in his way less often at his
reaches' starts (``LEAD`` before his wrist reaches the fixture) than over the rest of his time
away; one that does not, about as often. Beside it: how much of his time away the arm spends on
moves to goals at his fixture (a goal whose tool point is within ``IN_WAY`` of one of his reaches'
envelopes, as the task file writes them), and how often its other moves are in his way.

    python -m bench.in_his_way out/bench/collab/production/*/spader-any [...]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from service.core.arm import _separations
from service.core.envelope import build_envelope
from service.core.kinematics import LINK_RADII
from service.settings import Settings
from simulator.operator import load as load_operator
from simulator.record import load as record_rows
from simulator.scenarios import COLLAB_DWELL, production

STEP = 0.05  # [s]
MARGIN = 0.05  # a wrist this near the fixture's box is in it [m]
IN_WAY = 0.08  # the arm's links nearer his reach's envelope than this stand in his way [m]
LEAD = 0.3  # a reach starts this long before his wrist is in the fixture [s]


@dataclass(frozen=True)
class InHisWay:
    """One run: how often the arm is in his way while he is out of the fixture, and at his reaches' starts."""

    out_share: float  # of his time out of the fixture [-]
    at_starts: int  # reaches whose start found the arm in his way
    reaches: int
    fixture_moves_share: float  # of his time out, the arm on a move to a goal at his fixture [-]
    other_moves_in_way: float  # of the time on its other moves, in his way [-]

    @property
    def at_starts_share(self) -> float:
        """Of his reaches, those whose start found the arm in his way [-]."""
        return self.at_starts / self.reaches if self.reaches else float("nan")


def measure_run(run_dir: Path, t0: float, fixture: tuple[np.ndarray, np.ndarray], goals: np.ndarray,
                seconds: float, settings: Settings | None = None) -> InHisWay:
    """``run_dir``'s records, its time zero ``t0`` (wall clock [s]), the fixture's box (lower, upper) [m], the
    task's goals (n, 3) [m], over ``seconds`` of the run."""
    s = settings or Settings()
    rows = record_rows(run_dir / "plc.jsonl")
    operator = load_operator(run_dir / "operator.jsonl")
    report = json.loads((run_dir / "report.json").read_text()) if (run_dir / "report.json").exists() else {}
    wall = np.array([r["t"] for r in rows]) - t0
    q = np.array([r["joints"] for r in rows], float)
    lo, hi = np.asarray(fixture[0], float) - MARGIN, np.asarray(fixture[1], float) + MARGIN
    times = np.arange(0.0, seconds, STEP)
    poses = [operator.human_at(float(t)) for t in times]
    inside = np.array([p is not None and any(bool(np.all(np.asarray(p[k]) > lo) and np.all(np.asarray(p[k]) < hi))
                                             for k in ("left_wrist", "right_wrist")) for p in poses])
    edges = np.diff(np.concatenate([[0], inside.astype(int), [0]]))
    begins, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    envelopes = [build_envelope(poses[(b + e) // 2], None, s.hand_radius) for b, e in zip(begins, ends, strict=True)]
    arm = q[np.clip(np.searchsorted(wall, times), 0, len(q) - 1)]
    upcoming = np.searchsorted(ends - 1, np.arange(len(times)))  # the reach not yet ended at each step
    in_way = np.zeros(len(times), bool)
    for k, env in enumerate(envelopes):
        now = upcoming == k
        if now.any():
            in_way[now] = _separations(arm[now], env)[0] < IN_WAY
    at_fixture = {i for i, g in enumerate(np.asarray(goals, float))
                  if any(float(env.distance(g)) - float(LINK_RADII[-1]) < IN_WAY for env in envelopes)}
    goal_of = np.full(len(times), -1)
    for move in report.get("moves", []):
        span = (times >= move["sent"] - t0) & (times < move["ended"] - t0 + COLLAB_DWELL)
        goal_of[span] = move["goal_index"]
    out = ~inside & (upcoming < len(envelopes))  # out of the fixture, with a reach to come
    on_fixture = np.isin(goal_of, sorted(at_fixture))
    other = out & ~on_fixture & (goal_of >= 0)
    starts = np.clip(np.searchsorted(times, times[begins] - LEAD), 0, len(times) - 1)
    return InHisWay(float(in_way[out].mean()) if out.any() else float("nan"), int(in_way[starts].sum()), len(begins),
                    float(on_fixture[out].mean()) if out.any() else float("nan"),
                    float(in_way[other].mean()) if other.any() else float("nan"))


def measure(run_dir: Path, seconds: float = 90.0) -> InHisWay:
    """A run of ``bench.collab``'s production benches: its bench from the report's scenario (production-SIDE-SEED)."""
    report = json.loads((run_dir / "report.json").read_text())
    name = str(report["scenario"]).split()[0].removeprefix("production-")  # "production-y+-1 SPADER, ..."
    side, seed = name[:2], int(name.rsplit("-", 1)[1])
    sc = production(seed, side, seconds)
    assert sc.station is not None
    fixture = (np.array(sc.station.fixture_lower), np.array(sc.station.fixture_upper))
    return measure_run(run_dir, float((run_dir / "t0").read_text()), fixture, np.array(sc.goals, float), seconds)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path, help="run directories of bench.collab's production benches")
    ap.add_argument("--seconds", type=float, default=90.0)
    args = ap.parse_args(argv)
    print("| run | in his way while he is out | at his reaches' starts | on moves to his fixture | "
          "other moves in his way |\n|---|---:|---:|---:|---:|")
    for run in args.runs:
        r = measure(run, args.seconds)
        print(f"| {run.parent.name}/{run.name} | {r.out_share:.0%} | {r.at_starts} of {r.reaches} "
              f"({r.at_starts_share:.0%}) | {r.fixture_moves_share:.0%} | {r.other_moves_in_way:.0%} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
