"""`spader dataset`: operator configurations labelled with the fewest verified waypoint cells.

Each sample is an operator pose (``models.operator``), a start and a goal in free space
(cell centres or arbitrary points), the network input of paper Fig. 3 and the target of
Fig. 4. The label is ``service.core.cellpath.grid_path`` of the input grid (fewest waypoint
cells, then shortest, deterministic ties), a function of what the network reads; it is kept
only if the core realises it as a verified trajectory on the continuous scene.
Half the draws whose direct path is clear are dropped (``DIRECT_KEEP``) so that blocked
configurations make up a good share of the data. Sample ``i`` draws from
``default_rng([seed, i])``, so the data set is the same for any ``--jobs``.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from service.core.cellpath import MAX_LABEL_WAYPOINTS, centres, grid_path
from service.core.envelope import DEFAULT_CLEARANCE, build_envelope
from service.core.grid import DEFAULT_GRID, Grid
from service.core.pipeline import PlanProblem, realise

from .operator import sample_operator

GENERATOR_VERSION = "2"
CENTRE_SHARE = 0.7  # share of starts and goals placed on cell centres [-]
MIN_MOVE = 0.1  # shortest start-goal distance sampled [m]
MAX_TRIES = 200  # draws per sample before giving up [-]
PAPER_SIZE = 664  # the paper's data set size
DIRECT_KEEP = 0.5  # share of direct (no-waypoint) draws kept, so blocked cases are not rare [-]


@dataclass(frozen=True)
class Sample:
    """One labelled configuration (SI units); ``cells`` are 1-based waypoint cells in path order."""

    start: list[float]
    goal: list[float]
    human: dict[str, list[float]]
    cells: list[tuple[int, int, int]]
    length: float
    rejected: dict[str, int]


def _point(rng: np.random.Generator, grid: Grid) -> np.ndarray:
    if rng.random() < CENTRE_SHARE:
        ijk = tuple(int(rng.integers(1, n + 1)) for n in grid.shape)
        return grid.centre(ijk)  # type: ignore[arg-type]
    return rng.uniform(grid.box_lo, grid.box_hi)


def make_sample(seed: int, index: int, grid: Grid = DEFAULT_GRID, clearance: float = DEFAULT_CLEARANCE) -> Sample:
    """Sample ``index`` of the data set of ``seed``: drawn until it is labelled and verified."""
    rng = np.random.default_rng([seed, index])
    rejected: Counter[str] = Counter()
    blocked = grid.blocked_mask
    for _ in range(MAX_TRIES):
        human = sample_operator(rng, grid)
        env = build_envelope(human)
        start, goal = _point(rng, grid), _point(rng, grid)
        if np.linalg.norm(goal - start) < MIN_MOVE or grid.cell_of(start) == grid.cell_of(goal):
            rejected["too_short"] += 1  # the encoding needs start and goal in different cells
            continue
        if grid.blocked and (blocked[grid.flat_index(grid.cell_of(start))] or
                             blocked[grid.flat_index(grid.cell_of(goal))]):
            rejected["out_of_reach"] += 1  # a layout's cell whose centre the arm cannot reach
            continue
        if float(env.distance(start)) < clearance or float(env.distance(goal)) < clearance:
            rejected["end_in_envelope"] += 1
            continue
        path = grid_path(grid.encode(start, goal, env, clearance), grid)
        if path is None:
            rejected["no_cell_path"] += 1
            continue
        if not path.cells and rng.random() >= DIRECT_KEEP:
            rejected["direct_thinned"] += 1
            continue
        if realise(PlanProblem(start, goal, env, clearance, grid=grid), centres(grid, path)) is None:
            rejected["not_verified"] += 1
            continue
        return Sample(start.tolist(), goal.tolist(), human, list(path.cells), path.length, dict(rejected))
    raise RuntimeError(f"sample {index}: no labelled configuration in {MAX_TRIES} draws")


def _chunk(args: tuple[int, int, int]) -> list[Sample]:
    seed, lo, hi = args
    return [make_sample(seed, i) for i in range(lo, hi)]


def generate(n: int, seed: int, jobs: int = 1, progress: bool = True) -> list[Sample]:
    """``n`` samples of the data set of ``seed``, on ``jobs`` processes (same result for any jobs)."""
    step = 50
    chunks = [(seed, lo, min(lo + step, n)) for lo in range(0, n, step)]
    out: list[Sample] = []
    bar = tqdm(total=n, desc="labelling", unit="sample", disable=not progress)
    if jobs <= 1:
        for c in chunks:
            out.extend(_chunk(c))
            bar.update(c[2] - c[1])
    else:
        with ProcessPoolExecutor(jobs) as pool:
            for part in pool.map(_chunk, chunks):
                out.extend(part)
                bar.update(len(part))
    bar.close()
    return out


def to_arrays(samples: list[Sample], grid: Grid = DEFAULT_GRID, clearance: float = DEFAULT_CLEARANCE) -> dict:
    """Network inputs and targets (float32) and the raw scenarios, for ``np.savez``."""
    x = np.empty((len(samples), grid.size), np.float32)
    y = np.empty((len(samples), grid.size), np.float32)
    cells = np.zeros((len(samples), MAX_LABEL_WAYPOINTS, 3), np.int8)
    for k, s in enumerate(samples):
        env = build_envelope(s.human)
        x[k] = grid.encode(np.array(s.start), np.array(s.goal), env, clearance)
        y[k] = grid.encode_waypoints(s.cells)
        for m, c in enumerate(s.cells):
            cells[k, m] = c
    return {
        "inputs": x,
        "targets": y,
        "start": np.array([s.start for s in samples]),
        "goal": np.array([s.goal for s in samples]),
        "head": np.array([s.human["head"] for s in samples]),
        "left_wrist": np.array([s.human["left_wrist"] for s in samples]),
        "right_wrist": np.array([s.human["right_wrist"] for s in samples]),
        "cells": cells,
        "n_waypoints": np.array([len(s.cells) for s in samples], np.int8),
        "label_length": np.array([s.length for s in samples]),
    }


def scenarios(data: dict) -> list[dict]:
    """The raw scenarios of a loaded data set, as plan requests (for re-verification)."""
    return [
        {"start": data["start"][k].tolist(), "goal": data["goal"][k].tolist(),
         "human": {n: data[n][k].tolist() for n in ("head", "left_wrist", "right_wrist")}}
        for k in range(len(data["start"]))
    ]


def card(samples: list[Sample], seed: int, seconds: float) -> dict:
    """The data set card: counts, waypoint histogram, blocked share, rejections, seed, version."""
    hist = Counter(len(s.cells) for s in samples)
    rejected: Counter[str] = Counter()
    for s in samples:
        rejected.update(s.rejected)
    return {
        "generator_version": GENERATOR_VERSION,
        "seed": seed,
        "samples": len(samples),
        "waypoint_histogram": {str(k): hist[k] for k in sorted(hist)},
        "direct_blocked_share": sum(v for k, v in hist.items() if k > 0) / max(len(samples), 1),
        "rejected_draws": dict(sorted(rejected.items())),
        "grid": {"shape": list(DEFAULT_GRID.shape), "pitch_m": DEFAULT_GRID.pitch},
        "clearance_m": DEFAULT_CLEARANCE,
        "seconds": round(seconds, 1),
    }


def write(path: Path, samples: list[Sample], seed: int, seconds: float) -> dict:
    """Write ``path`` (.npz) and its card (``path`` with ``.card.json``); returns the card."""
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **to_arrays(samples))
    c = card(samples, seed, seconds)
    path.with_suffix(".card.json").write_text(json.dumps(c, indent=2) + "\n")
    return c


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``spader dataset``."""
    p.add_argument("--out", type=Path, default=Path("out/dataset.npz"), help="output .npz (card beside it)")
    p.add_argument("--samples", type=int, default=20000, help="number of samples (default 20000)")
    p.add_argument("--paper", action="store_true", help=f"the paper's size, {PAPER_SIZE} samples")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--jobs", type=int, default=1, help="worker processes")


def run(args: argparse.Namespace) -> int:
    """``spader dataset``."""
    n = PAPER_SIZE if args.paper else args.samples
    if n < 1:
        raise SystemExit("--samples: must be at least 1")
    t0 = time.perf_counter()
    samples = generate(n, args.seed, args.jobs)
    c = write(args.out, samples, args.seed, time.perf_counter() - t0)
    print(json.dumps(c, indent=2))  # noqa: T201 - the command's output
    return 0
