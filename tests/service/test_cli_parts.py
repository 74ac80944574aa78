"""The `spader plan` contract with parts (boxes with known motion) and a carried payload."""

import json

import numpy as np

from service.core.parts import Part, box_distance
from tests.service.test_cli import run

STRAIGHT = {"start": [0.1, 0.3, 0.2], "goal": [0.5, 0.3, 0.2]}


def _belt_part(**over):
    """A part on a belt along y that crosses the straight path at (0.3, 0.3, 0.2) as the tool gets there."""
    part = {"id": 4, "center": [0.3, 0.05, 0.2], "size": [0.06, 0.06, 0.06], "velocity": [0.0, 0.25, 0.0]}
    part.update(over)
    return part


def _samples_clear(resp, part: dict, clearance: float) -> float:
    """The least distance [m] of the answer's samples to ``part`` at their times."""
    s = np.array(resp["samples"])
    p = Part(part["id"], np.array(part["center"]), np.array(part["size"]), np.array(part.get("velocity", [0, 0, 0])),
             None if part.get("stops_at") is None else np.array(part["stops_at"]))
    d = box_distance(s[:, 1:4] - p.center_at(s[:, 0]), p.half)
    return float(d.min())


def test_an_old_request_answers_as_before():
    _, (plain,) = run(json.dumps(STRAIGHT))
    _, (with_none,) = run(json.dumps(dict(STRAIGHT, parts=[])))
    assert plain["ok"] and plain["planner"] == "direct" and plain["min_part_clearance"] is None
    assert with_none["samples"] == plain["samples"]


def test_a_part_the_belt_brings_into_the_path_is_planned_around_in_time():
    part = _belt_part()
    _, (snapshot,) = run(json.dumps(STRAIGHT))  # at t = 0 the straight path is clear of it...
    assert _samples_clear(snapshot, part, 0.02) < 0.02  # ...but the part gets there as the tool does
    _, (resp,) = run(json.dumps(dict(STRAIGHT, parts=[part])))
    assert resp["ok"], resp["reason"]
    assert resp["planner"] != "direct"
    assert resp["min_part_clearance"] >= 0.02
    assert _samples_clear(resp, part, 0.02) >= 0.02


def test_a_part_stopped_short_by_its_station_leaves_the_straight_path():
    part = _belt_part(stops_at=[0.3, 0.18, 0.2])
    _, (resp,) = run(json.dumps(dict(STRAIGHT, parts=[part])))
    assert resp["ok"] and resp["planner"] == "direct"
    assert resp["min_part_clearance"] >= 0.02


def test_a_start_or_goal_in_a_part_has_its_own_status():
    at_start = {"id": 1, "center": [0.1, 0.3, 0.2], "size": [0.05, 0.05, 0.05]}
    _, (resp,) = run(json.dumps(dict(STRAIGHT, parts=[at_start])))
    assert not resp["ok"] and resp["status"] == "start_in_part" and "part 1" in resp["reason"]
    # a part that will come to rest on the goal: the goal is in it, however fast the tool
    onto_goal = {"id": 2, "center": [0.5, 0.1, 0.2], "size": [0.05, 0.05, 0.05], "velocity": [0, 0.1, 0],
                 "stops_at": [0.5, 0.3, 0.2]}
    _, (resp,) = run(json.dumps(dict(STRAIGHT, parts=[onto_goal])))
    assert not resp["ok"] and resp["status"] == "goal_in_part" and "part 2" in resp["reason"]


def test_a_carried_box_is_kept_clear_where_the_tool_point_would_pass():
    beside = {"id": 5, "center": [0.3, 0.36, 0.2], "size": [0.04, 0.04, 0.04]}  # 0.04 m from the straight line
    _, (bare,) = run(json.dumps(dict(STRAIGHT, parts=[beside])))
    assert bare["ok"] and bare["planner"] == "direct"
    box = {"size": [0.06, 0.08, 0.06]}  # reaches 0.04 m to either side: it would touch the part
    _, (carried,) = run(json.dumps(dict(STRAIGHT, parts=[beside], payload=box)))
    assert carried["ok"] and carried["planner"] != "direct" and carried["min_part_clearance"] >= 0.02


def test_bad_parts_are_errors_that_name_the_field():
    bad = [
        dict(STRAIGHT, parts=[_belt_part(stops_at=[0.35, 0.2, 0.2])]),  # off the line of motion
        dict(STRAIGHT, parts=[_belt_part(stops_at=[0.3, 0.0, 0.2])]),  # behind it
        dict(STRAIGHT, parts=[_belt_part(size=[0.06, 0.0, 0.06])]),
        dict(STRAIGHT, parts=[_belt_part(velocity=[3.0, 0.0, 0.0])]),
        dict(STRAIGHT, parts=[_belt_part(), _belt_part()]),
        dict(STRAIGHT, part_clearance=-0.01),
    ]
    code, resps = run("\n".join(json.dumps(b) for b in bad) + "\n" + json.dumps(STRAIGHT) + "\n")
    assert code == 2 and resps[-1]["ok"]
    errors = [r["error"] for r in resps[:-1]]
    assert all(r["status"] == "invalid_input" for r in resps[:-1])
    assert errors[0].startswith("parts.0:") and "off the part's line of motion" in errors[0]
    assert errors[1].startswith("parts.0:") and "behind" in errors[1]
    assert errors[2].startswith("parts.0.size:") and "sy = 0.0 m" in errors[2]
    assert errors[3].startswith("parts.0.velocity:") and "over 2.0 m/s" in errors[3]
    assert errors[4].startswith("parts:") and "unique" in errors[4]
    assert errors[5].startswith("part_clearance:")
