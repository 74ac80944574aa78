"""The robot's task in a cell run: where the tool starts, the goals it visits, how long it dwells, how often.

A task file (``spader cell --task FILE``) is one JSON object::

    {"start": [0.1, 0.1, 0.5],
     "goals": [[0.1, 0.12, 0.3], {"at": [0.45, 0.4, 0.4], "dwell": 1.0}],
     "order": "fixed", "dwell": 0.5, "repeats": 3, "first_move_at": 0.5, "move_timeout": 25.0,
     "duration": null}

Each cycle visits every goal once, ``repeats`` times (``null``: over and over until ``duration``
ends, seconds from the first move; a ``null`` duration: when the repeats are done). With
``"order": "fixed"`` (the default) the goals are visited in the order written; with ``"any"``
each move offers every goal still pending in the cycle but the one the arm stands at, and the
service chooses (a move with alternatives). After each goal is reached the tool dwells there (its
own ``dwell`` or the task's) before the next move is commanded. A move not ended after
``move_timeout`` counts as timed out (its goal is skipped in the cycle) and the next is commanded.
Positions in metres in the cell frame, times in seconds; every goal must lie in the workspace box
and within the arm's reach.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from service.core.arm import reach_shortfall
from service.layout import DEFAULT_LAYOUT, CellLayout

Vec3 = tuple[float, float, float]


def _in_box(v: Vec3, info: ValidationInfo) -> Vec3:
    """In the workspace box: the shipped cell's, or that of the layout in the validation's context (``layout``)."""
    layout = (info.context or {}).get("layout")
    lo, hi = (layout or DEFAULT_LAYOUT).box_lo, (layout or DEFAULT_LAYOUT).box_hi
    if not all(math.isfinite(c) for c in v):
        raise ValueError("must be three finite numbers [m]")
    for axis, c, a, b in zip("xyz", v, lo, hi, strict=True):
        if not a - 1e-9 <= c <= b + 1e-9:
            raise ValueError(f"{axis} = {c:g} m is outside the workspace box [{a:g}, {b:g}] m")
    return v


def _reachable(v: Vec3) -> Vec3:
    short = reach_shortfall(np.array(v, dtype=float))
    if short > 0.0:
        raise ValueError(f"is out of the arm's reach within its joint limits (by {short:.3f} m)")
    return v


BoxPoint = Annotated[Vec3, AfterValidator(_in_box), AfterValidator(_reachable)]


class Goal(BaseModel):
    """A goal and, optionally, its own dwell."""

    model_config = ConfigDict(extra="forbid")

    at: BoxPoint
    dwell: float | None = Field(default=None, ge=0.0, le=600.0)  # [s]


class Task(BaseModel):
    """Start, goals, dwell [s], repeats (None: until the run ends), first move time [s], move timeout [s]."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    start: BoxPoint = (0.1, 0.1, 0.5)
    goals: tuple[Goal, ...] = Field(min_length=1)
    order: Literal["fixed", "any"] = "fixed"  # fixed: in the order written; any: the service chooses in each cycle
    dwell: float = Field(default=0.0, ge=0.0, le=600.0)
    repeats: int | None = Field(default=1, ge=1, le=100000)
    first_move_at: float = Field(default=0.5, ge=0.0, le=600.0)
    move_timeout: float = Field(default=25.0, gt=0.0, le=3600.0)
    duration: float | None = Field(default=None, gt=0.0, le=86400.0)

    @model_validator(mode="after")
    def _ends(self) -> Task:
        if self.repeats is None and self.duration is None:
            raise ValueError("duration: needed when repeats is null (the task would never end)")
        return self

    @field_validator("goals", mode="before")
    @classmethod
    def _goal_forms(cls, v: object) -> object:
        if isinstance(v, list | tuple):
            return [{"at": g} if isinstance(g, list | tuple) else g for g in v]
        return v

    @staticmethod
    def single(start: Vec3, goal: Vec3, first_move_at: float = 0.5, move_timeout: float = 40.0) -> Task:
        """One move from ``start`` to ``goal``."""
        return Task(start=start, goals=(Goal(at=goal),), first_move_at=first_move_at, move_timeout=move_timeout)


class TaskFileError(ValueError):
    """A malformed task file: the message names the file and the field (and the line for JSON syntax)."""


def parse(text: str, source: str = "<task>", layout: CellLayout | None = None) -> Task:
    """A task from its JSON text (its points in ``layout``'s box; default: the shipped cell's)."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise TaskFileError(f"{source}:{exc.lineno}: not JSON ({exc.msg} at column {exc.colno})") from None
    try:
        return Task.model_validate(data, context={"layout": layout})
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "task"
        line = _line_of(text, err["loc"])
        msg = err["msg"].removeprefix("Value error, ")
        raise TaskFileError(f"{source}:{line}: {field}: {msg}") from None


def _line_of(text: str, loc: tuple) -> int:
    """The line where the field at ``loc`` is written (its key's first appearance), else 1."""
    key = next((p for p in loc if isinstance(p, str) and p != "at"), None)
    if key is None:
        return 1
    for n, line in enumerate(text.splitlines(), start=1):
        if f'"{key}"' in line:
            return n
    return 1


def load(path: Path, layout: CellLayout | None = None) -> Task:
    """The task file at ``path`` (in ``layout``'s box; default: the shipped cell's); raises TaskFileError."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise TaskFileError(f"{path}: cannot be read ({exc})") from None
    return parse(text, str(path), layout)


def dump(task: Task) -> str:
    """The task as the JSON of a task file, one field per line."""
    data = task.model_dump(mode="json")
    data["goals"] = [g["at"] if g["dwell"] is None else g for g in data["goals"]]
    fields = [f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in data.items()]
    return "{\n" + ",\n".join(fields) + "\n}\n"
