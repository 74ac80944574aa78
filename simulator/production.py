"""A task's production as jobs: which goals each move offers, in what order, and what was done.

``Production`` is a pure state machine over a ``Task`` (``simulator.task``), driven by whoever
commands the moves: the HTTP task runner of ``spader cell`` and the PLC's program of
``spader plc --task`` alike. ``offer()`` names the goals of the next move (indexes into the task's
goals), ``ended(goal, done)`` says which goal the move ended at (the one the service chose) and
whether it got there. A fixed order offers one goal at a time, in the order written; ``any``
offers every goal still pending in the cycle except the one the arm stands at. A move that failed
or timed out skips its goal in the cycle, as a fixed order goes on to the next.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .task import Task


@dataclass
class Production:
    """Where the task is: the cycle, the goals pending in it, the goal the arm stands at."""

    task: Task
    most: int | None = None  # offer at most this many goals a move (the PLC's job table: 8) [-]
    cycles: int = 0  # cycles completed [-]
    visits: int = 0  # moves ended [-]
    standing: int | None = None  # the goal the arm stands at (None: the start, no goal)
    pending: list[int] = field(default_factory=list)  # the goals left in this cycle, in the task's order

    def __post_init__(self) -> None:
        self.pending = list(range(len(self.task.goals)))

    @property
    def done(self) -> bool:
        """True once the task's repeats are done (never with repeats null: the run's duration ends it)."""
        return self.task.repeats is not None and self.cycles >= self.task.repeats

    def offer(self) -> list[int] | None:
        """The goals the next move offers (indexes into the task's goals), or None when the task is done."""
        if self.done:
            return None
        if self.task.order == "fixed":
            return [self.pending[0]]
        offer = [g for g in self.pending if g != self.standing] or list(self.pending)
        return offer[: self.most] if self.most is not None else offer

    def ended(self, goal: int, done: bool) -> float:
        """The move to ``goal`` ended (reached it: ``done``); returns the dwell before the next move [s]."""
        self.visits += 1
        if goal in self.pending:
            self.pending.remove(goal)
        if done:
            self.standing = goal
        if not self.pending:
            self.cycles += 1
            self.pending = list(range(len(self.task.goals)))
        if not done:
            return 0.0
        g = self.task.goals[goal]
        return self.task.dwell if g.dwell is None else g.dwell

    def goal(self, index: int) -> tuple[float, float, float]:
        """Goal ``index`` of the task [m]."""
        return self.task.goals[index].at
