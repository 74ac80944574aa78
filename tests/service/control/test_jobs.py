"""The PLC's job table on the controller's tick (fake clock): requests taken once, refusals, the status answered."""

import numpy as np
import pytest

from gateway.blocks import JobRequest
from gateway.tags import JobCommand, JobReason, JobState, MoveSource
from service.control import Mode, MoveState
from service.control.jobs import JobTable, reason_code
from service.control.moves import Source

from .harness import AWAY, Cell

GOALS = np.array([[0.35, 0.3, 0.45], [0.1, 0.1, 0.1]])


def _table(**settings) -> tuple[Cell, JobTable]:
    cell = Cell(move_source="plc", **settings) if "move_source" not in settings else Cell(**settings)
    table = JobTable(cell.c)
    assert not table.take(JobRequest(41, int(JobCommand.MOVE), GOALS, 2), cell.now())  # found at start: not run
    assert table.status().state is JobState.IDLE and table.status().taken_seq == 41
    return cell, table


def test_a_move_job_is_a_move_with_alternatives_from_the_plc_and_its_status_follows_it():
    cell, table = _table()
    cell.ticks(30, human=AWAY)
    assert table.take(JobRequest(42, int(JobCommand.MOVE), GOALS, 2), cell.now())
    assert not table.take(JobRequest(42, int(JobCommand.MOVE), GOALS, 2), cell.now())  # once per sequence
    move = cell.c.moves.active
    assert move is not None and move.source is Source.PLC and np.allclose(move.goals, GOALS)
    status = table.status()
    assert (status.taken_seq, status.state, status.move_id, status.source) == (42, JobState.PLANNING, move.id,
                                                                             MoveSource.PLC)
    cell.serve(600, human=AWAY)
    status = table.status()
    assert move.state is MoveState.DONE and status.state is JobState.DONE and status.reason is JobReason.NONE
    assert status.chosen == move.goal_index + 1 and 1 <= status.chosen <= 2


def test_in_http_mode_moves_from_the_table_are_refused_and_stops_are_taken():
    cell, table = _table(move_source="http")
    assert table.source is MoveSource.HTTP
    table.take(JobRequest(42, int(JobCommand.MOVE), GOALS, 2), cell.now())
    assert cell.c.moves.active is None
    assert table.status().state is JobState.FAILED and table.status().reason is JobReason.WRONG_SOURCE
    table.take(JobRequest(43, int(JobCommand.STOP)), cell.now())
    assert cell.c.stops.operator_hold and table.status().state is JobState.IDLE
    table.take(JobRequest(44, int(JobCommand.RESUME)), cell.now())
    assert not cell.c.stops.operator_hold


@pytest.mark.parametrize("bad", [
    JobRequest(42, int(JobCommand.MOVE), GOALS, 0),  # no candidate
    JobRequest(42, int(JobCommand.MOVE), np.zeros((8, 3)), 9),  # more than the table holds
    JobRequest(42, int(JobCommand.MOVE), np.array([[0.35, 0.3, 0.45], [0.9, 0.1, 0.1]]), 2),  # outside the box
    JobRequest(42, int(JobCommand.MOVE), np.array([[0.35, 0.3, 0.45], [np.nan, 0.1, 0.1]]), 2),
    JobRequest(42, 77, GOALS, 2),  # not a command
])
def test_a_bad_request_is_refused_and_must_be_acknowledged_before_the_next_move(bad):
    cell, table = _table()
    cell.ticks(30, human=AWAY)
    table.take(bad, cell.now())
    assert cell.c.moves.active is None
    assert table.status().state is JobState.FAILED and table.status().reason is JobReason.INVALID_REQUEST
    table.take(JobRequest(43, int(JobCommand.MOVE), GOALS, 2), cell.now())
    assert cell.c.moves.active is None and table.status().reason is JobReason.NOT_ACKNOWLEDGED
    table.take(JobRequest(44, int(JobCommand.ACKNOWLEDGE)), cell.now())
    assert table.status().state is JobState.IDLE
    table.take(JobRequest(45, int(JobCommand.MOVE), GOALS, 2), cell.now())
    assert cell.c.moves.active is not None and table.status().state is JobState.PLANNING


def test_a_new_move_supersedes_the_running_job_and_a_cancel_stops_it():
    cell, table = _table()
    cell.ticks(30, human=AWAY)
    table.take(JobRequest(42, int(JobCommand.MOVE), GOALS, 2), cell.now())
    first = cell.c.moves.active
    cell.serve(30, human=AWAY)
    table.take(JobRequest(43, int(JobCommand.MOVE), GOALS[::-1], 2), cell.now())
    assert first.state is MoveState.FAILED and reason_code(first.reason) is JobReason.SUPERSEDED
    cell.serve(30, human=AWAY)
    assert cell.c.mode is Mode.MOVING
    table.take(JobRequest(44, int(JobCommand.CANCEL)), cell.now())
    cell.hold(3)
    assert cell.c.mode is Mode.STOPPED and cell.c.moves.active is None
    status = table.status()
    assert status.state is JobState.FAILED and status.reason is JobReason.CANCELLED
    table.take(JobRequest(45, int(JobCommand.MOVE), GOALS, 2), cell.now())  # a cancel needs no acknowledgement
    assert cell.c.moves.active is not None


def test_a_stop_job_holds_the_arm_until_resumed_and_the_status_says_why():
    cell, table = _table()
    cell.ticks(30, human=AWAY)
    table.take(JobRequest(42, int(JobCommand.MOVE), GOALS, 2), cell.now())
    cell.serve(30, human=AWAY)
    table.take(JobRequest(43, int(JobCommand.STOP)), cell.now())
    cell.serve(30, human=AWAY)
    status = table.status()
    assert cell.c.mode is Mode.STOPPED and status.state is JobState.STOPPED
    assert status.reason is JobReason.OPERATOR_STOP and status.taken_seq == 43
    table.take(JobRequest(44, int(JobCommand.RESUME)), cell.now())
    cell.serve(600, human=AWAY)
    assert table.status().state is JobState.DONE


@pytest.mark.parametrize(("reason", "code"), [
    ("no human data: nothing received since the service started", JobReason.NO_HUMAN_DATA),
    ("human data stale: the last sample is 0.250 s old (limit 0.200 s)", JobReason.HUMAN_DATA_STALE),
    ("human sensing fault: human.left_wrist: moved at 9.0 m/s", JobReason.HUMAN_SENSING_FAULT),
    ("separation 0.131 m too close to move off (S_p(0) 0.195 m, ISO/TS 15066)", JobReason.TOO_CLOSE_TO_MOVE_OFF),
    ("separation 0.131 m too close to move off that way (S_p(0) 0.195 m)", JobReason.TOO_CLOSE_TO_MOVE_OFF),
    ("separation 0.120 m under S_p(0) 0.150 m (ISO/TS 15066)", JobReason.TOO_CLOSE_TO_MOVE_OFF),
    ("separation 0.180 m allows under 0.03 m/s (S_p(0) 0.150 m, ISO/TS 15066): monitored standstill",
     JobReason.MONITORED_STANDSTILL),
    ("the monitor would stop it at once (a standstill predicted 0.10 s in)", JobReason.MONITORED_STANDSTILL),
    ("tool separation 0.070 m under 0.075 m", JobReason.TOO_CLOSE_TO_THE_TOOL),
    ("no safe trajectory: goal 0: blocked", JobReason.NO_SAFE_TRAJECTORY),
    ("controller link lost", JobReason.LINK_FAULT),
    ("robot state unknown: the PLC has not scanned yet", JobReason.LINK_FAULT),
    ("PLC not scanning", JobReason.PLC_FAULT),
    ("planner failed: no answer within 1.0 s", JobReason.PLANNER_FAULT),
    ("operator stop: the arm holds until POST /v1/resume", JobReason.OPERATOR_STOP),
    ("cancelled by the PLC's job table", JobReason.CANCELLED),
    ("superseded by move 3", JobReason.SUPERSEDED),
    ("no parts data: the PLC has not published its parts block", JobReason.NO_PARTS_DATA),
    ("parts data stale: the PLC's parts block has not changed for 0.12 s", JobReason.PARTS_DATA_STALE),
    ("late against the parts: the arm is 0.01 s past the timing its trajectory was verified for",
     JobReason.LATE_AGAINST_PARTS),
    ("", JobReason.NONE),
    ("something new", JobReason.OTHER),
])
def test_every_reason_the_controller_gives_has_its_code(reason, code):
    assert reason_code(reason) is code


def test_a_pick_and_a_place_from_the_job_table_and_their_refusals():
    from gateway.blocks import PartRecord
    from gateway.tags import PartState

    cell, table = _table(parts=True)
    part = PartRecord(5, PartState.AT_PICK, np.array([0.4, 0.2, 0.1]), np.full(3, 0.04))
    cell.parts = [part, PartRecord(6, PartState.ON_BELT, np.array([0.1, 0.2, 0.1]), np.full(3, 0.04),
                                   np.array([0.1, 0.0, 0.0]), np.array([0.24, 0.2, 0.1]))]
    cell.ticks(30, human=AWAY)
    table.take(JobRequest(42, int(JobCommand.PLACE), GOALS[:1], 1), cell.now())  # nothing held yet
    assert table.status().state is JobState.FAILED and table.status().reason is JobReason.PART_NOT_READY
    table.take(JobRequest(43, int(JobCommand.ACKNOWLEDGE)), cell.now())
    table.take(JobRequest(44, int(JobCommand.PICK), part=6), cell.now())  # still riding
    assert table.status().reason is JobReason.PART_NOT_READY
    table.take(JobRequest(45, int(JobCommand.ACKNOWLEDGE)), cell.now())
    assert table.take(JobRequest(46, int(JobCommand.PICK), part=5), cell.now())
    move = cell.c.moves.active
    assert move is not None and move.handling is not None and move.handling.part == 5
    for _ in range(30):
        cell.serve(100, human=AWAY)
        if move.state.finished:
            break
    assert move.state is MoveState.DONE, move.reason
    assert table.status().state is JobState.DONE and cell.c.payload is not None
    table.take(JobRequest(47, int(JobCommand.PLACE), np.array([[0.15, 0.15, 0.25], [0.25, 0.12, 0.3]]), 2), cell.now())
    place = cell.c.moves.active
    assert place is not None and place.handling is not None and place.alternatives
