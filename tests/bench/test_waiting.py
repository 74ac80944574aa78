"""bench.waiting on a small run of its own: an arm standing with its elbow beside the operator's hand."""

from __future__ import annotations

import json
from pathlib import Path

from bench import waiting
from service.core import ik
from service.core.arm import HOME_POSTURE
from service.core.envelope import build_envelope
from service.core.kinematics import tool_position
from service.core.separation import arm_separation
from service.settings import Settings
from tests.service.core.test_arm import BESIDE_THE_ELBOW, GOAL, START


def _run(tmp_path: Path, monitored: float) -> tuple[Path, dict, float]:
    """A 2 s run: a move pending, the arm standing at GOAL in the plain posture, the operator still."""
    q = ik.solve(GOAL, ik.solve(START, HOME_POSTURE, HOME_POSTURE)[0], HOME_POSTURE)[0]
    t0 = 1000.0
    with (tmp_path / "operator.jsonl").open("w") as f:
        for t in (0.0, 5.0):
            f.write(json.dumps({"t": t, **{k: list(v) for k, v in BESIDE_THE_ELBOW.items()}}) + "\n")
    with (tmp_path / "plc.jsonl").open("w") as f:
        for k in range(500):
            f.write(json.dumps({"t": t0 + 0.004 * k, "sim_t": 0.004 * k, "tool": tool_position(q[None])[0].tolist(),
                                "joints": q.tolist(), "separation": monitored, "s_p": 0.15}) + "\n")
    report = {"t0": t0, "moves": [{"sent": t0, "ended": t0 + 2.0}]}
    env = build_envelope(BESIDE_THE_ELBOW, None, Settings().hand_radius)
    return tmp_path, report, arm_separation(q, env).distance


def test_the_gain_of_a_swivel_is_counted_where_the_monitor_lets_the_arm_move(tmp_path: Path) -> None:
    run_dir, report, before = _run(tmp_path, monitored=0.25)
    s = waiting.summary([waiting.measure_run(run_dir, report)])
    assert s is not None
    assert 1.5 <= s["standstill_s"] <= 2.1
    assert s["gain_p50_m"] >= 0.05 and s["gain_free_p50_m"] == s["gain_p50_m"]
    assert s["free_s"] == s["standstill_s"] and s["freed_s"] == 0.0
    assert abs(sum(s["nearest_link_share"].values()) - 1.0) < 1e-9
    assert before < 0.0  # the elbow stood inside the hand's envelope
    assert "| SPADER | " in "\n".join(waiting.lines({"SPADER": s}))


def test_a_standstill_under_s_p_is_not_free_unless_the_swivel_frees_it(tmp_path: Path) -> None:
    run_dir, report, _ = _run(tmp_path, monitored=0.17)  # under S_p(0) + the resume margin
    s = waiting.summary([waiting.measure_run(run_dir, report)])
    assert s is not None and s["free_s"] == 0.0
    assert s["freed_s"] == s["standstill_s"]  # the gain (over 5 cm) lifts 0.17 m over 0.20 m
    assert waiting.summary([{"samples": []}]) is None
