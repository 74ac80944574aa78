"""The shipped model on a small held-out file (tests/data/heldout.npz, seed 2026, not in training).

These are regression floors a little under what the shipped waypoint-set network measures
on this file (R 0.971, MSE 0.0012, cell hit 97.3 %, first-choice validity 99.3 %, mlp
success 100 %). The issue's goals are MSE <= 0.0025 and first-choice >= 95 %, which hold
here too, and R >= 0.98, which the network does not quite reach (0.9796 on the
50,000-sample test split): see models/MODEL_CARD.md.
"""

from pathlib import Path

import numpy as np

from models import SHIPPED_MODEL
from models.dataset import scenarios
from models.train import planner_metrics, regression_metrics
from service.mlp import WaypointModel

HELDOUT = Path(__file__).resolve().parents[1] / "data" / "heldout.npz"


def test_shipped_model_metrics_do_not_regress():
    data = dict(np.load(HELDOUT))
    pred = WaypointModel.load(SHIPPED_MODEL).scores(data["inputs"])
    r, mse, hit = regression_metrics(pred, data["targets"])
    first, success, _ = planner_metrics(pred, scenarios(data), [None] * len(pred))
    assert r >= 0.95 and mse <= 0.0025 and hit >= 0.95
    assert first >= 0.95 and success >= 0.98
