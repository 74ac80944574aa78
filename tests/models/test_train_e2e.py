"""A tiny end-to-end run: generate, train a few epochs, export, load in onnxruntime, plan."""

import json

import numpy as np
import pytest

from models.dataset import generate, write
from service.cli import main
from service.mlp import WaypointModel
from service.planning import plan_json

pytestmark = pytest.mark.slow  # real processes and sockets


def test_generate_train_export_load_plan(tmp_path, capsys):
    samples = generate(160, seed=21, progress=False)
    write(tmp_path / "d.npz", samples, 21, 1.0)
    out = tmp_path / "train"
    ship = tmp_path / "ship" / "waypoints.onnx"
    code = main(["train", "--data", str(tmp_path / "d.npz"), "--out", str(out), "--hidden", "16,8", "--sets", "--only",
                 "--epochs", "3", "--eval-limit", "8", "--ship", str(ship)])
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert report["chosen"] in ("16-8", "sets") and report["seed"] == 0
    assert [row["structure"] for row in report["rows"]] == ["16-8", "sets"]
    for row in report["rows"]:
        assert row["epochs"] == 3 and row["evaluated"] == 8
        assert 0.5 <= row["logit_scale"] <= 4.0 and (row["structure"] == "sets" or row["logit_scale"] == 1.0)
        assert (out / f"mlp-{row['structure']}.pt").is_file()
        assert (out / f"mlp-{row['structure']}.onnx").is_file()
    assert report["onnx_parity_max_abs"] <= 1e-5
    printed = capsys.readouterr().out
    assert "| 16-8 |" in printed and "| sets |" in printed
    assert np.nextafter(np.float64(0.0), 1.0) > 0.0  # denormals are back after training (process-wide state)
    model = WaypointModel.load(ship)
    data = np.load(tmp_path / "d.npz")
    assert model.scores(data["inputs"][:4]).shape == (4, 125)
    # the trained model is what the mlp planner consults: its proposals are realised and verified
    # (a network this small may propose nothing that verifies, but it is never "unavailable")
    s = next(x for x in samples if x.cells)  # a sample the straight move does not solve
    resp, valid = plan_json(json.dumps({"start": s.start, "goal": s.goal, "human": s.human, "planner": "mlp"}), model)
    assert valid
    assert (resp.ok and resp.planner == "mlp" and resp.min_clearance >= 0.05) or \
        (resp.status == "no_safe_path" and resp.reason == "no waypoint proposal of the model verified"), resp


def test_onnx_parity_on_export(tmp_path):
    import torch

    from models.train import build_mlp, export_onnx

    torch.manual_seed(0)
    net = build_mlp((12, 6)).eval()
    x = np.random.default_rng(0).choice([-0.5, 0.0, 0.5, 1.0], size=(64, 125)).astype(np.float32)
    diff = export_onnx(net, tmp_path / "m.onnx", x)
    assert diff <= 1e-5
    loaded = WaypointModel.load(tmp_path / "m.onnx")
    with torch.no_grad():
        np.testing.assert_allclose(loaded.scores(x), net(torch.from_numpy(x)).numpy(), atol=1e-5)


def test_an_exported_model_carries_its_layout_and_is_refused_for_another(tmp_path):
    import torch

    from models.train import build_mlp, export_onnx
    from service.layout import DEFAULT_LAYOUT, CellLayout, Workspace
    from service.mlp import ModelError

    torch.manual_seed(0)
    x = np.zeros((4, 125), np.float32)
    export_onnx(build_mlp((8,)).eval(), tmp_path / "m.onnx", x)
    assert WaypointModel.load(tmp_path / "m.onnx").fingerprint == DEFAULT_LAYOUT.fingerprint
    assert WaypointModel.load(tmp_path / "m.onnx", layout=DEFAULT_LAYOUT).grid.size == 125
    other = CellLayout(workspace=Workspace(lower=(0.05, 0.05, 0.05), upper=(0.55, 0.55, 0.45), cell=0.1))
    export_onnx(build_mlp((8,)).eval(), tmp_path / "o.onnx", x, fingerprint=other.fingerprint)
    with pytest.raises(ModelError, match=f"trained for the layout {other.fingerprint}, not for this one"):
        WaypointModel.load(tmp_path / "o.onnx", layout=DEFAULT_LAYOUT)
    with pytest.raises(ModelError, match=f"trained for the layout {DEFAULT_LAYOUT.fingerprint}"):
        WaypointModel.load(tmp_path / "m.onnx", layout=other)
