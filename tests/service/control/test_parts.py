"""A cell with a conveyor on the controller's tick (fake clock): parts known or not, planned around, the guard."""

from dataclasses import replace

import numpy as np

from gateway.blocks import PartRecord
from gateway.tags import CommandMode, PartState
from service.control import Mode, MoveState
from service.control.parts import GUARD_MARGIN, LatenessGuard, PartsTracker
from service.control.replanner import PlanOutcome, auto_planner
from service.core.parts import Part, box_distance
from service.core.pipeline import plan
from service.mlp import SHIPPED_MODEL, WaypointModel

from .harness import AWAY, GOAL, Cell

SIZE = np.full(3, 0.04)
# A part riding along y that crosses the straight way HOME -> GOAL at (0.3, 0.25, 0.4) as the tool gets there
# (the move is asked for 0.31 s after the belt starts, its straight trajectory is half way 1.55 s later).
CROSSING = PartRecord(7, PartState.ON_BELT, np.array([0.3, 0.064, 0.4]), SIZE, np.array([0.0, 0.1, 0.0]),
                      np.array([0.3, 0.5, 0.4]))
# A part riding along y that stops below and short of the straight way.
SHORT = PartRecord(8, PartState.ON_BELT, np.array([0.45, 0.05, 0.12]), SIZE, np.array([0.0, 0.1, 0.0]),
                   np.array([0.45, 0.15, 0.12]))
STANDING_FAR = PartRecord(3, PartState.AT_PICK, np.array([0.45, 0.1, 0.1]), SIZE)


def _move(cell: Cell, n: int = 30):
    cell.ticks(n, human=AWAY)
    move = cell.c.request_move(GOAL, None, cell.now())
    cell.ticks(1, human=AWAY)
    return move


def test_knowing_nothing_of_the_parts_is_no_empty_belt():
    cell = Cell(parts=True)
    move = _move(cell)
    assert not cell.jobs and move.state is MoveState.WAITING
    assert "no parts data" in move.reason
    cell.parts = [STANDING_FAR]
    cell.ticks(3, human=AWAY)
    assert cell.jobs, "a whole parts block read: the move is planned"


def test_a_part_the_belt_brings_into_the_way_is_never_met_at_any_timing_the_monitor_allows():
    """The straight way meets the part; whatever the service does instead keeps clear of it, tool and links."""
    cell = Cell(parts=True)
    cell.parts = [CROSSING]
    move = _move(cell)
    job = cell.jobs.pop()
    assert job.problem.parts and job.context.parts_at is not None
    part = job.problem.parts[0]  # as known when the plan was asked for, moved to the time its t = 0 stands for
    direct = plan(replace(job.problem, parts=()), "direct").trajectory
    assert direct is not None
    t = np.linspace(0.0, direct.duration, 2000)
    assert float(box_distance(direct.at_time(t)[0] - part.center_at(t), part.half).min()) < 0.02  # it meets it
    outcome = PlanOutcome(job, auto_planner(WaypointModel.load(SHIPPED_MODEL))(job))  # the service's planner
    cell.tick((outcome,))
    if cell.c.mode is not Mode.MOVING:  # no plan whose whole arm keeps off the part's track: the arm waits
        assert move.state is MoveState.WAITING and "part" in move.reason, move.reason
        return
    traj = cell.c.follower.traj
    t = np.linspace(0.0, traj.duration, 2000)
    for late in (t, 2.0 * t + 0.3):  # at its own timing, and at the latest the guard lets the arm be
        d = box_distance(traj.at_time(t)[0] - part.center_at(late), part.half)
        assert float(d.min()) >= cell.c.settings.part_clearance


def test_a_part_the_belt_stops_short_of_the_way_lets_the_arm_go_straight():
    cell = Cell(parts=True)
    cell.parts = [SHORT]
    move = _move(cell)
    cell.tick((cell.run(cell.jobs.pop()),))
    assert cell.c.mode is Mode.MOVING and move.state is MoveState.MOVING, move.reason
    assert move.planner == "direct"


def test_a_parts_block_that_stops_changing_stops_the_moving_arm():
    cell = Cell(parts=True)
    cell.parts = [STANDING_FAR]
    _move(cell)
    cell.tick((cell.run(cell.jobs.pop()),))
    assert cell.c.mode is Mode.MOVING
    cell.publishing = False
    cell.ticks(15, human=AWAY)
    assert cell.c.mode is Mode.STOPPED and cell.wire is CommandMode.PROTECTIVE_STOP
    assert "parts data stale" in cell.c.last_stop_reason


def test_an_arm_later_than_its_verified_timing_is_stopped_before_a_part_can_reach_it():
    cell = Cell(parts=True)
    cell.parts = [SHORT]
    _move(cell)
    cell.tick((cell.run(cell.jobs.pop()),))
    assert cell.c.mode is Mode.MOVING
    traj = cell.c.follower.traj
    anchor = cell.c._anchors[id(traj)]
    # the monitor holds the arm (a standstill): real time runs on, the trajectory's does not
    for _ in range(200):
        cell.c.follower.override = 0.0
        cell.human(AWAY)
        cell.clock.advance(0.01)
        guard = LatenessGuard(cell.c.settings.part_stretch, cell.c.settings.part_lag, anchor)
        if guard.late(cell.now().mono, cell.c.follower.tau) is not None:
            break
    tau = cell.c.follower.tau
    cell.tick()
    assert cell.c.mode is Mode.STOPPED and "late against the parts" in cell.c.last_stop_reason
    # it stopped with the margin to spare: the verified window still held the part away
    assert cell.now().mono - anchor <= 2.0 * tau + 0.3 - GUARD_MARGIN + 0.05


def test_the_tracker_drops_torn_reads_and_advances_riding_parts_to_the_time_asked():
    from gateway.blocks import PartsBlock

    tr = PartsTracker(0.1)
    tr.take(PartsBlock(4, parts=(CROSSING,), whole=False), 10.0)
    assert tr.block is None and tr.torn == 1 and "no parts data" in tr.problem(10.0)
    tr.take(PartsBlock(5, parts=(CROSSING, PartRecord(9, PartState.CARRIED, np.zeros(3), SIZE))), 10.0)
    (p,) = tr.parts(12.0)  # the carried part is the arm's payload, no obstacle
    assert isinstance(p, Part) and p.id == 7
    np.testing.assert_allclose(p.center, [0.3, 0.264, 0.4], atol=1e-12)  # 2 s at 0.1 m/s
    assert tr.problem(10.05) is None and "stale" in tr.problem(10.2)


def test_the_stop_for_parts_baseline_waits_while_a_part_stands_on_its_straight_path():
    """The comparison policy of issue 35: the straight path, and no start while a part stands within its clearance
    of it; the part gone, it goes. SPADER plans with the same part there."""
    standing = PartRecord(9, PartState.PLACED, np.array([0.3, 0.25, 0.4]), SIZE)  # on the way HOME -> GOAL
    cell = Cell(parts=True, motion_policy="stop-for-parts")
    cell.parts = [standing]
    move = _move(cell)
    cell.ticks(5, human=AWAY)
    assert not cell.jobs and move.state is MoveState.WAITING
    assert "part 9 on the straight path" in move.reason, move.reason
    cell.parts = [STANDING_FAR]
    cell.ticks(5, human=AWAY)
    assert cell.jobs and cell.jobs[-1].strategy == "direct"
    spader = Cell(parts=True)
    spader.parts = [standing]
    _move(spader)
    spader.ticks(2, human=AWAY)
    assert spader.jobs and spader.jobs[-1].strategy != "direct"
