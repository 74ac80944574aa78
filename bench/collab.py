"""Sharing production activities (issue 34): throughput beside two kinds of operator, seven policies side by side.

Each run is the real multi-process cell (``simulator.cell.run_cell``: gateway, PLC with the
pybullet arm, service, operator over HTTP), 90 s of a task, on four benches (the side of the
cell the operator's bench is on, and the seed the operator is drawn with). Two kinds of operator:

* **production** (``simulator.scenarios.production``): he works at his own bench, beyond S_p at the
  speed cap from the robot's own work, and every 3 to 8 s one hand reaches into a shared fixture
  at the cell's edge, dwells 1 to 3 s and returns; the robot's task is nine goals, three above the
  fixture's slots and six feeders and stores in the rest of the cell;
* **stress** (``simulator.scenarios.collab``, the benchmark of issue 9): the operator reaches
  anywhere in the half of the cell nearest him, 1 to 4 s apart; the robot's task is four goals, two
  in each half.

The same operator file and task are played under each policy:

* operator absent, with a fixed order and with any order (the service chooses);
* the cobot program: speed and separation monitoring on the direct path (``SPADER_MOTION_POLICY=ssm-direct``),
  fixed order: what a user would pick instead;
* the cobot program with any order: the choice without SPADER's planning;
* SPADER with a fixed order, SPADER with any order (the default), SPADER with any order and the operator's
  monitored speed (``SPADER_SSM_HUMAN_SPEED=measured``).

Counted per run from the task runner and the PLC's flight record: moves done per minute (and the
ratio to the operator absent at the same order), moves failed or timed out and why, standstill (a
move pending and no point of the arm moving), switches of goal, contacts while moving (pybullet, the
operator's body with hands) and the least true separation while moving, contacts with the arm at
rest, the peak tool speed (and the arm's fastest point), who closed the gap before each protective
stop (``bench.stop_cause``), the choice's planning times by the alternatives offered; per goal, the
share of the run the operator's envelope was within S_p(0) of it (``blocked_shares``). Beside each
run, the floor on the same cores: a bare uvloop loop's lateness (``bench.bare_loop``), and after it
the run's plan jobs replayed alone (``bench.replay_plans``). And one run of its own for the choice's
latency: SPADER with the production operator, every move offering eight goals (all nine but the one
the arm stands at, ``EightAlternatives``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bench import bare_loop, replay_plans, stop_cause
from bench.doc import write_between
from service.core.envelope import build_envelope, hand_sphere_radius
from service.core.kinematics import LINK_RADII
from service.core.ssm import SsmParameters, protective_separation
from simulator.cell import CellRun, generic_reason, run_cell
from simulator.operator import load as load_operator
from simulator.production import Production
from simulator.record import in_motion, true_separation
from simulator.record import load as record_rows
from simulator.scenarios import COLLAB_SECONDS, Scenario, collab, production
from simulator.task import Task

BEGIN, END = "<!-- collab:begin -->", "<!-- collab:end -->"
KINDS = ("production", "stress")
SPEED_CAP = 0.25  # [m/s]


@dataclass(frozen=True)
class Policy:
    """A policy of the benchmark: its name, whether the operator is there, the task's order, the service's settings."""

    key: str
    name: str
    operator: bool
    order: str
    env: dict[str, str] = field(default_factory=dict)


COBOT = {"SPADER_MOTION_POLICY": "ssm-direct"}
POLICIES = (
    Policy("absent-fixed", "operator absent, fixed order", False, "fixed"),
    Policy("absent-any", "operator absent, any order", False, "any"),
    Policy("cobot-fixed", "cobot program (SSM, direct path), fixed order", True, "fixed", COBOT),
    Policy("cobot-any", "cobot program, any order", True, "any", COBOT),
    Policy("spader-fixed", "SPADER, fixed order", True, "fixed"),
    Policy("spader-any", "SPADER, any order", True, "any"),
    Policy("spader-measured", "SPADER, any order, measured human speed", True, "any",
           {"SPADER_SSM_HUMAN_SPEED": "measured"}),
)
BY_KEY = {p.key: p for p in POLICIES}
ABSENT = {"fixed": "absent-fixed", "any": "absent-any"}  # the operator-absent policy of each order
# (the bench's side of the cell, the operator's seed): four operators of each kind over the three sides
VARIANTS = (("y+", 1), ("x+", 2), ("x-", 3), ("y+", 4))


class EightAlternatives(Production):
    """Every move offers every goal of the task but the one the arm stands at, 8 at most (the latency run)."""

    def offer(self) -> list[int] | None:
        """All goals but the standing one, up to ``most`` (8), whatever the cycle."""
        return [g for g in range(len(self.task.goals)) if g != self.standing][: self.most or 8]


def eight_alternatives(task: Task) -> Production:
    """The latency run's production: eight alternatives a move."""
    return EightAlternatives(task, most=8)


def scenario(kind: str, side: str, seed: int, seconds: float) -> Scenario:
    """The operator and the task of ``kind`` on bench (``side``, ``seed``)."""
    return production(seed, side, seconds) if kind == "production" else collab(seed, side, seconds)


def run_variant(kind: str, side: str, seed: int, seconds: float, out: Path, policies: tuple[Policy, ...] = POLICIES,
                bar: tqdm | None = None) -> dict[str, dict]:
    """Every policy on one operator and task; returns each run's report by policy key."""
    sc = scenario(kind, side, seed, seconds)
    reports = {}
    for pol in policies:
        where = out / kind / f"{side}-{seed}" / pol.key
        task = sc.task.model_copy(update={"order": pol.order})
        reports[pol.key] = measure_run(CellRun(f"{sc.name} {pol.name}", sc if pol.operator else None, task, seconds,
                                               pol.env, operator_seconds=seconds + 10.0), where, sc, pol.operator)
        if bar is not None:
            bar.update(1)
    return reports


def measure_run(run: CellRun, where: Path, sc: Scenario, operator: bool) -> dict:
    """One run of the cell and its figures (the report, and what the records say beside it)."""
    if where.exists():
        shutil.rmtree(where)  # a run's record of plan jobs must not mix with an earlier run's
    run = CellRun(run.name, run.operator, run.task, run.duration,
                  {**run.service_env, "SPADER_PLAN_RECORD": str(where / "plans")}, run.operator_seconds,
                  run.move_source, run.production)
    floor = bare_loop.start("uvloop")  # the floor beside the run: a bare event loop on the same cores
    try:
        report = run_cell(run, where)
    finally:  # the bare loop never outlives the run, whatever fails
        floor_ms = bare_loop.finish(floor)
    report["bare_loop_ms"] = floor_ms
    report["operator_peak_speed_mps"] = load_operator(where / "operator.jsonl").peak_speed()
    rows = record_rows(where / "plc.jsonl")  # the PLC's flight record, read once
    report["timeline"] = _timeline(rows, report)
    report["stopped_by_separation_s"] = stopped_by_separation(rows)
    report["switches"] = sum(int(m.get("switches", 0)) for m in report["moves"])
    report["offered"] = [len(m.get("offered", [])) for m in report["moves"]]
    if operator:
        report["stop_cause"] = stop_cause.measure_run(where, report["t0"])
    report["blocked_share"] = blocked_shares(sc, [g.at for g in run.task.goals], report)
    alone = replay_plans.replay([where / "plans"])
    report["plans_alone_cpu_ms"] = [j["alone_cpu_ms"] for j in alone["jobs"]]
    report["plans_cell_gap_s"] = alone["cell_gap_p50"]
    return report


def blocked_shares(sc: Scenario, goals: list[tuple[float, float, float]], report: dict, rate: float = 20.0
                   ) -> list[float]:
    """Per goal, the share of the run the operator's envelope (hands included) was within S_p(0) of it.

    S_p(0) at the T_r the run measured; the arm standing there is at most the tool's distance less the flange
    capsule's radius from the operator: under S_p(0) a standing arm there is too close, and one moving there
    would have stopped on its way. Sampled at ``rate`` [Hz] over the task's seconds.
    """
    rt = report.get("reaction_time_s") or {}
    s_p0 = protective_separation(0.0, float(rt.get("reaction_time", 0.035)), 0.02, SsmParameters()).total
    t0 = sc.task.first_move_at
    times = np.arange(t0, t0 + (report.get("task_seconds") or sc.duration), 1.0 / rate)
    g = np.array(goals, dtype=float)
    blocked = np.zeros(len(g))
    radius = hand_sphere_radius(0.05)
    for t in times:
        pose = sc.human_at(float(t))
        if pose is None:
            continue
        env = build_envelope(pose, hand_radius=radius)
        blocked += (env.distance(g) - float(LINK_RADII[-1])) < s_p0
    return (blocked / max(len(times), 1)).round(3).tolist()


STOPPED_BINS = (0.05, 0.10, 0.15, 0.20)  # bounds of the monitored separation while stopped [m]


def stopped_by_separation(rows: list[dict]) -> list[float]:
    """Seconds of the PLC's scans with a protective stop commanded (mode 2), by the monitored separation
    written with it: under each of ``STOPPED_BINS`` [m] in turn, and above the last."""
    out = [0.0] * (len(STOPPED_BINS) + 1)
    for row, nxt in zip(rows, rows[1:], strict=False):
        if row["mode"] == 2:
            out[int(np.searchsorted(STOPPED_BINS, row["separation"], side="right"))] += nxt["t"] - row["t"]
    return out


def _timeline(rows: list[dict], report: dict) -> dict:
    """Per scan of the PLC's record ``rows``, thinned to 20 Hz: task time [s], the arm in motion, the true
    separation [m]."""
    if not rows:
        return {"t": [], "moving": [], "separation": []}
    moving = in_motion(rows)
    t = np.array([r["t"] for r in rows])
    step = max(1, int(round(0.05 / max(float(np.median(np.diff(t))), 1e-4))))
    first = report["moves"][0]["sent"] if report["moves"] else t[0]
    dist = true_separation(rows)
    return {"t": (t[::step] - first).round(3).tolist(), "moving": moving[::step].astype(int).tolist(),
            "separation": np.minimum(dist[::step], 2.0).round(4).tolist(),
            "done": [m["ended"] - first for m in report["moves"] if m["state"] == "done"]}


def summary(results: dict[str, dict[str, dict[str, dict]]]) -> dict[str, dict[str, dict]]:
    """Per kind and policy, over its benches: throughput (mean), the ratio to the operator absent at the same
    order, the worst safety figures, the reasons, the choices."""
    out: dict[str, dict[str, dict]] = {}
    for kind, variants in results.items():
        out[kind] = {}
        for pol in POLICIES:
            runs = [v[pol.key] for v in variants.values() if pol.key in v]
            if runs:
                out[kind][pol.key] = _policy_summary(runs)
        for key, s in out[kind].items():
            s["ratio_to_absent"] = ratio_to_absent(variants, key)
    return out


def _policy_summary(runs: list[dict]) -> dict:
    seps = [r["true_min_separation_moving_m"] for r in runs if r["true_min_separation_moving_m"] is not None]
    reasons: dict[str, int] = {}
    waits: dict[str, float] = {}
    for r in runs:
        for m in r["moves"]:
            if m["state"] in ("failed", "timed out"):
                key = f"{m['state']}: {generic_reason(m['reason'])}"
                reasons[key] = reasons.get(key, 0) + 1
        for k, v in r["waiting_s_by_reason"].items():
            waits[k] = waits.get(k, 0.0) + v
    blocked = [r["blocked_share"] for r in runs if r.get("blocked_share")]
    return {
        "moves_per_minute": float(np.mean([r["moves_per_minute"] for r in runs])),
        "per_variant": [r["moves_per_minute"] for r in runs],
        "done": sum(r["moves_done"] for r in runs),
        "failed": sum(r["moves_failed"] for r in runs),
        "timed_out": sum(r["moves_timed_out"] for r in runs),
        "why": reasons,
        "waits": dict(sorted(waits.items(), key=lambda kv: -kv[1])[:4]),
        "standstill_s": float(np.mean([r["standstill_s"] for r in runs])),
        "switches": sum(r.get("switches", 0) for r in runs),
        "collisions": sum(r["collisions"] for r in runs),
        "contacts_at_rest": sum(r["contacts_with_the_arm_at_rest"] for r in runs),
        "min_separation_moving_m": min(seps) if seps else None,
        "peak_tool_speed_mps": max(r["peak_tool_speed_mps"] for r in runs),
        "peak_arm_speed_mps": max(r["peak_arm_speed_mps"] for r in runs),
        "peak_hand_speed_mps": max((r.get("operator_peak_speed_mps", 0.0) for r in runs), default=0.0),
        "replans": sum(r["replans"] for r in runs),
        "plan_ms": _plan_ms(runs),
        "choice": _choice_ms(runs),
        "tick_lateness_ms": _worst(runs, "tick_lateness_ms"),
        "bare_loop_ms": _worst(runs, "bare_loop_ms"),
        "plans_alone": _pooled(runs, "plans_alone_cpu_ms"),
        "stop_cause": stop_cause.summary([x for r in runs for x in r.get("stop_cause", [])])
        if any("stop_cause" in r for r in runs) else None,
        "stopped_by_separation_s": [float(sum(v)) for v in zip(*(r["stopped_by_separation_s"] for r in runs),
                                                               strict=True)],
        "blocked_share": np.mean(blocked, axis=0).round(3).tolist() if blocked else [],
    }


def ratio_to_absent(variants: dict[str, dict[str, dict]], key: str) -> float:
    """Mean moves per minute of policy ``key`` over the benches it ran on, against the operator absent's at the same
    order on the same benches (nan without those)."""
    pol = BY_KEY[key]
    base_key = ABSENT[pol.order]
    runs = [(r[key]["moves_per_minute"], r[base_key]["moves_per_minute"]) for r in variants.values()
            if key in r and base_key in r]
    base = float(np.mean([b for _, b in runs])) if runs else 0.0
    return float(np.mean([m for m, _ in runs])) / base if base > 0 else float("nan")


def _scheduling(runs: list[dict]) -> str:
    """How the runs' service scheduled its control loop and planner (``GET /v1/cell`` ``scheduling``), in words."""
    seen = []
    for r in runs:
        s = r.get("scheduling") or {}
        text = f"loop {s.get('control_loop', '?')}, planner {s.get('planner', '?')}"
        if "refused" in s:
            text += f" ({s['refused']})"
        if text not in seen:
            seen.append(text)
    return " / ".join(seen)


def _plan_ms(runs: list[dict]) -> dict[str, float] | None:
    """The worst whole-arm planning figures over the runs [ms]: p50, p99 in the planner, p99 to the result, n."""
    stats = [s for r in runs if (s := (r.get("plan_ms") or {}).get("whole_arm"))]
    if not stats:
        return None
    return {"p50": max(s["p50"] for s in stats), "p99": max(s["p99"] for s in stats),
            "p99_wall": max(s["p99_wall"] for s in stats), "n": sum(s["n"] for s in stats),
            "budget_cut": sum(s.get("budget_cut", 0) for s in stats)}


def _choice_ms(runs: list[dict]) -> dict[str, dict] | None:
    """The choices over the runs, by alternatives offered: n, the worst p99 to the result [ms], judged in full."""
    out: dict[str, dict] = {}
    for r in runs:
        for k, c in ((r.get("plan_ms") or {}).get("choice") or {}).items():
            o = out.setdefault(k, {"n": 0, "p99": 0.0, "judged": {}, "budget_cut": 0})
            o["n"] += c["n"]
            o["p99"] = max(o["p99"], c["p99"])
            o["budget_cut"] += c["budget_cut"]
            for j, n in c["judged"].items():
                o["judged"][j] = o["judged"].get(j, 0) + n
    return dict(sorted(out.items(), key=lambda kv: int(kv[0]))) or None


def _worst(runs: list[dict], key: str) -> dict[str, float] | None:
    """The worst (largest) of each figure of ``key`` over the runs; None without any."""
    stats = [r[key] for r in runs if r.get(key)]
    return {k: max(s[k] for s in stats) for k in stats[0]} if stats else None


def _pooled(runs: list[dict], key: str) -> dict[str, float] | None:
    """p50, p90, p99 and max [ms] of the jobs of every run, pooled; None without any."""
    ms = [v for r in runs for v in r.get(key, [])]
    if not ms:
        return None
    return {"p50": float(np.median(ms)), "p90": float(np.percentile(ms, 90)), "p99": float(np.percentile(ms, 99)),
            "max": float(np.max(ms)), "n": len(ms)}


def plots(results: dict[str, dict[str, dict[str, dict]]], summ: dict[str, dict[str, dict]], img: Path) -> list[str]:
    """The bar chart of throughput per policy for each kind; returns the file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, len(summ), figsize=(6.5 * len(summ), 4.4), squeeze=False)
    for ax, (kind, by_pol) in zip(axes[0], summ.items(), strict=True):
        keys = list(by_pol)
        x = np.arange(len(keys))
        variants = list(results[kind])
        width = 0.8 / max(len(variants), 1)
        for k, var in enumerate(variants):
            vals = [results[kind][var].get(p, {}).get("moves_per_minute", np.nan) for p in keys]
            ax.bar(x + (k - (len(variants) - 1) / 2) * width, vals, width, label=f"bench {var}")
        ax.plot(x, [by_pol[p]["moves_per_minute"] for p in keys], "k_", markersize=26, label="mean")
        ax.set_xticks(x, [textwrap.fill(BY_KEY[p].name, 14) for p in keys], fontsize=7)
        ax.set_ylabel("moves done per minute")
        ax.set_title(f"{kind} operator")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Sharing production activities: throughput per policy (one `make bench` run)")
    fig.tight_layout()
    fig.savefig(img / "collab_throughput.png", dpi=110)
    plt.close(fig)
    return ["collab_throughput.png"]


def _m(d: float | None) -> str:
    return "-" if d is None else f"{d:.3f}"


def _ratio(a: dict, b: dict) -> float:
    return a.get("moves_per_minute", 0.0) / b["moves_per_minute"] if b.get("moves_per_minute") else float("inf")


def _verdict(ok: bool) -> str:
    return "**met**" if ok else "**NOT met**"


def goals(summ: dict[str, dict[str, dict]], latency: dict | None) -> list[str]:
    """The issue's goals as they stand in this run, one line each."""
    p, s = summ.get("production", {}), summ.get("stress", {})
    lines = []
    if p:
        any_, meas = p.get("spader-any", {}), p.get("spader-measured", {})
        r1, r2 = any_.get("ratio_to_absent", float("nan")), meas.get("ratio_to_absent", float("nan"))
        r3, r4 = _ratio(any_, p.get("cobot-fixed", {})), _ratio(any_, p.get("spader-fixed", {}))
        lines += [f"* production operator: SPADER (any order) / operator absent (any order) = {r1:.2f} (goal 0.8: "
                  f"{_verdict(r1 >= 0.8)}); with the measured human speed {r2:.2f} (goal 0.9: {_verdict(r2 >= 0.9)}); "
                  f"SPADER (any order) / the cobot program = {r3:.2f} (goal 1.2: {_verdict(r3 >= 1.2)}); / SPADER "
                  f"with a fixed order = {r4:.2f} (goal 1.2: {_verdict(r4 >= 1.2)});"]
    if s:
        any_ = s.get("spader-any", {})
        r5, r6 = _ratio(any_, s.get("cobot-fixed", {})), _ratio(any_, s.get("spader-fixed", {}))
        lines += [f"* stress operator: SPADER (any order) / the cobot program = {r5:.2f} (goal 1.5: "
                  f"{_verdict(r5 >= 1.5)}); / SPADER with a fixed order = {r6:.2f} (goal 1.25: "
                  f"{_verdict(r6 >= 1.25)}); ratios to absent: "
                  + ", ".join(f"{BY_KEY[k].name} {v['ratio_to_absent']:.2f}" for k, v in s.items()
                              if BY_KEY[k].operator) + ";"]
    every = [v for kind in summ.values() for v in kind.values()]
    contacts = sum(v["collisions"] for v in every)
    seps = [v["min_separation_moving_m"] for v in every if v["min_separation_moving_m"] is not None]
    peak = max((v["peak_tool_speed_mps"] for v in every), default=0.0)
    lines += [f"* every policy and operator: {contacts} contacts while moving (goal 0: {_verdict(contacts == 0)}); "
              f"least true separation while moving {min(seps, default=float('nan')):.3f} m (goal 0.02: "
              f"{_verdict(min(seps, default=0.0) >= 0.02)}); peak tool speed {peak:.3f} m/s (goal 0.25: "
              f"{_verdict(peak <= SPEED_CAP)});"]
    if latency:
        eight = ((latency.get("plan_ms") or {}).get("choice") or {}).get("8")
        if eight:
            ok = eight["p99"] <= 10.0
            lines += [f"* choosing among 8 alternatives and planning the move, from the job's start to its result: "
                      f"p99 {eight['p99']:.1f} ms over {eight['n']} choices (goal 10 ms: {_verdict(ok)}); judged in "
                      "full: " + ", ".join(f"{j} of 8 in {n}" for j, n in eight["judged"].items())
                      + f"; {eight['budget_cut']} cut short by the planning budget."]
    return lines


def section(results: dict[str, dict[str, dict[str, dict]]], summ: dict[str, dict[str, dict]], seconds: float,
            img_rel: str, latency: dict | None = None) -> list[str]:
    """The benchmark's section of docs/benchmarks.md."""
    lines = [
        BEGIN,
        "## Sharing production activities (issue 34): two kinds of operator, seven policies",
        "",
        f"`bench/collab.py`, real processes (`spader cell` with the task runner), {seconds:.0f} s per run, "
        f"{len(VARIANTS)} benches per kind of operator ({', '.join(f'{s}-{n}' for s, n in VARIANTS)}: the side of "
        "the cell the operator's bench is on and the seed he is drawn with); every policy plays the same operator "
        "file and task on a bench. The **production** operator (`spader scenario export production`) works at his "
        "own bench, beyond S_p at the speed cap from the robot's own work, and every 3 to 8 s reaches into the "
        "shared fixture at the cell's edge for 1 to 3 s; the robot's task is nine goals, three above the fixture's "
        "slots. The **stress** operator (`simulator.scenarios.bench_operator`) reaches anywhere in the half of the "
        "cell nearest him; the robot's task is four goals, two in each half. Any order: each move offers the "
        "goals still pending in the cycle but the one the arm stands at; ratios are to the operator absent at "
        "the same order.",
        "",
        "Goals in this run:",
        "",
        *goals(summ, latency),
        "",
    ]
    for kind, by_pol in summ.items():
        lines += [
            f"### The {kind} operator",
            "",
            "| policy | moves / min (per bench) | ratio to absent | failed / timed out | standstill [s / run] | "
            "switches | contacts while moving | least true separation while moving [m] | contacts at rest "
            "[scans] | peak tool / arm speed [m/s] |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for key, s in by_pol.items():
            per = ", ".join(f"{v:.1f}" for v in s["per_variant"])
            lines.append(f"| {BY_KEY[key].name} | {s['moves_per_minute']:.1f} ({per}) | {s['ratio_to_absent']:.2f} | "
                         f"{s['failed']} / {s['timed_out']} | {s['standstill_s']:.1f} | {s['switches']} | "
                         f"{s['collisions']} | {_m(s['min_separation_moving_m'])} | {s['contacts_at_rest']} | "
                         f"{s['peak_tool_speed_mps']:.3f} / {s['peak_arm_speed_mps']:.3f} |")
        goal_names = [f"goal {k}" for k in range(len(next(iter(by_pol.values()))["blocked_share"]))]
        lines += ["", "How long each goal was blocked to an arm moving there: the share of the run the operator's "
                  "envelope (hands included) lay within S_p(0) of it, at each run's measured T_r (mean over the "
                  "benches; the goals as the task file writes them).", "",
                  "| policy | " + " | ".join(goal_names) + " |", "|---|" + "---:|" * len(goal_names)]
        for key, s in by_pol.items():
            if BY_KEY[key].operator and s["blocked_share"]:
                lines.append(f"| {BY_KEY[key].name} | " + " | ".join(f"{v:.0%}" for v in s["blocked_share"]) + " |")
        lines += ["", "Why moves failed or timed out, and the longest waits (seconds over the benches, numbers left "
                  "out):", "", "| policy | failed or timed out | longest waits |", "|---|---|---|"]
        for key, s in by_pol.items():
            why = "; ".join(f"{k} ({v})" for k, v in s["why"].items()) or "-"
            waits = "; ".join(f"{k} ({v:.0f} s)" for k, v in s["waits"].items()) or "-"
            lines.append(f"| {BY_KEY[key].name} | {why} | {waits} |")
        lines += ["", *stop_cause.lines({BY_KEY[k].name: s.get("stop_cause") for k, s in by_pol.items()}), ""]
        plans = [(BY_KEY[k].name, s) for k, s in by_pol.items() if s.get("plan_ms")]
        lines += ["Planning in the cell (`GET /v1/cell` `plan_ms`, the worst run of each policy; whole-arm plans and "
                  "choices): " + "; ".join(
                      f"{n}: p50 {s['plan_ms']['p50']:.1f} ms, p99 {s['plan_ms']['p99']:.1f} ms in the planner, p99 "
                      f"{s['plan_ms']['p99_wall']:.1f} ms from the job's start to its result ({s['plan_ms']['n']:.0f} "
                      f"plans)" + ("; choices by alternatives offered: " + ", ".join(
                          f"{k}: {c['n']} (p99 {c['p99']:.1f} ms, judged in full "
                          + "/".join(f"{j}x{m}" for j, m in c["judged"].items()) + ")"
                          for k, c in s["choice"].items()) if s.get("choice") else "")
                      for n, s in plans) + ".", "",
                  "The service's control task beside it and the floor, a bare uvloop loop on the same cores "
                  "(`bench/bare_loop.py`), worst run: " + "; ".join(
                      f"{BY_KEY[k].name}: lateness p99 {t['p99']:.2f} ms, {t['missed']:.0f} ticks missed"
                      + (f" (the bare loop p99 {f['p99']:.2f} ms)" if (f := s.get("bare_loop_ms")) else "")
                      for k, s in by_pol.items() if (t := s.get("tick_lateness_ms"))) + ".", ""]
    if latency:
        lines += [*_latency_lines(latency), ""]
    hand = max((s["peak_hand_speed_mps"] for k in summ.values() for s in k.values()), default=0.0)
    lines += [f"The operators' fastest keypoint in the files played: {hand:.2f} m/s.", "",
              f"![throughput]({img_rel}/collab_throughput.png)", "", END]
    return lines


def _latency_lines(latency: dict) -> list[str]:
    choice = (latency.get("plan_ms") or {}).get("choice") or {}
    rows = ["### The choice's latency: eight alternatives a move", "",
            f"SPADER with the production operator (bench y+-1), every move offering eight goals: all nine of the "
            f"task but the one the arm stands at ({latency['moves_done']} moves done in "
            f"{latency['task_seconds']:.0f} s). From the job's start (the control task sending it) to its result, "
            "the planner's process and the way there and back included; how many alternatives each choice judged in "
            "full (the rest: blocked by the operator, unable to arrive sooner than the best by their bound, or cut by "
            "the planning budget):", "",
            "| alternatives offered | choices | p50 [ms] | p99 [ms] | max [ms] | judged in full (how many of them: "
            "choices) | cut by the budget |", "|---:|---:|---:|---:|---:|---|---:|"]
    for k, c in choice.items():
        judged = ", ".join(f"{j}: {n}" for j, n in c["judged"].items())
        rows.append(f"| {k} | {c['n']} | {c['p50']:.1f} | {c['p99']:.1f} | {c['max']:.1f} | {judged} | "
                    f"{c['budget_cut']} |")
    return rows


def measure(seconds: float = COLLAB_SECONDS, variants: tuple[tuple[str, int], ...] = VARIANTS,
            out: Path = Path("out/bench/collab"), policies: tuple[Policy, ...] = POLICIES,
            kinds: tuple[str, ...] = KINDS, latency: bool = True) -> tuple[dict, dict | None]:
    """Every kind, variant and policy, then the latency run; the reports (also written to ``out``)."""
    results: dict[str, dict[str, dict[str, dict]]] = {}
    total = len(kinds) * len(variants) * len(policies) + int(latency)
    with tqdm(total=total, desc="collaborative runs", disable=not sys.stderr.isatty()) as bar:
        for kind in kinds:
            results[kind] = {f"{side}-{seed}": run_variant(kind, side, seed, seconds, out, policies, bar)
                             for side, seed in variants}
        lat = None
        if latency:
            sc = production(1, "y+", seconds)
            lat = measure_run(CellRun(f"{sc.name} eight alternatives", sc, sc.task, seconds,
                                      operator_seconds=seconds + 10.0, production=eight_alternatives),
                              out / "latency", sc, True)
            bar.update(1)
    out.mkdir(parents=True, exist_ok=True)
    (out / "collab.json").write_text(json.dumps({"results": results, "latency": lat}, indent=1, default=float) + "\n")
    return results, lat


def write_section(doc: Path, lines: list[str]) -> None:
    """Put the section between its markers of ``doc`` (appended when it has none)."""
    write_between(doc, BEGIN, END, "\n".join(lines))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=COLLAB_SECONDS)
    ap.add_argument("--variants", default=",".join(f"{s}:{n}" for s, n in VARIANTS), help="side:seed,...")
    ap.add_argument("--kinds", default=",".join(KINDS), help="production, stress")
    ap.add_argument("--out", type=Path, default=Path("out/bench/collab"))
    ap.add_argument("--doc", type=Path, help="write the section into this markdown file")
    ap.add_argument("--policies", help="only these policies, comma-separated keys: " + ", ".join(BY_KEY))
    ap.add_argument("--no-latency", action="store_true", help="skip the run of eight alternatives a move")
    ap.add_argument("--render", action="store_true", help="run nothing: the section from the reports in --out")
    a = ap.parse_args(argv)
    variants = tuple((v.split(":")[0], int(v.split(":")[1])) for v in a.variants.split(","))
    chosen = POLICIES if not a.policies else tuple(p for p in POLICIES if p.key in a.policies.split(","))
    t0 = time.time()
    if a.render:
        data = json.loads((a.out / "collab.json").read_text())
        results, lat = data["results"], data["latency"]
    else:
        results, lat = measure(a.seconds, variants, a.out, chosen, tuple(a.kinds.split(",")), not a.no_latency)
    summ = summary(results)
    img = (a.doc.parent if a.doc else a.out) / "img"
    plots(results, summ, img)
    lines = section(results, summ, a.seconds, "img", lat)
    if a.doc:
        from bench import headline  # headline imports this module

        write_section(a.doc, lines)
        headline.write(a.doc.parent.parent / "README.md", a.out.parent)
    print("\n".join(lines))  # noqa: T201
    print(f"({time.time() - t0:.0f} s)")  # noqa: T201
    return 0


if __name__ == "__main__":
    sys.exit(main())
