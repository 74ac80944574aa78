"""What no choice of goal can win back: the production operator's reaches slow every leg of the task."""

import numpy as np

from bench import reach_stall
from simulator.scenarios import production


def test_the_legs_slow_only_while_his_hand_is_in_the_cell_and_less_with_his_monitored_speed():
    seconds = 30.0
    rate = reach_stall.progress(seconds, "y+", 4, measured=False)
    sc = production(4, "y+", seconds)
    times = np.arange(0.0, seconds, reach_stall.STEP)
    in_cell = np.array([min(sc.human_at(float(t))[k][1] for k in ("left_wrist", "right_wrist")) < 0.8 for t in times])
    slowed = rate < reach_stall.SLOWED
    assert slowed.any() and not slowed[~in_cell].any()  # at his bench every leg runs at the cap
    iso, measured = reach_stall.stall(seconds, "y+", 4, False), reach_stall.stall(seconds, "y+", 4, True)
    assert 0.0 < iso.estimate < 1.0 and iso.lost > 0.0
    assert measured.lost < iso.lost  # a hand dwelling in the fixture is slow: the monitor allows more
    lines = reach_stall.section([("ISO 13855", iso), ("measured", measured)], seconds)
    assert lines[0] == reach_stall.BEGIN and lines[-1] == reach_stall.END and any("y+-4" in x for x in lines)


def test_the_floor_is_taken_from_the_benchmark_s_own_runs():
    def absent(moves: list[float]) -> dict:
        return {"task_seconds": 90.0, "moves": [{"seconds": s} for s in moves]}

    def spader(t_r: float) -> dict:
        return {"reaction_time_s": {"reaction_time": t_r, "update_interval": 0.01}}

    runs = {"a": {"absent-any": absent([1.5] * 40), "spader-any": spader(0.04)},
            "b": {"absent-any": absent([1.7] * 45), "spader-any": spader(0.06)}}
    floor = reach_stall.Floor.from_collab(runs)
    assert floor.reaction_time == 0.05 and floor.update_interval == 0.01
    assert abs(floor.stand - (0.75 + 0.3) / 2) < 1e-9  # (90 - 60) / 40 and (90 - 76.5) / 45, their median
    assert reach_stall.Floor.from_collab({}) == reach_stall.Floor()  # no runs: the documented defaults
