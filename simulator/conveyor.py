"""The FMS's conveyor: an accumulating belt that brings parts to a pick station, driven by the PLC.

The belt runs along a straight line from ``entry`` to the pick station ``pick``. A new part comes on
at the entry every ``period`` while there is room, up to ``capacity`` parts on the belt. Each part
rides at the belt's ``speed`` until it reaches its stop: the pick station for the first, a
``spacing`` behind the part ahead for the others (an accumulating belt: the queued parts stand on
the running belt, held by the stop gate and by each other). The belt brings parts faster than an
arm takes them, so a queue forms at the pick station and the arm, not the belt, sets the rate.

An interlock, as a real cell has one: ``step`` with ``running`` False (a protective stop, a watchdog
trip, an operator stop) stops the belt; nothing moves and nothing comes on until it runs again.

What the PLC publishes of each part (``Conveyor.parts``) is what the service plans against: its
centre now, its velocity and where it will stop (``stops_at``), in the planning contract's terms
(``service.core.parts.Part``). Pure, SI units, time on the PLC's clock [s].

The pick station has an escapement, as a real one does: once its part is taken, the next stays where
it stands until the arm's tool has left the station (``clear_of``, ``STATION_CLEAR`` from it), so
that no part rides in under an arm that is still there.

The gripper takes a part from the pick station (``grasp``: the tool point within ``GRASP_TOLERANCE``
of its grasp point, the centre of its top face) and puts it down where the tool is (``release``):
a placed part stands there, an obstacle, until it is taken away ``placed_kept`` later (by the
operator from the fixture, or into storage).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from gateway.tags import MAX_PARTS, BeltState, PartState
from service.core.geometry import FloatArray
from service.core.parts import Part

Vec3 = tuple[float, float, float]
GRASP_TOLERANCE = 0.01  # the tool point within this of a part's grasp point grasps it [m]
STATION_CLEAR = 0.2  # the escapement lets the next part in once the tool is this far from the pick station [m]


class BeltLayout(BaseModel):
    """The belt's line, speed and indexing, and the parts it brings; SI units."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    entry: Vec3  # where parts come on [m]
    pick: Vec3  # the pick station: where the first part stops [m]
    speed: float = Field(default=0.1, gt=0.0, le=0.5)  # [m/s]
    period: float = Field(default=3.0, gt=0.0, le=600.0)  # a new part every [s] (the indexing cycle)
    spacing: float = Field(default=0.07, gt=0.0, le=1.0)  # centre to centre of queued parts [m]
    part_size: Vec3 = (0.04, 0.04, 0.04)  # each part's box [m]
    capacity: int = Field(default=4, ge=1, le=MAX_PARTS - 4)  # parts on the belt at most (the block's others:
    # the part carried and those placed) [-]
    placed_kept: float = Field(default=10.0, gt=0.0, le=3600.0)  # a placed part stands this long, then is taken [s]
    # Where the arm puts parts down (``spader plc --pick-place``): tool points, in the fixture or storage [m].
    slots: tuple[Vec3, ...] = Field(default=(), max_length=8)

    @model_validator(mode="after")
    def _shape(self) -> BeltLayout:
        length = float(np.linalg.norm(np.subtract(self.pick, self.entry)))
        if length < 1e-3:
            raise ValueError("pick: must be away from entry")
        if min(self.part_size) <= 0.0 or max(self.part_size) > 0.5:
            raise ValueError("part_size: each edge must be in (0, 0.5] m")
        if self.spacing < self._extent():
            raise ValueError(f"spacing: {self.spacing} m is under the parts' length along the belt "
                             f"{self._extent():.3f} m (queued parts would overlap)")
        return self

    @property
    def length(self) -> float:
        """From the entry to the pick station [m]."""
        return float(np.linalg.norm(np.subtract(self.pick, self.entry)))

    @property
    def direction(self) -> FloatArray:
        """The belt's unit direction of travel."""
        return np.subtract(self.pick, self.entry) / self.length

    def _extent(self) -> float:
        """A part's length along the belt [m]."""
        d = np.subtract(self.pick, self.entry)
        return float(np.abs(d / np.linalg.norm(d)) @ np.array(self.part_size))


@dataclass
class _Riding:
    id: int
    s: float  # along the belt from the entry [m]
    state: PartState = PartState.ON_BELT


@dataclass
class _Placed:
    id: int
    center: FloatArray
    since: float  # on the PLC's clock [s]


@dataclass
class Conveyor:
    """The belt and its parts, the part carried and those placed; ``step`` advances it, ``parts`` says where."""

    layout: BeltLayout
    state: BeltState = BeltState.STOPPED
    position: float = 0.0  # the belt's travel since it started [m]
    riding: list[_Riding] = field(default_factory=list)  # front (nearest the pick station) first
    next_id: int = 1
    since_part: float = math.inf  # since the last part came on [s] (inf: one comes on at the start)
    carried: tuple[int, FloatArray] | None = None  # the part in the gripper: id, its centre less the tool point [m]
    placed: list[_Placed] = field(default_factory=list)
    clock: float = 0.0  # the PLC's time [s]
    vacant: bool = False  # the pick station's part was taken: the queue waits for the tool to leave

    def step(self, dt: float, running: bool, tool: FloatArray | None = None) -> None:
        """Advance ``dt`` [s]; ``running`` False is the interlock: the belt stops, nothing comes on.

        ``tool`` [m]: where the arm's tool is, for the escapement (None: away).
        """
        self.clock += dt
        if self.vacant and (tool is None or float(np.linalg.norm(np.asarray(tool, float) - np.asarray(
                self.layout.pick, float))) >= STATION_CLEAR):
            self.vacant = False  # the tool has left the station: the queue moves up
        self.placed = [p for p in self.placed if self.clock - p.since < self.layout.placed_kept]
        if not running:
            self.state = BeltState.INTERLOCKED if self.state is not BeltState.STOPPED else BeltState.STOPPED
            return
        self.state = BeltState.RUNNING
        travel = self.layout.speed * dt
        self.position += travel
        for k, part in enumerate(self.riding):
            stop = self._stop(k)
            part.s = min(part.s + travel, stop) if part.s < stop else stop
            standing = PartState.AT_PICK if k == 0 and not self.vacant else PartState.QUEUED
            part.state = PartState.ON_BELT if part.s < stop - 1e-9 else standing
        self.since_part += dt
        room = not self.riding or self.riding[-1].s >= self.layout.spacing - 1e-9
        if self.since_part >= self.layout.period and room and len(self.riding) < self.layout.capacity:
            self.riding.append(_Riding(self.next_id, 0.0))
            self.next_id = self.next_id % 65535 + 1
            self.since_part = 0.0

    def _stop(self, k: int) -> float:
        """Where the ``k``-th part from the front stops [m along the belt] (one place back while the station waits)."""
        return max(0.0, self.layout.length - (k + int(self.vacant)) * self.layout.spacing)

    def take(self, part_id: int) -> bool:
        """The part ``part_id`` leaves the belt (picked): True when it stood at the pick station."""
        if not self.riding or self.riding[0].id != part_id or self.riding[0].state is not PartState.AT_PICK:
            return False
        self.riding.pop(0)
        self.vacant = True
        return True

    def grasp(self, tool: FloatArray) -> int | None:
        """Close the gripper at ``tool`` [m]: the part standing at the pick station whose grasp point is there."""
        if self.carried is not None or not self.riding or self.riding[0].state is not PartState.AT_PICK:
            return None
        front = self.riding[0]
        top = self.center(front.s) + np.array([0.0, 0.0, self.layout.part_size[2] / 2])
        if float(np.linalg.norm(np.asarray(tool, float) - top)) > GRASP_TOLERANCE:
            return None
        self.riding.pop(0)
        self.carried = (front.id, self.center(front.s) - np.asarray(tool, float))
        self.vacant = True
        return front.id

    def release(self, tool: FloatArray) -> int | None:
        """Open the gripper at ``tool`` [m]: the part carried stands where it is now."""
        if self.carried is None:
            return None
        pid, offset = self.carried
        while len(self.placed) >= MAX_PARTS - self.layout.capacity - 1:  # the block holds them all: storage is full,
            self.placed.pop(0)  # the oldest placed is taken away now
        self.placed.append(_Placed(pid, np.asarray(tool, float) + offset, self.clock))
        self.carried = None
        return pid

    def at_grasp(self, tool: FloatArray, within: float) -> int | None:
        """The part whose grasp point is within ``within`` [m] of ``tool`` [m] (None: none).

        The one at the pick station, about to be grasped, or one just placed, just let go.
        """
        half_z = self.layout.part_size[2] / 2
        tops = [(p.id, p.center + np.array([0.0, 0.0, half_z])) for p in self.placed]
        if self.riding and self.riding[0].state is PartState.AT_PICK:
            front = self.riding[0]
            tops.append((front.id, self.center(front.s) + np.array([0.0, 0.0, half_z])))
        near = [(float(np.linalg.norm(np.asarray(tool, float) - top)), pid) for pid, top in tops]
        best = min(near, default=(np.inf, None))
        return best[1] if best[0] <= within else None

    def center(self, s: float) -> FloatArray:
        """The point ``s`` [m] along the belt, at the parts' centre height."""
        return np.asarray(self.layout.entry, float) + self.layout.direction * s

    def parts(self, tool: FloatArray | None = None) -> list[tuple[Part, PartState]]:
        """Each part as the planner knows it (centre, velocity, where it stops) and its state.

        The belt's first, then the one carried (at ``tool`` [m]), then those placed.
        """
        size = np.asarray(self.layout.part_size, float)
        out = []
        moving = self.state is BeltState.RUNNING
        for k, part in enumerate(self.riding):
            stop = self._stop(k)
            rides = moving and part.s < stop - 1e-9
            v = self.layout.direction * self.layout.speed if rides else np.zeros(3)
            out.append((Part(part.id, self.center(part.s), size, v, self.center(stop) if rides else None),
                        part.state))
        if self.carried is not None and tool is not None:
            out.append((Part(self.carried[0], np.asarray(tool, float) + self.carried[1], size), PartState.CARRIED))
        out += [(Part(p.id, p.center, size), PartState.PLACED) for p in self.placed]
        return out


class BeltFileError(ValueError):
    """A belt layout file that cannot be used: the message names the file and the field."""


def load(path: Path) -> BeltLayout:
    """The belt layout of a JSON file (``BeltLayout``'s fields)."""
    try:
        return BeltLayout.model_validate(json.loads(Path(path).read_text()))
    except OSError as exc:
        raise BeltFileError(f"{path}: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise BeltFileError(f"{path}: line {exc.lineno}: {exc.msg}") from exc
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"]) or "layout"
        raise BeltFileError(f"{path}: {where}: {first['msg']}") from exc


def dump(layout: BeltLayout, path: Path) -> None:
    """Write ``layout`` as a belt layout file."""
    Path(path).write_text(layout.model_dump_json(indent=2) + "\n")
