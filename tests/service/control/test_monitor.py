"""The monitor's decisions, against the real arm's separation from a hand."""

import time

import numpy as np

from service.control.monitor import CRAWL_SPEED, CREEP_SPEED, RESUME_FACTOR, SsmMonitor, share_towards
from service.core.envelope import build_envelope
from service.core.separation import ArmSeparation, arm_separation
from service.core.ssm import SsmParameters, standstill_speed

from .harness import joints_at

MONITOR = SsmMonitor(SsmParameters(), resume_margin=0.05)
T_R, Z_D = 0.07, 0.02


def _verdict(q, pose):
    sep = arm_separation(q, build_envelope(pose))
    return MONITOR.evaluate(sep, np.zeros(3), np.zeros(3), T_R, Z_D)


def test_a_standing_arm_may_move_off_away_from_the_operator_before_it_may_move_towards_them():
    q = joints_at(np.array([0.24, 0.34, 0.19]))
    verdicts = []
    for y in np.arange(0.45, 1.2, 0.002):  # the operator's hand further and further away along y
        pose = {"head": (0.25, y + 0.3, 0.62), "left_wrist": (0.24, y, 0.19), "right_wrist": (0.1, y + 0.1, 0.12)}
        v = _verdict(q, pose)
        u = v.separation.direction
        verdicts.append((MONITOR.may_move_off(v, -u), MONITOR.may_move_off(v, u)))
    first_away = next(k for k, (a, _) in enumerate(verdicts) if a)
    first_towards = next(k for k, (_, t) in enumerate(verdicts) if t)
    assert first_away < first_towards  # moving off away from the hand is allowed closer to it
    assert all(a for a, t in verdicts if t)  # whatever may move towards may move away


def test_a_standing_arm_allowed_between_creep_and_resume_speed_moves_off_away_and_keeps_going():
    """Moving away needs only the creep speed (the separation does not close), and the monitor then lets it go."""
    u, interval = np.array([1.0, 0.0, 0.0]), 0.01  # from the arm's closest point to the hand; between updates [s]

    def verdict(d: float, v: np.ndarray):
        return MONITOR.evaluate(ArmSeparation(d, 5, "left_hand", np.zeros(3), u), v, v, T_R, Z_D, interval)

    rest = verdict(1.0, np.zeros(3))
    # over S_p(0) + the resume margin; less the update band, 1 m/s allowed a metre of slack away (a_s / v_h)
    d = rest.s_p_rest + rest.update_band + 1.5 * CREEP_SPEED
    standing = verdict(d, np.zeros(3))
    assert d >= standing.s_p_rest + MONITOR.resume_margin
    away, sideways, towards = -u, np.array([0.0, 0.0, 1.0]), np.array([0.3, 0.0, 1.0])
    assert MONITOR.may_move_off(standing, away) and MONITOR.may_move_off(standing, sideways)
    assert not MONITOR.may_move_off(standing, towards)  # closing the gap: the resume speed
    assert "that way" in MONITOR.move_off_refusal(standing, towards)
    override, speed = 1.0, 0.0
    for _ in range(200):  # 2 s along a 0.25 m/s trajectory away, the separation held (no credit for moving away)
        moving = verdict(d, away * speed)
        override, stop = MONITOR.next_override(override, moving, 0.25, speed, 0.01, None)
        assert stop is None
        speed = override * 0.25
    assert speed >= CREEP_SPEED


def test_allowed_under_creep_brakes_a_fast_trajectory_but_not_one_already_slower():
    near = ArmSeparation(0.23, 7, "left_hand", np.zeros(3), np.array([1.0, 0.0, 0.0]))  # just over S_p(0)
    v = MONITOR.evaluate(near, np.array([0.2, 0.0, 0.0]), np.array([0.2, 0.0, 0.0]), T_R, Z_D)
    assert v.s_p_rest < 0.23 and 0.0 < v.allowed_speed < CREEP_SPEED, v.allowed_speed
    fast, stop = MONITOR.next_override(1.0, v, 0.2, 0.2, 0.01, None)
    assert fast < 1.0 and stop is None  # braking
    _, stop = MONITOR.next_override(0.05, v, 0.2, 0.01, 0.01, None)
    assert stop is not None and "monitored standstill" in stop
    slow, stop = MONITOR.next_override(1.0, v, v.allowed_speed * 0.5, v.allowed_speed * 0.5, 0.01, None)
    assert slow == 1.0 and stop is None  # the last centimetres before the goal, under what is allowed


def test_the_monitor_is_fast():
    q = joints_at(np.array([0.24, 0.34, 0.19]))
    env = build_envelope({"head": (0.25, 0.85, 0.62), "left_wrist": (0.24, 0.48, 0.19), "right_wrist": (0.1, 0.6, 0.1)})
    t0 = time.perf_counter()
    for _ in range(200):
        MONITOR.evaluate(arm_separation(q, env), np.zeros(3), np.zeros(3), T_R, Z_D)
    assert (time.perf_counter() - t0) / 200 < 2e-3


def test_an_arm_allowed_to_move_off_is_not_stopped_again_by_the_monitor():
    """No stop-and-go: where a standing arm may move off, the moving arm is allowed over the speed it stops under."""
    rng = np.random.default_rng(3)
    checked = away = 0
    for _ in range(3000):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        sep = ArmSeparation(float(rng.uniform(0.1, 0.6)), 7, "left_hand", np.zeros(3), u)
        t_r, interval = float(rng.uniform(0.02, 0.1)), float(rng.uniform(0.005, 0.03))
        standing = MONITOR.evaluate(sep, np.zeros(3), np.zeros(3), t_r, Z_D, interval)
        d = rng.normal(size=3)
        if not MONITOR.may_move_off(standing, d):
            continue
        checked += 1
        floor = float(standstill_speed(share_towards(u, d)))
        away += floor == CRAWL_SPEED
        v = d / np.linalg.norm(d) * floor
        moving = MONITOR.evaluate(sep, v, 0.25 * v / floor, t_r, Z_D, interval)
        assert moving.allowed_speed >= floor and not moving.too_close
        _, stop = MONITOR.next_override(floor / 0.25, moving, 0.25, floor, 0.01, None)
        assert stop is None
    assert checked > 500 and away > 100


def test_a_standing_arm_within_the_resume_margin_crawls_out_away_from_the_operator():
    """Allowed under the creep speed, inside the resume margin: away it crawls out and speeds up, towards it stands."""
    u, interval, dt = np.array([1.0, 0.0, 0.0]), 0.01, 0.01

    def verdict(d: float, v: np.ndarray):
        return MONITOR.evaluate(ArmSeparation(d, 5, "left_hand", np.zeros(3), u), v, v, T_R, Z_D, interval)

    rest = verdict(1.0, np.zeros(3))
    d = rest.s_p_rest + rest.update_band + 1.25 * RESUME_FACTOR * CRAWL_SPEED  # 1 m/s allowed per metre of slack
    standing = verdict(d, np.zeros(3))
    assert d < standing.s_p_rest + MONITOR.resume_margin and standing.allowed_speed < CREEP_SPEED
    away, sideways, towards = -u, np.array([0.0, 0.0, 1.0]), np.array([0.3, 0.0, 1.0])
    assert MONITOR.may_move_off(standing, away) and MONITOR.may_move_off(standing, sideways)
    assert MONITOR.may_move_off(standing, None)  # a retreat (no motion) too
    assert not MONITOR.may_move_off(standing, towards)
    override, speed, t, fastest = 0.0, 0.0, 0.0, 0.0
    while t < 4.0:  # along a 0.25 m/s trajectory straight away: the separation opens as it goes
        moving = verdict(d, away * speed)
        assert speed == 0.0 or moving.allowed_speed >= speed - 1e-9  # S_p(v) within the separation at every tick
        override, stop = MONITOR.next_override(override, moving, 0.25, speed, dt, None)
        assert stop is None
        speed = override * 0.25
        d, t, fastest = d + speed * dt, t + dt, max(fastest, speed)
    assert fastest > 4 * CREEP_SPEED  # out of the crawl within 4 s
    # the operator then closes in on the crawling arm faster than it goes: a monitored standstill before S_p(0)
    d, override = standing.separation.distance, 0.5 * RESUME_FACTOR * CRAWL_SPEED / 0.25
    for _ in range(400):
        speed = override * 0.25
        moving = verdict(d, away * speed)
        assert not moving.too_close
        override, stop = MONITOR.next_override(override, moving, 0.25, speed, dt, None)
        if stop is not None:
            assert "monitored standstill" in stop and "0.01 m/s" in stop
            break
        d -= 0.2 * dt  # the hand comes on at 0.2 m/s
    else:
        raise AssertionError("the crawling arm never stopped")


def test_the_measured_speed_is_directed_at_the_arm_and_unknown_until_a_keypoint_has_moved():
    from service.control.monitor import measured_speed

    from .harness import AWAY, HOME, Cell

    q = joints_at(HOME)
    cell = Cell()
    cell.human(AWAY)
    assert measured_speed(cell.c.tracker.estimate, q) is None  # one sample: no velocity yet, the ISO speeds
    towards = {**AWAY, "left_wrist": (0.3, 0.8 - 0.015, 0.2)}  # 1.5 m/s towards the arm (at y < 0.5)
    cell.human(towards, dt=0.01)
    est = cell.c.tracker.estimate
    v = measured_speed(est, q)
    assert v is not None and 0.5 < v <= 1.5 + 1e-9
    cell = Cell()
    cell.human(AWAY)
    cell.human({**AWAY, "left_wrist": (0.3, 0.8 + 0.015, 0.2)}, dt=0.01)  # as fast, away from every link
    assert measured_speed(cell.c.tracker.estimate, q) == 0.0
    assert measured_speed(Cell().c.tracker.estimate, q) == 0.0  # no keypoints (the controller holds on unknown data)


def test_a_tool_moving_away_while_the_closest_point_closes_in_is_no_retreat():
    """Share towards the operator: the tool's and the closest point's: an elbow closing in keeps the creep rule."""
    u, interval = np.array([1.0, 0.0, 0.0]), 0.01
    rest = MONITOR.evaluate(ArmSeparation(1.0, 4, "left_hand", np.zeros(3), u), np.zeros(3), np.zeros(3), T_R, Z_D,
                            interval)
    d = rest.s_p_rest + rest.update_band + 0.02  # allowed about 0.02 m/s with nothing of it towards the operator
    sep = ArmSeparation(d, 4, "left_hand", np.zeros(3), u)
    tool = -u * 0.015  # the tool crawls away...
    elbow = u * 0.1  # ...while the elbow, nearest the operator, is planned to close in
    alone = MONITOR.evaluate(sep, tool, tool / 0.06, T_R, Z_D, interval)
    both = MONITOR.evaluate(sep, tool, tool / 0.06, T_R, Z_D, interval, v_closest=elbow)
    assert alone.retreating and not both.retreating
    assert both.s_p.total > alone.s_p.total and both.allowed_speed < alone.allowed_speed
    assert MONITOR.next_override(0.06, alone, 0.25, 0.015, 0.01, None)[1] is None  # crawling out
    _, stop = MONITOR.next_override(0.06, both, 0.25, 0.015, 0.01, None)
    assert stop is not None and "monitored standstill" in stop


def test_a_standing_arm_under_s_p0_may_not_move_off_even_on_a_trajectory_that_barely_moves():
    u = np.array([1.0, 0.0, 0.0])
    rest = MONITOR.evaluate(ArmSeparation(1.0, 4, "left_hand", np.zeros(3), u), np.zeros(3), np.zeros(3), T_R, Z_D)
    close = MONITOR.evaluate(ArmSeparation(rest.s_p_rest - 0.001, 4, "left_hand", np.zeros(3), u), np.zeros(3),
                             np.zeros(3), T_R, Z_D)
    for direction in (-u, None, u):
        assert not MONITOR.may_move_off(close, direction, peak_speed=0.0)
