import json

import numpy as np

from models.dataset import card, generate, make_sample, scenarios, to_arrays, write
from models.operator import sample_operator
from service.core.cellpath import grid_path
from service.core.envelope import build_envelope
from service.core.grid import DEFAULT_GRID
from service.core.pipeline import PlanProblem, realise


def test_operator_poses_are_plausible():
    rng = np.random.default_rng(3)
    for _ in range(200):
        h = sample_operator(rng, DEFAULT_GRID)
        assert 0.45 <= h["head"][2] <= 0.65 + 1e-9
        for w in ("left_wrist", "right_wrist"):
            assert DEFAULT_GRID.contains(np.array(h[w]))


def test_samples_are_deterministic_and_independent_of_jobs():
    a = generate(60, seed=5, jobs=1, progress=False)
    b = generate(60, seed=5, jobs=2, progress=False)
    assert a == b
    assert make_sample(5, 7) == a[7]
    assert generate(5, seed=6, progress=False) != a[:5]


def test_labels_are_verified_and_arrays_consistent(tmp_path):
    samples = generate(40, seed=11, progress=False)
    c = write(tmp_path / "d.npz", samples, 11, 1.0)
    data = dict(np.load(tmp_path / "d.npz"))
    assert data["inputs"].shape == data["targets"].shape == (40, 125)
    assert set(np.unique(data["inputs"])) <= {-0.5, 0.0, 0.5, 1.0}
    assert np.all((data["targets"] > 0).sum(axis=1) == data["n_waypoints"])
    for k, (s, req) in enumerate(zip(samples, scenarios(data), strict=True)):
        # the label is a function of the network input alone, and it verifies on the continuous scene
        label = grid_path(data["inputs"][k], DEFAULT_GRID)
        assert label is not None and list(label.cells) == s.cells
        env = build_envelope(req["human"])
        wps = np.array([DEFAULT_GRID.centre(cell) for cell in s.cells]).reshape(-1, 3)
        assert realise(PlanProblem(np.array(req["start"]), np.array(req["goal"]), env), wps) is not None
    card_file = json.loads((tmp_path / "d.card.json").read_text())
    assert card_file == c and c["samples"] == 40 and c["seed"] == 11
    assert sum(c["waypoint_histogram"].values()) == 40
    assert 0.0 <= c["direct_blocked_share"] <= 1.0
    assert card(samples, 11, 1.0)["generator_version"] == c["generator_version"]
    assert to_arrays(samples)["inputs"].dtype == np.float32
