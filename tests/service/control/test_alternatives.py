"""Moves with alternatives on the controller's tick (fake clock): the choice, switches, unverified goals, stops."""

from dataclasses import replace

import numpy as np
import pytest

from gateway.tags import CommandMode
from service.control import Mode, MoveState, WrongSource
from service.control.moves import Source
from service.control.replanner import PlanOutcome
from service.core.choice import blocking

from .harness import AWAY, HOME, Cell

NEAR = np.array([0.35, 0.3, 0.45])  # towards the operator's side, the nearest in time from HOME
FAR = np.array([0.1, 0.1, 0.1])  # below HOME, away from the operator
GOALS = np.stack([NEAR, FAR])
HAND_AT_NEAR = {**AWAY, "left_wrist": (0.45, 0.55, 0.4)}  # the left hand reaching in beside NEAR


def _started(cell: Cell, goals: np.ndarray = GOALS, human: dict = AWAY):
    """A move with ``goals`` asked for and its first plan (a choice) run and taken; returns the move."""
    cell.ticks(30, human=human)  # T_r is measured from these arrivals
    move = cell.c.request_move(goals, None, cell.now())
    cell.ticks(1, human=human)
    job = cell.jobs.pop()
    if len(goals) > 1:
        assert job.goals is not None and len(job.goals) == len(goals) and job.current is None
    else:
        assert job.goals is None  # a single goal is planned as before
    cell.human(human)
    cell.tick((cell.run(job),))
    return move


def test_a_move_with_alternatives_reads_as_one_goal_until_chosen_and_then_as_the_choice():
    cell = Cell()
    move = _started(cell)
    assert cell.c.mode is Mode.MOVING and move.state is MoveState.MOVING
    assert move.goal_index == 0 and np.allclose(move.goal, NEAR)  # the soonest, free
    assert move.committed and move.switches == []
    single = Cell()
    one = _started(single, NEAR[None])
    assert not one.alternatives and np.allclose(one.goal, NEAR) and one.goal_index == 0


def test_the_choice_avoids_the_goal_the_hand_is_at():
    cell = Cell()
    arm = cell.c._arm_problem(np.zeros(7), np.zeros(7))
    move = _started(cell, human=HAND_AT_NEAR)
    assert blocking(NEAR, replace(arm, body=cell.c.tracker.estimate.predicted)) is not None
    assert cell.c.mode is Mode.MOVING and move.goal_index == 1 and np.allclose(move.goal, FAR)
    assert move.switches == []  # the first choice is no switch: the arm had not set off
    final = cell.c.follower.traj.at_time(cell.c.follower.traj.duration)[0]
    assert np.allclose(final, FAR, atol=1e-6)


def _hand_arrives(cell: Cell, pose: dict, steps: int = 40):
    """The operator's hand moves towards ``pose`` over ``steps`` ticks, a sample a tick, and stops where it is when
    the controller asks for a plan; returns that job (None: none was asked for)."""
    begin = cell.c.tracker.estimate.keypoints
    for k in range(1, steps + 1):
        s = k / steps
        cell.human({n: tuple((1 - s) * np.array(begin[n]) + s * np.array(pose[n])) for n in pose})
        if cell.tick().plan is not None:
            return cell.jobs.pop()
    return None


def _here(cell: Cell) -> dict:
    """The operator where the last sample had them (the hand stays)."""
    return dict(cell.c.tracker.estimate.keypoints)


def test_a_switch_when_the_hand_arrives_at_the_chosen_goal():
    cell = Cell()
    move = _started(cell)
    cell.hold(5)
    job = _hand_arrives(cell, HAND_AT_NEAR)
    assert job is not None and job.goals is not None and job.current == 0
    assert job.context.purpose in ("goal blocked", "human update")
    hand = _here(cell)
    cell.human(hand)
    cell.tick((cell.run(job),))
    assert move.goal_index == 1 and np.allclose(move.goal, FAR)
    assert len(move.switches) == 1
    sw = move.switches[0]
    assert (sw.from_index, sw.to_index) == (0, 1) and "goal 0 blocked" in sw.reason
    events = [e for e in cell.c.log.events if e.kind == "switch"]
    assert len(events) == 1 and "goal 0 -> 1" in events[0].reason
    # the switch is continuous and the arm gets to FAR
    for _ in range(800):
        cell.serve(1, human=hand)
        if move.state is MoveState.DONE:
            break
    assert move.state is MoveState.DONE and np.allclose(cell.tool, FAR, atol=2e-3)


def test_no_switch_to_a_goal_without_a_verified_plan():
    cell = Cell()
    move = _started(cell)
    cell.hold(5)
    job = _hand_arrives(cell, HAND_AT_NEAR)
    assert job is not None and job.goals is not None
    # The planner answers a choice whose other goal has no verified plan: the arm does not switch to it.
    outcome = cell.run(job)
    unverified = replace(outcome.result, index=1, plan=replace(outcome.result.plan, path=None))
    assert not unverified.ok and unverified.trajectory is None
    cell.human(_here(cell))
    cell.tick((PlanOutcome(job, unverified),))
    assert move.goal_index == 0 and move.switches == []
    # ... and where the other goal is in the operator's envelope too, the real planner chooses no switch either
    cell2 = Cell()
    both = np.stack([NEAR, np.array([0.45, 0.4, 0.4])])  # the other goal where the hand will be
    move2 = _started(cell2, both)
    assert move2.goal_index == 0
    cell2.hold(5)
    job2 = _hand_arrives(cell2, HAND_AT_NEAR)
    assert job2 is not None and job2.goals is not None
    out2 = cell2.run(job2)
    assert out2.result.alternatives[1].predicted == np.inf or not out2.result.alternatives[1].judged
    cell2.human(_here(cell2))
    cell2.tick((out2,))
    assert move2.goal_index == 0 and move2.switches == []


def test_a_stop_during_a_switch_stops_the_arm_and_drops_the_switch():
    cell = Cell()
    move = _started(cell)
    cell.hold(5)
    job = _hand_arrives(cell, HAND_AT_NEAR)
    assert job is not None and job.goals is not None
    cell.c.operator_stop(cell.now())  # while the choice is being planned
    cell.human(_here(cell))
    cell.tick((cell.run(job),))
    assert cell.c.mode is Mode.STOPPED and cell.wire == CommandMode.PROTECTIVE_STOP
    assert move.state is MoveState.STOPPED and move.goal_index == 0 and move.switches == []
    # a switch adopted and scheduled ahead, then a stop before its time: the arm stops, nothing is followed
    cell2 = Cell()
    move2 = _started(cell2)
    cell2.hold(5)
    job2 = _hand_arrives(cell2, HAND_AT_NEAR)
    assert job2 is not None
    hand = _here(cell2)
    cell2.human(hand)
    cell2.tick((cell2.run(job2),))
    assert cell2.c.follower.switch_pending and move2.goal_index == 1
    cell2.c.operator_stop(cell2.now())
    cell2.ticks(3, human=hand)
    assert cell2.c.mode is Mode.STOPPED and not cell2.c.follower.active and cell2.wire == CommandMode.PROTECTIVE_STOP
    held = cell2.tool.copy()
    cell2.ticks(20, human=hand)
    assert np.allclose(cell2.tool, held)  # an operator stop holds, switch or not
    assert not cell2.jobs


def test_a_resumed_move_chooses_again_and_keeps_its_goal_unless_blocked():
    cell = Cell()
    move = _started(cell)
    cell.hold(3)
    cell.c.operator_stop(cell.now())
    cell.hold(5)
    cell.c.operator_resume()
    for _ in range(20):
        cell.hold(1)
        if cell.jobs:
            break
    job = cell.jobs.pop()
    assert job.goals is not None and job.current == 0 and job.context.purpose == "resume"
    cell.human(AWAY)
    cell.tick((cell.run(job),))
    assert cell.c.mode is Mode.MOVING and move.goal_index == 0 and move.switches == []


def test_one_source_at_a_time():
    cell = Cell(move_source="plc")
    with pytest.raises(WrongSource, match="move_source"):
        cell.c.request_move(GOALS, None, cell.now())
    assert cell.c.moves.active is None
    move = cell.c.request_move(GOALS, "plc:1", cell.now(), Source.PLC)
    assert move.source is Source.PLC
    http = Cell()
    with pytest.raises(WrongSource):
        http.c.request_move(GOALS, None, http.now(), Source.PLC)


def test_a_cancel_stops_a_moving_arm_and_fails_the_move():
    cell = Cell()
    move = _started(cell)
    cell.hold(3)
    cell.c.cancel_move("cancelled by the PLC", cell.now())
    cell.tick()
    assert move.state is MoveState.FAILED and move.reason == "cancelled by the PLC"
    assert cell.c.mode is Mode.STOPPED and cell.wire == CommandMode.PROTECTIVE_STOP
    assert cell.c.moves.active is None
    held = cell.tool.copy()
    cell.hold(20)
    assert np.allclose(cell.tool, held) and not cell.jobs
    assert np.allclose(HOME, HOME)
