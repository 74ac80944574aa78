"""The moves the service was asked for: ids, idempotency keys, each move's state and the goal it has chosen.

A move has one goal or several alternatives, any of which will do (``core.choice`` chooses). Its
``goal`` is the current choice. The first choice is provisional until the arm sets off towards
it; every change of goal after that is a ``Switch``, with its reason.
"""

from __future__ import annotations

import itertools
from collections import OrderedDict
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from ..core.geometry import FloatArray
from .handling import Handling

MOVES_KEPT = 10000  # the oldest finished moves are forgotten beyond this many [-]


class MoveState(Enum):
    """Where a move is; ``reason`` says why it waits, stopped or failed."""

    PLANNING = "planning"  # a plan is being made
    WAITING = "waiting"  # accepted, not started: something it needs is missing (the reason names it)
    MOVING = "moving"
    STOPPED = "stopped"  # a protective stop interrupted it; it resumes by itself when that is safe
    DONE = "done"
    FAILED = "failed"

    @property
    def finished(self) -> bool:
        """True for a move that will not move again."""
        return self in (MoveState.DONE, MoveState.FAILED)


class Source(Enum):
    """Where moves come from: the HTTP API or the PLC's job table (one at a time: ``Settings.move_source``)."""

    HTTP = "http"
    PLC = "plc"


@dataclass(frozen=True)
class Switch:
    """The move's goal changed from ``from_index`` to ``to_index`` at ``t`` (wall clock [s]), for ``reason``."""

    t: float
    from_index: int
    to_index: int
    reason: str


@dataclass(eq=False)
class Move:
    """One commanded move to one of ``goals`` (k, 3) [m] and what happened to it; times on the wall clock [s]."""

    id: int
    goals: FloatArray
    created: float
    source: Source = Source.HTTP
    goal_index: int = 0  # the current choice
    state: MoveState = MoveState.PLANNING
    planner: str = "none"
    reason: str = ""
    replans: int = 0
    finished: float | None = None
    committed: bool = False  # the arm has set off towards the choice: a change of goal from now on is a switch
    switches: list[Switch] = field(default_factory=list)
    handling: Handling | None = None  # a pick or a place: what it does at its goal, and its phase

    @property
    def goal(self) -> FloatArray:
        """The goal chosen now [m]."""
        return np.asarray(self.goals[self.goal_index])

    @property
    def offered_index(self) -> int:
        """The goal chosen among those the move was given [-].

        A handling move past its approach goes on to the slot its approach chose (its later phases
        have one goal each).
        """
        h = self.handling
        return h.chosen if h is not None and h.history else self.goal_index

    @property
    def alternatives(self) -> bool:
        """True for a move with more than one goal to choose from."""
        return len(self.goals) > 1

    def choose(self, index: int, reason: str, wall: float) -> Switch | None:
        """Take goal ``index`` as the choice; the ``Switch`` when it changes a committed move's goal."""
        old, self.goal_index = self.goal_index, int(index)
        if old == index or not self.committed:
            return None
        switch = Switch(wall, old, int(index), reason)
        self.switches.append(switch)
        return switch


class MoveRegistry:
    """Moves by id, the active one, and the Idempotency-Key of each POST that created one."""

    def __init__(self) -> None:
        self._moves: OrderedDict[int, Move] = OrderedDict()
        self._keys: dict[str, int] = {}
        self._ids = itertools.count(1)
        self.active: Move | None = None

    def get(self, move_id: int) -> Move | None:
        """The move with ``move_id``, if known."""
        return self._moves.get(move_id)

    def by_key(self, key: str | None) -> Move | None:
        """The move an earlier request with this Idempotency-Key created."""
        return self._moves.get(self._keys[key]) if key is not None and key in self._keys else None

    def create(self, goals: FloatArray, key: str | None, wall: float, source: Source = Source.HTTP,
               first: int = 0, handling: Handling | None = None) -> tuple[Move, Move | None]:
        """A new active move to one of ``goals`` (k, 3) [m] (``first`` chosen for now), and the one it supersedes."""
        move = Move(next(self._ids), np.asarray(goals, dtype=float).reshape(-1, 3), wall, source, int(first),
                    handling=handling)
        old = self.active
        self._moves[move.id] = move
        if key is not None:
            self._keys[key] = move.id
        self.active = move
        self._forget()
        return move, (old if old is not None and not old.state.finished else None)

    def wait(self, why: str) -> None:
        """The active move does not start (or resume) now, because of ``why``."""
        move = self.active
        if move is not None:
            if move.state in (MoveState.PLANNING, MoveState.WAITING):
                move.state = MoveState.WAITING
            move.reason = why

    def stopped(self, why: str) -> None:
        """A protective stop interrupted the active move (or kept it from starting)."""
        move = self.active
        if move is not None and move.state in (MoveState.PLANNING, MoveState.WAITING, MoveState.MOVING):
            move.state, move.reason = MoveState.STOPPED, why

    @staticmethod
    def moving(move: Move, planner: str) -> bool:
        """``move`` follows a new trajectory made by ``planner``; True when it is its first (a plan, not a replan)."""
        first = move.state in (MoveState.PLANNING, MoveState.WAITING)
        move.state, move.planner, move.reason, move.committed = MoveState.MOVING, planner, "", True
        if not first:
            move.replans += 1
        return first

    @staticmethod
    def next_phase(move: Move, goals: FloatArray) -> None:
        """A handling move's next phase: its goals now ``goals`` (k, 3) [m], planned afresh."""
        move.goals = np.asarray(goals, dtype=float).reshape(-1, 3)
        move.goal_index, move.state, move.committed = 0, MoveState.PLANNING, False

    def finish(self, move: Move, state: MoveState, reason: str, wall: float) -> None:
        """End ``move`` as DONE or FAILED."""
        move.state, move.reason, move.finished = state, reason, wall
        if self.active is move:
            self.active = None

    def _forget(self) -> None:
        while len(self._moves) > MOVES_KEPT:
            oldest = next(iter(self._moves.values()))
            if not oldest.state.finished:
                break
            del self._moves[oldest.id]
            self._keys = {k: v for k, v in self._keys.items() if v != oldest.id}
