"""The real controller's contract at run time: an arm whose links leave the IK's configuration is stopped."""

import numpy as np

from gateway.tags import CommandMode
from service.control import Mode, MoveState
from service.control.conformance import POSTURE_GRACE, POSTURE_TOLERANCE, link_deviation
from service.core import ik
from service.core.arm import HOME_POSTURE

from .harness import AWAY, Cell

GOAL = np.array([0.4, 0.2, 0.2])  # below and beside the start, away from the operator at his bench [m]
SWUNG = HOME_POSTURE + np.array([0.0, 0.0, 0.9, 0.0, 0.0, 0.0, 0.0])  # the elbow swivelled: its own resolution


def test_an_arm_on_the_iks_configuration_is_not_off_and_a_swivelled_elbow_is_named():
    tool = np.array([0.35, 0.25, 0.35])
    q = ik.solve(tool, HOME_POSTURE, HOME_POSTURE)[0]
    assert link_deviation(q, tool, HOME_POSTURE)[0] < 1e-4
    q_own = ik.solve(tool, SWUNG, SWUNG)[0]  # the same flange, another redundancy resolution
    moved, joint, off = link_deviation(q_own, tool, HOME_POSTURE)
    assert moved > 5 * POSTURE_TOLERANCE and off > 0.3 and 1 <= joint <= 7


def test_a_controller_that_holds_its_own_posture_is_stopped_naming_the_joint():
    cell = Cell()
    cell.own_posture = SWUNG
    cell.ticks(30, human=AWAY)
    move = cell.c.request_move(GOAL, None, cell.now())
    over, pending = 0, ()  # ticks the arm moved with a link off by more than the tolerance
    for _ in range(600):
        cell.human(AWAY)
        out = cell.tick(pending)
        pending = (cell.run(cell.jobs.pop()),) if out.plan is not None else ()
        fb, sent = cell.c.robot.feedback, cell.c.posture_watch.posture
        if cell.c.mode is Mode.MOVING and sent is not None:
            over += link_deviation(fb.joints, fb.tool, sent)[0] > POSTURE_TOLERANCE
        if cell.c.mode is Mode.STOPPED:
            break
    assert cell.c.mode is Mode.STOPPED, cell.c.mode
    assert "controller off the posture" in move.reason and "joint" in move.reason, move.reason
    assert 0 < over * 0.01 <= POSTURE_GRACE + 0.02  # stopped once the grace was over, not later
    assert cell.blocks[-1].mode is not CommandMode.RUN and move.state is MoveState.STOPPED

def test_a_controller_that_follows_the_posture_finishes_its_move():
    cell = Cell()
    cell.ticks(30, human=AWAY)
    move = cell.c.request_move(GOAL, None, cell.now())
    cell.serve(600, human=AWAY)
    assert move.state is MoveState.DONE, move.reason
    assert cell.c.posture_watch.worst < POSTURE_TOLERANCE / 4
