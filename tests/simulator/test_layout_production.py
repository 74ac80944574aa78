"""A layout's production scenario: its operator at its station reaching into its fixture, its task in its box."""

import numpy as np
import pytest

from service.core.arm import reach_shortfall
from service.layout import load
from simulator import station as station_file
from simulator import task as task_file
from simulator.export import main as scenario_main
from simulator.scenarios import FEEDER_FROM_BASE, layout_production, layout_production_goals
from tests.service.test_layout import WIDE

STATION = """
[station]
head = [0.3, 1.15, 0.62]
left_rest = [0.42, 0.95, 0.2]
right_rest = [0.18, 0.95, 0.2]
"""


@pytest.fixture
def wide(tmp_path):
    path = tmp_path / "wide.toml"
    path.write_text(WIDE + STATION)
    return path


def test_the_task_lies_in_the_layout_s_box_three_goals_above_its_fixture_six_away_from_the_bench(wide):
    layout = load(wide)
    start, goals = layout_production_goals(layout)
    assert len(goals) == 9 and len(set(goals)) == 9
    for g in (start, *goals):
        assert layout.goal_problem(np.array(g)) is None and reach_shortfall(np.array(g)) <= 0.0
    fixture = layout.fixtures[0]
    above = [g for g in goals if fixture.lower[0] <= g[0] <= fixture.upper[0] and g[2] > fixture.upper[2]]
    assert len(above) == 3
    feeders = [np.array(g) for g in goals if g not in above]
    base = np.array(layout.robot.base)
    assert all(np.linalg.norm((f - base)[:2]) >= FEEDER_FROM_BASE - 1e-9 for f in feeders)
    bench = np.array(layout.station.left_rest)
    assert min(np.linalg.norm(f - bench) for f in feeders) > max(np.linalg.norm(np.array(a) - bench) for a in above)
    sc = layout_production(layout)
    assert sc.task.order == "any" and sc.station.fixture_lower == fixture.lower


def test_spader_scenario_export_production_for_a_layout_writes_files_read_in_its_box(wide, tmp_path):
    out = tmp_path / "prod"
    assert scenario_main(["export", "production", "--cell", str(wide), "--seed", "3", "--out", str(out)]) == 0
    layout = load(wide)
    task = task_file.load(out / "production.task.json", layout)
    assert any(g.at[0] > 0.55 or g.at[0] < 0.05 for g in task.goals)  # beyond the shipped cell's box
    with pytest.raises(task_file.TaskFileError, match="outside the workspace box"):
        task_file.load(out / "production.task.json")
    st = station_file.load(out / "production.station.json", layout)
    assert st.seed == 3 and st.head == (0.3, 1.15, 0.62)
    assert (out / "production.operator.jsonl").stat().st_size > 1000
    with pytest.raises(SystemExit):
        scenario_main(["export", "fig17", "--cell", str(wide), "--out", str(out)])


def test_a_layout_without_a_station_has_no_production_scenario(tmp_path):
    path = tmp_path / "wide.toml"
    path.write_text(WIDE)
    with pytest.raises(ValueError, match=r"needs a \[station\]"):
        layout_production(load(path))
