"""The production operator: his own bench, a shared fixture, human speeds, a station file a user can change."""

import json
import subprocess

import numpy as np
import pytest

from service.core import ik
from service.core.arm import HOME_POSTURE
from service.core.envelope import build_envelope, hand_sphere_radius
from service.core.separation import arm_separation
from service.core.ssm import SsmParameters, protective_separation
from simulator import station as station_file
from simulator.operator import load as load_operator
from simulator.operator import sample
from simulator.scenarios import SIDES, production, production_station

from ..helpers import SPADER

BOX_LO, BOX_HI = 0.05, 0.55


def _in_box(p: np.ndarray) -> np.ndarray:
    return np.all((p >= BOX_LO) & (p <= BOX_HI), axis=-1)


@pytest.mark.parametrize(("seed", "side"), [(1, "y+"), (2, "x+"), (3, "x-"), (4, "y+")])
def test_the_operator_works_at_his_bench_and_reaches_into_the_fixture_every_few_seconds(seed, side):
    sc = production(seed, side)
    st = sc.station
    assert st is not None
    trace = sample(sc, 90.0, 100.0)
    hands = trace.points[:, 1:]  # (n, 2, 3): the wrists
    in_box = _in_box(hands).any(axis=1)
    assert 0.1 < in_box.mean() < 0.4  # outside the box most of the time
    entries = np.flatnonzero(np.diff(in_box.astype(int)) == 1)
    assert 6 <= len(entries) <= 20  # every few seconds
    lo, hi = np.array(st.fixture_lower), np.array(st.fixture_upper)
    inside = hands[in_box.nonzero()[0]]
    deepest = inside[np.arange(len(inside)), np.argmax(_in_box(inside), axis=1)]
    near_fixture = np.all((deepest >= lo - 0.12) & (deepest <= hi + 0.12), axis=1)
    assert near_fixture.mean() > 0.95  # a hand in the box is on its way to or at the fixture, nowhere else
    speed = np.linalg.norm(np.diff(trace.points, axis=0), axis=2) / np.diff(trace.t)[:, None]
    assert speed.max() <= 2.0  # human speeds


def test_the_bench_is_where_s_p_at_the_speed_cap_puts_it_and_the_fixture_in_reach():
    st = production_station(1, "y+")
    env = build_envelope({"head": st.head, "left_wrist": st.left_rest, "right_wrist": st.right_rest},
                         hand_radius=hand_sphere_radius(0.05))
    full = protective_separation(0.25, 0.05, 0.02, SsmParameters()).total  # at T_r 0.05 s
    sc = production(1, "y+")
    fixture_goals = 0
    for g in sc.goals:
        q, _ = ik.solve(np.array(g), HOME_POSTURE, HOME_POSTURE)
        d = arm_separation(q, env).distance
        near = float(np.linalg.norm(np.array(g)[:2] - (np.array(st.fixture_lower)[:2] + st.fixture_upper[:2]) / 2))
        if near < 0.2:
            fixture_goals += 1  # the robot's work at the fixture: slowed by the resting operator, not stopped
            assert 0.25 < d < full
        else:
            assert d >= full  # its own work: beyond S_p at the cap from the operator at his bench
    assert fixture_goals == 3
    reach = np.linalg.norm(np.array(st.left_rest) - (np.array(st.fixture_lower) + st.fixture_upper) / 2)
    assert reach < 0.65  # an arm's reach from the bench, with the lean


def test_the_same_seed_draws_the_same_operator_and_another_seed_another():
    a, b, c = (sample(production(s, "y+"), 30.0, 50.0) for s in (5, 5, 6))
    assert np.array_equal(a.points, b.points) and not np.array_equal(a.points, c.points)


def test_sides_map_the_station_and_the_task_together():
    for side, to_cell in SIDES.items():
        sc = production(1, side)
        assert sc.goals[0] == tuple(float(v) for v in to_cell((0.1, 0.1, 0.15)))
        st = sc.station
        centre = (np.array(st.fixture_lower) + np.array(st.fixture_upper)) / 2
        assert np.allclose(centre, to_cell((0.3, 0.5, 0.12)), atol=1e-9)


@pytest.mark.parametrize(("change", "named"), [
    ({"hand_speed": [1.0, 2.5]}, "hand_speed"),
    ({"dwell": [3.0, 1.0]}, "dwell"),
    ({"fixture_upper": [0.42, 0.6, 0.16]}, "fixture"),
    ({"left_rest": [0.3, 0.3, 0.3]}, "left_rest"),
    ({"speed": 1}, "speed"),
])
def test_a_bad_station_file_is_refused_naming_the_field(tmp_path, change, named):
    data = production_station(1, "y+").model_dump(mode="json") | change
    path = tmp_path / "station.json"
    path.write_text(json.dumps(data))
    with pytest.raises(station_file.StationFileError, match=named):
        station_file.load(path)


def test_export_writes_the_station_the_operator_and_the_task_and_takes_a_users_station(tmp_path):
    done = subprocess.run([SPADER, "scenario", "export", "production", "--out", str(tmp_path)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    st = station_file.load(tmp_path / "production.station.json")
    assert st == production_station(1, "y+")
    task = json.loads((tmp_path / "production.task.json").read_text())
    assert task["order"] == "any" and len(task["goals"]) == 9
    played = load_operator(tmp_path / "production.operator.jsonl")
    # the user's own station: the fixture moved, a slower operator; the operator file follows it
    mine = st.model_copy(update={"fixture_lower": (0.3, 0.45, 0.1), "fixture_upper": (0.5, 0.52, 0.2),
                                 "hand_speed": (0.5, 0.8), "seed": 9})
    (tmp_path / "mine.json").write_text(station_file.dump(mine))
    out = tmp_path / "mine"
    done = subprocess.run([SPADER, "scenario", "export", "production", "--station", str(tmp_path / "mine.json"),
                           "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert station_file.load(out / "production.station.json") == mine
    theirs = load_operator(out / "production.operator.jsonl")
    assert theirs.peak_speed() <= 0.8 + 1e-6 < played.peak_speed()
    bad = subprocess.run([SPADER, "scenario", "export", "collab", "--seed", "3", "--out", str(out)],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "production" in bad.stderr
