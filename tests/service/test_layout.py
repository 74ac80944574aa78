"""The cell's layout file: the default is today's cell; every bad field is named; the reach check blocks cells."""

from pathlib import Path

import numpy as np
import pytest

from service.core.grid import DEFAULT_GRID
from service.layout import DEFAULT_LAYOUT, LayoutError, load

TODAY = """
[workspace]
lower = [0.05, 0.05, 0.05]
upper = [0.55, 0.55, 0.55]
cell = 0.1
[robot]
base = [0.3, -0.25, 0.0]
"""
# The larger cell: 0.8 x 0.6 x 0.5 m at 0.1 m cells, in front of the arm.
WIDE = """
[workspace]
lower = [-0.1, -0.1, 0.05]
upper = [0.7, 0.5, 0.55]
cell = 0.1
[robot]
base = [0.3, -0.25, 0.0]
[[fixtures]]
name = "shared"
lower = [0.2, 0.4, 0.05]
upper = [0.4, 0.5, 0.15]
[plc]
box_lower = [-0.1, -0.1, 0.05]
box_upper = [0.7, 0.5, 0.55]
speed_cap = 0.25
[model]
path = "wide/waypoints.onnx"
"""


def _file(tmp_path: Path, text: str, name: str = "cell.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_the_default_layout_is_today_s_cell_and_a_file_of_it_has_its_fingerprint(tmp_path):
    g = DEFAULT_LAYOUT.grid
    assert g.shape == DEFAULT_GRID.shape and g.pitch == DEFAULT_GRID.pitch
    assert np.allclose(g.centres, DEFAULT_GRID.centres)
    same = load(_file(tmp_path, TODAY))
    assert same.fingerprint == DEFAULT_LAYOUT.fingerprint and len(same.fingerprint) == 16
    assert int(DEFAULT_LAYOUT.unreachable.sum()) < g.size // 4  # the strip next to the base, partly
    # the shipped grid is taken as it is, its reach check not run: it holds, every centre in reach
    assert g is DEFAULT_GRID and same.grid is DEFAULT_GRID
    assert not DEFAULT_LAYOUT._unreachable_in(DEFAULT_GRID).any()


def test_the_wide_cell_has_240_cells_and_34_of_their_centres_out_of_reach(tmp_path):
    layout = load(_file(tmp_path, WIDE))
    assert layout.grid.shape == (8, 6, 5) and layout.grid.size == 240
    assert int(layout.unreachable.sum()) == 34  # by the project's own reach check (core.arm.reach_shortfall)
    assert layout.fingerprint != DEFAULT_LAYOUT.fingerprint
    assert layout.model_path(tmp_path / "cell.toml") == tmp_path / "wide" / "waypoints.onnx"
    blocked = layout.grid.centres[int(np.flatnonzero(layout.unreachable)[0])]
    assert "out of the arm's reach" in (layout.goal_problem(blocked) or "")
    assert "outside the workspace box" in (layout.goal_problem(np.array([0.8, 0.0, 0.3])) or "")
    free = layout.grid.centres[int(np.flatnonzero(~layout.unreachable)[0])]
    assert layout.goal_problem(free) is None


@pytest.mark.parametrize(("change", "field"), [
    (("cell = 0.1", "cell = 0.07"), "workspace.cell"),
    (("upper = [0.55, 0.55, 0.55]", "upper = [0.55, 0.55, 0.05]"), "workspace.upper"),
    (("base = [0.3, -0.25, 0.0]", "base = [0.0, 0.0, 0.0]"), "robot.base"),
    (("cell = 0.1", "cell = -0.1"), "workspace.cell"),
    (("lower = [0.05, 0.05, 0.05]", "lower = [0.05, nan, 0.05]"), "workspace.lower.1"),
    (("[robot]", "[robot]\nmass = 30"), "robot.mass"),
])
def test_a_bad_field_is_named(tmp_path, change, field):
    with pytest.raises(LayoutError) as exc:
        load(_file(tmp_path, TODAY.replace(*change)))
    assert field in str(exc.value) and "cell.toml" in str(exc.value)


def test_the_plc_s_guard_must_agree_with_the_planner_s(tmp_path):
    with pytest.raises(LayoutError, match="plc.box_lower, plc.box_upper"):
        load(_file(tmp_path, WIDE.replace("box_upper = [0.7, 0.5, 0.55]", "box_upper = [0.7, 0.6, 0.55]")))
    with pytest.raises(LayoutError, match="plc.speed_cap"):
        load(_file(tmp_path, WIDE.replace("speed_cap = 0.25", "speed_cap = 0.5")))
    with pytest.raises(LayoutError, match=r"fixtures\[0\]"):
        load(_file(tmp_path, WIDE.replace("upper = [0.4, 0.5, 0.15]", "upper = [0.4, 0.9, 0.15]")))


def test_a_box_mostly_out_of_reach_a_missing_file_and_no_toml_are_refused(tmp_path):
    far = TODAY.replace("lower = [0.05, 0.05, 0.05]", "lower = [1.05, 1.05, 0.05]").replace(
        "upper = [0.55, 0.55, 0.55]", "upper = [1.55, 1.55, 0.55]")
    with pytest.raises(LayoutError, match="workspace: .* out of the arm's reach"):
        load(_file(tmp_path, far))
    with pytest.raises(LayoutError, match="no such layout file"):
        load(tmp_path / "missing.toml")
    with pytest.raises(LayoutError, match="not TOML"):
        load(_file(tmp_path, "[workspace\nlower = "))


def _plan(argv, request):
    import io
    import json

    from service.cli import main
    out = io.StringIO()
    code = main(["plan", *argv], stdin=io.StringIO(json.dumps(request)), stdout=out)
    return code, [json.loads(line) for line in out.getvalue().splitlines()]


def test_spader_plan_plans_in_the_layout_s_box_and_refuses_a_goal_out_of_reach(tmp_path, caplog):
    cell = _file(tmp_path, WIDE)
    request = {"start": [-0.05, 0.0, 0.3], "goal": [0.6, 0.3, 0.3]}  # outside today's box, inside the wide one
    code, (resp,) = _plan(["--cell", str(cell)], request)
    assert code == 0 and resp["ok"], resp
    # the layout names a model that is not there, and the shipped one is for the default layout: no model
    code, (resp,) = _plan(["--cell", str(cell), "--model", str(Path("service/resources/waypoints.onnx"))], request)
    assert code == 0 and resp["ok"] and resp["planner"] in ("direct", "search")
    assert any("trained for the layout" in r.message for r in caplog.records)
    code, (resp,) = _plan([], request)  # without the layout: today's box
    assert code == 2 and "start" in resp["error"] and "outside the workspace box" in resp["error"]
    layout = load(cell)
    blocked = layout.grid.centres[int(np.flatnonzero(layout.unreachable)[0])].tolist()
    code, (resp,) = _plan(["--cell", str(cell)], {"start": [0.3, 0.3, 0.3], "goal": blocked})
    assert code == 2 and "goal" in resp["error"] and "out of the arm's reach" in resp["error"]


def test_spader_plan_with_a_bad_layout_says_which_field_and_plans_nothing(tmp_path, capsys):
    code, lines = _plan(["--cell", str(_file(tmp_path, TODAY.replace("cell = 0.1", "cell = 0.3")))],
                        {"start": [0.1, 0.1, 0.1], "goal": [0.2, 0.2, 0.2]})
    assert code == 2 and lines == [] and "workspace.cell" in capsys.readouterr().err


def test_the_plc_job_table_takes_candidate_goals_in_the_layout_s_box(tmp_path):
    from service.control.jobs import goal_problem

    layout = load(_file(tmp_path, WIDE))
    goal = np.array([0.6, 0.0, 0.3])
    assert goal_problem(goal, layout) is None
    assert "outside the workspace box" in (goal_problem(goal) or "")  # the shipped cell's
    blocked = layout.grid.centres[layout.grid.blocked[0]]
    assert goal_problem(np.asarray(blocked), layout) is not None
