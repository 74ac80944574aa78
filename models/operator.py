"""A parametric upper-body model of an operator working at the cell (cf. paper Fig. 6).

The operator stands at one of the four sides of the workspace box, facing into it, may
lean in, and moves each hand in one of three motion forms: reaching into the cell,
resting near the body, or crossing over to the other side. Only the head and the two
wrists are returned: they are what the wearable sensors measure and what the network and
the default envelope read.
"""

from __future__ import annotations

import numpy as np

from service.core.geometry import FloatArray
from service.core.grid import Grid

ARM_LENGTH = 0.65  # shoulder to wrist, fully stretched [m]
SHOULDER_DROP = 0.25  # shoulders below the head [m]
SHOULDER_HALF_WIDTH = 0.18  # shoulder offset from the body axis [m]
HEAD_HEIGHT = (0.45, 0.65)  # head height range above the cell floor [m]
STANDOFF = (-0.05, 0.15)  # body axis outside the box face (negative: inside) [m]
LEAN = (0.0, 0.25)  # head leaning into the cell [m]
REACH_HEIGHT = (0.05, 0.40)  # heights a reaching hand works at [m]
_INWARD = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0]])
_UP = np.array([0.0, 0.0, 1.0])


def sample_operator(rng: np.random.Generator, grid: Grid) -> dict[str, list[float]]:
    """Head and wrists [m] of one random operator pose, wrists kept inside the workspace box."""
    lo, hi = grid.box_lo, grid.box_hi
    side = int(rng.integers(4))
    inward = _INWARD[side]
    left = np.cross(_UP, inward)  # facing ``inward`` with z up, the left hand is on this side
    axis = int(np.flatnonzero(inward)[0])
    face = lo[axis] if inward[axis] > 0 else hi[axis]
    body = np.zeros(3)
    body[axis] = face - inward[axis] * rng.uniform(*STANDOFF)
    along = 1 - axis if axis < 2 else 0
    body[along] = rng.uniform(lo[along], hi[along])
    head = body + rng.uniform(*LEAN) * inward + rng.uniform(*HEAD_HEIGHT) * _UP
    shoulders = {s: head - SHOULDER_DROP * _UP + sign * SHOULDER_HALF_WIDTH * left
                 for s, sign in (("left", 1.0), ("right", -1.0))}
    forms = ["reach", "rest", "cross"]
    form = {"left": forms[int(rng.choice(3, p=[0.55, 0.25, 0.2]))],
            "right": forms[int(rng.choice(3, p=[0.55, 0.25, 0.2]))]}
    if form["left"] == form["right"] == "cross":  # both arms cannot cross in front of each other
        form["right"] = "reach"
    out: dict[str, list[float]] = {"head": head.tolist()}
    for s in ("left", "right"):
        sh = shoulders[s]
        other = shoulders["right" if s == "left" else "left"]
        if form[s] == "reach":
            target = np.array([rng.uniform(lo[0], hi[0]), rng.uniform(lo[1], hi[1]), rng.uniform(*REACH_HEIGHT)])
        elif form[s] == "rest":
            target = sh - rng.uniform(0.2, 0.35) * _UP + rng.uniform(0.05, 0.2) * inward + rng.normal(0, 0.03, 3)
        else:  # cross over in front of the body to the other side
            target = other + rng.uniform(0.1, 0.35) * inward - rng.uniform(0.1, 0.3) * _UP
        out[f"{s}_wrist"] = _wrist(sh, target, lo, hi).tolist()
    return out


def _wrist(shoulder: FloatArray, target: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """The hand at ``target``, pulled back to arm's length from the shoulder, inside the box."""
    reach = target - shoulder
    n = float(np.linalg.norm(reach))
    if n > ARM_LENGTH:
        target = shoulder + reach * (ARM_LENGTH / n)
    return np.clip(target, lo, hi)
