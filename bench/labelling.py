"""Labelling on Ray (issue 37): the throughput at 1 and 2 workers here, and what 10M samples on 64 cores would take.

The same labelling (``models.labelling.label``, the default layout, one seed) at each worker count,
into a fresh directory each, one after the other: its samples a second over the labelling (Ray's
start and each worker's imports included, as a user sees it), each task's own time and the
driver's time per task (taking the result, writing the chunk). The data sets' sha256 must agree.
The projection for ``PROJECT_SAMPLES`` on ``PROJECT_CORES`` cores: the tasks' work spread over the
cores, and the driver's handling of every task in series; the larger is the limit.

    python -m bench.labelling [--samples 16384] [--doc docs/benchmarks.md]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import tempfile
from pathlib import Path

from bench.doc import write_between
from models.labelling import CHUNK, label
from service.layout import DEFAULT_LAYOUT

SAMPLES = 16_384  # per worker count [-]
WORKERS = (1, 2)
PROJECT_SAMPLES = 10_000_000
PROJECT_CORES = 64
BEGIN, END = "<!-- labelling:begin -->", "<!-- labelling:end -->"


def measure(samples: int = SAMPLES, workers: tuple[int, ...] = WORKERS, seed: int = 7) -> list[dict]:
    """One labelling per worker count; each run's card."""
    cards = []
    root = Path(tempfile.mkdtemp(prefix="spader-label-"))
    try:
        for w in workers:
            cards.append(label(DEFAULT_LAYOUT, root / f"w{w}", samples, seed, workers=w, progress=False))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return cards


def projection(card: dict, samples: int = PROJECT_SAMPLES, cores: int = PROJECT_CORES) -> dict:
    """The time for ``samples`` on ``cores`` from one run's per-task cost and driver time [s], and its limit."""
    tasks = -(-samples // card["chunk"])
    work = tasks * card["task_seconds_median"] / cores
    driver = tasks * card["driver_seconds_per_task"]
    return {"tasks": tasks, "work_s": work, "driver_s": driver, "total_s": max(work, driver),
            "limit": "the driver, writing each chunk in series" if driver > work else "the cores' labelling work"}


def section(cards: list[dict], samples: int) -> list[str]:
    """The markdown section."""
    one = cards[0]
    lines = [BEGIN, "", "## Labelling on Ray (issue 37)", "",
             f"`python -m bench.labelling`: {samples} samples of the default layout, seed {one['seed']}, chunks of "
             f"{CHUNK}, at each worker count on this machine ({platform.machine()}, {os.cpu_count()} cores), one "
             "after the other. Samples a second over the labelling (Ray's start and each worker's imports "
             "included); a task's own time (median); the driver's time per task (taking its result, writing its "
             "chunk).", "",
             "| workers | samples / s | × 1 worker | task [s] (median) | driver per task [ms] | dataset sha256 |",
             "|---:|---:|---:|---:|---:|---|"]
    for c in cards:
        lines.append(f"| {c['workers']} | {c['samples_per_second']:.0f} | "
                     f"{c['samples_per_second'] / one['samples_per_second']:.2f} | {c['task_seconds_median']:.3f} | "
                     f"{c['driver_seconds_per_task'] * 1e3:.1f} | `{c['sha256'][:16]}` |")
    same = len({c["sha256"] for c in cards}) == 1
    lines += ["", f"The same data set bytes at every worker count: **{'yes' if same else 'NO'}**."]
    p = projection(cards[-1])
    lines += ["", f"Projected for {PROJECT_SAMPLES:,} samples on {PROJECT_CORES} cores ({p['tasks']:,} tasks): the "
              f"labelling work {p['work_s'] / 60:.1f} min spread over the cores, the driver's handling "
              f"{p['driver_s'] / 60:.1f} min in series: about {p['total_s'] / 60:.0f} min, limited by "
              f"{p['limit']} (larger chunks, or the workers writing their own chunks to shared storage, lift it).",
              "", END]
    return lines


def write_section(doc: Path, lines: list[str]) -> None:
    """Put the section into ``doc`` between its markers (appended when it has none)."""
    write_between(doc, BEGIN, END, "\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=SAMPLES)
    ap.add_argument("--doc", type=Path, help="write the section into this markdown file")
    args = ap.parse_args(argv)
    lines = section(measure(args.samples), args.samples)
    if args.doc is not None:
        write_section(args.doc, lines)
    print("\n".join(lines))  # noqa: T201
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
