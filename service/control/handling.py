"""Pick and place: what a move does at its goal with the gripper, and the ways in and out.

A pick or place move runs in phases, each a move of its own kind planned and verified as any is:

1. ``approach``: to the hover point ``APPROACH_HEIGHT`` above where the gripper acts (a pick: the
   part's grasp point, the centre of its top face; a place: the release point of the chosen slot),
   every part keeping its clearance. A place offers its slots as alternatives (``core.choice``).
2. ``descend``: straight down to that point. On a pick's way down the part to be picked is exempt
   from its own clearance (the gripper must reach it); its neighbours keep theirs.
3. ``grip``: the arm holds while the gripper acts: a pick closes it and waits for the PLC's grasp
   confirmation (``GripperStatus.GRASPED``, naming the part) for ``GRIP_TIMEOUT``: without it the
   move fails with its reason and the gripper opens. A place opens it and waits until it reads open.
4. ``retreat``: straight back up to the hover point. A picked part is carried (the planner's
   payload, part of the arm for the person's separation and for the other parts); a placed one
   stands where it was put, an obstacle.

Pure state; the controller drives it. SI units, times monotonic [s].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from gateway.tags import GripperCommand

from ..core.geometry import FloatArray

APPROACH_HEIGHT = 0.12  # the hover point above where the gripper acts: the links clear of the part by its clearance [m]
GRIP_TIMEOUT = 1.0  # the gripper confirms within this, or the move fails [s]


class Kind(Enum):
    """What a handling move does."""

    PICK = "pick"
    PLACE = "place"


class Phase(Enum):
    """Where a handling move is."""

    APPROACH = "approach"
    DESCEND = "descend"
    GRIP = "grip"
    RETREAT = "retreat"


@dataclass(eq=False)
class Handling:
    """A pick of part ``part`` at ``targets`` (1, 3), or a place of it at one of ``targets`` (k, 3) [m].

    The targets are tool points: where the gripper acts.
    """

    kind: Kind
    targets: FloatArray
    part: int | None = None
    phase: Phase = Phase.APPROACH
    gripping_since: float | None = None  # when the gripper was commanded (monotonic [s])
    chosen: int = 0  # the slot chosen (a place) [-]
    history: list[str] = field(default_factory=list)

    @property
    def hovers(self) -> FloatArray:
        """The hover points above the targets [m]."""
        return np.asarray(self.targets, float) + np.array([0.0, 0.0, APPROACH_HEIGHT])

    @property
    def gripper(self) -> GripperCommand:
        """What the gripper is commanded in this phase."""
        if self.phase in (Phase.GRIP, Phase.RETREAT):
            return GripperCommand.CLOSE if self.kind is Kind.PICK else GripperCommand.OPEN
        return GripperCommand.KEEP

    def exempt(self) -> frozenset[int]:
        """The parts exempt from their clearance now: a pick's own part on its way down, a placed one on the way up."""
        if self.part is not None and (self.kind is Kind.PICK and self.phase is Phase.DESCEND
                                      or self.kind is Kind.PLACE and self.phase is Phase.RETREAT):
            return frozenset({self.part})
        return frozenset()

    def next_goals(self) -> FloatArray | None:
        """The goals of the phase after the one just ended at its goal; None when the arm holds (grip) or is done."""
        if self.phase is Phase.APPROACH:
            self.phase = Phase.DESCEND
            return np.asarray(self.targets[self.chosen], float)[None]
        if self.phase is Phase.DESCEND:
            self.phase = Phase.GRIP
            return None
        return None  # the retreat ended: done

    def retreat(self) -> FloatArray:
        """The grip done: the way back up [m]."""
        self.phase = Phase.RETREAT
        return self.hovers[self.chosen][None]
