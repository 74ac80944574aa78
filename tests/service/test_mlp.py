import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper

from service.core.envelope import build_envelope
from service.core.pipeline import PlanProblem, PlanStatus, plan
from service.mlp import SHIPPED_MODEL, ModelError, WaypointModel, load_or_warn

BLOCKED = {"start": [0.1, 0.1, 0.5], "goal": [0.5, 0.4, 0.3],
           "human": {"head": [0.25, 0.6, 0.62], "left_wrist": [0.3, 0.25, 0.4], "right_wrist": [0.1, 0.45, 0.25]}}
SPADER = str(Path(sys.executable).parent / "spader")


def test_shipped_model_loads_and_scores_in_range():
    model = WaypointModel.load(SHIPPED_MODEL)
    out = model.scores(np.zeros((3, 125), np.float32))
    # tanh in float32: a saturated output may round to one ulp above 1 (1 + 1.2e-7)
    assert out.shape == (3, 125) and np.all(np.abs(out) <= 1.0 + 2 * np.finfo(np.float32).eps)


def test_missing_and_corrupt_files_are_clear_errors(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        WaypointModel.load(tmp_path / "nope.onnx")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x08\x07garbage, not a protobuf")
    with pytest.raises(ModelError, match="not a valid ONNX model"):
        WaypointModel.load(bad)
    model, reason = load_or_warn(bad)
    assert model is None and "not a valid ONNX model" in reason


def test_model_of_the_wrong_shape_is_refused(tmp_path):
    x = helper.make_tensor_value_info("grid", TensorProto.FLOAT, ["batch", 10])
    y = helper.make_tensor_value_info("waypoints", TensorProto.FLOAT, ["batch", 10])
    graph = helper.make_graph([helper.make_node("Identity", ["grid"], ["waypoints"])], "id", [x], [y])
    path = tmp_path / "small.onnx"
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), path)
    with pytest.raises(ModelError, match="125"):
        WaypointModel.load(path)


def test_auto_order_direct_then_mlp_then_search():
    model = WaypointModel.load(SHIPPED_MODEL)
    clear = plan(PlanProblem(np.array([0.1, 0.1, 0.1]), np.array([0.5, 0.5, 0.5])), "auto", model)
    assert clear.planner == "direct"
    env = build_envelope(BLOCKED["human"])
    problem = PlanProblem(np.array(BLOCKED["start"]), np.array(BLOCKED["goal"]), env)
    res = plan(problem, "auto", model)
    assert res.ok and res.planner in ("mlp", "search")
    forced = plan(problem, "mlp", model)
    assert forced.planner in ("mlp", "none")  # forced mlp never falls back to search
    assert forced.ok or forced.status == PlanStatus.NO_SAFE_PATH


def test_cli_with_a_corrupt_model_warns_and_auto_still_plans(tmp_path):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not onnx")
    reqs = json.dumps(BLOCKED) + "\n" + json.dumps(dict(BLOCKED, planner="mlp")) + "\n"
    p = subprocess.run([SPADER, "plan", "--model", str(bad)], input=reqs, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "WARNING" in p.stderr and "not a valid ONNX model" in p.stderr and "falls back to search" in p.stderr
    auto, forced = (json.loads(line) for line in p.stdout.splitlines())
    assert auto["ok"] and auto["planner"] == "search"
    assert not forced["ok"] and forced["status"] == "model_unavailable"


def test_the_network_sees_the_cells_a_part_will_occupy_during_the_move():
    """A part riding across the middle of the cell: its cells are obstacles in the grid the network reads, as the
    person's are; the same problem without it leaves them free."""
    from service.core.grid import DEFAULT_GRID, OBSTACLE_VALUE
    from service.core.parts import Part

    model = WaypointModel.load(SHIPPED_MODEL)
    seen = []
    scores = model.scores
    model.scores = lambda x: (seen.append(np.array(x[0])), scores(x))[1]  # type: ignore[method-assign]
    part = Part(4, np.array([0.3, 0.1, 0.3]), np.full(3, 0.04), np.array([0.0, 0.1, 0.0]), np.array([0.3, 0.4, 0.3]))
    start, goal = np.array([0.1, 0.25, 0.3]), np.array([0.5, 0.25, 0.3])
    for parts in ((part,), ()):
        next(iter(model(PlanProblem(start, goal, parts=parts))), None)
    track = [DEFAULT_GRID.flat_index(DEFAULT_GRID.cell_of(part.center_at(t))) for t in (0.0, 1.0, 2.0, 3.0)]
    assert all(seen[0][i] == OBSTACLE_VALUE for i in track)
    assert not np.any(seen[1] == OBSTACLE_VALUE)


def test_the_shipped_model_is_the_default_layout_s():
    from service.layout import DEFAULT_LAYOUT
    model = WaypointModel.load(SHIPPED_MODEL, layout=DEFAULT_LAYOUT)  # it predates the key: the default layout's
    assert model.fingerprint in (None, DEFAULT_LAYOUT.fingerprint)
