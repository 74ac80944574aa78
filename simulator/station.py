"""An operator who works where his parts are: his own bench beside the cell, and a shared fixture in it.

The paper's shared assembly: the operator does his own work at his station, his hands outside the
workspace box most of the time with small working motions; every few seconds one hand reaches
into a shared fixture in the cell to place or take a part, dwells there and returns. A ``Station``
(a JSON file, ``spader scenario export production`` writes one beside the operator and the task)
holds the layout and the timing; ``operator_of`` draws the operator from it, repeatably by its seed.

The built-in layout (``production_station``) puts the bench where a real cell would: the operator
at rest is beyond the protective separation distance S_p at the speed cap (ISO/TS 15066, about
0.45 m at T_r 0.05 s) from the arm at every goal of the robot's own work, so that work runs at full
speed while he works at his bench; the fixture lies at the cell's edge nearest him, in his reach,
where the arm slows and stops for him. Positions in metres in the cell frame, times in seconds.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator, model_validator

from service.layout import DEFAULT_LAYOUT, CellLayout

Vec3 = tuple[float, float, float]
Range = tuple[float, float]
MAX_HAND_SPEED = 2.0  # the fastest a reach's hand may be drawn (the human speed) [m/s]
HAND_ACCELERATION = 10.0  # a reach's peak acceleration at most (the service's a_h) [m/s^2]
MIN_SPAN = 0.25  # no hand motion is quicker than this [s]


def _ordered(v: Range) -> Range:
    if not (math.isfinite(v[0]) and math.isfinite(v[1]) and 0.0 <= v[0] <= v[1]):
        raise ValueError("must be [least, most], finite, 0 <= least <= most")
    return v


class Station(BaseModel):
    """The operator's station, the shared fixture and the timing of his reaches; SI units."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    seed: int = Field(ge=0)
    duration: float = Field(gt=0.0, le=86400.0)  # how long the operator works [s]
    head: Vec3  # at the bench [m]
    left_rest: Vec3  # the wrists at the bench [m]
    right_rest: Vec3
    bench_motion: float = Field(default=0.025, ge=0.0, le=0.2)  # the working motions at the bench, at most [m]
    bench_period: Range = (0.6, 1.5)  # a working motion every [s]
    fixture_lower: Vec3  # the fixture's box in the cell, where the hand goes to place or take a part [m]
    fixture_upper: Vec3
    lean: Vec3 = (0.0, 0.0, 0.0)  # the head's displacement while a hand is in the fixture [m]
    reach_every: Range = (3.0, 8.0)  # from a hand's return to the next reach [s]
    dwell: Range = (1.0, 3.0)  # a hand's stay in the fixture [s]
    hand_speed: Range = (1.0, 1.8)  # a reach's peak hand speed [m/s]

    @field_validator("bench_period", "reach_every", "dwell", "hand_speed")
    @classmethod
    def _ranges(cls, v: Range) -> Range:
        return _ordered(v)

    @field_validator("hand_speed")
    @classmethod
    def _human(cls, v: Range) -> Range:
        if v[1] > MAX_HAND_SPEED or v[0] <= 0.0:
            raise ValueError(f"a reach's peak hand speed must be in (0, {MAX_HAND_SPEED}] m/s")
        return v

    @model_validator(mode="after")
    def _layout(self, info: ValidationInfo) -> Station:
        """The fixture in the workspace box, the hands at rest outside it: the shipped cell's box or a layout's.

        The layout is the validation's context's (``layout``), if any.
        """
        layout = (info.context or {}).get("layout")
        box_lo, box_hi = (layout or DEFAULT_LAYOUT).box_lo, (layout or DEFAULT_LAYOUT).box_hi
        lo, hi = np.array(self.fixture_lower), np.array(self.fixture_upper)
        if np.any(lo > hi):
            raise ValueError("fixture_lower: must be below fixture_upper on every axis")
        if np.any(lo < box_lo - 1e-9) or np.any(hi > box_hi + 1e-9):
            raise ValueError("fixture_lower, fixture_upper: the fixture must lie in the workspace box "
                             f"[{box_lo.tolist()}, {box_hi.tolist()}] m")
        for name in ("left_rest", "right_rest"):
            p = np.array(getattr(self, name))
            if np.all(p >= box_lo - 1e-9) and np.all(p <= box_hi + 1e-9):
                raise ValueError(f"{name}: the hands rest at the operator's own bench, outside the workspace box")
        return self


class StationFileError(ValueError):
    """A malformed station file: the message names the file and the field."""


def load(path: Path, layout: CellLayout | None = None) -> Station:
    """The station file at ``path`` (in ``layout``'s box; default: the shipped cell's); raises StationFileError."""
    try:
        return Station.model_validate(json.loads(path.read_text()), context={"layout": layout})
    except (OSError, UnicodeDecodeError) as exc:
        raise StationFileError(f"{path}: cannot be read ({exc})") from None
    except json.JSONDecodeError as exc:
        raise StationFileError(f"{path}:{exc.lineno}: not JSON ({exc.msg})") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "station"
        raise StationFileError(f"{path}: {field}: {err['msg'].removeprefix('Value error, ')}") from None


def dump(station: Station) -> str:
    """The station as the JSON of a station file, one field per line."""
    data = station.model_dump(mode="json")
    return "{\n" + ",\n".join(f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in data.items()) + "\n}\n"


def operator_of(station: Station) -> tuple[tuple[tuple[float, dict[str, Vec3]], ...], tuple[float, ...]]:
    """Key poses and transition times of the operator at ``station``, repeatably by its seed.

    At the bench each hand makes a small working motion every ``bench_period`` (within
    ``bench_motion`` of its rest, slowly). After ``reach_every`` one hand (left or right, drawn)
    reaches to a random point of the fixture, the head leaning in, in a smoothstep whose peak
    speed is drawn from ``hand_speed`` (and whose peak acceleration is at most ``HAND_ACCELERATION``),
    places or takes its part (a nudge of 2 cm halfway through its ``dwell``) and returns to the bench.
    """
    rng = np.random.default_rng(station.seed)
    head = np.array(station.head)
    rest = {"left_wrist": np.array(station.left_rest), "right_wrist": np.array(station.right_rest)}
    lo, hi = np.array(station.fixture_lower), np.array(station.fixture_upper)
    pose = {"head": head.copy(), **{k: v.copy() for k, v in rest.items()}}
    keys: list[tuple[float, dict[str, Vec3]]] = [(0.0, _as_pose(pose))]
    spans: list[float] = [MIN_SPAN]

    def move(t: float, new: dict[str, np.ndarray], speed: float) -> float:
        d = max(float(np.linalg.norm(new[k] - pose[k])) for k in new)
        # a smoothstep over ``span`` peaks at 1.5 d / span in speed and 6 d / span^2 in acceleration
        span = max(1.5 * d / speed, math.sqrt(6.0 * d / HAND_ACCELERATION), MIN_SPAN)
        pose.update({k: v.copy() for k, v in new.items()})
        keys.append((t + span, _as_pose(pose)))
        spans.append(span)
        return t + span

    t = 0.0
    next_reach = float(rng.uniform(*station.reach_every))
    while t < station.duration:
        if t < next_reach:  # working at the bench
            t += float(rng.uniform(*station.bench_period))
            work = {k: rest[k] + _within(rng, station.bench_motion) for k in rest}
            t = move(t, {"head": head + _within(rng, 0.01), **work}, 0.2)
            continue
        hand = ("left_wrist", "right_wrist")[int(rng.integers(2))]
        target = rng.uniform(lo, hi)
        t = move(t, {"head": head + np.array(station.lean), hand: target}, float(rng.uniform(*station.hand_speed)))
        stay = float(rng.uniform(*station.dwell))
        t = move(t + stay / 2, {hand: np.clip(target + _within(rng, 0.02), lo, hi)}, 0.2)
        t = move(t + stay / 2, {"head": head, hand: rest[hand]}, float(rng.uniform(*station.hand_speed)))
        next_reach = t + float(rng.uniform(*station.reach_every))
    return tuple(keys), tuple(spans)


def _within(rng: np.random.Generator, r: float) -> np.ndarray:
    return rng.uniform(-r, r, 3) if r > 0.0 else np.zeros(3)


def _as_pose(pose: dict[str, np.ndarray]) -> dict[str, Vec3]:
    return {k: (float(v[0]), float(v[1]), float(v[2])) for k, v in pose.items()}
