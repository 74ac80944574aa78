"""`spader label`: a layout's labelled data set, on Ray: the same bytes for a seed, a killed run resumed.

Labelling is the time-consuming part of commissioning a cell (the paper's one drawback: 1M
samples took 22 min here). Its samples are independent (sample ``i`` draws from
``default_rng([seed, i])``: ``models.dataset.make_sample``), so it scales out: each chunk of
``--chunk`` indices is a Ray task, run by ``--workers`` processes on this machine (``ray.init()``
with no cluster) or by an existing cluster (``--ray-address``). The driver writes each chunk's
labels to ``OUT/chunks/NNNNNNN.json`` as it comes back, atomically; a rerun with the same
arguments skips the chunks written, so a killed run resumes and no finished chunk is labelled
twice (a chunk under way when it was killed is labelled again). A rerun with another ``--samples``
keeps them too (sample ``i`` is the same whatever the size): a data set grows without relabelling,
and a smaller one is a prefix of the larger. ``OUT/dataset.npz`` is then
assembled from the chunks in index order, with fixed archive timestamps: the same bytes for a
layout and a seed, whatever the number of workers. Its card (``OUT/dataset.card.json``) gives the
layout's fingerprint, the counts and the throughput.

    spader label cell.toml --out DIR [--samples N] [--seed S] [--workers W] [--ray-address ADDR]
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import socket
import sys
import time
import zipfile
from dataclasses import asdict
from pathlib import Path

import numpy as np
from tqdm import tqdm

from service.layout import DEFAULT_LAYOUT, CellLayout, LayoutError
from service.layout import load as load_layout

from .dataset import GENERATOR_VERSION, Sample, make_sample, to_arrays

CHUNK = 256  # samples a task labels [-]: about 0.7 s of work here, against Ray's ~1 ms a task
ARCHIVE_TIME = (1980, 1, 1, 0, 0, 0)  # the data set's zip entries' timestamp: its bytes do not depend on when

_LAYOUTS: dict[str, CellLayout] = {}  # a worker's layouts, by fingerprint: the reach check once per process


def label_chunk(layout_json: str, seed: int, begin: int, end: int) -> tuple[list[dict], float]:
    """The samples ``begin`` .. ``end`` - 1 of ``seed`` in the layout (its JSON), as dicts, and their seconds.

    A Ray task's body: the layout's grid (and its reach check) made once per worker process.
    """
    t0 = time.perf_counter()
    layout = CellLayout.model_validate_json(layout_json)
    layout = _LAYOUTS.setdefault(layout.fingerprint, layout)
    rows = [asdict(make_sample(seed, i, layout.grid)) for i in range(begin, end)]
    return rows, time.perf_counter() - t0


def _sample(d: dict) -> Sample:
    """A sample from its chunk file's dict."""
    return Sample(**{**d, "cells": [tuple(c) for c in d["cells"]]})


def _same_labelling(before: dict, now: dict) -> bool:
    """True when a directory's chunks were labelled as ``now`` would label them (the data set's size aside)."""
    return all(before.get(k) == v for k, v in now.items() if k != "generator" or "generator" in before)


def chunk_path(out: Path, k: int) -> Path:
    """The file of chunk ``k``."""
    return out / "chunks" / f"{k:07d}.json"


def _write_atomic(path: Path, data: str | bytes) -> None:
    """``path`` holds ``data`` whole or not at all (written beside it, then renamed over it)."""
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(data.encode() if isinstance(data, str) else data)
    os.replace(tmp, path)


def label(layout: CellLayout, out: Path, samples: int, seed: int, workers: int = 1, address: str | None = None,
          chunk: int = CHUNK, progress: bool = True) -> dict:
    """Label ``samples`` samples of ``seed`` in ``layout`` into ``out`` (resuming); returns the run's figures."""
    import ray

    if address is not None:
        _reachable(address)  # before anything is written
    out.mkdir(parents=True, exist_ok=True)
    (out / "chunks").mkdir(exist_ok=True)
    spans = [(k, b, min(b + chunk, samples)) for k, b in enumerate(range(0, samples, chunk))]
    meta = {"fingerprint": layout.fingerprint, "seed": seed, "chunk": chunk, "generator": GENERATOR_VERSION}
    meta_path = out / "labelling.json"
    if meta_path.exists() and not _same_labelling(json.loads(meta_path.read_text()), meta):
        raise ValueError(f"{out}: it holds chunks of another labelling ({meta_path.read_text().strip()}); "
                         "use another --out")
    _write_atomic(meta_path, json.dumps(meta) + "\n")
    # each chunk file read once: what it holds decides what is labelled, and the data set is assembled from it
    have = {k: json.loads(chunk_path(out, k).read_text()) for k, _, _ in spans if chunk_path(out, k).exists()}
    todo = [s for s in spans if len(have.get(s[0], ())) < s[2] - s[1]]
    began = time.perf_counter()
    task_seconds: list[float] = []  # each task's own time [s]
    driver = 0.0  # the driver's time taking the results and writing the chunks [s]
    if todo:
        ray_init(workers, address)
        try:
            started = time.perf_counter()
            task = ray.remote(label_chunk)
            text = layout.model_dump_json()
            pending = {task.remote(text, seed, b, e): k for k, b, e in todo}
            bar = tqdm(total=len(spans), initial=len(spans) - len(todo), unit="chunk", disable=not progress,
                       desc="labelling")
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    t0 = time.perf_counter()
                    k = pending.pop(ref)
                    rows, seconds = ray.get(ref)
                    _write_atomic(chunk_path(out, k), json.dumps(rows))
                    have[k] = rows
                    task_seconds.append(seconds)
                    driver += time.perf_counter() - t0
                    bar.update(1)
            bar.close()
            labelling = time.perf_counter() - started
        finally:
            ray.shutdown()
    else:
        labelling = 0.0
    # a chunk labelled for a larger data set holds these samples first: sample i is the same whatever the size
    rows = [_sample(d) for k, b, e in spans for d in have[k][: e - b]]
    arrays = to_arrays(rows, layout.grid)
    digest = write_npz(out / "dataset.npz", arrays)
    card_path = out / "dataset.card.json"
    before = json.loads(card_path.read_text()) if card_path.exists() else {}
    card = {**meta, "samples": samples, "resumed_from": len(spans) - len(todo), "chunks": len(spans),
            "labelled": len(todo),
            "workers": workers if address is None else None, "ray_address": address,
            "seconds_labelling": round(labelling, 2),
            # every run's labelling in this directory, this one's included: what the data set cost [s]
            # (None when a run before kept no such figure: its time is not known)
            "seconds_labelling_all_runs": None if before and before.get("seconds_labelling_all_runs") is None else
            round(before.get("seconds_labelling_all_runs", 0.0) + labelling, 2),
            "seconds_total": round(time.perf_counter() - began, 2),
            "samples_per_second": round(sum(e - b for _, b, e in todo) / labelling, 1) if labelling > 0 else None,
            "task_seconds_median": round(float(np.median(task_seconds)), 4) if task_seconds else None,
            "task_seconds_sum": round(float(np.sum(task_seconds)), 2),
            "driver_seconds_per_task": round(driver / len(task_seconds), 5) if task_seconds else None,
            "sha256": digest, "grid": {"shape": list(layout.grid.shape), "pitch_m": layout.grid.pitch,
                                       "blocked": len(layout.grid.blocked)}}
    _write_atomic(card_path, json.dumps(card, indent=2) + "\n")
    return card


def ray_init(workers: int, address: str | None) -> None:
    """Ray on this machine with ``workers`` processes, or the cluster at ``address`` (checked first)."""
    import ray

    if address is not None:
        _reachable(address)
        ray.init(address=address, log_to_driver=False)
    else:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                 object_store_memory=200 * 1024 * 1024)


def _reachable(address: str, timeout: float = 5.0) -> None:
    """``ValueError`` naming ``address`` when no server answers at its host and port (Ray itself waits minutes)."""
    if address in ("auto", "local"):
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout):
            pass
    except (OSError, ValueError) as exc:
        raise ValueError(f"--ray-address {address}: no Ray cluster answers there ({exc})") from None


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> str:
    """Write ``arrays`` as an .npz (``np.load`` reads it) whose bytes depend on the arrays only; their sha256."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for name in sorted(arrays):
            entry = io.BytesIO()
            np.lib.format.write_array(entry, np.ascontiguousarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=ARCHIVE_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, entry.getvalue())
    data = buf.getvalue()
    _write_atomic(path, data)
    return hashlib.sha256(data).hexdigest()


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """Arguments of ``spader label``."""
    ap.description = __doc__
    ap.formatter_class = argparse.RawDescriptionHelpFormatter
    ap.add_argument("cell", nargs="?", help="the cell's layout file (TOML; default: the shipped cell)")
    ap.add_argument("--out", type=Path, required=True, help="the run's directory (its chunks, dataset.npz)")
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="Ray workers on this machine")
    ap.add_argument("--ray-address", help="an existing Ray cluster (ray.init(address=...)) instead of this machine")
    ap.add_argument("--chunk", type=int, default=CHUNK, help="samples a task labels")
    ap.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    """``spader label``: label the layout's data set; 2 on a bad argument or layout (named), 0 when written."""
    if args.samples < 1 or args.chunk < 1 or args.workers < 1:
        sys.stderr.write("spader label: --samples, --chunk and --workers must be at least 1\n")
        return 2
    try:
        layout = load_layout(args.cell) if args.cell else DEFAULT_LAYOUT
        card = label(layout, args.out, args.samples, args.seed, args.workers, args.ray_address, args.chunk,
                     progress=not args.no_progress)
    except (LayoutError, ValueError) as exc:
        sys.stderr.write(f"spader label: {exc}\n")
        return 2
    sys.stdout.write(json.dumps(card, indent=2) + "\n")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m models.labelling``: as ``spader label``."""
    ap = argparse.ArgumentParser(prog="spader label")
    add_arguments(ap)
    return run(ap.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
