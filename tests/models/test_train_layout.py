"""A model for another cell by documented commands: spader label, spader train --cell, spader plan --cell."""

import io
import json

import numpy as np
import pytest

from models.labelling import label
from service.cli import main
from service.layout import DEFAULT_LAYOUT, load
from service.mlp import ModelError, WaypointModel
from tests.service.test_layout import WIDE

pytestmark = pytest.mark.slow  # Ray's processes, PyTorch


def test_a_layout_s_model_is_trained_for_its_grid_carries_its_fingerprint_and_plans_there(tmp_path):
    cell = tmp_path / "wide.toml"
    cell.write_text(WIDE)
    layout = load(cell)
    label(layout, tmp_path / "data", 192, seed=2, workers=1, chunk=64, progress=False)
    ship = tmp_path / "wide" / "waypoints.onnx"  # where the layout's [model] path points
    code = main(["train", "--data", str(tmp_path / "data" / "dataset.npz"), "--cell", str(cell), "--out",
                 str(tmp_path / "train"), "--hidden", "24", "--only", "--epochs", "2", "--eval-limit", "6",
                 "--ship", str(ship)])
    assert code == 0
    report = json.loads((tmp_path / "train" / "report.json").read_text())
    assert report["layout_fingerprint"] == layout.fingerprint and report["grid"]["shape"] == [8, 6, 5]
    model = WaypointModel.load(ship, layout=layout)
    assert model.fingerprint == layout.fingerprint and model.scores(np.zeros((1, 240))).shape == (1, 240)
    with pytest.raises(ModelError, match="trained for the layout"):
        WaypointModel.load(ship, layout=DEFAULT_LAYOUT)
    out = io.StringIO()
    request = {"start": [-0.05, 0.0, 0.3], "goal": [0.6, 0.3, 0.3], "planner": "mlp",
               "human": {"head": [0.3, 0.9, 0.6], "left_wrist": [0.3, 0.25, 0.3], "right_wrist": [0.2, 0.6, 0.3]}}
    assert main(["plan", "--cell", str(cell)], stdin=io.StringIO(json.dumps(request)), stdout=out) == 0
    resp = json.loads(out.getvalue())
    assert resp["status"] != "model_unavailable", resp  # the layout's own model, found by its [model] path
    assert resp["ok"] or resp["status"] == "no_safe_path", resp


def test_training_a_data_set_of_another_grid_is_refused(tmp_path):
    cell = tmp_path / "wide.toml"
    cell.write_text(WIDE)
    label(DEFAULT_LAYOUT, tmp_path / "data", 64, seed=2, workers=1, chunk=64, progress=False)
    with pytest.raises(SystemExit, match="has 125 inputs a sample, the layout's grid 240 cells"):
        main(["train", "--data", str(tmp_path / "data" / "dataset.npz"), "--cell", str(cell), "--out",
              str(tmp_path / "train"), "--hidden", "8", "--only", "--epochs", "1"])
