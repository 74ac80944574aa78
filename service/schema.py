"""The `spader plan` contract as pydantic v2 models, shared by the CLI and the HTTP API.

SI units throughout: metres, seconds, the cell frame with z up.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from .core.arm import reach_shortfall
from .core.envelope import DEFAULT_CLEARANCE, KEYPOINTS
from .core.fusion import ANCHORS
from .core.parts import DEFAULT_PART_CLEARANCE, ON_TRACK_TOLERANCE
from .core.trajectory import DEFAULT_MAX_ACCELERATION, MAX_SPEED_CAP
from .layout import DEFAULT_LAYOUT, CellLayout, served


def _three_coordinates(v: object) -> object:
    if isinstance(v, list | tuple) and len(v) != 3:
        raise ValueError(f"expected [x, y, z], a list of 3 numbers, got {len(v)}")
    return v


# A list of exactly three numbers (not a tuple: "prefixItems" trips up some OpenAPI tools).
Vec3 = Annotated[
    list[float],
    BeforeValidator(_three_coordinates),
    Field(min_length=3, max_length=3, description="[x, y, z] in metres, cell frame, z up"),
]
KeypointName = Literal[
    "head", "left_wrist", "right_wrist", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow"
]
assert set(KeypointName.__args__) == set(KEYPOINTS)  # type: ignore[attr-defined]

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False)


class Human(BaseModel):
    """Keypoints of the operator [m]; head and wrists required, shoulders and elbows optional."""

    model_config = _STRICT

    head: Vec3
    left_wrist: Vec3
    right_wrist: Vec3
    left_shoulder: Vec3 | None = None
    right_shoulder: Vec3 | None = None
    left_elbow: Vec3 | None = None
    right_elbow: Vec3 | None = None
    sigma: dict[KeypointName, Annotated[float, Field(ge=0.0, le=1.0)]] | None = Field(
        default=None, description="standard deviation per keypoint [m]; inflates its radius by 3 sigma"
    )

    def keypoints(self) -> dict[str, list[float]]:
        """The keypoints that are given, by name."""
        return {k: v for k in KEYPOINTS if (v := getattr(self, k)) is not None}


MAX_PARTS = 32  # parts one request may name [-]
MAX_PART_SPEED = 2.0  # a part faster than this is not a part on a belt [m/s]
MAX_PART_REACH = 10.0  # a part's coordinates [m]: one farther is not in this cell
Size3 = Annotated[
    list[float],
    BeforeValidator(_three_coordinates),
    Field(min_length=3, max_length=3, description="[sx, sy, sz], the box's edges along the cell's axes [m]"),
]


def _positive_size(v: list[float]) -> list[float]:
    for axis, x in zip("xyz", v, strict=True):
        if not 0.0 < x <= 1.0:
            raise ValueError(f"s{axis} = {x} m: an edge must be in (0, 1] m")
    return v


class PartIn(BaseModel):
    """A part as an axis-aligned box with known motion: at time t its centre is ``center + velocity * t``."""

    model_config = _STRICT

    id: int = Field(ge=0, le=65535)
    center: Vec3
    size: Annotated[Size3, AfterValidator(_positive_size)]
    velocity: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0], description="[m/s]")
    stops_at: Vec3 | None = Field(default=None, description="it stops here once reached, on its line of motion [m]")

    @field_validator("center", "stops_at")
    @classmethod
    def _near_the_cell(cls, v: list[float] | None) -> list[float] | None:
        for axis, x in zip("xyz", v or (), strict=False):
            if abs(x) > MAX_PART_REACH:
                raise ValueError(f"{axis} = {x} m is more than {MAX_PART_REACH} m from the cell's origin")
        return v

    @field_validator("velocity")
    @classmethod
    def _belt_speed(cls, v: list[float]) -> list[float]:
        speed = float(np.linalg.norm(v))
        if speed > MAX_PART_SPEED:
            raise ValueError(f"speed {speed:.3f} m/s is over {MAX_PART_SPEED} m/s")
        return v

    @model_validator(mode="after")
    def _on_its_track(self) -> PartIn:
        if self.stops_at is None:
            return self
        c, v, s = (np.asarray(x, float) for x in (self.center, self.velocity, self.stops_at))
        d = s - c
        speed2 = float(v @ v)
        if speed2 == 0.0:
            off = float(np.linalg.norm(d))
        else:
            along = float(d @ v) / speed2
            if along < -ON_TRACK_TOLERANCE / np.sqrt(speed2):
                raise ValueError("stops_at: behind the part (against its velocity)")
            off = float(np.linalg.norm(d - along * v))
        if off > ON_TRACK_TOLERANCE:
            raise ValueError(f"stops_at: {off:.4f} m off the part's line of motion (tolerance {ON_TRACK_TOLERANCE} m)")
        return self


class PayloadIn(BaseModel):
    """A box the tool carries, its edges along the cell's axes, its centre at the tool point + ``offset``."""

    model_config = _STRICT

    size: Annotated[Size3, AfterValidator(_positive_size)]
    offset: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0], description="from the tool point [m]")


class PlanRequest(BaseModel):
    """One planning request: move the tool from ``start`` to ``goal`` around ``human``."""

    model_config = _STRICT

    start: Vec3
    goal: Vec3
    human: Human | None = Field(default=None, description="absent or null: nobody in the cell")
    max_speed: float = Field(default=MAX_SPEED_CAP, gt=0.0, le=MAX_SPEED_CAP, description="[m/s]")
    max_acceleration: float = Field(default=DEFAULT_MAX_ACCELERATION, gt=0.0, le=10.0, description="[m/s^2]")
    clearance: float = Field(default=DEFAULT_CLEARANCE, ge=0.0, le=0.5, description="[m]")
    planner: Literal["auto", "direct", "search", "mlp"] = "auto"
    sample_period: float = Field(default=0.004, ge=0.0005, le=0.1, description="[s]")
    parts: list[PartIn] | None = Field(default=None, max_length=MAX_PARTS,
                                       description="boxes with known motion, kept part_clearance from at every time")
    part_clearance: float = Field(default=DEFAULT_PART_CLEARANCE, ge=0.0, le=0.5,
                                  description="the least distance from the tool (or payload) to a part's box [m]")
    payload: PayloadIn | None = Field(default=None, description="a box the tool carries; absent: the tool point")

    @field_validator("parts")
    @classmethod
    def _unique_ids(cls, v: list[PartIn] | None) -> list[PartIn] | None:
        ids = [p.id for p in v or []]
        if len(set(ids)) != len(ids):
            raise ValueError(f"part ids must be unique, got {ids}")
        return v

    @field_validator("start", "goal")
    @classmethod
    def _inside_box(cls, v: list[float], info: ValidationInfo) -> list[float]:
        """In the workspace box: the default one, or that of the layout in the validation's context (``layout``).

        In a layout, a goal in a cell out of the arm's reach is refused too.
        """
        layout = _layout_of(info)
        _in_box(v, layout.box_lo, layout.box_hi)
        problem = layout.goal_problem(np.asarray(v, float)) if info.field_name == "goal" else None
        if problem is not None:
            raise ValueError(problem)
        return v


def _in_box(v: list[float], lo: np.ndarray, hi: np.ndarray) -> list[float]:
    """``v`` [m], or ValueError naming the axis outside the box [``lo``, ``hi``] [m]."""
    for axis, x, a, b in zip("xyz", v, lo, hi, strict=True):
        if not a <= x <= b:
            raise ValueError(f"{axis} = {x} m is outside the workspace box [{a:.3f}, {b:.3f}] m")
    return v


class Segment(BaseModel):
    """One quintic segment: time span [s] and coefficients a0..a5 per axis (local time t - t0)."""

    t0: float
    t1: float
    x: list[float]
    y: list[float]
    z: list[float]


class PlanResponse(BaseModel):
    """The answer to one request; ``error`` is set for invalid input, ``reason`` for any failure."""

    ok: bool
    status: str = Field(description="ok, invalid_input, start_in_envelope, goal_in_envelope, no_safe_path, "
                                    "model_unavailable, start_in_part, goal_in_part")
    reason: str | None = None
    error: str | None = None
    planner: Literal["direct", "search", "mlp", "none"] = "none"
    waypoints: list[Vec3] = Field(default_factory=list, description="waypoints the trajectory passes [m]")
    proposed_waypoints: list[Vec3] = Field(default_factory=list, description="before pruning and shortening [m]")
    duration: float | None = Field(default=None, description="[s]")
    samples: list[list[float]] = Field(default_factory=list, description="rows [t, x, y, z, vx, vy, vz, ax, ay, az]")
    segments: list[Segment] = Field(default_factory=list)
    min_clearance: float | None = Field(default=None, description="to the envelope surface [m]; null: nobody")
    min_part_clearance: float | None = Field(default=None,
                                             description="certified, to the nearest part's box over time [m]; null: "
                                                         "no parts")
    path_length: float | None = Field(default=None, description="[m]")
    path_length_unoptimized: float | None = Field(default=None, description="before pruning and shortening [m]")
    timings: dict[str, float] = Field(default_factory=dict, description="microseconds per stage")


def describe_validation_error(exc: ValidationError) -> str:
    """One line naming each offending field and its problem, e.g. ``start.0: Input should be a finite number``."""
    parts = []
    for err in exc.errors(include_url=False):
        loc = ".".join(str(x) for x in err["loc"]) or "request"
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown field"
        parts.append(f"{loc}: {msg}")
    return "; ".join(parts)


Accel = Annotated[float, Field(ge=-200.0, le=200.0)]  # beyond any human motion [m/s^2]
Rate = Annotated[float, Field(ge=-100.0, le=100.0)]  # [rad/s]
Dbm = Annotated[float, Field(ge=-120.0, le=0.0)]  # received power a radio can report [dBm]


class NodeReading(BaseModel):
    """Raw readings of one wearable node: IMU in the cell frame (gravity removed) and RSSI per anchor."""

    model_config = _STRICT

    accel: list[Accel] = Field(min_length=3, max_length=3, description="acceleration [m/s^2], each axis +-200")
    gyro: list[Rate] = Field(min_length=3, max_length=3, description="angular rate [rad/s] (carried, unused)")
    rssi: list[Dbm] = Field(min_length=len(ANCHORS), max_length=len(ANCHORS),
                            description=f"received power at each of the {len(ANCHORS)} anchors [dBm], -120..0")


class HumanUpdate(BaseModel):
    """One human sample and its time: fused keypoints [m], raw node readings, or ``present: false``.

    ``present: false`` means the tracker reports nobody in the cell. No sample since start, or the last one
    too old, is not an empty cell: the arm does not move.
    """

    model_config = _STRICT

    present: bool = Field(default=True, description="false: nobody is in the cell (give neither human nor nodes)")
    human: Human | None = None
    nodes: dict[Literal["head", "left_wrist", "right_wrist"], NodeReading] | None = None
    timestamp: float | None = Field(default=None, description="seconds since the epoch; default: received now")

    @model_validator(mode="after")
    def _one_source(self) -> HumanUpdate:
        given = [name for name in ("human", "nodes") if getattr(self, name) is not None]
        if not self.present:
            if given:
                raise ValueError(f"present: false (nobody in the cell) contradicts the {' and '.join(given)} given")
            return self
        if len(given) != 1:
            raise ValueError("give exactly one of human (keypoints) and nodes (raw readings), "
                             "or present: false when nobody is in the cell")
        if self.nodes is not None and set(self.nodes) != {"head", "left_wrist", "right_wrist"}:
            raise ValueError("nodes: head, left_wrist and right_wrist are all required")
        return self


MAX_ALTERNATIVES = 16  # goals a move may offer [-]


def _layout_of(info: ValidationInfo) -> CellLayout:
    """The layout a request is validated in: its context's, or without a context the process's cell.

    A context's ``layout`` None is the shipped cell (``spader plan`` without ``--cell``); FastAPI's bodies come
    without a context, and are checked in the cell the service runs (``service.layout.served``).
    """
    if info.context is not None and "layout" in info.context:
        return info.context["layout"] or DEFAULT_LAYOUT
    return served()


def _move_goal(v: list[float], info: ValidationInfo) -> list[float]:
    """A goal of a move: inside the cell's box, not in a cell of it out of reach, within the arm's reach."""
    layout = _layout_of(info)
    v = _in_box(v, layout.box_lo, layout.box_hi)
    problem = layout.goal_problem(np.asarray(v, float))
    if problem is not None:
        raise ValueError(problem)
    short = reach_shortfall(np.array(v, dtype=float))
    if short > 0.0:
        raise ValueError(f"is out of the arm's reach within its joint limits (by {short:.3f} m)")
    return v


MoveGoal = Annotated[Vec3, AfterValidator(_move_goal)]


class MoveRequest(BaseModel):
    """Move the tool to ``goal`` [m], or to any one of ``goals``, around the human, replanning as the human moves.

    With ``goals`` (2 to 16 alternatives) the service chooses the one it predicts to reach soonest under the
    speed and separation monitoring, and may switch to another while the chosen one is blocked.
    """

    model_config = _STRICT

    goal: MoveGoal | None = Field(default=None, description="the goal [m]; give this or goals")
    goals: list[MoveGoal] | None = Field(default=None, min_length=2, max_length=MAX_ALTERNATIVES,
                                         description="2 to 16 alternative goals [m], any of which will do; give this "
                                                     "or goal")
    pick: int | None = Field(default=None, ge=1, le=65535,
                             description="pick this part (its id in the parts block) where it stands: down to its "
                                         "top, the gripper closed and confirmed, back up; no goal with it")
    place: bool = Field(default=False, description="place the part the gripper holds with the tool at goal, or at "
                                                   "one of goals (the service chooses): down, the gripper opened, up")

    @model_validator(mode="after")
    def _one_of(self) -> MoveRequest:
        if self.pick is not None:
            if self.goal is not None or self.goals is not None or self.place:
                raise ValueError("pick: a pick goes to its part: give no goal, goals or place with it")
            return self
        if (self.goal is None) == (self.goals is None):
            raise ValueError("goal, goals: give exactly one of goal (one goal) and goals (2 to 16 alternatives)"
                             if self.goal is None else
                             "goal, goals: both given; give goal (one goal) or goals (alternatives), not both")
        return self

    def targets(self) -> list[list[float]]:
        """The goals offered, one or more [m]."""
        return [self.goal] if self.goal is not None else list(self.goals or [])


class Switch(BaseModel):
    """The move's goal changed: when (wall clock [s]), from and to which of ``goals`` (from 0), why."""

    t: float
    from_index: int
    to_index: int
    reason: str


class MoveStatus(BaseModel):
    """State of one move: planning, waiting, moving, stopped (protective stop), done or failed.

    ``reason`` says what a waiting move waits for, why a move stopped or failed. ``goal`` is the
    goal chosen now, one of ``goals`` (``goal_index``, from 0); a move with one goal has it alone
    in ``goals``. ``switches`` lists every change of the chosen goal after the arm set off.
    """

    id: int
    state: str
    goal: Vec3
    goals: list[Vec3]
    goal_index: int
    switches: list[Switch]
    source: Literal["http", "plc"]
    handling: str | None = Field(default=None, description="pick or place, and its phase (approach, descend, grip, "
                                                           "retreat); null for a plain move")
    planner: str
    replans: int
    reason: str
    created: float
    finished: float | None
