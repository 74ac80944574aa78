"""Replay plan jobs recorded in the cell (``SPADER_PLAN_RECORD=DIR``), alone, and say where their time goes.

The same jobs the service's planner process ran, in the same order, planned again in this
process with nothing else running: CPU per job (the least of ``--repeat`` runs back to back,
warm) beside the times measured in the cell, then the slowest jobs with what the planner did.
Then once more, each job once after ``--idle`` seconds asleep: the planner in the cell waits
for its next job (a median of about a second in the collaborative benchmark, 0.1 s at the
shortest) and starts it with its caches cold, and that is measured here without the cell.

    python -m bench.replay_plans out/bench/collab/y+-1/spader/plans [--repeat 3] [--top 8] [--idle 0.1]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from service.control.replanner import PlanJob, auto_planner, recorded_jobs
from service.core.arm_plan import ArmPlan
from service.core.choice import Choice
from service.mlp import load_or_warn
from service.settings import Settings


def _cpu_ms(run, job: PlanJob, repeat: int) -> float:  # noqa: ANN001 - a Planner
    best = float("inf")
    for _ in range(repeat):
        c0 = time.thread_time()
        run(job)
        best = min(best, (time.thread_time() - c0) * 1e3)
    return best


def _stats(ms: list[float]) -> dict[str, float]:
    a = np.asarray(ms, dtype=float)
    if a.size == 0:
        return {}
    return {"p50": float(np.median(a)), "p90": float(np.percentile(a, 90)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max()), "n": int(a.size)}


IDLE = 0.1  # each job of the second replay follows this long asleep, the shortest gap between jobs in the cell [s]


def replay(directories: list[Path], repeat: int = 3, idle: float = IDLE) -> dict:
    """Whole-arm jobs of ``directories``: measured in the cell and replayed alone [ms], and every job's detail.

    Alone: back to back (the least of ``repeat``), then each once after ``idle`` [s] asleep.
    """
    recorded = [recorded_jobs(d) for d in directories]
    records = [r for rs in recorded for r in rs if r["job"].arm is not None and r["error"] is None]
    # the planner's waits: between any two jobs it ran, within one directory (one run)
    gaps = np.concatenate([np.diff([r["job"].context.requested for r in rs]) for rs in recorded] + [np.zeros(0)])
    run = auto_planner(load_or_warn(Settings().model)[0])
    for r in records[:3]:  # the first plans of a process load numba's kernels and the model's session
        run(r["job"])
    jobs = []
    for r in records:
        job = r["job"]
        ms = _cpu_ms(run, job, repeat)
        result = run(job)
        choice = result if isinstance(result, Choice) else None  # a move with alternatives: its chosen plan
        plan = choice.plan if choice is not None else result
        assert isinstance(plan, ArmPlan)
        jobs.append({
            "purpose": job.context.purpose, "moving": bool(np.linalg.norm(job.problem.start_velocity) > 1e-9),
            "cell_ms": r["compute"] * 1e3, "cell_cpu_ms": r["cpu"] * 1e3, "alone_cpu_ms": ms,
            "planner": plan.planner, "ok": result.ok,
            "candidates": [(c.detour, c.planner, c.verdict) for c in plan.candidates],
            "tool_us": {k: round(v) for k, v in plan.result.timings_us.items()},
            "alternatives": len(choice.alternatives) if choice is not None else 1,
            "judged": choice.judged if choice is not None else 1,
        })
    for r, j in zip(records, jobs, strict=True):
        time.sleep(idle)
        c0 = time.thread_time()
        run(r["job"])
        j["idle_cpu_ms"] = (time.thread_time() - c0) * 1e3
    return {
        "jobs": jobs,
        "cell": _stats([j["cell_ms"] for j in jobs]),
        "cell_cpu": _stats([j["cell_cpu_ms"] for j in jobs]),
        "alone_cpu": _stats([j["alone_cpu_ms"] for j in jobs]),
        "alone_cpu_moving": _stats([j["alone_cpu_ms"] for j in jobs if j["moving"]]),
        "idle_cpu": _stats([j["idle_cpu_ms"] for j in jobs]),
        "idle": idle,
        "cell_gap_p50": float(np.median(gaps)) if len(gaps) else float("nan"),  # between jobs in the cell [s]
    }


def _line(name: str, s: dict[str, float]) -> str:
    if not s:
        return f"{name}: none"
    return f"{name}: p50 {s['p50']:.1f}, p90 {s['p90']:.1f}, p99 {s['p99']:.1f}, max {s['max']:.1f} ms ({s['n']} jobs)"


def main(argv: list[str] | None = None) -> int:
    """Entry point: print the replay's figures and the slowest jobs."""
    p = argparse.ArgumentParser(prog="python -m bench.replay_plans", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dirs", nargs="+", type=Path, help="directories of recorded jobs (SPADER_PLAN_RECORD)")
    p.add_argument("--repeat", type=int, default=3, help="runs per job; the least CPU counts")
    p.add_argument("--top", type=int, default=8, help="the slowest jobs to describe")
    p.add_argument("--idle", type=float, default=IDLE, help="seconds asleep before each job of the second replay")
    a = p.parse_args(argv)
    out = replay(a.dirs, a.repeat, a.idle)
    print(f"jobs in the cell {out['cell_gap_p50']:.2f} s apart (median)")  # noqa: T201 - the command's output
    for name, key in (("in the cell, wall", "cell"), ("in the cell, CPU", "cell_cpu"), ("alone, CPU", "alone_cpu"),
                      ("alone, CPU, replans in motion", "alone_cpu_moving"),
                      (f"alone, CPU, each after {out['idle']:.2f} s asleep", "idle_cpu")):
        print(_line(name, out[key]))  # noqa: T201
    for j in sorted(out["jobs"], key=lambda j: -j["alone_cpu_ms"])[:a.top]:
        print(f"  {j['alone_cpu_ms']:6.1f} ms alone ({j['cell_ms']:.1f} in the cell): {j['purpose']}"  # noqa: T201
              f"{', in motion' if j['moving'] else ''}; {j['planner'] if j['ok'] else 'no plan'}; "
              f"{j['candidates']}; tool {j['tool_us']} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
