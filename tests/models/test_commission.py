"""spader commission: one command labels, trains, validates and cards a layout's model; a rerun redoes nothing."""

import io
import json

import pytest

from service.cli import main
from service.layout import load
from service.mlp import WaypointModel
from tests.service.test_layout import WIDE

# A 4x4x3 cell in the shipped one's place, small enough for the fast subset to commission end to end.
TINY = """
[workspace]
lower = [0.1, 0.1, 0.15]
upper = [0.5, 0.5, 0.45]
cell = 0.1
[robot]
base = [0.3, -0.25, 0.0]
[plc]
box_lower = [0.1, 0.1, 0.15]
box_upper = [0.5, 0.5, 0.45]
speed_cap = 0.25
"""


def test_a_tiny_layout_is_commissioned_end_to_end(tmp_path):
    """Label (Ray), train (PyTorch), validate and card: the one command, at the least size, in the fast subset."""
    cell = tmp_path / "tiny.toml"
    cell.write_text(TINY)
    out = tmp_path / "tiny"
    assert main(["commission", str(cell), "--out", str(out), "--samples", "64", "--epochs", "1", "--hidden", "16",
                 "--scenarios", "6", "--eval-limit", "4", "--workers", "1", "--no-progress"]) == 0
    r = json.loads((out / "commissioning.json").read_text())
    layout = load(cell)
    assert r["layout"] == layout.fingerprint and r["data"]["samples"] == 64 and r["structure"] == "16"
    assert r["drawn"]["scenarios"] == 6 and r["drawn"]["unsafe"] == 0 and r["drawn"]["auto_success"] == 1.0
    assert "the grid is 4x4x3" in (out / "model-card.md").read_text()
    assert WaypointModel.load(out / "waypoints.onnx", layout=layout).fingerprint == layout.fingerprint


@pytest.mark.slow  # Ray's processes, PyTorch, a model of the 8x6x5 cell
def test_a_layout_is_commissioned_in_one_command_and_a_rerun_resumes(tmp_path, capsys):
    cell = tmp_path / "wide.toml"
    cell.write_text(WIDE)
    out = tmp_path / "wide"
    argv = ["commission", str(cell), "--out", str(out), "--samples", "256", "--epochs", "2", "--hidden", "32",
            "--scenarios", "24", "--eval-limit", "10", "--workers", "2", "--no-progress"]
    assert main(argv) == 0
    assert "commissioned" in capsys.readouterr().out
    r = json.loads((out / "commissioning.json").read_text())
    layout = load(cell)
    assert r["layout"] == layout.fingerprint and r["structure"] == "32" and r["data"]["samples"] == 256
    assert r["drawn"]["scenarios"] == 24 and r["drawn"]["unsafe"] == 0 and r["drawn"]["auto_success"] == 1.0
    assert r["drawn"]["seed"] != r["data"]["seed"]  # scenarios the training never saw
    assert 0.0 <= r["drawn"]["mlp_alone_success"] <= 1.0 and r["inference_us"]["p99"] > 0
    rec = r["record"]
    assert rec["plc_guard"]["box_lower_m"] == [-0.1, -0.1, 0.05] and rec["plc_guard"]["speed_cap_m_s"] == 0.25
    assert rec["stop_deceleration_a_s_m_s2"] > 0 and rec["workspace"]["cells_out_of_reach"] == 34
    card = (out / "model-card.md").read_text()
    assert "the grid is 8x6x5" in card and "unsafe answers: **0**" in card and "stopping deceleration a_s" in card
    assert WaypointModel.load(out / "waypoints.onnx", layout=layout).fingerprint == layout.fingerprint
    trained = (out / "train" / "report.json").stat().st_mtime_ns
    assert main(argv) == 0  # again: nothing labelled, nothing trained
    again = json.loads((out / "commissioning.json").read_text())
    assert again["data"]["labelled"] == 0 and again["data"]["resumed_from"] == 1
    assert (out / "train" / "report.json").stat().st_mtime_ns == trained and again["model_sha256"] == r["model_sha256"]
    request = {"start": [-0.05, 0.0, 0.3], "goal": [0.6, 0.3, 0.3], "planner": "auto",
               "human": {"head": [0.3, 0.9, 0.6], "left_wrist": [0.3, 0.25, 0.3], "right_wrist": [0.2, 0.6, 0.3]}}
    answer = io.StringIO()
    assert main(["plan", "--cell", str(cell), "--model", str(out / "waypoints.onnx")],
                stdin=io.StringIO(json.dumps(request)), stdout=answer) == 0
    assert json.loads(answer.getvalue())["ok"]


def test_a_bad_layout_is_named_and_nothing_is_written(tmp_path, capsys):
    cell = tmp_path / "bad.toml"
    cell.write_text(WIDE.replace("cell = 0.1", "cell = 0.07"))
    assert main(["commission", str(cell), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    assert "workspace.cell" in capsys.readouterr().err and not (tmp_path / "out").exists()


@pytest.mark.slow
def test_the_shipped_cell_is_commissioned_with_the_shipped_model_s_structure(tmp_path):
    from service.layout import DEFAULT_LAYOUT

    out = tmp_path / "default"
    assert main(["commission", "--out", str(out), "--samples", "600", "--epochs", "1", "--scenarios", "10",
                 "--eval-limit", "10", "--workers", "1", "--no-progress"]) == 0
    r = json.loads((out / "commissioning.json").read_text())
    assert r["structure"] == "sets" and r["layout"] == DEFAULT_LAYOUT.fingerprint and r["record"]["plc_guard"] is None
    assert WaypointModel.load(out / "waypoints.onnx", layout=DEFAULT_LAYOUT).fingerprint == DEFAULT_LAYOUT.fingerprint
    assert "the grid is 5x5x5" in (out / "model-card.md").read_text()
