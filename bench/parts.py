"""The FMS's moving parts (issue 35): production with the conveyor, pick and place, two policies side by side.

Each run is the real multi-process cell (``simulator.cell.run_cell``) of the ``production-parts``
scenario (``simulator.scenarios.production_parts``): the PLC drives the conveyor, which brings parts
faster than the arm takes them, and its pick-and-place program picks each at the pick station and
places it in a slot of the shared fixture (the production operator takes it from there) or in
storage, through the job table. Each policy runs with the operator absent and present, on the same
seed and belt:

* **SPADER**: the parts as obstacles with known motion (space-time verification of the tool, the
  carried part and every link), whole-arm planning around the person and the parts;
* **stop for parts** (``SPADER_MOTION_POLICY=stop-for-parts``), the baseline the issue names: the
  direct path (speed and separation monitoring for the person, as the cobot program), and no start
  while any part other than its target stands within its clearance of that path.

Counted per run from the PLC's flight record and its jobs log: parts placed a minute; parts that
reached the pick station, picked, placed; every picked part placed (the one in the gripper when the
run ends aside); jobs failed; collisions of the arm, tool or carried part with a part (pybullet
truth, a part distance of 0 or less while the gripper is not at it); contacts with the person while
moving and the least true separation; the peak tool speed; the planning time of plans against
parts in the cell (``plan_ms.with_parts``); beside each run, a bare uvloop loop's lateness.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from bench import bare_loop, headline
from bench.doc import write_between
from gateway.tags import PartState
from simulator.cell import CellRun, generic_reason, run_cell
from simulator.record import load as record_rows
from simulator.scenarios import production_parts

BEGIN, END = "<!-- parts:begin -->", "<!-- parts:end -->"
PARTS_SECONDS = 300.0  # a production of 5 minutes [s]
SIDE, SEED = "y+", 1  # the operator's bench and seed (production's first bench)
PLAN_GOAL_MS = 10.0  # the goal for a plan with parts in the cell, p99 [ms]


@dataclass(frozen=True)
class Policy:
    """A policy of the parts benchmark: its key, its name, the service's settings."""

    key: str
    name: str
    env: dict[str, str] = field(default_factory=dict)


POLICIES = (Policy("spader", "SPADER"),
            Policy("stop", "stop for parts (direct path)", {"SPADER_MOTION_POLICY": "stop-for-parts"}))


def reached_pick(rows: list[dict]) -> set[int]:
    """The ids of the parts the PLC's record shows standing at the pick station at some scan."""
    return {int(p[0]) for r in rows for p in r.get("parts", ()) if int(p[1]) == PartState.AT_PICK}


def measure_run(policy: Policy, operator: bool, seconds: float, out: Path) -> dict:
    """One production-parts run and its figures."""
    sc = production_parts(SEED, SIDE, seconds)
    where = out / f"{policy.key}-{'present' if operator else 'absent'}"
    if where.exists():
        shutil.rmtree(where)
    run = CellRun(f"{sc.name} {policy.name}, operator {'present' if operator else 'absent'}",
                  sc if operator else None, sc.task, seconds, dict(policy.env), operator_seconds=seconds + 10.0,
                  move_source="plc", belt=sc.belt)
    floor = bare_loop.start("uvloop")  # the floor beside the run: a bare event loop on the same cores
    try:
        report = run_cell(run, where)
    finally:
        floor_ms = bare_loop.finish(floor)
    rows = record_rows(where / "plc.jsonl")
    reached = reached_pick(rows)
    held_at_end = report["picks_done"] - report["parts_placed"]
    reasons: dict[str, int] = {}
    for m in report["moves"]:
        if m["state"] in ("failed", "timed out"):
            key = f"{m['kind']} {m['state']}: {generic_reason(m['reason'])}"
            reasons[key] = reasons.get(key, 0) + 1
    return {
        "policy": policy.key, "operator": operator, "seconds": seconds,
        **{k: report[k] for k in ("parts_placed", "parts_per_minute", "picks_done", "picks_failed", "places_failed",
                                  "part_collisions", "least_part_distance_moving_m", "collisions",
                                  "true_min_separation_moving_m", "peak_tool_speed_mps", "speed_cap_held",
                                  "waiting_s_by_reason", "standstill_s", "replans", "tick_lateness_ms",
                                  "reaction_time_s")},
        "reached_pick": len(reached),
        "placed_share_of_reached": report["parts_placed"] / len(reached) if reached else 0.0,
        "held_at_end": held_at_end,
        "every_picked_placed": held_at_end <= 1,  # the part in the gripper as the run ends
        "protective_stops": len(report["protective_stops"]),
        "failed_why": reasons,
        "plan_ms": (report.get("plan_ms") or {}).get("with_parts"),
        "bare_loop_ms": floor_ms,
    }


def measure(seconds: float = PARTS_SECONDS, out: Path = Path("out/bench/parts"),
            policies: tuple[Policy, ...] = POLICIES) -> dict[str, dict]:
    """Every policy with the operator absent and present; the reports by ``policy-absent|present``."""
    results: dict[str, dict] = {}
    with tqdm(total=2 * len(policies), desc="production with parts", disable=not sys.stderr.isatty()) as bar:
        for pol in policies:
            for operator in (False, True):
                results[f"{pol.key}-{'present' if operator else 'absent'}"] = measure_run(pol, operator, seconds, out)
                bar.update(1)
    out.mkdir(parents=True, exist_ok=True)
    (out / "parts.json").write_text(json.dumps(results, indent=1, default=float) + "\n")
    return results


def _m(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def _plans(p: dict | None) -> str:
    """p50 / p99 to the result [ms] of a run's plans with parts ("-": none)."""
    return "-" if not p else f"{p['p50']:.1f} / {p['p99_wall']:.1f}"


def _verdict(ok: bool) -> str:
    return "**met**" if ok else "**NOT met**"


def goals(results: dict[str, dict]) -> list[str]:
    """The issue's goals as they stand in this run, one line each."""
    lines = []
    every = list(results.values())
    part_hits = sum(r["part_collisions"] for r in every)
    contacts = sum(r["collisions"] for r in every)
    lines.append(f"* every run: {part_hits} collisions with a part (goal 0: {_verdict(part_hits == 0)}), "
                 f"{contacts} contacts with the person while moving (goal 0: {_verdict(contacts == 0)}), peak tool "
                 f"speed {max(r['peak_tool_speed_mps'] for r in every):.3f} m/s;")
    absent = results.get("spader-absent")
    if absent:
        share, ok_all = absent["placed_share_of_reached"], absent["every_picked_placed"]
        lines.append(f"* SPADER, operator absent: {absent['parts_placed']} of the {absent['reached_pick']} parts that "
                     f"reached the pick station picked and placed ({100 * share:.0f} %, goal 90 %: "
                     f"{_verdict(share >= 0.9)}); every picked part placed: {_verdict(ok_all)} "
                     f"({absent['held_at_end']} in the gripper as the run ended);")
    for where in ("absent", "present"):
        s, b = results.get(f"spader-{where}"), results.get(f"stop-{where}")
        if s and b:
            ratio = s["parts_per_minute"] / b["parts_per_minute"] if b["parts_per_minute"] else float("inf")
            lines.append(f"* operator {where}: SPADER {s['parts_per_minute']:.2f} parts a minute, stop for parts "
                         f"{b['parts_per_minute']:.2f}: {ratio:.2f}x (goal 1.3x: {_verdict(ratio >= 1.3)});")
    plans = [r["plan_ms"] for r in results.values() if r["policy"] == "spader" and r["plan_ms"]]
    if plans:
        p99 = max(p["p99_wall"] for p in plans)
        lines.append(f"* a plan with parts in the cell (SPADER, from the job's start to its result): p99 {p99:.1f} ms "
                     f"over {sum(int(p['n']) for p in plans)} plans (goal {PLAN_GOAL_MS:.0f} ms: "
                     f"{_verdict(p99 <= PLAN_GOAL_MS)}).")
    return lines


def section(results: dict[str, dict], seconds: float) -> list[str]:
    """The benchmark's section of docs/benchmarks.md."""
    lines = [
        BEGIN,
        "## The FMS's moving parts (issue 35): production with the conveyor, pick and place",
        "",
        f"`bench/parts.py`, real processes (`spader cell` with the PLC's conveyor and pick-and-place program), "
        f"{seconds:.0f} s per run of `production-parts` (bench {SIDE}-{SEED}); each policy with the operator absent "
        "and present, on the same belt and operator. The baseline takes the direct path and waits while any part "
        "other than its target stands within its clearance of that path (`SPADER_MOTION_POLICY=stop-for-parts`).",
        "",
        "| policy | operator | parts placed / min | reached the pick station | picked | placed | jobs failed "
        "| collisions with parts | least part distance moving [m] | contacts (person) | least separation moving [m] "
        "| peak tool speed [m/s] | plans with parts p50 / p99 to the result [ms] | bare loop p99 [ms] |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results.values():
        pol = next(p for p in POLICIES if p.key == r["policy"])
        plans = r["plan_ms"]
        lines.append(
            f"| {pol.name} | {'present' if r['operator'] else 'absent'} | {r['parts_per_minute']:.2f} | "
            f"{r['reached_pick']} | {r['picks_done']} | {r['parts_placed']} | "
            f"{r['picks_failed'] + r['places_failed']} | {r['part_collisions']} | "
            f"{_m(r['least_part_distance_moving_m'])} | {r['collisions']} | {_m(r['true_min_separation_moving_m'])} | "
            f"{r['peak_tool_speed_mps']:.3f} | "
            f"{_plans(plans)} | "
            f"{(r['bare_loop_ms'] or {}).get('p99', float('nan')):.2f} |")
    lines += ["", "Where the time went (seconds waiting, by reason, the four longest) and why jobs failed:", ""]
    for key, r in results.items():
        waits = sorted(r["waiting_s_by_reason"].items(), key=lambda kv: -kv[1])[:4]
        lines.append(f"* {key}: " + ("; ".join(f"{k} {v:.0f} s" for k, v in waits) or "no waits")
                     + (("; failed: " + ", ".join(f"{k} x{n}" for k, n in r["failed_why"].items()))
                        if r["failed_why"] else ""))
    lines += ["", "Goals (issue 35):", "", *goals(results), "", END]
    return lines


def write_section(doc: Path, lines: list[str]) -> None:
    """Put the section between its markers of ``doc`` (appended when it has none)."""
    write_between(doc, BEGIN, END, "\n".join(lines))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=PARTS_SECONDS)
    ap.add_argument("--out", type=Path, default=Path("out/bench/parts"))
    ap.add_argument("--doc", type=Path, help="write the section into this markdown file")
    ap.add_argument("--render", action="store_true", help="run nothing: the section from the reports in --out")
    a = ap.parse_args(argv)
    t0 = time.time()
    results = json.loads((a.out / "parts.json").read_text()) if a.render else measure(a.seconds, a.out)
    lines = section(results, a.seconds)
    if a.doc:
        write_section(a.doc, lines)
        headline.write(a.doc.parent.parent / "README.md", a.out.parent)
    print("\n".join(lines))  # noqa: T201
    print(f"({time.time() - t0:.0f} s)")  # noqa: T201
    return 0


if __name__ == "__main__":
    sys.exit(main())
