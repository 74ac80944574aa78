"""The validation of a layout's model judges each answer from its samples: a safe one passes, each breach is named."""

import copy

import numpy as np
import pytest

from models.validation import draw, problems, summary
from service.layout import DEFAULT_LAYOUT, load
from service.planning import plan_request
from service.schema import PlanRequest
from tests.service.test_layout import WIDE

REQUEST = {"start": [0.1, 0.1, 0.5], "goal": [0.5, 0.4, 0.3],
           "human": {"head": [0.3, 0.9, 0.62], "left_wrist": [0.27, 0.24, 0.27], "right_wrist": [0.18, 0.8, 0.2]}}


@pytest.fixture(scope="module")
def answer() -> dict:
    resp = plan_request(PlanRequest.model_validate(REQUEST)).model_dump()
    assert resp["ok"], resp
    return resp


def test_a_verified_plan_has_no_problem(answer):
    assert problems(REQUEST, answer, DEFAULT_LAYOUT) == []


@pytest.mark.parametrize(("breach", "named"), [
    (lambda rows: rows[:, 4:7].__imul__(3.0), "over the cap"),
    (lambda rows: rows[-1, 1:4].__iadd__(0.01), "from the start to the goal"),
    (lambda rows: rows[len(rows) // 2, 1:4].__setitem__(slice(None), [0.27, 0.24, 0.27]), "under the clearance"),
    (lambda rows: rows[len(rows) // 2, 3:4].__setitem__(slice(None), [0.6]), "leaves the workspace box"),
])
def test_each_breach_of_the_contract_is_named(answer, breach, named):
    bad = copy.deepcopy(answer)
    rows = np.array(bad["samples"])
    breach(rows)
    bad["samples"] = rows.tolist()
    assert any(named in p for p in problems(REQUEST, bad, DEFAULT_LAYOUT)), problems(REQUEST, bad, DEFAULT_LAYOUT)


def test_drawn_scenarios_lie_in_the_layout_with_no_end_in_a_cell_out_of_reach(tmp_path):
    (tmp_path / "wide.toml").write_text(WIDE)
    layout = load(tmp_path / "wide.toml")
    scen = draw(layout, 40, seed=99)
    assert all(s["oracle_length"] > 0 for s in scen) and 4 <= sum(s["direct_blocked"] for s in scen) <= 36
    assert len({s["id"] for s in scen}) == 40
    for s in scen:
        for end in (s["start"], s["goal"]):
            assert layout.grid.contains(np.array(end), 1e-9)
            assert not layout.unreachable[layout.grid.flat_index(layout.grid.cell_of(np.array(end)))]
    assert draw(layout, 3, seed=99) == scen[:3]  # a prefix: the same seed draws the same scenarios


def test_the_summary_counts_an_unsafe_answer_of_either_planner():
    ok = {"mlp_ok": True, "auto_ok": True, "mlp_unsafe": [], "auto_unsafe": [], "mlp_ms": 1.0, "auto_ms": 2.0}
    outcomes = [{**ok, "id": "a"}, {**ok, "id": "b", "mlp_ok": False},
                {**ok, "id": "c", "auto_unsafe": ["leaves the workspace box"]}]
    s = summary(outcomes)
    assert s["mlp_alone_success"] == pytest.approx(2 / 3) and s["auto_success"] == 1.0 and s["unsafe"] == 1
    assert s["mlp_failed_examples"] == ["b"] and s["unsafe_examples"][0][0] == "c"
