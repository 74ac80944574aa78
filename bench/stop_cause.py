"""Who closed the gap before each protective stop of a collaborative run: the operator's motion or the arm's.

For every protective stop in a run's PLC record (a scan commanding mode 2 after one that did
not), the separation of the arm's moving links from the operator's envelope (the keypoints
played, with the hand spheres, no sensing noise) ``LOOKBACK`` before the stop and at it, and the
two parts of the change: the arm's motion alone (the arm at the stop, the operator as they were)
and the operator's alone (the operator at the stop, the arm as it was). A stop that the
operator's approach brought on shows its loss in the second part; one that the plan drove the
arm into, in the first. The two parts need not add up to the change (the distance is not
linear in the two motions), but each says what that motion alone did.

    python -m bench.stop_cause out/bench/collab/*/spader [out/bench/collab/*/spader-measured ...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from service.core.envelope import build_envelope
from service.core.separation import arm_separation
from service.settings import Settings
from simulator.operator import load as load_operator
from simulator.record import load as record_rows

LOOKBACK = 0.5  # how long before each stop the separation is compared [s]
ARM_SHARE = 0.02  # a stop the arm's own motion closed by more than this is counted apart [m]


def measure_run(run_dir: Path, t0: float, settings: Settings | None = None) -> list[dict[str, float]]:
    """Every protective stop of one run (``run_dir``: ``plc.jsonl``, ``operator.jsonl``; ``t0``: the
    operator file's time zero, wall clock [s]): when [s from t0], the separation before and at it,
    and the change the arm's motion alone and the operator's alone made [m]."""
    s = settings or Settings()
    rows = record_rows(run_dir / "plc.jsonl")
    operator_file = run_dir / "operator.jsonl"
    if not rows or not operator_file.exists():
        return []
    operator = load_operator(operator_file)
    wall = np.array([r["t"] for r in rows])
    mode = np.array([r["mode"] for r in rows])
    out = []
    for i in np.flatnonzero((mode[1:] == 2) & (mode[:-1] != 2)) + 1:
        j = int(np.searchsorted(wall, wall[i] - LOOKBACK))
        was, now = operator.human_at(float(wall[j] - t0)), operator.human_at(float(wall[i] - t0))
        if was is None or now is None:
            continue
        env_was, env_now = (build_envelope(k, None, s.hand_radius) for k in (was, now))
        q_was, q_now = (np.asarray(rows[k]["joints"], float) for k in (j, i))
        before = arm_separation(q_was, env_was).distance
        out.append({
            "t": float(wall[i] - t0), "before_m": before, "at_m": arm_separation(q_now, env_now).distance,
            "arm_m": arm_separation(q_now, env_was).distance - before,
            "operator_m": arm_separation(q_was, env_now).distance - before,
        })
    return out


def summary(stops: list[dict[str, float]]) -> dict[str, float]:
    """Over stops: how many, the separation lost before them in all [m], the arm's and the operator's parts [m],
    and how many the arm's own motion closed by more than ``ARM_SHARE``."""
    lost = sum(x["before_m"] - x["at_m"] for x in stops)
    return {"stops": len(stops), "lost_m": lost, "arm_m": sum(x["arm_m"] for x in stops),
            "operator_m": sum(x["operator_m"] for x in stops),
            "arm_closed": sum(x["arm_m"] < -ARM_SHARE for x in stops)}


def lines(by_policy: dict[str, dict[str, float] | None]) -> list[str]:
    """The collaborative benchmark's table of it, one row per policy that stopped."""
    out = [
        f"Who closed the gap before each protective stop (`bench/stop_cause.py`): the separation of the moving links "
        f"from the operator's envelope (the keypoints played) {LOOKBACK:g} s before each stop and at it, over the "
        "benches, and what the operator's motion alone (the arm held as it was) and the arm's alone (the operator "
        "held) did to it. A stop the plan drove the arm into would show its loss in the arm's part.",
        "",
        f"| policy | protective stops | separation lost before them [m] | the operator's motion alone [m] | "
        f"the arm's motion alone [m] | stops the arm closed by over {ARM_SHARE * 100:.0f} cm |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, s in by_policy.items():
        if s is None or not s["stops"]:
            continue
        out.append(f"| {name} | {s['stops']} | {s['lost_m']:.2f} | {s['operator_m']:+.2f} | {s['arm_m']:+.2f} | "
                   f"{s['arm_closed']} |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", type=Path, nargs="+", help="run directories of bench.collab (each with report.json)")
    a = ap.parse_args()
    every = []
    for run in a.runs:
        stops = measure_run(run, json.loads((run / "report.json").read_text())["t0"])
        every += stops
        s = summary(stops)
        print(f"{run}: {s['stops']} stops; separation lost in the {LOOKBACK:g} s before them {s['lost_m']:.3f} m, "
              f"the arm's motion alone {s['arm_m']:+.3f} m, the operator's {s['operator_m']:+.3f} m; "
              f"{s['arm_closed']} closed by the arm by over {ARM_SHARE * 100:.0f} cm")
    s = summary(every)
    print(f"all: {s['stops']} stops, lost {s['lost_m']:.3f} m: arm {s['arm_m']:+.3f} m, "
          f"operator {s['operator_m']:+.3f} m, {s['arm_closed']} closed by the arm")


if __name__ == "__main__":
    main()
