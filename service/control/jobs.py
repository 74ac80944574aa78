"""The PLC's job table on the controller: each request taken once, and the status block the service answers with.

A real cell's PLC runs the production: it writes a request to the job block (``gateway.tags``:
a sequence, a command, up to 8 candidate goals) and reads the answer in the job-status block.
``JobTable.take`` hands a request (parsed by ``gateway.blocks.JobRequest``) to the controller
once per sequence: a move with its candidates as alternatives (``core.choice`` chooses), an
operator stop or resume, a cancel, or the acknowledgement of a failed request. ``status`` is the
answer: the sequence taken, the job's move state, the chosen candidate, the switches and a
reason code (``reason_code``: the one table the PLC reads, documented in docs/tags.md).

One source of moves at a time: in HTTP mode a move or a cancel from the table is refused
(``WRONG_SOURCE``), as a POST in PLC job mode is (409). Stops and resumes are taken from either:
an operator's stop is never refused. A request refused for the PLC's own fault (an unknown
command, a bad candidate, the wrong source) must be acknowledged before the next move is taken.
The first request seen after a start is taken as already handled: a restarted service does not
run a job it finds in the table; it waits for a new sequence. Nothing here does I/O.
"""

from __future__ import annotations

import logging
import re

import numpy as np

from gateway.blocks import JobRequest, JobStatus
from gateway.tags import MAX_JOB_GOALS, JobCommand, JobReason, JobState, MoveSource

from ..core.arm import reach_shortfall
from ..layout import DEFAULT_LAYOUT, CellLayout
from .clock import Now
from .controller import Controller, HandlingRefused, WrongSource
from .moves import MoveState, Source

log = logging.getLogger("spader.jobs")

#: The reason codes of the job-status block: the first pattern (at the start of a move's reason) that matches.
REASON_PATTERNS: tuple[tuple[str, JobReason], ...] = (
    (r"no human data", JobReason.NO_HUMAN_DATA),
    (r"human data stale", JobReason.HUMAN_DATA_STALE),
    (r"human sensing fault", JobReason.HUMAN_SENSING_FAULT),
    (r"separation \S+ m too close to move off", JobReason.TOO_CLOSE_TO_MOVE_OFF),
    (r"separation \S+ m under S_p\(0\)", JobReason.TOO_CLOSE_TO_MOVE_OFF),
    (r"separation \S+ m (allows under|under S_p at full speed)", JobReason.MONITORED_STANDSTILL),
    (r"the monitor would stop it at once", JobReason.MONITORED_STANDSTILL),
    (r"tool separation", JobReason.TOO_CLOSE_TO_THE_TOOL),
    (r"no safe trajectory", JobReason.NO_SAFE_TRAJECTORY),
    (r"controller link lost|robot state unknown", JobReason.LINK_FAULT),
    (r"PLC not scanning", JobReason.PLC_FAULT),
    (r"planner failed", JobReason.PLANNER_FAULT),
    (r"operator stop", JobReason.OPERATOR_STOP),
    (r"cancelled", JobReason.CANCELLED),
    (r"superseded", JobReason.SUPERSEDED),
    (r"no parts data", JobReason.NO_PARTS_DATA),
    (r"parts data stale", JobReason.PARTS_DATA_STALE),
    (r"late against the parts|part \d+ in the way", JobReason.LATE_AGAINST_PARTS),
    (r"grasp not confirmed|release not confirmed", JobReason.GRASP_NOT_CONFIRMED),
    (r"part not ready", JobReason.PART_NOT_READY),
)
_COMPILED = tuple((re.compile(p), code) for p, code in REASON_PATTERNS)
NO_ACK_NEEDED = (JobReason.SUPERSEDED, JobReason.CANCELLED)  # ends of a job the PLC itself asked for


def reason_code(reason: str) -> JobReason:
    """The job-status reason code of a move's ``reason`` (``NONE`` for none, ``OTHER`` for one not in the table)."""
    if not reason:
        return JobReason.NONE
    for pattern, code in _COMPILED:
        if pattern.match(reason):
            return code
    return JobReason.OTHER


def goal_problem(goal: np.ndarray, layout: CellLayout = DEFAULT_LAYOUT) -> str | None:
    """Why a candidate goal [m] cannot be taken in ``layout`` (not finite, outside its box, out of reach), or None."""
    if not np.all(np.isfinite(goal)):
        return "is not three finite numbers"
    lo, hi = layout.box_lo, layout.box_hi
    for axis, c, a, b in zip("xyz", goal, lo, hi, strict=True):
        if not a - 1e-6 <= c <= b + 1e-6:
            return f"{axis} = {c * 1e3:.1f} mm is outside the workspace box [{a * 1e3:.0f}, {b * 1e3:.0f}] mm"
    short = reach_shortfall(np.clip(goal, lo, hi))
    if short > 0.0:
        return f"is out of the arm's reach within its joint limits (by {short * 1e3:.1f} mm)"
    return layout.goal_problem(goal)  # a cell of the layout out of the arm's reach


class JobTable:
    """The requests taken from the PLC's job block and the answer for its status block."""

    def __init__(self, controller: Controller) -> None:
        self.controller = controller
        self.taken_seq: int | None = None  # None until the first read: that request counts as handled
        self.move_id: int | None = None  # the move of the last move request taken
        self.refused: JobReason | None = None  # the last request was refused for this (shown until the next one)
        self.unacknowledged = False  # a refusal the PLC has not acknowledged: no move is taken meanwhile

    @property
    def source(self) -> MoveSource:
        """Where the cell takes its moves from, as the tag says it."""
        return MoveSource.PLC if self.controller.settings.move_source == "plc" else MoveSource.HTTP

    def take(self, request: JobRequest, now: Now) -> bool:
        """Take ``request`` if its sequence is new; True when it was (whether carried out or refused)."""
        if self.taken_seq is None:
            self.taken_seq = request.seq  # found in the table at start: not run (a new sequence is)
            return False
        if request.seq == self.taken_seq:
            return False
        self.taken_seq = request.seq
        self.refused = self._carry_out(request, now)
        if self.refused is not None:
            self.unacknowledged = self.refused not in NO_ACK_NEEDED
            log.warning("job %d refused: %s", request.seq, self.refused.name.lower())
        return True

    def _carry_out(self, request: JobRequest, now: Now) -> JobReason | None:
        """Do what ``request`` asks; the reason it is refused, or None."""
        c = self.controller
        command = request.known_command
        if command is JobCommand.STOP:
            c.operator_stop(now)
            return None
        if command is JobCommand.RESUME:
            c.operator_resume()
            return None
        if command is JobCommand.ACKNOWLEDGE:
            self.unacknowledged = False
            return None
        if command not in (JobCommand.MOVE, JobCommand.CANCEL, JobCommand.PICK, JobCommand.PLACE):
            log.warning("job %d: job_command %d is not a command", request.seq, request.command)
            return JobReason.INVALID_REQUEST
        if self.source is not MoveSource.PLC:
            return JobReason.WRONG_SOURCE
        if command is JobCommand.CANCEL:
            move = c.moves.get(self.move_id) if self.move_id is not None else None
            if move is not None and not move.state.finished:
                c.cancel_move("cancelled by the PLC's job table", now)
            return None
        if self.unacknowledged:
            return JobReason.NOT_ACKNOWLEDGED
        if command is not JobCommand.PICK:  # a pick goes to its part: it has no candidates
            if not 1 <= request.count <= MAX_JOB_GOALS:
                log.warning("job %d: job_count %d is not 1..%d", request.seq, request.count, MAX_JOB_GOALS)
                return JobReason.INVALID_REQUEST
            for k, goal in enumerate(request.goals, start=1):
                problem = goal_problem(goal, self.controller.settings.layout)
                if problem is not None:
                    log.warning("job %d: job_goal%d %s", request.seq, k, problem)
                    return JobReason.INVALID_REQUEST
        key = f"plc:{request.seq}"
        try:
            if command is JobCommand.PICK:
                move = c.pick(request.part, key, now, Source.PLC)
            elif command is JobCommand.PLACE:
                move = c.place(request.goals, key, now, Source.PLC)
            else:
                move = c.request_move(request.goals, key, now, Source.PLC)
        except HandlingRefused as exc:
            log.warning("job %d: %s", request.seq, exc)
            return JobReason.PART_NOT_READY
        except WrongSource:
            return JobReason.WRONG_SOURCE
        self.move_id = move.id
        return None

    def status(self) -> JobStatus:
        """The job-status block now: the last request's answer."""
        seq = self.taken_seq or 0
        if self.refused is not None:
            return JobStatus(seq, JobState.FAILED, self.refused, 0, 0, 0, self.source)
        move = self.controller.moves.get(self.move_id) if self.move_id is not None else None
        if move is None:
            return JobStatus(seq, JobState.IDLE, JobReason.NONE, 0, 0, 0, self.source)
        state = JobState[move.state.name]
        reason = reason_code(move.reason) if move.state in (MoveState.WAITING, MoveState.STOPPED,
                                                             MoveState.FAILED) else JobReason.NONE
        return JobStatus(seq, state, reason, move.offered_index + 1, len(move.switches), move.id, self.source)
