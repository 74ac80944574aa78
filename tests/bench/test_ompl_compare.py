"""The OMPL comparison runs end to end and judges both planners with the same exact check."""

import json

import numpy as np

from bench.ompl_compare import _exactly_valid, compare_in_subprocess
from service.core.envelope import build_envelope

HUMAN = {"head": [0.22, 0.7, 0.62], "left_wrist": [0.27, 0.24, 0.27], "right_wrist": [0.05, 0.62, 0.12]}


def test_both_planners_solve_and_verify(tmp_path):
    scen = [{"start": [0.1, 0.1, 0.45], "goal": [0.45, 0.4, 0.3], "human": HUMAN},
            {"start": [0.45, 0.1, 0.1], "goal": [0.1, 0.4, 0.1], "human": HUMAN}]
    path = tmp_path / "scen.jsonl"
    path.write_text("".join(json.dumps(s) + "\n" for s in scen))
    r = compare_in_subprocess(path, seeds=2)
    assert r["search"]["n"] == 2 and r["ompl RRTConnect"]["n"] == 4
    assert r["search"]["valid"] == 1.0 and r["ompl RRTConnect"]["ok"] == 1.0
    assert 0.8 < r["length_ratio"] < 2.0  # OMPL's simplified paths are not shorter than the lattice optimum by much


def test_the_exact_check_rejects_a_path_through_the_hand():
    env = build_envelope(HUMAN)
    through = np.array([[0.1, 0.1, 0.45], [0.27, 0.24, 0.27], [0.45, 0.4, 0.3]])
    assert not _exactly_valid(through, env, 0.05)
