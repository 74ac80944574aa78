"""The shipped model on a small held-out file (tests/data/heldout.npz, seed 2026, not in training).

These are regression floors a little under what the shipped model measures on this file
(R 0.686, MSE 0.0113, cell hit 71 %, first-choice validity 90 %, mlp success 100 %), not the
issue's goals (R >= 0.98, MSE <= 0.0025, first-choice >= 95 %), which the shipped model
does not reach: see models/MODEL_CARD.md.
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
    assert r >= 0.62 and mse <= 0.0135 and hit >= 0.64
    assert first >= 0.84 and success >= 0.97
