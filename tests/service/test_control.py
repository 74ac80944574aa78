"""The controller's replanning, without processes: continuity across the switch and protective stops."""

import asyncio
import time

import numpy as np

from service.control import Controller
from service.settings import Settings

HOME = {"tool_x": 0.1, "tool_y": 0.1, "tool_z": 0.5, "status": 0.0}
AWAY = {"head": (0.22, 0.85, 0.62), "left_wrist": (0.3, 0.8, 0.2), "right_wrist": (0.05, 0.78, 0.12)}
BLOCKING = {"head": (0.22, 0.7, 0.62), "left_wrist": (0.27, 0.24, 0.3), "right_wrist": (0.05, 0.62, 0.12)}


def _steady(c, pose, stamp):
    """Updates of a human who has stopped moving (the velocity estimate settles to zero), as they arrive."""
    for k in range(25):
        c.set_human(pose, None, stamp + 0.004 * k)
    c.update_latencies()  # the sensing latency T_r is made of, measured from these arrivals


def _controller():
    c = Controller(Settings(model=None), None)
    c.feedback = dict(HOME)
    return c


def test_replan_keeps_position_velocity_and_acceleration_continuous():
    async def scenario():
        c = _controller()
        c.set_human(AWAY, None, time.time())
        c.start_move(np.array([0.5, 0.4, 0.3]))
        await c.replan("new move")
        assert c.mode == "moving" and c.move.planner == "direct"
        old, old_t0 = c.traj, c.traj_t0
        await asyncio.sleep(0.4)  # under way
        _steady(c, BLOCKING, time.time())
        assert c.needs_replan(time.monotonic())
        await c.replan("human update")
        assert c.traj is not old and c.move.replans == 1
        t_switch = c.traj_t0 - old_t0  # the new trajectory starts here on the old one
        for x_old, x_new in zip(old.at_time(t_switch), c.traj.at_time(0.0), strict=True):
            np.testing.assert_allclose(x_new, x_old, atol=1e-9)
        p, _, _ = c.traj.at_time(np.linspace(0, c.traj.duration, 2000))
        assert c.envelope.distance(p).min() >= c.settings.clearance - 1e-9

    asyncio.run(scenario())


def test_no_safe_trajectory_is_a_protective_stop_then_resume():
    async def scenario():
        c = _controller()
        goal = np.array([0.5, 0.4, 0.3])
        on_goal = {"head": (0.5, 0.62, 0.62), "left_wrist": (0.5, 0.4, 0.3), "right_wrist": (0.05, 0.62, 0.12)}
        _steady(c, on_goal, time.time() - 0.03)
        c.start_move(goal)
        await c.replan("new move")
        assert c.mode == "stopped" and "goal" in c.last_stop_reason and c.move.state == "stopped"
        block, _ = c.setpoint(time.monotonic())
        assert block["command_mode"] == 2  # protective stop on the wire
        _steady(c, AWAY, time.time() + 0.02)
        assert c.needs_replan(time.monotonic())
        await c.replan("human update")
        assert c.mode == "moving" and c.move.state == "moving"
        block, _ = c.setpoint(time.monotonic())
        assert block["command_mode"] == 1

    asyncio.run(scenario())


def test_stale_human_data_and_sensing_faults_stop_the_arm():
    async def scenario():
        c = _controller()
        _steady(c, AWAY, time.time() - 0.16)
        c.start_move(np.array([0.5, 0.4, 0.3]))
        await c.replan("new move")
        assert c.mode == "moving"
        await asyncio.sleep(0.25)  # the operator's sensors go quiet for longer than 0.2 s
        block, _ = c.setpoint(time.monotonic())
        assert c.mode == "stopped" and "stale" in c.last_stop_reason and block["command_mode"] == 2
        # a jump faster than a human can move is named by keypoint
        _steady(c, AWAY, time.time() - 0.16)
        jumped = {**AWAY, "right_wrist": (0.5, 0.1, 0.1)}
        assert c.check_human(jumped, time.time(), time.time()).startswith("human.right_wrist")
        assert c.check_human(AWAY, time.time() + 1.0, time.time()).startswith("timestamp")

    asyncio.run(scenario())


def test_a_stopped_arm_may_move_off_away_from_the_operator_before_it_may_move_towards_them():
    from service.core.kinematics import tool_position
    from simulator.world import CellWorld

    world = CellWorld.create()
    world.reset_tool(np.array([0.24, 0.34, 0.19]))
    q = world.joints()
    world.close()
    c = _controller()
    c.feedback = {**dict(zip(("tool_x", "tool_y", "tool_z"), tool_position(q), strict=True)), "status": 0.0,
                  "scan_counter": 1.0, **{f"q{j + 1}": float(q[j]) for j in range(7)}}
    verdicts = []
    for y in np.arange(0.45, 1.2, 0.01):  # the operator's hand further and further away along y
        pose = {"head": (0.25, y + 0.3, 0.62), "left_wrist": (0.24, y, 0.19), "right_wrist": (0.1, y + 0.1, 0.12)}
        _steady(c, pose, time.time())
        away = -c.approach_direction if c.approach_direction is not None else None
        verdicts.append((c.ssm_clear(away), c.ssm_clear(c.approach_direction)))
    first_away = next(k for k, (a, _) in enumerate(verdicts) if a)
    first_towards = next(k for k, (_, t) in enumerate(verdicts) if t)
    assert first_away < first_towards  # moving off away from the hand is allowed closer to it
    assert all(a for a, t in verdicts if t)  # whatever may move towards may move away
