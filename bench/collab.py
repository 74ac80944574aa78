"""The collaborative benchmark (issue 9): throughput beside a working operator, five policies side by side
(and the default's planner at a lower priority, and its stop deceleration raised).

Each run is the real multi-process cell (``simulator.cell.run_cell``: gateway, PLC with the
pybullet arm, service, operator over HTTP) playing the ``collab`` task: an operator at a bench
on one side of the cell rests and reaches into the half nearest them (hands at up to 1.9 m/s,
drawn from a seeded random model, ``simulator.scenarios.bench_operator``), while the arm cycles
through four goals, two in each half, dwelling 0.5 s at each, for 90 s. The same operator file
and task are played under each policy:

* operator absent: nobody in the cell (the tracker reports ``present: false``);
* stop-only: a protective stop whenever the separation is under S_p at full speed, the direct path;
* SSM on the direct path: speed scaling, no replanning (``SPADER_MOTION_POLICY=ssm-direct``);
* SPADER: whole-arm, monitor-aware replanning and SSM, the default;
* SPADER with the operator's monitored speed (``SPADER_SSM_HUMAN_SPEED=measured``);
* SPADER time-shared (``SPADER_REALTIME_PRIORITY=0``): the cell runs the control loop at SCHED_FIFO 20 and
  the planner at 19 (``simulator.cell.CELL_SERVICE_DEFAULTS``); here both as the operating system schedules
  any process, beside the cell's other processes on the same cores: the plan's time and the ticks' lateness;
* SPADER with the monitored stop at 5 m/s^2 instead of 2 (``SPADER_SSM_STOP_DECELERATION=5``): what the slope of
  S_p(v) costs, v_h / a_s being most of it. Not a default: a_s must come from the arm's stopping data.

Counted per run from the task runner and the PLC's flight record: moves done per minute, moves
failed or timed out and why, standstill (a move pending and no point of the arm moving), contacts
while moving (pybullet, the operator's body with hands), the least true separation while moving,
and who closed the gap before each protective stop, the operator or the arm (``bench.stop_cause``).
Beside each run, the floor on the same cores: a bare uvloop loop's lateness (``bench.bare_loop``), and
after it the run's plan jobs replayed alone (``bench.replay_plans``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bench import bare_loop, replay_plans, stop_cause, waiting
from bench.doc import write_between
from simulator.cell import CellRun, generic_reason, run_cell
from simulator.record import in_motion, true_separation
from simulator.record import load as record_rows
from simulator.scenarios import COLLAB_SECONDS, collab

BEGIN, END = "<!-- collab:begin -->", "<!-- collab:end -->"
ABSENT = "operator absent"
STOP5 = "SPADER, monitored stop at 5 m/s^2"
ABLATION_VARIANTS = 2  # the two policies that are not the (a planner priority, a faster stop) run on so many


@dataclass(frozen=True)
class Policy:
    """A policy of the benchmark: its name, whether the operator is there, the service's settings."""

    key: str
    name: str
    operator: bool
    env: dict[str, str]
    variants: int | None = None  # it runs on the first this many variants only (None: on all of them)


POLICIES = (
    Policy("absent", ABSENT, False, {}),
    Policy("stop-only", "stop-only", True, {"SPADER_MOTION_POLICY": "stop-only"}),
    Policy("ssm-direct", "SSM, direct path", True, {"SPADER_MOTION_POLICY": "ssm-direct"}),
    Policy("spader", "SPADER", True, {}),
    Policy("spader-measured", "SPADER, measured human speed", True, {"SPADER_SSM_HUMAN_SPEED": "measured"}),
    # the cell's service time-shared, as before: what SCHED_FIFO buys the plan's time and costs the control task's ticks
    Policy("spader-timeshared", "SPADER, time-shared", True, {"SPADER_REALTIME_PRIORITY": "0"},
           variants=ABLATION_VARIANTS),
    # what S_p's slope costs: v_h / a_s is 1.0 s of it at the default a_s; an arm whose stopping data certify a
    # faster monitored stop may set it (not the default: the integrator's risk assessment decides)
    Policy("spader-stop5", STOP5, True, {"SPADER_SSM_STOP_DECELERATION": "5"}, variants=ABLATION_VARIANTS),
)
# (the bench's side, the operator's seed). Four operators, over the three sides: with two, the same code and operator
# gave the direct-path policy 13 moves in one run and 5 in the next (its trap facing the operator comes and goes
# with timing), too few runs to tell a ratio of 1.3 from that noise.
VARIANTS = (("y+", 1), ("x+", 2), ("x-", 3), ("y+", 4))


def run_variant(side: str, seed: int, seconds: float, out: Path, policies: tuple[Policy, ...] = POLICIES,
                bar: tqdm | None = None) -> dict[str, dict]:
    """Every policy on one operator and task; returns each run's report."""
    sc = collab(seed, side, seconds)
    reports = {}
    for pol in policies:
        where = out / f"{side}-{seed}" / pol.key
        if where.exists():
            shutil.rmtree(where)  # a run's record of plan jobs must not mix with an earlier run's
        env = {**pol.env, "SPADER_PLAN_RECORD": str(where / "plans")}  # every plan job, for the replay alone
        run = CellRun(f"{sc.name} {pol.name}", sc if pol.operator else None, sc.task, seconds, env,
                      operator_seconds=seconds + 10.0)
        floor = bare_loop.start("uvloop")  # the floor beside the run: a bare event loop on the same cores
        try:
            report = run_cell(run, where)
        finally:  # the bare loop never outlives the run, whatever fails
            floor_ms = bare_loop.finish(floor)
        report["bare_loop_ms"] = floor_ms
        report["operator_peak_speed_mps"] = _peak_speed(where / "operator.jsonl")
        rows = record_rows(where / "plc.jsonl")  # the PLC's flight record, read once
        report["timeline"] = _timeline(rows, report)
        report["stopped_by_separation_s"] = stopped_by_separation(rows)
        if pol.operator:
            report["stop_cause"] = stop_cause.measure_run(where, report["t0"])
        if pol.operator and pol.key != "stop-only":  # stop-only lets nothing move under S_p at full speed
            report["waiting"] = waiting.measure_run(where, report)
        alone = replay_plans.replay([where / "plans"])
        report["plans_alone_cpu_ms"] = [j["alone_cpu_ms"] for j in alone["jobs"]]
        report["plans_alone_cpu_ms_moving"] = [j["alone_cpu_ms"] for j in alone["jobs"] if j["moving"]]
        report["plans_idle_cpu_ms"] = [j["idle_cpu_ms"] for j in alone["jobs"]]
        report["plans_cell_gap_s"] = alone["cell_gap_p50"]
        reports[pol.name] = report
        if bar is not None:
            bar.update(1)
    return reports


STOPPED_BINS = (0.05, 0.10, 0.15, 0.20)  # bounds of the monitored separation while stopped [m]


def stopped_by_separation(rows: list[dict]) -> list[float]:
    """Seconds of the PLC's scans with a protective stop commanded (mode 2), by the monitored separation
    written with it: under each of ``STOPPED_BINS`` [m] in turn, and above the last."""
    out = [0.0] * (len(STOPPED_BINS) + 1)
    for row, nxt in zip(rows, rows[1:], strict=False):
        if row["mode"] == 2:
            out[int(np.searchsorted(STOPPED_BINS, row["separation"], side="right"))] += nxt["t"] - row["t"]
    return out


def _peak_speed(path: Path) -> float:
    from simulator.operator import load

    return load(path).peak_speed()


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


def summary(results: dict[str, dict[str, dict]]) -> dict[str, dict]:
    """Per policy over the variants it ran on: throughput (mean), its ratio to operator absent there, the worst
    safety figures."""
    out: dict[str, dict] = {}
    for pol in POLICIES:
        runs = [v[pol.name] for v in results.values() if pol.name in v]
        if not runs:
            continue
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
        out[pol.name] = {
            "moves_per_minute": float(np.mean([r["moves_per_minute"] for r in runs])),
            "per_variant": [r["moves_per_minute"] for r in runs],
            "done": sum(r["moves_done"] for r in runs),
            "failed": sum(r["moves_failed"] for r in runs),
            "timed_out": sum(r["moves_timed_out"] for r in runs),
            "why": reasons,
            "waits": dict(sorted(waits.items(), key=lambda kv: -kv[1])[:4]),
            "standstill_s": float(np.mean([r["standstill_s"] for r in runs])),
            "collisions": sum(r["collisions"] for r in runs),
            "contacts_at_rest": sum(r["contacts_with_the_arm_at_rest"] for r in runs),
            "min_separation_moving_m": min(seps) if seps else None,
            "peak_hand_speed_mps": max((r.get("operator_peak_speed_mps", 0.0) for r in runs), default=0.0),
            "replans": sum(r["replans"] for r in runs),
            "plan_ms": _plan_ms(runs),
            "scheduling": _scheduling(runs),
            "tick_lateness_ms": _worst(runs, "tick_lateness_ms"),
            "bare_loop_ms": _worst(runs, "bare_loop_ms"),
            "plans_alone": _pooled(runs, "plans_alone_cpu_ms"),
            "plans_alone_moving": _pooled(runs, "plans_alone_cpu_ms_moving"),
            "plans_idle": _pooled(runs, "plans_idle_cpu_ms"),
            "plans_cell_gap_s": _median_of(runs, "plans_cell_gap_s"),
            "waiting": waiting.summary([r["waiting"] for r in runs if "waiting" in r]),
            "stop_cause": stop_cause.summary([x for r in runs for x in r.get("stop_cause", [])])
            if any("stop_cause" in r for r in runs) else None,
            "stopped_by_separation_s": [float(sum(v)) for v in zip(*(r["stopped_by_separation_s"] for r in runs
                                                                    if "stopped_by_separation_s" in r),
                                                                  strict=True)],
        }
    for name, v in out.items():
        v["ratio_to_absent"] = ratio_to_absent(results, name)
    return out


def ratio_to_absent(results: dict[str, dict[str, dict]], name: str) -> float:
    """Mean moves per minute of policy ``name`` over the benches it ran on, against the operator absent's on the
    same benches (nan without those)."""
    runs = [(r[name]["moves_per_minute"], r[ABSENT]["moves_per_minute"]) for r in results.values()
            if name in r and ABSENT in r]
    base = float(np.mean([b for _, b in runs])) if runs else 0.0
    return float(np.mean([m for m, _ in runs])) / base if base > 0 else float("nan")


def policies_on(variant: int, policies: tuple[Policy, ...] = POLICIES) -> tuple[Policy, ...]:
    """The policies that run on the ``variant``-th bench (from 0)."""
    return tuple(p for p in policies if p.variants is None or variant < p.variants)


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
    """The worst whole-arm planning figures over the runs [ms]: p50, p99 in the planner and on a CPU, p99 overall
    and to the planner's start, n.

    Also the plans whose detours the budget cut, summed over the runs (when the runs report them).
    """
    stats = [r.get("plan_ms", {}).get("whole_arm") for r in runs]
    stats = [s for s in stats if s]
    if not stats:
        return None
    return {"p50": max(s["p50"] for s in stats), "p99": max(s["p99"] for s in stats),
            "cpu_p50": max(s.get("cpu_p50", float("nan")) for s in stats),
            "cpu_p99": max(s.get("cpu_p99", float("nan")) for s in stats),
            "p99_wall": max(s["p99_wall"] for s in stats), "n": sum(s["n"] for s in stats),
            **({"p99_there": max(s["p99_there"] for s in stats)} if all("p99_there" in s for s in stats) else {}),
            **({"budget_cut": sum(s["budget_cut"] for s in stats)} if all("budget_cut" in s for s in stats) else {})}


def _worst(runs: list[dict], key: str) -> dict[str, float] | None:
    """The worst (largest) of each figure of ``key`` over the runs; None without any."""
    stats = [r[key] for r in runs if r.get(key)]
    return {k: max(s[k] for s in stats) for k in stats[0]} if stats else None


def _median_of(runs: list[dict], key: str) -> float | None:
    """The median of the runs' ``key`` (those that have it); None without any."""
    values = [r[key] for r in runs if key in r]
    return float(np.nanmedian(values)) if values else None


def _pooled(runs: list[dict], key: str) -> dict[str, float] | None:
    """p50, p90, p99 and max [ms] of the jobs of every run, pooled; None without any."""
    ms = [v for r in runs for v in r.get(key, [])]
    if not ms:
        return None
    return {"p50": float(np.median(ms)), "p90": float(np.percentile(ms, 90)), "p99": float(np.percentile(ms, 99)),
            "max": float(np.max(ms)), "n": len(ms)}


def plots(results: dict[str, dict[str, dict]], summ: dict[str, dict], img: Path) -> list[str]:
    """The bar chart of throughput per policy and the timeline of the first variant; returns the file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img.mkdir(parents=True, exist_ok=True)
    names = list(summ)
    fig, ax = plt.subplots(figsize=(10, 4.2))
    x = np.arange(len(names))
    variants = list(results)
    width = 0.8 / max(len(variants), 1)
    for k, var in enumerate(variants):
        vals = [results[var].get(n, {}).get("moves_per_minute", np.nan) for n in names]  # nan: not run there
        ax.bar(x + (k - (len(variants) - 1) / 2) * width, vals, width, label=f"bench {var}")
    ax.plot(x, [summ[n]["moves_per_minute"] for n in names], "k_", markersize=30, label="mean")
    ax.set_xticks(x, [textwrap.fill(n, 16) for n in names], fontsize=8)
    ax.set_ylabel("moves done per minute")
    ax.set_title("Collaborative task: throughput per policy (one `make bench` run)")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(img / "collab_throughput.png", dpi=110)
    plt.close(fig)

    first = results[variants[0]]
    fig, axes = plt.subplots(len(first), 1, figsize=(9, 1.5 * len(first) + 0.6), sharex=True)
    for ax, (name, r) in zip(np.atleast_1d(axes), first.items(), strict=True):
        tl = r["timeline"]
        t, moving, sep = np.array(tl["t"]), np.array(tl["moving"]), np.array(tl["separation"])
        if len(t):
            ax.fill_between(t, 0, 1, where=moving > 0, color="tab:blue", alpha=0.25, step="post",
                            transform=ax.get_xaxis_transform(), label="arm moving")
            ax.plot(t, np.where(sep < 1.9, sep, np.nan), color="tab:red", linewidth=0.8,
                    label="true separation [m]")
            for d in tl["done"]:
                ax.axvline(d, color="k", linewidth=0.8)
        ax.set_ylim(0, 0.8)
        ax.set_ylabel("m", fontsize=8)
        ax.set_title(f"{name}: {r['moves_done']} moves done (black lines)", fontsize=9, loc="left")
    np.atleast_1d(axes)[0].legend(fontsize=7, loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("task time [s]")
    fig.tight_layout()
    fig.savefig(img / "collab_timeline.png", dpi=110)
    plt.close(fig)
    return ["collab_throughput.png", "collab_timeline.png"]


def _idle_replay(summ: dict[str, dict]) -> list[str]:
    """The paragraph of the replay after a pause (``replay_plans.IDLE``), or nothing for reports without it."""
    rows = [f"{n}: p50 {a['p50']:.1f} ms, p90 {a['p90']:.1f} ms, p99 {a['p99']:.1f} ms, max {a['max']:.1f} ms "
            f"({a['n']} plans, {s['plans_cell_gap_s']:.2f} s apart in the cell)"
            for n, s in summ.items() if (a := s.get("plans_idle")) and s.get("plans_cell_gap_s") is not None]
    if not rows:
        return []
    return ["", f"The same jobs replayed alone once more, each after {replay_plans.IDLE:.1f} s asleep (the planner "
            "in the cell waits for its next job, and its caches grow cold; the median gap between two jobs of a run "
            "is given; CPU): " + "; ".join(rows) + "."]


def section(results: dict[str, dict[str, dict]], summ: dict[str, dict], seconds: float, img_rel: str) -> list[str]:
    """The collaborative benchmark's section of docs/benchmarks.md."""
    default, measured = summ.get("SPADER", {}), summ.get("SPADER, measured human speed", {})
    stop, direct = summ.get("stop-only", {}), summ.get("SSM, direct path", {})

    def ratio(a: dict, b: dict) -> float:
        return a.get("moves_per_minute", 0.0) / b["moves_per_minute"] if b.get("moves_per_minute") else float("inf")

    lines = [
        BEGIN,
        "## Working beside the operator (issue 9): the collaborative task, five policies, a planner priority and a "
        "faster stop",
        "",
        f"`bench/collab.py`, real processes (`spader cell` with the task runner), {seconds:.0f} s per run, "
        f"{len(results)} benches ({', '.join(results)}: the bench's side of the cell and the operator model's "
        f"seed; the last two policies, not the issue's, on the first {ABLATION_VARIANTS}). The operator rests 1 to "
        "4 s, reaches with one or both hands into the half of the cell nearest the bench and works there 0.5 to "
        "2.5 s (`simulator.scenarios.bench_operator`); the arm cycles through four goals, two in each half, "
        "dwelling 0.5 s at each. On each bench every policy plays the same operator file and task.",
        "",
        "| policy | moves / min (per bench) | ratio to absent | failed / timed out | standstill [s / run] | "
        "contacts while moving | least true separation while moving [m] | replans |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, s in summ.items():
        sep = _metres(s["min_separation_moving_m"])
        per = ", ".join(f"{v:.1f}" for v in s["per_variant"])
        lines.append(f"| {name} | {s['moves_per_minute']:.1f} ({per}) | {s['ratio_to_absent']:.2f} | "
                     f"{s['failed']} / {s['timed_out']} | {s['standstill_s']:.1f} | {s['collisions']} | {sep} | "
                     f"{s['replans']} |")
    hand = max((s["peak_hand_speed_mps"] for s in summ.values()), default=0.0)
    plans = [(f"{n} ({s['scheduling']})" if s.get("scheduling") else n, s["plan_ms"])
             for n, s in summ.items() if s.get("plan_ms")]
    lines += [
        "",
        f"The operator's fastest keypoint in the files played: {hand:.2f} m/s.",
        "",
        "Whole-arm planning in the cell (`GET /v1/cell` `plan_ms`, worst run of each policy; goal: p99 at most "
        "10 ms; in the planner is its wall clock, preempted by the cell's other processes on 2 cores unless it runs "
        "at SCHED_FIFO, on a CPU the work itself): " + "; ".join(
            f"{n}: p50 {m['p50']:.1f} ms, p99 {m['p99']:.1f} ms in the planner (on a CPU p50 {m['cpu_p50']:.1f} ms, "
            f"p99 {m['cpu_p99']:.1f} ms), p99 {m['p99_wall']:.1f} ms from the job's start to its result"
            + (f" and {m['p99_there']:.1f} ms to the planner's start" if "p99_there" in m else "") +
            f" ({m['n']:.0f} plans" + (f", {m['budget_cut']:.0f} with detours cut by the planning budget"
                                      if "budget_cut" in m else "") + ")" for n, m in plans) + ".",
        "",
        "The service's control task beside it (`GET /v1/cell` `tick_lateness_ms`, 100 Hz ticks, worst run), and the "
        "floor beside each run, a bare uvloop loop at 100 Hz as its own process, time-shared, on the same cores from "
        "the cell's start to its end (`bench/bare_loop.py`; worst run): " + "; ".join(
            f"{n}: lateness p50 {t['p50']:.2f} ms, p99 {t['p99']:.2f} ms, max {t['max']:.1f} ms, {t['missed']:.0f} "
            "ticks missed" + (f" (the bare loop p99 {f['p99']:.2f} ms, max {f['max']:.1f} ms)"
                              if (f := s.get("bare_loop_ms")) else "")
            for n, s in summ.items() if (t := s.get("tick_lateness_ms"))) + ".",
        "",
        "The same jobs replayed alone after each run, in the benchmark's process with nothing else running "
        "(recorded with `SPADER_PLAN_RECORD`, `python -m bench.replay_plans DIR`; CPU, the least of 3, over the "
        "benches): " + "; ".join(
            f"{n}: p50 {a['p50']:.1f} ms, p90 {a['p90']:.1f} ms, p99 {a['p99']:.1f} ms, max {a['max']:.1f} ms "
            f"({a['n']} plans" + (f"; the {m['n']} replans in motion p50 {m['p50']:.1f} ms, p99 {m['p99']:.1f} ms)"
                                   if (m := summ[n].get("plans_alone_moving")) else ")")
            for n, s in summ.items() if (a := s.get("plans_alone"))) + ".",
        *_idle_replay(summ),
        "",
        f"![throughput]({img_rel}/collab_throughput.png)",
        "",
        f"![timeline]({img_rel}/collab_timeline.png)",
        "",
        "Goals (issue 9) in this run:",
        "",
        f"* SPADER / operator absent = {default.get('ratio_to_absent', float('nan')):.2f} (goal 0.5); "
        f"SPADER / stop-only = {ratio(default, stop):.2f} (goal 2); SPADER / SSM on the direct path = "
        f"{ratio(default, direct):.2f} (goal 1.3);",
        f"* SPADER with measured human speed / operator absent = {measured.get('ratio_to_absent', float('nan')):.2f} "
        "(goal 0.7);",
        *([f"* not a goal, what S_p's slope costs: SPADER with the monitored stop at 5 m/s^2 instead of 2 "
           f"(`SPADER_SSM_STOP_DECELERATION=5`) / operator absent = {summ[STOP5]['ratio_to_absent']:.2f}, least true "
           f"separation while moving {_metres(summ[STOP5]['min_separation_moving_m'])} m, "
           f"{summ[STOP5]['collisions']} contacts;"] if STOP5 in summ else []),
        f"* contacts while moving, all policies: {sum(s['collisions'] for s in summ.values())} (goal 0); least true "
        "separation while moving: "
        f"{min((s['min_separation_moving_m'] for s in summ.values() if s['min_separation_moving_m'] is not None), default=float('nan')):.3f} m "  # noqa: E501
        "(goal 0.02).",
        "",
        f"The tables below sum over the benches each policy ran on: the last two policies ran on the first "
        f"{ABLATION_VARIANTS} of the {len(results)} only, so their seconds and stops cover less time than the others'.",
        "",
        "Why moves failed or timed out, and the longest waits (seconds over the benches, numbers left out):",
        "",
        "| policy | failed or timed out | longest waits |",
        "|---|---|---|",
    ]
    for name, s in summ.items():
        why = "; ".join(f"{k} ({v})" for k, v in s["why"].items()) or "-"
        waits = "; ".join(f"{k} ({v:.0f} s)" for k, v in s["waits"].items()) or "-"
        lines.append(f"| {name} | {why} | {waits} |")
    lines += ["", *_stopped_lines(summ), "", *stop_cause.lines({n: s.get("stop_cause") for n, s in summ.items()}),
              "", *waiting.lines({n: s.get("waiting") for n, s in summ.items()}), "", END]
    return lines


def _stopped_lines(summ: dict[str, dict]) -> list[str]:
    """Where the operator was while the arm stood in a protective stop: the table of the section."""
    bounds = [f"{b:.2f}" for b in STOPPED_BINS]
    heads = [f"under {bounds[0]} m", *(f"{a} to {b} m" for a, b in zip(bounds, bounds[1:], strict=False)),
             f"over {bounds[-1]} m"]
    lines = ["Where the operator was while the arm stood in a protective stop (the PLC's record: the scans with "
             "command mode 2, by the monitored separation the service wrote with them; seconds over the benches and "
             "their shares). Under 0.05 m the operator's hand is at the arm (within the intrusion distance C): no "
             "term of S_p, resume rule or plan lets it move there; the resume rule wants S_p(0) + 0.05 m, about "
             "0.2 m.", "",
             "| policy | in a protective stop [s] | " + " | ".join(heads) + " |",
             "|---|---:|" + "---:|" * len(heads)]
    for name, s in summ.items():
        secs = s.get("stopped_by_separation_s") or []
        total = sum(secs)
        if total <= 0.0:  # never stopped (the operator absent)
            continue
        lines.append(f"| {name} | {total:.1f} | " + " | ".join(f"{v:.1f} ({v / total:.0%})" for v in secs) + " |")
    return lines


def _metres(d: float | None) -> str:
    return "-" if d is None else f"{d:.3f}"


def render(out: Path) -> dict[str, dict[str, dict]]:
    """The reports ``measure`` wrote to ``out``, the stops by separation and their causes filled in from the records
    where missing."""
    results = json.loads((out / "collab.json").read_text())
    keys = {p.name: p.key for p in POLICIES}
    for variant, reports in results.items():
        for name, report in reports.items():
            if "stopped_by_separation_s" not in report:
                report["stopped_by_separation_s"] = stopped_by_separation(
                    record_rows(out / variant / keys[name] / "plc.jsonl"))
            if "stop_cause" not in report and name != ABSENT:
                report["stop_cause"] = stop_cause.measure_run(out / variant / keys[name], report["t0"])
    return results


def measure(seconds: float = COLLAB_SECONDS, variants: tuple[tuple[str, int], ...] = VARIANTS,
            out: Path = Path("out/bench/collab"), policies: tuple[Policy, ...] = POLICIES
            ) -> dict[str, dict[str, dict]]:
    """Every variant under every policy; the reports by variant and policy (also written to ``out``)."""
    results = {}
    chosen = [policies_on(k, policies) for k in range(len(variants))]
    with tqdm(total=sum(len(c) for c in chosen), desc="collaborative runs", disable=not sys.stderr.isatty()) as bar:
        for (side, seed), pols in zip(variants, chosen, strict=True):
            results[f"{side}-{seed}"] = run_variant(side, seed, seconds, out, pols, bar=bar)
    out.mkdir(parents=True, exist_ok=True)
    (out / "collab.json").write_text(json.dumps(results, indent=1, default=float) + "\n")
    return results


def write_section(doc: Path, lines: list[str]) -> None:
    """Put the section between its markers of ``doc`` (appended when it has none)."""
    write_between(doc, BEGIN, END, "\n".join(lines))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=COLLAB_SECONDS)
    ap.add_argument("--variants", default=",".join(f"{s}:{n}" for s, n in VARIANTS), help="side:seed,...")
    ap.add_argument("--out", type=Path, default=Path("out/bench/collab"))
    ap.add_argument("--doc", type=Path, help="write the section into this markdown file")
    ap.add_argument("--policies", help="only these policies, comma-separated keys: "
                    + ", ".join(p.key for p in POLICIES))
    ap.add_argument("--render", action="store_true",
                    help="run nothing: the section from the reports and records a run left in --out")
    a = ap.parse_args(argv)
    variants = tuple((v.split(":")[0], int(v.split(":")[1])) for v in a.variants.split(","))
    chosen = POLICIES if not a.policies else tuple(p for p in POLICIES if p.key in a.policies.split(","))
    t0 = time.time()
    results = render(a.out) if a.render else measure(a.seconds, variants, a.out, chosen)
    summ = summary(results)
    img = (a.doc.parent if a.doc else a.out) / "img"
    plots(results, summ, img)
    lines = section(results, summ, a.seconds, "img")
    if a.doc:
        write_section(a.doc, lines)
    print("\n".join(lines))  # noqa: T201
    print(f"({time.time() - t0:.0f} s)")  # noqa: T201
    return 0


if __name__ == "__main__":
    sys.exit(main())
