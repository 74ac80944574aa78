"""What the service knows of the parts: the PLC's parts block, how old it is, the parts as the planner predicts them.

The PLC publishes the conveyor and its parts every scan (``gateway.blocks.PartsBlock``); the
control loop reads the block every tick and gives it to ``PartsTracker.take``. A torn read is
dropped (the next tick reads again). The planner gets the parts as they will be at a time of its
choosing (``parts``): each part's published centre advanced along its velocity to its stop, by the
time since the block was read. Knowing nothing is not an empty belt: until a whole block has been
read, and whenever the PLC has stopped publishing for ``max_age``, ``problem`` names why no move
may start and a moving arm stops.

``LatenessGuard`` holds the other half of the verification against parts: a trajectory verified
for every timing up to ``stretch`` tau + ``lag`` (``core.parts``) is only as good as the arm's real
timing. The guard says when the arm, slowed by the monitor, runs later than that, less a margin
for its stop: the controller stops it then, and the PLC's interlock stops the belt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gateway.blocks import PartsBlock
from gateway.tags import PartState

from ..core.parts import Part

#: How much sooner than the verified window the guard stops the arm: its stop along the path (0.25 m/s at
#: 2 m/s^2 takes 0.125 s) and a tick or two, while the PLC sees the stop and stops the belt [s].
GUARD_MARGIN = 0.15


class PartsTracker:
    """The last whole parts block, when it was read and when its sequence last changed (monotonic [s])."""

    def __init__(self, max_age: float) -> None:
        self.max_age = max_age
        self.block: PartsBlock | None = None
        self.received = -np.inf
        self.changed = -np.inf
        self.torn = 0  # reads dropped as torn [-]

    def take(self, block: PartsBlock | None, now: float) -> None:
        """A read of the parts block at ``now`` (None: no answer; a torn read is dropped)."""
        if block is None:
            return
        if not block.whole:
            self.torn += 1
            return
        if self.block is None or block.seq != self.block.seq:
            self.changed = now
        self.block, self.received = block, now

    def problem(self, now: float) -> str | None:
        """Why the parts are not known now (None: they are)."""
        if self.block is None:
            return "no parts data: the PLC has not published its parts block"
        age = now - self.changed
        if age > self.max_age:
            return f"parts data stale: the PLC's parts block has not changed for {age:.2f} s"
        return None

    def parts(self, at: float) -> tuple[Part, ...]:
        """The parts as they will be at ``at`` (monotonic [s]): each block's part advanced from when it was read.

        A carried part is the arm's, not an obstacle (its payload); every other one is.
        """
        if self.block is None:
            return ()
        dt = max(0.0, at - self.received)
        out = []
        for r in self.block.parts:
            if r.state is PartState.CARRIED:
                continue
            moving = bool(np.any(r.velocity))
            part = Part(r.id, r.center, r.size, r.velocity if moving else np.zeros(3), r.stop if moving else None)
            out.append(part.after(dt) if dt > 0.0 else part)
        return tuple(out)


@dataclass
class LatenessGuard:
    """A trajectory's anchor: the monotonic time [s] its tau = 0 was verified against the parts for."""

    stretch: float
    lag: float
    anchor: float | None = None

    def late(self, now: float, tau: float) -> float | None:
        """How late [s] the arm, at trajectory time ``tau`` [s] at ``now``, is past what the guard allows, or None."""
        if self.anchor is None:
            return None
        over = (now - self.anchor) - (self.stretch * tau + self.lag - GUARD_MARGIN)
        return over if over > 0.0 else None
