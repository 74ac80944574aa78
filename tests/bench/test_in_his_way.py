"""bench.in_his_way on small runs of its own: an arm standing at the operator's fixture, and one far from it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bench import in_his_way
from service.core import ik
from service.core.arm import HOME_POSTURE

T0 = 1000.0  # the run's time zero, wall clock [s]
FIXTURE = (np.array([0.2, 0.45, 0.08]), np.array([0.4, 0.5, 0.16]))
GOALS = np.array([[0.3, 0.42, 0.2], [0.1, 0.1, 0.15]])  # above the fixture; a feeder far from it
BENCH = {"head": (0.3, 1.2, 0.62), "left_wrist": (0.42, 1.0, 0.2), "right_wrist": (0.18, 1.0, 0.2)}
REACHING = {**BENCH, "left_wrist": (0.3, 0.48, 0.12)}


def _run(tmp_path: Path, goal: int) -> Path:
    """4 s: he reaches into the fixture from 1.5 to 2.5 s; the arm stands at ``GOALS[goal]`` on one move there."""
    q = ik.solve(GOALS[goal], HOME_POSTURE, HOME_POSTURE)[0]
    with (tmp_path / "operator.jsonl").open("w") as f:
        for t, pose in ((0.0, BENCH), (1.0, BENCH), (1.5, REACHING), (2.5, REACHING), (3.0, BENCH), (4.0, BENCH)):
            f.write(json.dumps({"t": t, **{k: list(v) for k, v in pose.items()}}) + "\n")
    with (tmp_path / "plc.jsonl").open("w") as f:
        for k in range(1000):
            f.write(json.dumps({"t": T0 + 0.004 * k, "joints": q.tolist(), "mode": 1}) + "\n")
    (tmp_path / "report.json").write_text(json.dumps({"moves": [{"sent": T0, "ended": T0 + 4.0, "goal_index": goal}]}))
    return tmp_path


@pytest.mark.parametrize("goal", [0, 1])
def test_an_arm_at_his_fixture_is_in_his_way_and_one_far_from_it_is_not(tmp_path: Path, goal: int) -> None:
    r = in_his_way.measure_run(_run(tmp_path, goal), T0, FIXTURE, GOALS, 4.0)
    assert r.reaches == 1
    if goal == 0:  # standing above the fixture: in his way all the time, at his reach's start too
        assert r.out_share == 1.0 and r.at_starts == 1 and r.fixture_moves_share == 1.0
    else:
        assert r.out_share == 0.0 and r.at_starts == 0 and r.fixture_moves_share == 0.0
        assert r.other_moves_in_way == 0.0
