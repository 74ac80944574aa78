"""bench.stop_cause on small runs of its own: a hand that comes to a standing arm, an arm that drives to a hand."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from bench import stop_cause
from service.core import ik
from service.core.arm import HOME_POSTURE

T0 = 1000.0  # the run's time zero, wall clock [s]
NEAR_HAND = {"head": (0.3, 0.95, 0.62), "left_wrist": (0.45, 0.5, 0.35), "right_wrist": (0.05, 0.8, 0.12)}
FAR_HAND = {**NEAR_HAND, "left_wrist": (0.3, 0.8, 0.2)}


def _joints(tool: tuple[float, float, float]) -> np.ndarray:
    return ik.solve(np.array(tool), HOME_POSTURE, HOME_POSTURE)[0]


def _run(tmp_path: Path, poses: list[tuple[float, dict]], joints_at, stops_at: list[float]) -> Path:  # noqa: ANN001
    """A 2 s record at 250 Hz with protective stops (mode 2 for 0.2 s) at ``stops_at`` [s]."""
    with (tmp_path / "operator.jsonl").open("w") as f:
        for t, pose in poses:
            f.write(json.dumps({"t": t, **{k: list(v) for k, v in pose.items()}}) + "\n")
    with (tmp_path / "plc.jsonl").open("w") as f:
        for k in range(500):
            t = 0.004 * k
            stopped = any(s <= t < s + 0.2 for s in stops_at)
            f.write(json.dumps({"t": T0 + t, "joints": joints_at(t).tolist(), "mode": 2 if stopped else 1}) + "\n")
    return tmp_path


def test_a_hand_that_comes_to_a_standing_arm_is_the_operator_s_part(tmp_path: Path) -> None:
    q = _joints((0.35, 0.3, 0.35))
    run = _run(tmp_path, [(0.0, FAR_HAND), (0.5, FAR_HAND), (1.0, NEAR_HAND), (2.0, NEAR_HAND)], lambda t: q, [1.0])
    stops = stop_cause.measure_run(run, T0)
    assert len(stops) == 1 and abs(stops[0]["t"] - 1.0) < 0.005
    x = stops[0]
    assert x["operator_m"] < -0.1 and x["arm_m"] == 0.0
    assert abs(x["before_m"] - x["at_m"] + x["operator_m"]) < 1e-9  # the arm stood: the operator's part is all of it
    s = stop_cause.summary(stops)
    assert s["stops"] == 1 and s["arm_closed"] == 0
    table = stop_cause.lines({"SPADER": s, "operator absent": None, "SSM": stop_cause.summary([])})
    assert [r for r in table if r.startswith("| SPADER | 1 | ")] and not [r for r in table if "absent" in r or
                                                                           r.startswith("| SSM")]


def test_an_arm_that_drives_to_a_still_hand_is_the_arm_s_part(tmp_path: Path) -> None:
    far, near = _joints((0.1, 0.15, 0.3)), _joints((0.35, 0.3, 0.35))

    def joints_at(t: float) -> np.ndarray:  # from far to near between 0.5 and 1.0 s, then standing
        w = min(max((t - 0.5) / 0.5, 0.0), 1.0)
        return (1 - w) * far + w * near

    run = _run(tmp_path, [(0.0, NEAR_HAND), (2.0, NEAR_HAND)], joints_at, [1.0, 1.6])
    stops = stop_cause.measure_run(run, T0)
    assert len(stops) == 2  # one a stop, however long it lasts
    first = stops[0]
    assert first["arm_m"] < -0.05 and first["operator_m"] == 0.0
    s = stop_cause.summary(stops)
    assert s["arm_closed"] == 1 and s["lost_m"] > 0.05  # the second stop: neither moved in the 0.5 s before it
    assert abs(stops[1]["arm_m"]) < 1e-9 and abs(stops[1]["operator_m"]) < 1e-9
