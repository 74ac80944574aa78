"""The accumulating belt (simulator.conveyor): parts queue at the pick station, the interlock stops them."""

import numpy as np
import pytest
from pydantic import ValidationError

from simulator.conveyor import BeltLayout, BeltState, Conveyor, PartState

LAYOUT = BeltLayout(entry=(0.05, 0.1, 0.1), pick=(0.45, 0.1, 0.1), speed=0.1, period=1.0, spacing=0.07, capacity=4)
DT = 0.01


def _run(conv: Conveyor, seconds: float, running: bool = True) -> None:
    for _ in range(round(seconds / DT)):
        conv.step(DT, running)


def test_parts_ride_to_the_pick_station_and_queue_behind_it():
    conv = Conveyor(LAYOUT)
    _run(conv, 12.0)
    parts = conv.parts()
    assert len(parts) == LAYOUT.capacity  # more came than an arm took: the belt is full
    (first, s0), (second, s1) = parts[0], parts[1]
    np.testing.assert_allclose(first.center, LAYOUT.pick, atol=1e-9)
    assert s0 is PartState.AT_PICK and s1 is PartState.QUEUED
    np.testing.assert_allclose(second.center, np.subtract(LAYOUT.pick, (LAYOUT.spacing, 0, 0)), atol=1e-9)
    assert all(not np.any(p.velocity) for p, _ in parts)  # all standing: nothing predicted to move


def test_what_the_plc_publishes_predicts_where_a_riding_part_will_be():
    conv = Conveyor(LAYOUT)
    _run(conv, 1.0)
    (part, state), = conv.parts()
    assert state is PartState.ON_BELT
    assert part.stops_at is not None
    t_stop = part.stop_time
    _run(conv, 2.0)
    (later, _), = [(p, s) for p, s in conv.parts() if p.id == part.id]
    np.testing.assert_allclose(later.center, part.center_at(2.0), atol=1e-6)  # the prediction is the motion
    _run(conv, t_stop)
    (there, st), = [(p, s) for p, s in conv.parts() if p.id == part.id]
    np.testing.assert_allclose(there.center, part.stops_at, atol=1e-6)
    assert st is PartState.AT_PICK


def test_the_interlock_stops_the_belt_and_nothing_comes_on():
    conv = Conveyor(LAYOUT)
    _run(conv, 2.5)
    before = [(p.id, p.center.copy()) for p, _ in conv.parts()]
    _run(conv, 5.0, running=False)
    assert conv.state is BeltState.INTERLOCKED
    after = [(p.id, p.center) for p, _ in conv.parts()]
    assert [i for i, _ in after] == [i for i, _ in before]
    for (_, a), (_, b) in zip(before, after, strict=True):
        np.testing.assert_array_equal(a, b)
    assert all(not np.any(p.velocity) for p, _ in conv.parts())
    _run(conv, 0.5)
    assert conv.state is BeltState.RUNNING


def test_a_part_is_taken_only_from_the_pick_station_and_the_queue_moves_up():
    conv = Conveyor(LAYOUT)
    _run(conv, 12.0)
    (first, _), (second, _) = conv.parts()[:2]
    assert not conv.take(second.id)
    assert conv.take(first.id)
    _run(conv, 1.0)
    front, state = conv.parts()[0]
    assert front.id == second.id and state is PartState.AT_PICK


def test_a_layout_whose_parts_would_overlap_is_an_error_naming_the_field():
    with pytest.raises(ValidationError, match="spacing"):
        BeltLayout(entry=(0.05, 0.1, 0.1), pick=(0.45, 0.1, 0.1), spacing=0.03, part_size=(0.05, 0.04, 0.04))


def test_the_gripper_takes_the_part_at_the_pick_station_by_its_top_and_places_it_where_the_tool_is():
    conv = Conveyor(LAYOUT)
    _run(conv, 12.0)
    front, _ = conv.parts()[0]
    top = front.center + np.array([0.0, 0.0, LAYOUT.part_size[2] / 2])
    assert conv.grasp(top + np.array([0.0, 0.03, 0.0])) is None  # not at its grasp point
    assert conv.grasp(top + np.array([0.0, 0.0, 0.005])) == front.id
    tool = np.array([0.3, 0.4, 0.3])
    carried = [(p, s) for p, s in conv.parts(tool) if s is PartState.CARRIED]
    assert len(carried) == 1 and carried[0][0].id == front.id
    np.testing.assert_allclose(carried[0][0].center, tool + np.array([0.0, 0.0, -0.025]), atol=1e-9)
    assert conv.release(tool) == front.id and conv.carried is None
    (placed, state), = [(p, s) for p, s in conv.parts() if p.id == front.id]
    assert state is PartState.PLACED
    np.testing.assert_allclose(placed.center, tool + np.array([0.0, 0.0, -0.025]), atol=1e-9)
    _run(conv, LAYOUT.placed_kept + 0.1)
    assert all(p.id != front.id for p, _ in conv.parts())  # taken away


def test_every_part_fits_the_parts_block_however_many_are_placed():
    conv = Conveyor(LAYOUT)
    for _ in range(10):
        _run(conv, 6.0)
        front, _ = conv.parts()[0]
        assert conv.grasp(front.center + np.array([0.0, 0.0, LAYOUT.part_size[2] / 2])) == front.id
        conv.release(np.array([0.3, 0.4, 0.3]))
        assert len(conv.parts()) <= 8
