"""Pick and place on the controller's tick (fake clock, fake PLC with a gripper): phases, confirmation, payload."""

import numpy as np
import pytest

from gateway.blocks import PartRecord
from gateway.tags import GripperCommand, PartState
from service.control import HandlingRefused, Mode, MoveState
from service.control.handling import APPROACH_HEIGHT, GRIP_TIMEOUT, Phase

from .harness import AWAY, Cell

SIZE = np.full(3, 0.04)
AT_PICK = PartRecord(5, PartState.AT_PICK, np.array([0.4, 0.2, 0.1]), SIZE)
NEIGHBOUR = PartRecord(6, PartState.QUEUED, np.array([0.24, 0.2, 0.1]), SIZE)  # 0.16 m behind it on the belt
SLOTS = np.array([[0.15, 0.15, 0.25], [0.25, 0.12, 0.3]])  # tool points where a part may be put down [m]


def _cell() -> Cell:
    cell = Cell(parts=True)
    cell.parts = [AT_PICK, NEIGHBOUR]
    cell.ticks(30, human=AWAY)
    return cell


def _run_until(cell: Cell, done, n: int = 3000) -> None:
    """Ticks with the operator away, each plan asked for run at once and handed back at the next tick, until
    ``done()``."""
    pending = ()
    for _ in range(n):
        cell.human(AWAY)
        out = cell.tick(pending)
        pending = (cell.run(cell.jobs.pop()),) if out.plan is not None else ()
        if done():
            return
    raise AssertionError(f"not reached: {cell.c.moves.active and cell.c.moves.active.reason}")


def test_a_pick_goes_down_to_the_part_grasps_it_and_comes_back_up_carrying_it():
    cell = _cell()
    move = cell.c.pick(AT_PICK.id, None, cell.now())
    h = move.handling
    top = AT_PICK.center + np.array([0.0, 0.0, SIZE[2] / 2])
    np.testing.assert_allclose(move.goal, top + [0.0, 0.0, APPROACH_HEIGHT])  # first the hover point above it
    _run_until(cell, lambda: h.phase is Phase.DESCEND and cell.c.mode is Mode.MOVING)
    assert AT_PICK.id in cell.c.policy.exempt and NEIGHBOUR.id not in cell.c.policy.exempt  # its own part only
    _run_until(cell, lambda: h.phase is Phase.GRIP)
    np.testing.assert_allclose(cell.tool, top, atol=2e-3)
    assert cell.blocks[-1].gripper is GripperCommand.CLOSE
    _run_until(cell, lambda: move.state.finished)
    assert move.state is MoveState.DONE, move.reason
    assert h.history == ["descend", "grip", "retreat"]
    np.testing.assert_allclose(cell.tool, top + [0.0, 0.0, APPROACH_HEIGHT], atol=2e-3)
    assert cell.c.payload is not None  # carried: the planner's payload from now on
    np.testing.assert_allclose(cell.c.payload.size, SIZE)
    np.testing.assert_allclose(cell.c.payload.offset, [0.0, 0.0, -SIZE[2] / 2], atol=2e-3)


def test_a_place_chooses_a_slot_puts_the_part_down_and_lets_it_go():
    cell = _cell()
    pick = cell.c.pick(AT_PICK.id, None, cell.now())
    _run_until(cell, lambda: pick.state.finished)
    place = cell.c.place(SLOTS, None, cell.now())
    assert place.alternatives and place.handling is not None
    _run_until(cell, lambda: place.state.finished)
    assert place.state is MoveState.DONE, place.reason
    chosen = place.handling.chosen
    assert chosen == 1  # the nearer slot; the PLC's job status reports it, not the descent's one goal
    assert place.offered_index == chosen and place.goal_index == 0
    placed = next(r for r in cell.parts if r.id == AT_PICK.id)
    assert placed.state is PartState.PLACED
    np.testing.assert_allclose(placed.center, SLOTS[chosen] - [0.0, 0.0, SIZE[2] / 2], atol=2e-3)
    assert cell.c.payload is None and cell.blocks[-1].gripper is GripperCommand.OPEN


def test_a_pick_the_gripper_does_not_confirm_fails_with_its_reason_and_opens_the_gripper():
    cell = _cell()
    cell.grasp_works = False
    move = cell.c.pick(AT_PICK.id, None, cell.now())
    _run_until(cell, lambda: move.state.finished)
    assert move.state is MoveState.FAILED and move.reason.startswith("grasp not confirmed: part 5")
    assert cell.c.payload is None and cell.blocks[-1].gripper is GripperCommand.OPEN
    assert GRIP_TIMEOUT > 0


def test_a_pick_of_a_part_that_is_not_ready_or_a_place_with_nothing_held_is_refused():
    cell = _cell()
    with pytest.raises(HandlingRefused, match="part not ready: part 6 is queued"):
        cell.c.pick(NEIGHBOUR.id, None, cell.now())
    with pytest.raises(HandlingRefused, match="part 9 is unknown"):
        cell.c.pick(9, None, cell.now())
    with pytest.raises(HandlingRefused, match="holds no part"):
        cell.c.place(SLOTS, None, cell.now())
    assert cell.c.moves.active is None
