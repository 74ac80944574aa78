"""ISO/TS 15066 speed and separation monitoring end to end: the operator walks at the moving arm at 1.6 m/s.

The four processes of the cell on ephemeral ports; the PLC's per-scan record carries what
the service wrote (separation, S_p, speed override, mode) and pybullet's true distance
between every arm link and the operator.
"""

import json

import numpy as np
import pytest

from gateway.tags import CommandMode
from simulator.cell import run_cell
from simulator.record import tool_speed
from simulator.scenarios import APPROACH

pytestmark = pytest.mark.slow  # real processes and sockets

MOVING = 0.05  # a measured tool speed above this is motion [m/s]
AT_REST = 0.01  # [m/s]
SAMPLE_STEP = 2.0 * 0.01 + 0.01  # one human update at 2 m/s (100 Hz) and a centimetre [m]


def test_operator_walking_at_the_arm_slows_then_stops_it_and_it_resumes(tmp_path):
    report = run_cell("approach", tmp_path, timeout=40.0)
    rows = [json.loads(line) for line in (tmp_path / "plc.jsonl").read_text().splitlines()]
    speed = tool_speed(rows)
    mode = np.array([r["mode"] for r in rows])
    sep = np.array([r["separation"] for r in rows])
    s_p = np.array([r["s_p"] for r in rows])
    override = np.array([r["override"] for r in rows])
    t = np.array([r["t"] for r in rows]) - report["t0"]
    inside = (t > 0.9) & (t < 3.5 + 0.1)  # the operator walks in, stands, and begins to leave

    # the arm moved at speed before the operator came close
    assert speed[(t < 0.9 + 0.2)].max() > 0.15
    # it slows: the override scales the trajectory down while still running
    slowed = inside & (mode == CommandMode.RUN) & (override > 0.0) & (override < 0.95)
    assert slowed.sum() >= 5, "the speed override never slowed the arm"
    # it stops: a protective stop while the operator is in the cell, the arm at rest
    stopped = inside & (mode == CommandMode.PROTECTIVE_STOP)
    assert stopped.any()
    s_p_rest = float(np.min(s_p[stopped & (speed < AT_REST)]))  # S_p of the standing arm
    # while it moves, the separation keeps to S_p within one human update
    moving = inside & (speed > MOVING)
    assert np.all(sep[moving] >= s_p[moving] - SAMPLE_STEP), float(np.min(sep[moving] - s_p[moving]))
    # and it is at rest before the separation falls under the standing arm's S_p
    first_under = int(np.argmax(inside & (sep < s_p_rest)))
    assert sep[first_under] < s_p_rest and speed[first_under] < AT_REST, (first_under, speed[first_under])
    # no collision, ever: pybullet's distance between every link and the operator
    assert report["collisions"] == 0 and report["true_min_separation_m"] > 0.0
    assert report["peak_tool_speed_mps"] <= 0.25
    # it resumes after the operator leaves and reaches the goal
    assert report["goal_reached"], report["move"]
    assert np.any((t > 3.5) & (mode == CommandMode.RUN) & (speed > MOVING))
    assert report["scenario"] == APPROACH.name
