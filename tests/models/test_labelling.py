"""Labelling on Ray: the same bytes whatever the workers, a killed run resumed, a layout's own grid."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from models.dataset import generate, to_arrays
from models.labelling import chunk_path, label
from service.layout import DEFAULT_LAYOUT, load
from tests.service.test_layout import WIDE

pytestmark = pytest.mark.slow  # Ray's processes


def test_the_same_seed_gives_the_same_bytes_at_one_and_two_workers_and_spader_dataset_s_samples(tmp_path):
    one = label(DEFAULT_LAYOUT, tmp_path / "w1", 320, seed=5, workers=1, chunk=64, progress=False)
    two = label(DEFAULT_LAYOUT, tmp_path / "w2", 320, seed=5, workers=2, chunk=64, progress=False)
    assert one["sha256"] == two["sha256"] == hashlib.sha256((tmp_path / "w2" / "dataset.npz").read_bytes()).hexdigest()
    assert one["chunks"] == one["labelled"] == 5 and two["resumed_from"] == 0
    data = np.load(tmp_path / "w1" / "dataset.npz")
    ref = to_arrays(generate(320, 5, progress=False))  # the samples spader dataset draws for that seed
    assert all(np.array_equal(data[k], ref[k]) for k in ref)
    with pytest.raises(ValueError, match="another labelling"):
        label(DEFAULT_LAYOUT, tmp_path / "w1", 320, seed=6, workers=1, chunk=64, progress=False)


def test_a_killed_run_resumes_without_labelling_a_finished_chunk_again(tmp_path):
    out = tmp_path / "run"
    args = [sys.executable, "-m", "models.labelling", "--out", str(out), "--samples", "1536", "--chunk", "64",
            "--seed", "3", "--workers", "1", "--no-progress"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120.0
        while len(list((out / "chunks").glob("*.json"))) < 3 and time.monotonic() < deadline:
            assert proc.poll() is None, "the run ended before it could be killed"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and the Ray processes it started
        proc.wait(timeout=30)
    written = {p: p.stat().st_mtime_ns for p in (out / "chunks").glob("*.json")}
    assert 3 <= len(written) < 24 and not (out / "dataset.npz").exists()
    card = label(DEFAULT_LAYOUT, out, 1536, seed=3, workers=1, chunk=64, progress=False)
    assert card["resumed_from"] == len(written) and card["labelled"] == 24 - len(written)
    assert all(p.stat().st_mtime_ns == t for p, t in written.items())  # not labelled again
    whole = label(DEFAULT_LAYOUT, tmp_path / "whole", 1536, seed=3, workers=2, chunk=64, progress=False)
    assert card["sha256"] == whole["sha256"]


def test_a_layout_s_data_set_is_in_its_grid_with_no_end_out_of_reach(tmp_path):
    (tmp_path / "wide.toml").write_text(WIDE)
    layout = load(tmp_path / "wide.toml")
    card = label(layout, tmp_path / "wide", 128, seed=1, workers=1, chunk=64, progress=False)
    assert card["fingerprint"] == layout.fingerprint and card["grid"]["blocked"] == 34
    data = np.load(tmp_path / "wide" / "dataset.npz")
    assert data["inputs"].shape == (128, 240)
    blocked = layout.grid.blocked_mask
    for s, g in zip(data["start"], data["goal"], strict=True):
        assert not blocked[layout.grid.flat_index(layout.grid.cell_of(s))]
        assert not blocked[layout.grid.flat_index(layout.grid.cell_of(g))]
    assert np.all(data["inputs"][:, blocked] == 1.0)  # an obstacle to the network
    assert json.loads((tmp_path / "wide" / "dataset.card.json").read_text())["sha256"] == card["sha256"]
    assert chunk_path(tmp_path / "wide", 1).exists()


def test_a_ray_address_where_nothing_answers_is_an_error_naming_it(tmp_path, capsys):
    import socket

    from models.labelling import main
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(["--out", str(tmp_path / "x"), "--samples", "10", "--ray-address", f"127.0.0.1:{port}",
                 "--no-progress"]) == 2
    assert f"--ray-address 127.0.0.1:{port}: no Ray cluster answers there" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()  # nothing written


def test_a_data_set_grows_and_shrinks_without_labelling_a_sample_again(tmp_path):
    out = tmp_path / "run"
    small = label(DEFAULT_LAYOUT, out, 100, seed=4, workers=1, chunk=64, progress=False)
    assert small["labelled"] == 2  # 64 and the 36 of a partial chunk
    first = {p: p.stat().st_mtime_ns for p in (out / "chunks").glob("*.json")}
    grown = label(DEFAULT_LAYOUT, out, 192, seed=4, workers=1, chunk=64, progress=False)
    assert grown["resumed_from"] == 1 and grown["labelled"] == 2  # the partial chunk is labelled whole, then the next
    assert chunk_path(out, 0).stat().st_mtime_ns == first[chunk_path(out, 0)]
    big = dict(np.load(out / "dataset.npz"))
    shrunk = label(DEFAULT_LAYOUT, out, 100, seed=4, workers=1, chunk=64, progress=False)
    assert shrunk["labelled"] == 0 and shrunk["sha256"] == small["sha256"]  # a prefix of the larger one, same bytes
    assert np.array_equal(np.load(out / "dataset.npz")["inputs"], big["inputs"][:100])
