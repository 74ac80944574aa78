"""The speed cap holds at the PLC's measured tool, every scan: the PLC's scan logic driving the real pybullet arm."""

import numpy as np
import pytest

from gateway.blocks import SetpointBlock
from gateway.tags import CommandMode
from service.core.arm import HOME_POSTURE, PostureSchedule, posture_within_rate
from service.core.trajectory import MAX_SPEED_CAP, via_points
from simulator.plc import PlcSettings, build_plc, scan_logic
from simulator.record import SPEED_WINDOW, tool_speed, window_anchors
from simulator.world import SUBSTEPS

SERVICE_TICK = 0.01  # the service writes a setpoint block this often [s]
PATHS = [((0.1, 0.1, 0.5), (0.5, 0.4, 0.3)), ((0.1, 0.1, 0.1), (0.5, 0.5, 0.5)), ((0.5, 0.1, 0.5), (0.1, 0.5, 0.2)),
         ((0.1, 0.1, 0.5), (0.3, 0.45, 0.3), (0.5, 0.1, 0.2))]


def _drive(path: tuple, speed: float, late_every: int, seed: int, swivel: float = 0.0) -> np.ndarray:
    """The tool speed [m/s] of every scan, the PLC following a trajectory at ``speed`` [m/s] as the service sends it.

    Blocks every 10 ms (with up to 2 ms of jitter; one in ``late_every`` 10 to 20 ms late, as a service tick that
    was late: the setpoint pauses, then jumps on), scans every 4 ms, one in ``late_every`` three periods late (the
    physics and the speed limit advance by what it missed, as in ``run_plc``). With ``swivel`` [rad] the posture
    sent with the setpoints blends the elbow's swivel (joint 3) in over the move, as a whole-arm plan's does.
    """
    s = PlcSettings()
    plc = build_plc(s)
    try:
        plc.world.reset_tool(np.array(path[0]))
        plc.q_hold = plc.world.joints()
        plc.tripped, plc.trip_seq, plc.last_hb_change = False, -1, 0.0
        traj = via_points(np.array(path), max_speed=MAX_SPEED_CAP, max_acceleration=0.5)
        end = HOME_POSTURE + np.array([0.0, 0.0, swivel, 0.0, 0.0, 0.0, 0.0])
        posture = PostureSchedule(plc.world.joints(), posture_within_rate(plc.world.joints(), end, traj.duration),
                                  traj.duration)
        k = speed / traj.peaks()[0]  # the trajectory timed to peak at ``speed`` (from rest it plans 92 % of the cap)
        rng = np.random.default_rng(seed)
        now, next_block, seq, rows, sp = 0.0, 0.0, 0, [], None
        while now < traj.duration / k + 0.5:
            if now >= next_block:
                p, v, a = traj.at_time(min(now * k, traj.duration))
                seq += 1
                sp = SetpointBlock(CommandMode.RUN, p, v * k, a * k * k, 1.0, heartbeat=seq, command_seq=seq,
                                   posture=posture.at(min(now * k, traj.duration)) if swivel else np.zeros(7))
                next_block += SERVICE_TICK + rng.uniform(0.0, 0.002) + \
                    (rng.uniform(0.01, 0.02) if rng.random() < 1.0 / late_every else 0.0)
            steps = SUBSTEPS * (3 if rng.random() < 1.0 / late_every else 1)
            plc.elapsed = steps * s.scan_period / SUBSTEPS
            assert sp is not None
            plc.world.drive(scan_logic(plc, sp, now), steps)
            plc.sim_time += plc.elapsed
            now += plc.elapsed
            rows.append({"tool": plc.world.tool().tolist(), "sim_t": plc.sim_time})
        assert np.linalg.norm(np.array(rows[-1]["tool"]) - np.array(path[-1])) < 2e-3  # it got there
        return tool_speed(rows)
    finally:
        plc.world.close()


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("late_every", [5, 40])
@pytest.mark.parametrize("speed", [0.2, MAX_SPEED_CAP])
def test_the_tool_keeps_under_the_cap_every_scan_even_when_the_setpoint_moves_at_it(path, late_every, speed):
    # at the cap the PLC's limiter chases the setpoint every scan; at 0.2 m/s each block's step takes it 2 to 3
    # scans, so its target stops and goes, and the arm's lag behind it is made up now and then; the elbow swivels
    for seed, swivel in ((0, 0.0), (1, 1.5), (2, -1.5)):
        measured = _drive(path, speed, late_every, seed, swivel)
        assert float(measured.max()) <= MAX_SPEED_CAP, f"{measured.max():.4f} m/s at scan {int(np.argmax(measured))}"
        assert float(np.percentile(measured[measured > 0.01], 50)) > 0.8 * speed  # and it keeps the speed asked


def test_the_tool_speed_is_measured_over_at_least_the_window_the_governor_bounds() -> None:
    """Scans of 4 and 5 ms (late scans step the physics further): each speed spans 20 ms or more, never 4 scans of
    16 ms, and a 1 mm jump in one scan reads as 1 mm over the window, not over the scan."""
    dt = np.tile([0.004, 0.005], 50)
    sim_t = np.concatenate([[0.0], np.cumsum(dt)])
    x = np.where(np.arange(len(sim_t)) >= 60, 0.001, 0.0)
    rows = [{"sim_t": float(t), "tool": [float(v), 0.0, 0.0]} for t, v in zip(sim_t, x, strict=True)]
    speed = tool_speed(rows)
    anchors = window_anchors(sim_t)
    assert np.all(anchors[sim_t >= SPEED_WINDOW] >= 0) and np.all(anchors[sim_t < SPEED_WINDOW - 1e-9] == -1)
    spans = sim_t[anchors >= 0] - sim_t[anchors[anchors >= 0]]
    assert spans.min() >= SPEED_WINDOW - 1e-9 and spans.max() < SPEED_WINDOW + 0.005
    assert 0.001 / 0.025 <= speed.max() <= 0.001 / SPEED_WINDOW + 1e-9
