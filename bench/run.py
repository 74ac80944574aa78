"""`make bench`: measure, side by side in one run, and write docs/benchmarks.md.

Planning latency p50/p99 of the forced strategies on the public scenarios, search against
OMPL, the time law against Ruckig, the capsule distance kernel against python-fcl called pair
by pair on the same batch, the cell's reaction time with real processes (``bench.reaction``),
the throughput of each policy beside the production and the stress operator (``bench.collab``),
and production with the conveyor, pick and place, SPADER beside the stop-for-parts baseline (``bench.parts``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bench import collab, headline, labelling, oracle, parts, reach_stall, reaction
from bench.ompl_compare import compare_in_subprocess as compare_ompl
from bench.ruckig_compare import compare as compare_ruckig
from bench.soak import BEGIN as SOAK_BEGIN
from bench.soak import END as SOAK_END
from service.core.envelope import build_envelope
from service.core.geometry import capsule_capsule_distance
from service.core.grid import DEFAULT_GRID
from service.core.pipeline import PlanProblem, plan
from service.mlp import SHIPPED_MODEL, WaypointModel

SCENARIOS = Path(__file__).resolve().parents[1] / ".." / "shared" / "checks" / "plan_scenarios.jsonl"


def machine() -> str:
    cpu = "unknown cpu"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba
    import onnxruntime

    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}, "
            f"numba {numba.__version__}, onnxruntime {onnxruntime.__version__}, "
            f"{platform.system()} {platform.release()}")


def load_scenarios(path: Path) -> list[dict]:
    with path.open() as f:
        return [json.loads(line) for line in f if line.strip()]


def bench_planning(scenarios: list[dict], strategies: list[str], repeats: int, model=None) -> dict[str, dict]:
    problems = [PlanProblem(np.array(s["start"]), np.array(s["goal"]), build_envelope(s["human"])) for s in scenarios]
    plan(problems[0], "search")  # warm the lattice cache and imports
    out = {}
    for label in strategies:
        strategy, _, with_model = label.partition("+")
        proposer = model if with_model else None
        times, ok = [], 0
        for _ in range(repeats):
            for pr in tqdm(problems, desc=f"plan {label}", leave=False, disable=not sys.stderr.isatty()):
                t0 = time.perf_counter()
                r = plan(pr, strategy, proposer)
                times.append(time.perf_counter() - t0)
                ok += r.ok
        t = np.array(times) * 1e3
        out[label] = {"n": len(t), "ok": ok / repeats, "p50": float(np.percentile(t, 50)),
                         "p99": float(np.percentile(t, 99)), "max": float(t.max())}
    return out


def bench_distance(n_pairs: int, seed: int = 0) -> dict[str, float]:
    import fcl  # test-only oracle, installed with the dev extra

    rng = np.random.default_rng(seed)
    a1, b1, a2, b2 = (rng.uniform(0, 0.6, (n_pairs, 3)) for _ in range(4))
    r1, r2 = rng.uniform(0.02, 0.12, (2, n_pairs))
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        ours = capsule_capsule_distance(a1, b1, r1, a2, b2, r2)
        best = min(best, time.perf_counter() - t0)

    def obj(a, b, r):
        axis = b - a
        length = float(np.linalg.norm(axis))
        z = axis / length
        helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        rot = np.column_stack([x, np.cross(z, x), z])
        return fcl.CollisionObject(fcl.Capsule(float(r), length), fcl.Transform(rot, (a + b) / 2))

    objs = [(obj(a1[i], b1[i], r1[i]), obj(a2[i], b2[i], r2[i])) for i in range(n_pairs)]
    t0 = time.perf_counter()
    theirs = np.array([fcl.distance(o1, o2, fcl.DistanceRequest(), fcl.DistanceResult()) for o1, o2 in objs])
    t_fcl = time.perf_counter() - t0
    sep = ours > 1e-3
    return {"n": n_pairs, "ours_s": best, "fcl_s": t_fcl, "ratio": t_fcl / best,
            "max_abs_diff_m": float(np.abs(ours[sep] - theirs[sep]).max())}


def _kernel_row(name: str, seconds: float, n: int) -> str:
    return f"| {name} | {seconds * 1e3:.2f} | {n / seconds:,.0f} |"


def bench_onnx_threads(scenarios: list[dict], repeats: int = 2000) -> dict[int, float]:
    """Median single-request inference time [us] of the shipped model with 1 and 2 intra-op threads."""
    x = np.stack([DEFAULT_GRID.encode(np.array(s["start"]), np.array(s["goal"]), build_envelope(s["human"]), 0.05)
                  for s in scenarios]).astype(np.float32)
    out = {}
    for threads in (1, 2):
        model = WaypointModel.load(SHIPPED_MODEL, threads=threads)
        t = []
        for k in range(repeats):
            row = x[k % len(x)][None, :]
            t0 = time.perf_counter()
            model.scores(row)
            t.append(time.perf_counter() - t0)
        out[threads] = float(np.median(t) * 1e6)
    return out


def _ruckig_section(r: dict | None) -> list[str]:
    if r is None:
        return []
    goal = "met" if r["ratio_long_median"] <= 1.15 else "NOT met"
    return [
        "## Trajectory time against Ruckig",
        "",
        f"The {r['moves']} start-goal pairs of the public scenarios as straight rest-to-rest moves, nobody in the "
        "cell. Ruckig gets per-axis limits scaled along the direction of motion (so the Cartesian 0.25 m/s and "
        "0.5 m/s^2 hold) and, as its jerk limit, the peak jerk our own trajectory reaches. Our plans from rest "
        "use 92 % of the limits (headroom for replanning in motion).",
        "",
        "| measure | value |",
        "|---|---:|",
        f"| duration ours / Ruckig, median (all moves) | {r['ratio_median']:.3f} |",
        f"| duration ours / Ruckig, median (moves of 0.3 m and more) | {r['ratio_long_median']:.3f} |",
        f"| duration ours / Ruckig, worst | {r['ratio_max']:.3f} |",
        f"| computation, ours (via_points incl. limit fit), p50 [us] | {r['ours_us_p50']:.0f} |",
        f"| computation, Ruckig, p50 [us] | {r['ruckig_us_p50']:.0f} |",
        "",
        f"Goal (issue 5): within 15 % of Ruckig's time-optimal duration with continuous acceleration: **{goal}** "
        "on the median long move.",
        "",
    ]


def _ompl_section(r: dict | None) -> list[str]:
    if r is None:
        return []
    lines = [
        "## Planning against OMPL's RRTConnect",
        "",
        "The same public scenarios and the same validity checker (inside the box, at least 0.05 m from the default "
        "envelope). Geometric paths only: our lattice search with string pulling, and OMPL 1.7 RRTConnect with "
        "`simplifySolution` (3 seeds per scenario, motions checked every 1 mm, 1 s limit). Both paths are then "
        "checked exactly, segment by segment (`verified`).",
        "",
        "| planner | queries | solved | verified | mean length [m] | p50 [ms] | p99 [ms] |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name in ("search", "ompl RRTConnect"):
        x = r[name]
        lines.append(f"| {name} | {x['n']} | {x['ok']:.1%} | {x['valid']:.1%} | {x['mean_length_m']:.3f} | "
                     f"{x['p50_ms']:.1f} | {x['p99_ms']:.1f} |")
    ratio = r["search"]["p50_ms"] / r["ompl RRTConnect"]["p50_ms"]
    lines += [
        "",
        f"Median OMPL path length over ours on the same scenario: {r['length_ratio']:.3f}. Our search's p50 is "
        f"{ratio:.2f}x OMPL's. OMPL calls the Python validity checker once per state (thousands per query), which "
        "dominates its time; our search is compiled A*, with the distances of the nodes it reaches only.",
        "",
    ]
    return lines


def write_report(path: Path, planning: dict, distance: dict, threads: dict, n_scen: int, repeats: int,
                 reactions: list[dict] | None = None, peers: dict | None = None,
                 ompl: dict | None = None) -> str:
    lines = [
        "# Benchmarks",
        "",
        f"Measured by `make bench` (`.venv/bin/python -m bench.run`) on {time.strftime('%Y-%m-%d')}.",
        f"Machine: {machine()}.",
        "Absolute times drift on these shared machines; compare medians and ratios within one run.",
        "",
        "## Planning latency (in process, verification included)",
        "",
        f"{n_scen} public scenarios (`../shared/checks/plan_scenarios.jsonl`), each planned {repeats}x per "
        "strategy with the strategy forced. `ok` is the share planned and verified.",
        "",
        "| strategy | plans | ok | p50 [ms] | p99 [ms] | max [ms] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, r in planning.items():
        lines.append(f"| {name} | {r['n']} | {r['ok'] / n_scen:.1%} | {r['p50']:.2f} | {r['p99']:.2f} | "
                     f"{r['max']:.2f} |")
    goal = "met" if planning.get("search", {}).get("p99", 1e9) < 50 else "NOT met"
    mlp = planning.get("mlp+model", {})
    mlp_goal = "met" if mlp.get("p99", 1e9) <= 2.0 and mlp.get("p99", 1e9) < planning["search"]["p99"] else "NOT met"
    lines += [
        "",
        "`mlp+model` is the learned planner forced (no fallback), `auto+model` is direct, then mlp, then search;",
        "both with the shipped `service/resources/waypoints.onnx`.",
        "",
        f"Goal: search-planned p99 under 50 ms: **{goal}**. Goal: mlp p99 at most 2 ms and below search's: "
        f"**{mlp_goal}**.",
        "",
        "ONNX session threads (median single-request inference of the shipped model): "
        + ", ".join(f"{k} intra-op thread(s) {v:.1f} us" for k, v in threads.items())
        + "; the service uses 1.",
        "",
        "## Capsule distance kernel against python-fcl",
        "",
        f"{distance['n']} random capsule pairs in the cell; ours is one broadcasting call (a numba generalised "
        "ufunc) over the batch (best of 5), python-fcl is `fcl.distance` called pair by pair on prebuilt objects.",
        "",
        "| kernel | total [ms] | pairs/s |",
        "|---|---:|---:|",
        _kernel_row("service.core.geometry (batch)", distance["ours_s"], distance["n"]),
        _kernel_row("python-fcl (pair by pair)", distance["fcl_s"], distance["n"]),
        "",
        f"Ratio: ours is **{distance['ratio']:.1f}x** python-fcl (goal: at least 10x); largest difference on "
        f"separated pairs {distance['max_abs_diff_m']:.2e} m.",
        "",
        *_ompl_section(ompl),
        *_ruckig_section(peers),
        *(reaction.section(reactions) if reactions else []),
    ]
    text = "\n".join(lines)
    old = path.read_text() if path.exists() else ""
    if SOAK_BEGIN in old and SOAK_END in old:  # the soak section is written by `make soak`: keep it
        text = text.rstrip("\n") + "\n\n" + old[old.index(SOAK_BEGIN):old.index(SOAK_END) + len(SOAK_END)] + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("docs/benchmarks.md"))
    ap.add_argument("--scenarios", type=Path, default=SCENARIOS)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--pairs", type=int, default=20000)
    ap.add_argument("--reaction-steps", type=int, default=60, help="human steps per configuration (0: skip)")
    ap.add_argument("--reaction-probes", type=int, default=100, help="update-to-tag samples per configuration")
    ap.add_argument("--collab-seconds", type=float, default=collab.COLLAB_SECONDS,
                    help="length of each collaborative run (0: skip the collaborative-throughput section)")
    ap.add_argument("--label-samples", type=int, default=labelling.SAMPLES,
                    help="samples labelled at each worker count on Ray (0: skip the labelling section)")
    ap.add_argument("--parts-seconds", type=float, default=parts.PARTS_SECONDS,
                    help="length of each production run with parts (0: skip the parts section)")
    a = ap.parse_args(argv)
    if not a.scenarios.exists():
        print(f"scenario file {a.scenarios} not found", file=sys.stderr)
        return 1
    scen = load_scenarios(a.scenarios)
    model = WaypointModel.load(SHIPPED_MODEL)
    planning = bench_planning(scen, ["direct", "search", "mlp+model", "auto", "auto+model"], a.repeats, model)
    threads = bench_onnx_threads(scen)
    ompl = compare_ompl(a.scenarios)
    peers = compare_ruckig([(np.array(x["start"]), np.array(x["goal"])) for x in scen])
    reactions = reaction.measure(a.reaction_probes, a.reaction_steps) if a.reaction_steps > 0 else None
    distance = bench_distance(a.pairs)
    print(write_report(a.out, planning, distance, threads, len(scen), a.repeats, reactions, peers,
                              ompl))
    if a.collab_seconds > 0:  # the cell with an operator at work, every policy side by side (bench.collab)
        results, latency = collab.measure(a.collab_seconds)
        summ = collab.summary(results)
        collab.plots(results, summ, a.out.parent / "img")
        lines = collab.section(results, summ, a.collab_seconds, "img", latency)
        collab.write_section(a.out, lines)
        print("\n".join(lines))
        floor = reach_stall.Floor.from_collab(results.get("production", {}))  # what no choice wins back
        lines = reach_stall.section(reach_stall.measure(a.collab_seconds, floor=floor), a.collab_seconds, floor)
        reach_stall.write_section(a.out, lines)
        print("\n".join(lines))
        lines = oracle.section(oracle.measure(a.collab_seconds, floor=floor), a.collab_seconds, floor)  # knowing him
        oracle.write_section(a.out, lines)
        print("\n".join(lines))
    if a.parts_seconds > 0:  # production with the conveyor, pick and place, beside the baseline (bench.parts)
        lines = parts.section(parts.measure(a.parts_seconds), a.parts_seconds)
        parts.write_section(a.out, lines)
        print("\n".join(lines))
    if a.label_samples > 0:  # labelling on Ray at 1 and 2 workers, and the projection (bench.labelling)
        lines = labelling.section(labelling.measure(a.label_samples), a.label_samples)
        labelling.write_section(a.out, lines)
        print("\n".join(lines))
    headline.write(a.out.parent.parent / "README.md")  # the README's headline table, from these runs
    return 0


if __name__ == "__main__":
    sys.exit(main())
