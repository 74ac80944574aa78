"""`spader commission`: a new cell's waypoint model in one command: labelled, trained, validated, carded.

    spader commission cell.toml --out DIR [--samples N] [--seed S] [--workers W] [--ray-address ADDR]

1. **Label** a data set for the layout with the search oracle (``models.labelling``: Ray tasks,
   the same bytes for a seed whatever the workers, a killed run resumed, no chunk labelled twice)
   into ``DIR/data``.
2. **Train** the network for the layout's grid (``models.train``) and export ``DIR/waypoints.onnx``,
   carrying the layout's fingerprint. For the shipped cell's grid it is the waypoint-set network
   (the shipped model's structure); for another, the MLP of ``--hidden`` (its size grows linearly
   with the cells: 3n inputs and n outputs around fixed hidden layers). A finished training of the
   same data set and settings is not run again.
3. **Validate** it on the held-out split (the training's report) and on ``--scenarios`` requests
   of the public check's kind drawn for the layout with a seed the training never saw
   (``models.validation``, as Ray tasks): the model alone, auto, and every ok answer checked from
   its samples (unsafe: 0 is the goal). Single-request inference is timed (median and p99).
4. **Card** ``DIR/model-card.md`` and ``DIR/commissioning.json``: those figures, and the record of
   the layout's safety settings (the PLC's guard box and speed cap, a_s, the clearances, the
   human speed) as the service will run them.

``spader plan --cell cell.toml --model DIR/waypoints.onnx`` then plans in that layout.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

from service.layout import DEFAULT_LAYOUT, CellLayout, LayoutError
from service.layout import load as load_layout

from . import train, validation
from .labelling import CHUNK, label
from .waypoint_sets import NAME as SETS_NAME

DEFAULT_HIDDEN = "512,512"  # the MLP for a layout other than the shipped cell's [-]
SCENARIO_SEED_OFFSET = 1_000_003  # the drawn scenarios' seed is the data set's plus this: a stream training never saw
LATENCY_REPEATS = 2000  # single-request inferences timed [-]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def structure_for(layout: CellLayout, hidden: str | None) -> tuple[str, list[str]]:
    """The structure trained for ``layout`` and ``spader train``'s arguments for it."""
    if hidden is None and layout.fingerprint == DEFAULT_LAYOUT.fingerprint:
        return SETS_NAME, ["--only", "--sets"]
    h = hidden or DEFAULT_HIDDEN
    return h.replace(",", "-"), ["--only", "--hidden", h]


def inference_us(path: Path, x: np.ndarray, repeats: int = LATENCY_REPEATS) -> dict:
    """Median and p99 [us] of one single-request onnxruntime inference of ``path`` on one thread."""
    t = train.onnx_latencies_us(path, x, repeats)
    return {"p50": round(float(np.median(t)), 1), "p99": round(float(np.percentile(t, 99)), 1)}


def record(layout: CellLayout, layout_file: Path | None) -> dict:
    """The commissioning record of the layout's safety settings, as the service runs them (its settings)."""
    from service.core.envelope import DEFAULT_CLEARANCE
    from service.core.trajectory import MAX_SPEED_CAP
    from service.settings import Settings

    s = Settings()
    plc = layout.plc
    return {
        "layout_file": None if layout_file is None else str(layout_file),
        "layout_sha256": None if layout_file is None else _sha256(layout_file),
        "layout_fingerprint": layout.fingerprint,
        "workspace": {"lower_m": list(layout.workspace.lower), "upper_m": list(layout.workspace.upper),
                      "cell_m": layout.workspace.cell, "grid": list(layout.grid.shape),
                      "cells_out_of_reach": len(layout.grid.blocked)},
        "robot_base_m": list(layout.robot.base),
        "plc_guard": None if plc is None else {"box_lower_m": list(plc.box_lower), "box_upper_m": list(plc.box_upper),
                                               "speed_cap_m_s": plc.speed_cap},
        "planner_speed_cap_m_s": MAX_SPEED_CAP,
        "stop_deceleration_a_s_m_s2": s.ssm_stop_deceleration,
        "planning_clearance_m": DEFAULT_CLEARANCE,
        "cell_clearance_m": round(s.clearance, 6), "stop_distance_m": round(s.stop_distance, 6),
        "part_clearance_m": s.part_clearance,
        "human_speed_m_s": s.ssm_human_speed, "intrusion_c_m": s.ssm_intrusion,
        "robot_uncertainty_z_r_m": s.ssm_robot_uncertainty, "sensing_uncertainty_m": s.sensing_uncertainty,
        "fixtures": [f.model_dump() for f in layout.fixtures],
    }


def _train(layout_file: Path | None, data: Path, out: Path, ship: Path, args_train: list[str], seed: int,
           epochs: int, patience: int, eval_limit: int) -> dict:
    """``spader train`` for the layout, unless ``out`` holds a finished one of the same data and settings."""
    settings = {"data_sha256": _sha256(data), "args": args_train, "seed": seed, "epochs": epochs,
                "patience": patience, "eval_limit": eval_limit}
    done = out / "commission-train.json"
    before = json.loads(done.read_text()) if done.is_file() else {}
    if ship.is_file() and before.get("settings") == settings:
        return json.loads((out / "report.json").read_text()) | {"seconds": before["seconds"]}
    began = time.perf_counter()
    argv = ["--data", str(data), "--out", str(out), "--ship", str(ship), "--seed", str(seed), "--epochs",
            str(epochs), "--patience", str(patience), "--eval-limit", str(eval_limit), *args_train]
    if layout_file is not None:
        argv += ["--cell", str(layout_file)]
    p = argparse.ArgumentParser()
    train.add_arguments(p)
    train.run(p.parse_args(argv))
    seconds = round(time.perf_counter() - began, 1)
    done.write_text(json.dumps({"settings": settings, "seconds": seconds}) + "\n")
    return json.loads((out / "report.json").read_text()) | {"seconds": seconds}


def commission(layout_file: Path | None, out: Path, samples: int, seed: int, workers: int, address: str | None,
               hidden: str | None, epochs: int, patience: int, scenarios: int, eval_limit: int,
               progress: bool = True) -> dict:
    """Label, train, validate and card the model of the layout in ``layout_file`` (None: the shipped cell)."""
    layout = load_layout(layout_file) if layout_file is not None else DEFAULT_LAYOUT
    out.mkdir(parents=True, exist_ok=True)
    began = time.perf_counter()
    data = label(layout, out / "data", samples, seed, workers, address, CHUNK, progress)
    labelled = time.perf_counter()
    structure, args_train = structure_for(layout, hidden)
    ship = out / "waypoints.onnx"
    report = _train(layout_file, out / "data" / "dataset.npz", out / "train", ship, args_train, seed, epochs,
                    patience, eval_limit)
    trained = time.perf_counter()
    scenario_seed = seed + SCENARIO_SEED_OFFSET
    outcomes = validation.evaluate(layout, ship, scenarios, scenario_seed, workers, address, progress=progress)
    drawn = validation.summary(outcomes)
    x = np.load(out / "data" / "dataset.npz")["inputs"][:LATENCY_REPEATS]
    row = next(r for r in report["rows"] if r["structure"] == report["chosen"])
    result = {
        "layout": layout.fingerprint, "structure": structure, "model": str(ship), "model_sha256": _sha256(ship),
        "model_bytes": ship.stat().st_size, "parameters": row["parameters"],
        "data": {k: data[k] for k in ("samples", "seed", "sha256", "labelled", "resumed_from", "samples_per_second",
                                      "seconds_labelling_all_runs")},
        "held_out": {"samples": report["samples"]["test"], "r": row["r"], "mse": row["mse"],
                     "cell_hit": row["hit_rate"],
                     "first_choice_validity": row["first_choice_validity"], "mlp_success": row["mlp_success"],
                     "planned": row["evaluated"], "length_vs_search": row["length_vs_search"]},
        "drawn": {"seed": scenario_seed, **drawn},
        "inference_us": inference_us(ship, x),
        # what the model cost, over the runs that made it (a rerun's own time is in "this_run")
        "seconds": {"labelling": data["seconds_labelling_all_runs"], "training": report["seconds"],
                    "validation": round(time.perf_counter() - trained, 1)},
        "this_run": {"labelling_and_assembly": round(labelled - began, 1), "training": round(trained - labelled, 1)},
        "record": record(layout, layout_file),
    }
    (out / "commissioning.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "validation.jsonl").write_text("".join(json.dumps(o) + "\n" for o in outcomes))
    (out / "model-card.md").write_text(card(result, layout_file))
    return result


def card(r: dict, layout_file: Path | None) -> str:
    """The model card of a commissioning: its figures and the record of the layout's safety settings."""
    h, d, rec = r["held_out"], r["drawn"], r["record"]
    w = rec["workspace"]
    cell = str(layout_file) if layout_file is not None else "the shipped cell"
    plc = rec["plc_guard"]
    lines = [
        f"# Model card: `{Path(r['model']).name}` for {cell}",
        "",
        f"Commissioned by `spader commission` (layout fingerprint `{r['layout']}`).",
        "",
        "## The cell",
        "",
        f"- Workspace {w['lower_m']} .. {w['upper_m']} m, cells of {w['cell_m']} m: the grid is "
        f"{'x'.join(map(str, w['grid']))}, {w['cells_out_of_reach']} of its cells out of the arm's reach (blocked).",
        f"- Robot base {rec['robot_base_m']} m.",
        "",
        "## The network",
        "",
        f"- Structure `{r['structure']}`, {r['parameters']:,} parameters, {r['model_bytes'] / 1e6:.2f} MB "
        f"(sha256 `{r['model_sha256'][:16]}`).",
        f"- Single-request inference on one thread: median {r['inference_us']['p50']:.0f} us, "
        f"p99 {r['inference_us']['p99']:.0f} us.",
        "",
        "## Data",
        "",
        f"- {r['data']['samples']:,} samples, seed {r['data']['seed']}, sha256 `{r['data']['sha256'][:16]}` "
        f"({r['data']['labelled']} chunks labelled in this run, {r['data']['resumed_from']} resumed).",
        "",
        "## Figures",
        "",
        f"Held-out split ({h['samples']:,} samples; the planner metrics on the first {h['planned']:,}):",
        f"- R {h['r']:.4f}, MSE {h['mse']:.5f}, cell hit {h['cell_hit']:.1%}, first-choice validity "
        f"{h['first_choice_validity']:.1%}, mlp success {h['mlp_success']:.1%}, length / search "
        f"{h['length_vs_search']:.3f}.",
        "",
        f"{d['scenarios']:,} scenarios drawn for the layout (seed {d['seed']}, never seen in training), each answer "
        "checked from its samples:",
        f"- the model alone (`mlp` forced): **{d['mlp_alone_success']:.1%}**; auto: **{d['auto_success']:.1%}**; "
        f"unsafe answers: **{d['unsafe']}**. Each scenario is drawn solvable by the search planner, auto's last "
        "resort, so auto's figure checks the chain; the model alone is the model's measure.",
        f"- plan time in the validation's Ray workers (beside Ray's own processes, on the machine's cores; not the "
        f"service's figure, which `make bench` measures): the model alone p50 {d['mlp_ms_p50']:.2f} ms, p99 "
        f"{d['mlp_ms_p99']:.2f} ms; auto p50 {d['auto_ms_p50']:.2f} ms, p99 {d['auto_ms_p99']:.2f} ms.",
        "",
        f"Time on this machine: labelling {_seconds(r['seconds']['labelling'])}, training "
        f"{_seconds(r['seconds']['training'])}, validation {_seconds(r['seconds']['validation'])}.",
        "",
        "## Commissioning record: the safety settings this cell runs with",
        "",
        "| setting | value |",
        "|---|---|",
        f"| the PLC's guard box | {plc['box_lower_m']} .. {plc['box_upper_m']} m |" if plc else
        "| the PLC's guard box | (no [plc] section: `spader plc --cell` refuses this layout) |",
        f"| the PLC's speed cap | {plc['speed_cap_m_s']} m/s |" if plc else "| the PLC's speed cap | - |",
        f"| the planner's speed cap | {rec['planner_speed_cap_m_s']} m/s |",
        f"| stopping deceleration a_s | {rec['stop_deceleration_a_s_m_s2']} m/s^2 (the integrator's, "
        "SPADER_SSM_STOP_DECELERATION) |",
        f"| planning clearance | {rec['planning_clearance_m']} m |",
        f"| the cell's clearance / stop distance | {rec['cell_clearance_m']} / {rec['stop_distance_m']} m |",
        f"| part clearance | {rec['part_clearance_m']} m |",
        f"| human speed (ISO 13855) | {rec['human_speed_m_s']} |",
        f"| intrusion C / Z_r / sensing | {rec['intrusion_c_m']} / {rec['robot_uncertainty_z_r_m']} / "
        f"{rec['sensing_uncertainty_m']} m |",
        "",
        "Every plan is verified by the core before it reaches the robot; the model only proposes waypoints.",
        "",
    ]
    return "\n".join(lines)


def _seconds(s: float | None) -> str:
    return "not recorded (by a run before this was kept)" if s is None else f"{s:.0f} s"


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """Arguments of ``spader commission``."""
    ap.description = __doc__
    ap.formatter_class = argparse.RawDescriptionHelpFormatter
    ap.add_argument("cell", nargs="?", type=Path, help="the cell's layout file (TOML; default: the shipped cell)")
    ap.add_argument("--out", type=Path, required=True, help="the commissioning's directory")
    ap.add_argument("--samples", type=int, default=200_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=None, help="Ray workers on this machine (default: its cores)")
    ap.add_argument("--ray-address", help="an existing Ray cluster for labelling and validation")
    ap.add_argument("--hidden", help=f"the MLP's hidden layers (default: the set network for the shipped cell's "
                    f"grid, {DEFAULT_HIDDEN} for another)")
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--patience", type=int, default=5)
    ap.add_argument("--scenarios", type=int, default=1000, help="scenarios drawn for the layout to validate on")
    ap.add_argument("--eval-limit", type=int, default=1000, help="held-out samples planned for the report")
    ap.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    """``spader commission``: 2 on a bad argument or layout (named), 0 when the model and its card are written."""
    import os

    if args.samples < 20 or args.scenarios < 1 or args.epochs < 1 or (args.workers is not None and args.workers < 1):
        sys.stderr.write("spader commission: --samples must be at least 20, --scenarios, --epochs and --workers at "
                         "least 1\n")
        return 2
    try:
        r = commission(args.cell, args.out, args.samples, args.seed, args.workers or os.cpu_count() or 1,
                       args.ray_address, args.hidden, args.epochs, args.patience, args.scenarios, args.eval_limit,
                       progress=not args.no_progress)
    except (LayoutError, ValueError) as exc:
        sys.stderr.write(f"spader commission: {exc}\n")
        return 2
    d = r["drawn"]
    sys.stdout.write(f"commissioned {args.out / 'waypoints.onnx'}: held-out R {r['held_out']['r']:.4f}; "
                     f"{d['scenarios']} drawn scenarios: mlp alone {d['mlp_alone_success']:.1%}, auto "
                     f"{d['auto_success']:.1%}, unsafe {d['unsafe']}; card {args.out / 'model-card.md'}\n")
    return 0
