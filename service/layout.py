"""A cell's layout (issue 37): the workspace box and its grid, the robot's base, the fixtures, the operator's station.

A TOML file, validated with pydantic (``load``); SI units in the cell frame (metres, z up):

    [workspace]
    lower = [0.05, 0.05, 0.05]   # the box's corners [m]
    upper = [0.55, 0.55, 0.55]
    cell = 0.1                   # the grid's cell [m]
    [robot]
    base = [0.3, -0.25, 0.0]
    [[fixtures]]                 # boxes in the workspace the operator reaches into
    name = "shared"
    lower = [0.18, 0.47, 0.08]
    upper = [0.42, 0.53, 0.16]
    [station]                    # where the operator works (optional)
    head = [0.3, 1.2, 0.62]
    left_rest = [0.42, 1.0, 0.2]
    right_rest = [0.18, 1.0, 0.2]
    [plc]                        # the PLC's own guard limits, checked to agree with the planner's
    box_lower = [0.05, 0.05, 0.05]
    box_upper = [0.55, 0.55, 0.55]
    speed_cap = 0.25
    [model]
    path = "waypoints.onnx"      # relative to the layout file

Without a file the layout is the shipped cell (``DEFAULT_LAYOUT``): the 5x5x5 grid of paper 4.2.
Its ``fingerprint`` names what a waypoint model depends on (the box, the cell, the base): a model
carries the fingerprint of the layout it was trained for, and is refused for another. Cells whose
centre the arm cannot reach within its joint limits (``core.arm.reach_shortfall``) are blocked
(``unreachable``) like an obstacle, and a goal there is refused.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import replace
from functools import cached_property
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_core import ErrorDetails

from .core.geometry import FloatArray
from .core.grid import DEFAULT_GRID, Grid
from .core.kinematics import ARM_BASE
from .core.trajectory import MAX_SPEED_CAP

Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]  # [m]
DIVIDES = 1e-6  # a cell size divides the box when the cells' count is within this of a whole number [-]
AGREE = 1e-3  # the PLC's guard box agrees with the planner's within this [m]
MOSTLY_OUT = 0.5  # a box with more than this share of its cell centres out of reach is refused [-]
MAX_CELLS = 4096  # a grid larger than this is refused (the network's input grows with it) [-]


class LayoutError(ValueError):
    """The layout file is missing, is not TOML, or a field is invalid (the message names the field)."""


class Workspace(BaseModel):
    """The box the tool stays in [m] and the side of the grid's cubic cells [m]."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    lower: Vec3
    upper: Vec3
    cell: float = Field(gt=0.0, le=1.0)

    @model_validator(mode="after")
    def _divides(self) -> Workspace:
        span = np.array(self.upper) - np.array(self.lower)
        if np.any(span <= 0.0):
            raise ValueError("workspace.upper: must be above workspace.lower on every axis")
        counts = span / self.cell
        if np.any(np.abs(counts - np.round(counts)) > DIVIDES * np.maximum(counts, 1.0)):
            raise ValueError(f"workspace.cell: {self.cell} m does not divide the box ({span.round(6).tolist()} m)")
        if int(np.prod(np.round(counts))) > MAX_CELLS:
            raise ValueError(f"workspace.cell: {int(np.prod(np.round(counts)))} cells, more than {MAX_CELLS}")
        return self

    @property
    def shape(self) -> tuple[int, int, int]:
        """The grid's cells along x, y, z."""
        n = np.round((np.array(self.upper) - np.array(self.lower)) / self.cell).astype(int)
        return int(n[0]), int(n[1]), int(n[2])


class Robot(BaseModel):
    """The arm's mount: its base (link 0) in the cell frame [m], the base's axes the cell's."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    base: Vec3 = tuple(ARM_BASE.tolist())  # type: ignore[assignment]

    @field_validator("base")
    @classmethod
    def _supported(cls, v: Vec3) -> Vec3:
        if not np.allclose(v, ARM_BASE, atol=1e-9):
            raise ValueError(f"robot.base: the kinematics and the emulated arm mount the iiwa at "
                             f"{ARM_BASE.tolist()} m only, so far; move the workspace instead")
        return v


class Fixture(BaseModel):
    """A box in the workspace the operator reaches into (a shared fixture) [m]."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1, max_length=64)
    lower: Vec3
    upper: Vec3


class Station(BaseModel):
    """Where the operator works: his head and wrists at rest [m]."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    head: Vec3
    left_rest: Vec3
    right_rest: Vec3


class PlcLimits(BaseModel):
    """The PLC's own guard: the box its setpoints must stay in [m] and its speed cap [m/s]."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    box_lower: Vec3
    box_upper: Vec3
    speed_cap: float = Field(default=MAX_SPEED_CAP, gt=0.0, le=1.0)


class ModelRef(BaseModel):
    """The waypoint model of the layout (a path, relative to the layout file)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    path: str = Field(min_length=1)


class CellLayout(BaseModel):
    """A cell: its workspace and grid, the robot, the fixtures, the operator's station, the PLC's guard, the model."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    workspace: Workspace = Workspace(lower=tuple(DEFAULT_GRID.box_lo.tolist()),  # type: ignore[arg-type]
                                     upper=tuple(DEFAULT_GRID.box_hi.tolist()), cell=DEFAULT_GRID.pitch)
    robot: Robot = Robot()
    fixtures: tuple[Fixture, ...] = ()
    station: Station | None = None
    plc: PlcLimits | None = None
    model: ModelRef | None = None

    @model_validator(mode="after")
    def _agree(self) -> CellLayout:
        lo, hi = np.array(self.workspace.lower), np.array(self.workspace.upper)
        for i, f in enumerate(self.fixtures):
            if np.any(np.array(f.lower) > np.array(f.upper)):
                raise ValueError(f"fixtures[{i}].lower: must be below fixtures[{i}].upper on every axis")
            if np.any(np.array(f.lower) < lo - 1e-9) or np.any(np.array(f.upper) > hi + 1e-9):
                raise ValueError(f"fixtures[{i}]: {f.name!r} must lie in the workspace box")
        if self.plc is not None:
            agree = np.allclose(self.plc.box_lower, lo, atol=AGREE) and np.allclose(self.plc.box_upper, hi, atol=AGREE)
            if not agree:
                raise ValueError(f"plc.box_lower, plc.box_upper: the PLC's guard box {list(self.plc.box_lower)}.."
                                 f"{list(self.plc.box_upper)} m does not agree with the workspace "
                                 f"{lo.tolist()}..{hi.tolist()} m")
            if self.plc.speed_cap > MAX_SPEED_CAP + 1e-9:
                raise ValueError(f"plc.speed_cap: {self.plc.speed_cap} m/s is above the planner's cap "
                                 f"{MAX_SPEED_CAP} m/s (ISO 10218-1 reduced speed)")
        return self

    @cached_property
    def grid(self) -> Grid:
        """The grid: the workspace's cells, cell (1, 1, 1) the lowest; those out of reach blocked.

        The shipped cell's is ``DEFAULT_GRID`` itself, without its reach check run (every one of its centres is in
        reach: ``tests/service/test_layout.py`` runs the check): a request or a start-up in it never pays the IK.
        """
        origin = np.array(self.workspace.lower) - 0.5 * self.workspace.cell
        plain = Grid(self.workspace.shape, self.workspace.cell, tuple(float(c) for c in origin))  # type: ignore[arg-type]
        if plain == DEFAULT_GRID and np.allclose(self.robot.base, ARM_BASE):
            return DEFAULT_GRID
        return replace(plain, blocked=tuple(int(i) for i in np.flatnonzero(self._unreachable_in(plain))))

    @property
    def box_lo(self) -> np.ndarray:
        """The workspace box's lower corner [m], as written (the grid's own is computed from its cells)."""
        return np.array(self.workspace.lower, dtype=float)

    @property
    def box_hi(self) -> np.ndarray:
        """The workspace box's upper corner [m], as written."""
        return np.array(self.workspace.upper, dtype=float)

    @property
    def fingerprint(self) -> str:
        """What a waypoint model depends on, hashed: the box, the cell and the base (16 hex digits)."""
        w = self.workspace
        key = {"lower": [round(c, 6) for c in w.lower], "upper": [round(c, 6) for c in w.upper],
               "cell": round(w.cell, 6), "base": [round(c, 6) for c in self.robot.base]}
        return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]

    @property
    def unreachable(self) -> np.ndarray:
        """(size,) True for the cells whose centre the arm cannot reach within its joint limits."""
        return self.grid.blocked_mask

    @staticmethod
    def _unreachable_in(grid: Grid) -> np.ndarray:
        from .core.arm import reach_shortfall  # the IK: compiled on first use

        return np.array([reach_shortfall(c) > 0.0 for c in grid.centres])

    def check_reach(self) -> CellLayout:
        """The layout, or ``LayoutError`` when most of its box is out of the arm's reach."""
        out = int(self.unreachable.sum())
        if out > MOSTLY_OUT * self.grid.size:
            raise LayoutError(f"workspace: {out} of its {self.grid.size} cell centres are out of the arm's reach "
                              f"(base {list(self.robot.base)} m): move the box nearer the arm")
        return self

    def goal_problem(self, goal: FloatArray) -> str | None:
        """Why ``goal`` [m] is refused in this layout (outside the box, in a cell out of reach), or None."""
        g = np.asarray(goal, float)
        if not self.grid.contains(g, 1e-6):
            return (f"is outside the workspace box {list(self.workspace.lower)}..{list(self.workspace.upper)} m")
        i = self.grid.flat_index(self.grid.cell_of(g))
        if self.unreachable[i]:
            return "lies in a cell whose centre is out of the arm's reach (blocked in the layout's grid)"
        return None

    def model_path(self, layout_file: Path | None) -> Path | None:
        """The model the layout names, relative to its file (None: it names none)."""
        if self.model is None:
            return None
        p = Path(self.model.path)
        return p if p.is_absolute() or layout_file is None else layout_file.parent / p


DEFAULT_LAYOUT = CellLayout()
_SERVED: list[CellLayout] = [DEFAULT_LAYOUT]


def serve(layout: CellLayout) -> None:
    """Make ``layout`` this process's cell (the service runs one): requests validated without one are checked in it.

    The HTTP API's bodies are validated by FastAPI, which passes no validation context; ``create_app`` calls this
    with its settings' layout, so that a move's goals and a plan's ends are checked in the cell's own box.
    """
    _SERVED[0] = layout


def served() -> CellLayout:
    """The process's cell (``serve``; the shipped cell until then)."""
    return _SERVED[0]


def load(path: Path | str) -> CellLayout:
    """The layout in the TOML file ``path``; ``LayoutError`` naming the file and the field on any problem."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise LayoutError(f"{path}: no such layout file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LayoutError(f"{path}: cannot read it ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise LayoutError(f"{path}: not TOML ({exc})") from None
    try:
        layout = CellLayout.model_validate(data)
    except ValidationError as exc:
        raise LayoutError(f"{path}: " + "; ".join(_field_error(e) for e in exc.errors())) from None
    return layout.check_reach()


def _field_error(e: ErrorDetails) -> str:
    """One pydantic error as 'field.path: message' (a message that names its field already, as it is)."""
    where = ".".join(str(p) for p in e.get("loc", ()))
    msg = str(e.get("msg", "")).removeprefix("Value error, ")
    return msg if not where or msg.startswith(where) else f"{where}: {msg}"
