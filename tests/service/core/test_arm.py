"""The whole arm along a plan: redundancy away from the person, certified link separation, the monitor's speed."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from service.core import ik
from service.core.arm import (
    HOME_POSTURE,
    MAX_POSTURE_RATE,
    SAMPLE_TRAVEL,
    SAMPLE_VELOCITY_CHANGE,
    PostureSchedule,
    choose_posture,
    least_duration,
    posture_within_rate,
    predict,
    predict_speed,
    sample_times,
    standing_posture,
)
from service.core.arm_plan import DETOUR_PROPOSALS, DETOURS, ArmProblem, plan_arm
from service.core.envelope import Envelope, build_envelope
from service.core.geometry import closest_points_segments
from service.core.kinematics import link_capsules, tool_position
from service.core.pipeline import PlanProblem, plan
from service.core.separation import arm_separation
from service.core.ssm import CRAWL_SPEED, CREEP_SPEED, SsmParameters, allowed_speed
from service.core.trajectory import from_knots
from service.mlp import SHIPPED_MODEL, WaypointModel

HAND = 0.165  # the service's hand sphere radius (r + C = 0.215 m) [m]
START, GOAL = np.array([0.15, 0.15, 0.45]), np.array([0.3, 0.3, 0.3])
# an operator reaching in from the x+ side at the height of the arm's elbow (its hand beside link 4)
BESIDE_THE_ELBOW = {"head": (0.9, 0.1, 0.75), "left_wrist": (0.68, 0.05, 0.62), "right_wrist": (0.85, 0.3, 0.2)}


def _links_separation(q: np.ndarray, env: Envelope, links: slice) -> float:
    a, b, r = link_capsules(q.reshape(1, 7))
    a, b, r = a[0, links], b[0, links], r[links]
    _, _, d = closest_points_segments(a[:, None], b[:, None], env.a[None], env.b[None])
    return float(np.min(d - r[:, None] - env.radius[None]))


def _trajectory(start: np.ndarray, goal: np.ndarray):  # noqa: ANN202
    result = plan(PlanProblem(start, goal, Envelope.empty()), "direct")
    assert result.ok
    return result.trajectory


def test_redundancy_keeps_the_elbow_farther_from_the_person_at_the_same_tool_pose() -> None:
    env = build_envelope(BESIDE_THE_ELBOW, hand_radius=HAND)
    traj = _trajectory(START, GOAL)
    seed, _ = ik.solve(START, HOME_POSTURE, HOME_POSTURE)
    plain, err_plain = ik.solve(GOAL, seed, HOME_POSTURE)
    posture = choose_posture(traj, seed, HOME_POSTURE, env)
    chosen, err_chosen = ik.solve(GOAL, seed, posture)
    assert err_plain <= ik.TOLERANCE and err_chosen <= ik.TOLERANCE
    np.testing.assert_allclose(tool_position(chosen).reshape(3), GOAL, atol=1e-3)  # the tool pose within 1 mm
    np.testing.assert_allclose(tool_position(plain).reshape(3), GOAL, atol=1e-3)
    elbow = slice(3, 6)  # links 3 to 5: the upper arm's end, the elbow, the forearm
    before, after = _links_separation(plain, env, elbow), _links_separation(chosen, env, elbow)
    assert after >= before + 0.05, f"elbow {before:.3f} m -> {after:.3f} m"
    assert _links_separation(chosen, env, slice(0, 8)) > _links_separation(plain, env, slice(0, 8))


def test_with_nobody_in_the_cell_the_plain_posture_is_kept() -> None:
    traj = _trajectory(START, GOAL)
    seed, _ = ik.solve(START, HOME_POSTURE, HOME_POSTURE)
    np.testing.assert_array_equal(choose_posture(traj, seed, HOME_POSTURE, Envelope.empty()), HOME_POSTURE)


@pytest.mark.parametrize("seed", range(8))
def test_a_certified_clearance_holds_between_the_samples(seed: int) -> None:
    """``bound >= clearance`` means every configuration along the path keeps it (checked at 400 samples)."""
    rng = np.random.default_rng(seed)
    start, goal = rng.uniform(0.12, 0.5, 3), rng.uniform(0.12, 0.5, 3)
    wrist = (start + goal) / 2 + rng.uniform(-0.1, 0.1, 3) + np.array([0.0, 0.35, 0.0])
    env = build_envelope({"head": (0.25, 0.95, 0.65), "left_wrist": tuple(wrist), "right_wrist": (0.05, 0.9, 0.15)},
                         hand_radius=HAND)
    traj = _trajectory(start, goal)
    q0, _ = ik.solve(start, HOME_POSTURE, HOME_POSTURE)
    schedule = PostureSchedule(HOME_POSTURE, HOME_POSTURE, traj.duration)
    tau = np.linspace(0.0, traj.duration, 400)
    q, _ = ik.solve_path(traj.at_time(tau)[0], q0, schedule.at(tau))
    dense = min(_links_separation(qk, env, slice(0, 8)) for qk in q)
    for clearance in (dense - 0.05, dense - 0.01, dense - 0.002, dense + 0.002):
        path = predict(traj, q0, schedule, env, clearance=clearance)
        if path.bound >= clearance:
            assert dense >= clearance - 1e-9
    assert predict(traj, q0, schedule, env, clearance=dense - 0.02).bound >= dense - 0.02  # and not too cautious


def test_the_speed_prediction_slows_near_the_person_and_not_with_nobody() -> None:
    traj = _trajectory(START, GOAL)
    q0, _ = ik.solve(START, HOME_POSTURE, HOME_POSTURE)
    schedule = PostureSchedule.hold(HOME_POSTURE)
    nobody = predict_speed(traj, predict(traj, q0, schedule, Envelope.empty()), Envelope.empty(), 0.03, 0.02,
                           SsmParameters())
    assert nobody.duration == traj.duration and nobody.stops_at is None
    near = build_envelope({"head": (0.3, 1.0, 0.65), "left_wrist": (0.35, 0.75, 0.3),
                           "right_wrist": (0.05, 0.95, 0.15)}, hand_radius=HAND)
    slowed = predict_speed(traj, predict(traj, q0, schedule, near), near, 0.03, 0.02, SsmParameters())
    assert slowed.duration > traj.duration and slowed.least_override < 1.0
    measured = predict_speed(traj, predict(traj, q0, schedule, near), near, 0.03, 0.02, SsmParameters(),
                             measured_speed=0.0)
    assert measured.duration < slowed.duration  # a still operator, monitored, lets the arm go faster


@pytest.mark.parametrize("measured", [None, 0.0, 0.8])
def test_the_tool_alone_bounds_the_predicted_time_from_below(measured: float | None) -> None:
    """``least_duration`` (no IK) is never longer than the whole arm's prediction: a detour it prunes cannot win."""
    rng = np.random.default_rng(7)
    finite = 0
    for _ in range(40):
        start, goal = rng.uniform(0.1, 0.5, 3), rng.uniform(0.1, 0.5, 3)
        wrist = rng.uniform([0.0, 0.35, 0.1], [0.6, 0.8, 0.6])
        env = build_envelope({"head": (0.3, 1.0, 0.65), "left_wrist": tuple(wrist), "right_wrist": (0.05, 0.95, 0.15)},
                             hand_radius=HAND)
        traj = _trajectory(start, goal)
        q0, _ = ik.solve(start, HOME_POSTURE, HOME_POSTURE)
        end = choose_posture(traj, q0, HOME_POSTURE, env)
        path = predict(traj, q0, PostureSchedule(HOME_POSTURE, end, traj.duration), env)
        full = predict_speed(traj, path, env, 0.035, 0.02, SsmParameters(), 0.024, measured).duration
        bound = least_duration(traj, env, 0.035, 0.02, SsmParameters(), 0.024, measured)
        assert traj.duration - 1e-9 <= bound <= full + 1e-9
        finite += np.isfinite(bound) and bound > traj.duration * 1.05
    assert finite >= 5  # the bound is not just the trajectory's own duration


def _hand_beside_a_straight_move() -> tuple[np.ndarray, np.ndarray, Envelope, ArmProblem]:
    """A hand 0.35 m beside the middle of a straight move, the operator standing still and monitored."""
    start, goal = np.array([0.1, 0.25, 0.3]), np.array([0.5, 0.25, 0.3])
    person = {"head": (0.3, 1.1, 0.4), "left_wrist": (0.3, 0.6, 0.3), "right_wrist": (0.05, 1.1, 0.15)}
    env = build_envelope(person, hand_radius=HAND)
    seed, _ = ik.solve(start, HOME_POSTURE, HOME_POSTURE)
    return start, goal, env, ArmProblem(seed=seed, posture=HOME_POSTURE, body=env, reaction_time=0.03,
                                        sensing_z=0.02, measured_speed=0.0)


def test_a_detour_that_keeps_moving_beats_a_short_path_that_is_slowed() -> None:
    """A hand 0.35 m beside the middle of a straight move, the operator standing still and monitored."""
    start, goal, env, arm = _hand_beside_a_straight_move()
    result = plan_arm(PlanProblem(start, goal, env), arm, WaypointModel.load(SHIPPED_MODEL))  # detours: its proposals
    assert result.ok, result.reason
    judged = [c for c in result.candidates if c.verdict in ("chosen", "slower")]
    chosen = next(c for c in judged if c.verdict == "chosen")
    assert len(judged) >= 2 and chosen.detour > 0.0, result.candidates
    assert np.isfinite(chosen.predicted) and chosen.predicted <= min(c.predicted for c in judged)
    direct = next(c for c in judged if c.detour == 0.0)
    assert chosen.duration > direct.duration  # longer as a path, sooner at the goal


def test_every_link_of_the_chosen_plan_keeps_the_link_clearance() -> None:
    rng = np.random.default_rng(11)
    for _ in range(10):
        start, goal = rng.uniform([0.1, 0.12, 0.1], [0.5, 0.3, 0.5], (2, 3))
        wrist = rng.uniform([0.1, 0.35, 0.1], [0.5, 0.5, 0.4])
        env = build_envelope({"head": (0.25, 0.9, 0.65), "left_wrist": tuple(wrist), "right_wrist": (0.05, 0.8, 0.15)},
                             hand_radius=HAND)
        seed, _ = ik.solve(start, HOME_POSTURE, HOME_POSTURE)
        result = plan_arm(PlanProblem(start, goal, env, clearance=0.05),
                          ArmProblem(seed=seed, posture=HOME_POSTURE, body=env, reaction_time=0.03, sensing_z=0.02,
                                     link_clearance=0.02))
        if not result.ok:
            continue
        assert result.path is not None and result.path.certified and result.path.bound >= 0.02
        traj = result.trajectory
        tau = np.linspace(0, traj.duration, 200)
        q, err = ik.solve_path(traj.at_time(tau)[0], seed, result.path.schedule.at(tau))
        assert err <= 1e-3
        assert min(_links_separation(qk, env, slice(0, 8)) for qk in q) >= 0.02 - 1e-9



def test_a_standing_arm_could_swing_its_elbow_away_at_the_same_tool_point() -> None:
    env = build_envelope(BESIDE_THE_ELBOW, hand_radius=HAND)
    plain, _ = ik.solve(GOAL, ik.solve(START, HOME_POSTURE, HOME_POSTURE)[0], HOME_POSTURE)
    q, sep = standing_posture(plain, env)
    np.testing.assert_allclose(tool_position(q).reshape(3), tool_position(plain).reshape(3), atol=1e-3)
    assert sep == pytest.approx(_links_separation(q, env, slice(1, 8)))
    assert sep >= _links_separation(plain, env, slice(1, 8)) + 0.05  # the elbow was in the hand's envelope
    # an arm already in its best posture stays in it; nobody in the cell: nothing to gain
    again, sep_again = standing_posture(q, env)
    np.testing.assert_allclose(again, q, atol=1e-6)
    assert sep_again == pytest.approx(sep)
    same, far = standing_posture(plain, Envelope.empty())
    np.testing.assert_array_equal(same, plain)
    assert far == float("inf")


class _CountingProposer:
    """The shipped model, counting how often the planner asks it for proposals."""

    def __init__(self) -> None:
        self.model, self.calls = WaypointModel.load(SHIPPED_MODEL), 0

    def __call__(self, problem: PlanProblem):  # noqa: ANN204 - the model's iterator of waypoint candidates
        self.calls += 1
        return self.model(problem)


def test_no_detour_is_asked_for_when_the_direct_path_keeps_its_clearance_itself() -> None:
    """The hand 0.39 m from a straight move: the monitor slows it, but the path keeps the detours' clearance itself."""
    start, goal = np.array([0.1, 0.2, 0.3]), np.array([0.45, 0.2, 0.3])
    person = {"head": (0.3, 1.2, 0.5), "left_wrist": (0.3, 0.75, 0.3), "right_wrist": (0.05, 1.2, 0.15)}
    env = build_envelope(person, hand_radius=HAND)
    seed, _ = ik.solve(start, HOME_POSTURE, HOME_POSTURE)
    arm = ArmProblem(seed=seed, posture=HOME_POSTURE, body=env, reaction_time=0.03, sensing_z=0.02)
    proposer = _CountingProposer()
    result = plan_arm(PlanProblem(start, goal, env), arm, proposer)
    assert result.ok and result.planner == "direct"
    (chosen,) = result.candidates
    assert chosen.predicted > chosen.duration * 1.15  # slowed enough that detours are considered
    assert result.result.verification is not None
    assert result.result.verification.clearance_bound >= 0.1 + max(arm.detours)
    assert proposer.calls == 0


def test_no_detour_is_asked_for_when_the_first_candidate_finds_no_path() -> None:
    """A wall of capsules across the cell between start and goal: no path at the clearance, so none farther away."""
    start, goal = np.array([0.06, 0.3, 0.3]), np.array([0.54, 0.3, 0.3])
    ys, zs = np.meshgrid(np.linspace(0.0, 0.6, 7), np.linspace(0.0, 0.6, 7))
    a = np.column_stack([np.full(ys.size, 0.3), ys.ravel(), zs.ravel()])
    wall = Envelope(a, a + [0.0, 0.1, 0.0], np.full(len(a), 0.04), tuple(f"wall {k}" for k in range(len(a))))
    room = 0.05 + DETOURS[1]  # the ends leave room for a detour
    assert float(wall.distance(start)) > room and float(wall.distance(goal)) > room
    seed, _ = ik.solve(start, HOME_POSTURE, HOME_POSTURE)
    arm = ArmProblem(seed=seed, posture=HOME_POSTURE, body=wall, reaction_time=0.03, sensing_z=0.02)
    proposer = _CountingProposer()
    result = plan_arm(PlanProblem(start, goal, wall, clearance=0.05), arm, proposer)
    assert not result.ok
    assert [c.detour for c in result.candidates] == [0.0]
    assert proposer.calls == 1  # the first candidate's own proposals (auto), no detour's


def test_a_detour_tries_only_the_first_proposals() -> None:
    """Detours (the model asked at a larger clearance) draw at most DETOUR_PROPOSALS of its proposals each."""
    start, goal, env, arm = _hand_beside_a_straight_move()
    drawn: dict[float, int] = {}

    def into_the_hand(problem: PlanProblem):  # noqa: ANN202 - endless proposals through the hand, never verifying
        while True:
            drawn[problem.clearance] = drawn.get(problem.clearance, 0) + 1
            yield np.array([[0.3, 0.6, 0.3]])

    result = plan_arm(PlanProblem(start, goal, env), arm, into_the_hand)
    assert result.ok and result.planner == "direct"  # the first candidate, slowed, and no detour planned
    asked = [c.detour for c in result.candidates if c.detour > 0.0]
    assert asked and len(drawn) == len(asked), (result.candidates, drawn)  # at least one detour was asked for
    assert all(n == DETOUR_PROPOSALS for n in drawn.values()), drawn


def test_detours_cut_to_the_same_clearance_plan_it_once() -> None:
    """Start and goal 0.09 m from a hand: both detours are cut to that clearance, and it is planned once."""
    start, goal = np.array([0.2, 0.37, 0.3]), np.array([0.4, 0.37, 0.3])  # the hand below the middle
    person = {"head": (0.3, 1.1, 0.4), "left_wrist": (0.3, 0.37, 0.07), "right_wrist": (0.05, 1.1, 0.15)}
    env = build_envelope(person, hand_radius=HAND)
    ends = min(float(env.distance(start)), float(env.distance(goal)))
    assert 0.05 + DETOURS[1] > ends - 1e-3 > 0.05 + 0.02  # room for one detour, and both are cut to it
    seed, _ = ik.solve(start, HOME_POSTURE, HOME_POSTURE)
    arm = ArmProblem(seed=seed, posture=HOME_POSTURE, body=env, reaction_time=0.03, sensing_z=0.02,
                     measured_speed=0.0)
    asked: list[float] = []

    def into_the_hand(problem: PlanProblem):  # noqa: ANN202 - proposals through the hand, never verifying
        asked.append(problem.clearance)
        yield np.array([[0.3, 0.37, 0.07]])

    result = plan_arm(PlanProblem(start, goal, env, clearance=0.05), arm, into_the_hand)
    assert result.ok and result.planner == "direct", result.reason
    assert asked == [pytest.approx(ends - 1e-3)], (asked, result.candidates)


def test_samples_are_spaced_by_the_tools_travel_and_velocity_change_not_by_the_clock() -> None:
    """A brake from 0.23 m/s into a 20 s crawl: samples as its motion needs, each interval within both bounds."""
    z = np.zeros(3)
    knots = [(np.array([0.1, 0.2, 0.3]), np.array([0.23, 0.0, 0.0]), z),
             (np.array([0.3, 0.2, 0.3]), np.array([0.02, 0.0, 0.0]), z),
             (np.array([0.7, 0.2, 0.3]), np.array([0.02, 0.0, 0.0]), z),
             (np.array([0.71, 0.2, 0.3]), z, z)]
    traj = from_knots(knots, [1.6, 20.0, 1.0])
    tau = sample_times(traj)
    assert tau[0] == 0.0 and tau[-1] == traj.duration and np.all(np.diff(tau) > 0)
    fine = np.linspace(0.0, traj.duration, 20001)
    p, v, _ = traj.at_time(fine)
    travel = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    change = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(v, axis=0), axis=1))])
    assert np.max(np.diff(np.interp(tau, fine, travel))) <= SAMPLE_TRAVEL + 1e-4
    assert np.max(np.diff(np.interp(tau, fine, change))) <= SAMPLE_VELOCITY_CHANGE + 1e-4
    by_the_clock = traj.duration * 0.23 / SAMPLE_TRAVEL  # time-even samples at the top speed
    assert len(tau) <= 1.5 * max(travel[-1] / SAMPLE_TRAVEL, change[-1] / SAMPLE_VELOCITY_CHANGE) + 2
    assert len(tau) < by_the_clock / 4


def test_a_short_move_blends_its_posture_in_no_faster_than_the_rate_bound() -> None:
    """A 0.2 s replan beside the elbow: the posture moves at most MAX_POSTURE_RATE, so the elbow is not swung."""
    env = build_envelope(BESIDE_THE_ELBOW, hand_radius=HAND)
    z = np.zeros(3)
    short = from_knots([(GOAL, z, z), (GOAL + np.array([0.006, 0.0, 0.0]), z, z)], [0.2])
    seed, _ = ik.solve(GOAL, HOME_POSTURE, HOME_POSTURE)
    swivelled = HOME_POSTURE + np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0])
    for start in (HOME_POSTURE, swivelled):
        end = choose_posture(short, seed, start, env)
        assert np.max(np.abs(end - start)) <= MAX_POSTURE_RATE * short.duration / 1.5 + 1e-12
        assert np.max(np.abs(choose_posture(short, seed, start, Envelope.empty()) - start)) <= \
            MAX_POSTURE_RATE * short.duration / 1.5 + 1e-12
    # the rate the arm's joints then move at, solved every millisecond as the PLC does
    end = choose_posture(short, seed, swivelled, env)
    tau = np.arange(0.0, short.duration + 1e-9, 1e-3)
    q, err = ik.solve_path(short.at_time(tau)[0], ik.solve(GOAL, seed, swivelled)[0],
                           PostureSchedule(swivelled, end, short.duration).at(tau))
    assert err <= ik.TOLERANCE
    assert float(np.max(np.abs(np.diff(q, axis=0)) / 1e-3)) <= 2 * MAX_POSTURE_RATE
    # a move long enough keeps the whole choice: the redundancy test's swivel is not cut
    assert posture_within_rate(HOME_POSTURE, swivelled, 2.5)[2] == swivelled[2]


class _Clock:
    """A clock that advances ``step`` [s] at every reading."""

    def __init__(self, step: float) -> None:
        self.now, self.step = 0.0, step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def test_no_detour_is_planned_past_the_budget_and_the_first_candidate_still_is() -> None:
    """The case where a detour wins: with each candidate taking 5 ms and 8 ms to spend, only the first is planned."""
    start, goal, env, arm = _hand_beside_a_straight_move()
    model = WaypointModel.load(SHIPPED_MODEL)
    ample = plan_arm(PlanProblem(start, goal, env), replace(arm, budget=0.1, clock=_Clock(0.005)), model)
    detours = [c.detour for c in ample.candidates if c.detour > 0.0 and c.verdict in ("chosen", "slower")]
    assert detours  # with the time, a detour is planned and judged
    tight = plan_arm(PlanProblem(start, goal, env), replace(arm, budget=0.008, clock=_Clock(0.005)), model)
    assert tight.ok, tight.reason  # the first candidate, verified
    assert [c.detour for c in tight.candidates if c.verdict in ("chosen", "slower")] == [0.0]
    cut = [c for c in tight.candidates if c.verdict.startswith("not planned")]
    assert len(cut) == 1 and cut[0].detour == min(detours) and "8 ms budget" in cut[0].verdict
    assert tight.path is not None and tight.path.certified and tight.path.bound >= arm.link_clearance


def test_the_budget_counts_from_when_the_job_was_sent() -> None:
    """A job that took long to reach the planner has less of its budget left: the first candidate only."""
    start, goal, env, arm = _hand_beside_a_straight_move()
    model = WaypointModel.load(SHIPPED_MODEL)

    def judged(sent: float | None, budget: float = 0.1) -> list[float]:
        out = plan_arm(PlanProblem(start, goal, env), replace(arm, budget=budget, clock=_Clock(0.005), sent=sent),
                       model)
        assert out.ok, out.reason
        return [c.detour for c in out.candidates if c.verdict in ("chosen", "slower")]

    assert len(judged(None)) > 1 and judged(0.0) == judged(None)  # sent just before the planner's first reading
    late = plan_arm(PlanProblem(start, goal, env), replace(arm, budget=0.1, clock=_Clock(0.005), sent=-0.1), model)
    assert [c.detour for c in late.candidates if c.verdict in ("chosen", "slower")] == [0.0]
    assert late.budget_cut and late.path is not None and late.path.certified
    # stamped by a clock ahead of the planner's: from the planner's start, no budget gained by it
    assert judged(1.0, budget=0.008) == judged(None, budget=0.008) == [0.0]


def _where_standing_crawls(q0: np.ndarray, person_at, lo: float, hi: float, t_r: float, z_d: float,  # noqa: ANN001
                           params: SsmParameters) -> Envelope:
    """``person_at(s)`` at the s in [lo, hi] where the arm standing at ``q0`` is allowed 0.02 m/s away [m/s].

    Between the crawl and the creep speed: a motion away crawls there, one towards the person stops.
    """
    def allowed_standing(s: float) -> float:
        return allowed_speed(arm_separation(q0, person_at(s)).distance, t_r, z_d, params, towards=0.0)

    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if allowed_standing(mid) < 0.02 else (lo, mid)
    assert CRAWL_SPEED < allowed_standing(hi) < CREEP_SPEED
    return person_at(hi)


def test_the_speed_prediction_lets_an_arm_crawl_away_where_it_stops_one_going_towards() -> None:
    """Standing allowed under the creep speed: the monitor's stop law (``brakes_to_standstill``) as predicted."""
    start = np.array([0.4, 0.3, 0.3])
    q0, _ = ik.solve(start, HOME_POSTURE, HOME_POSTURE)
    t_r, z_d, params = 0.03, 0.02, SsmParameters()

    def hand_at(x: float) -> Envelope:
        return build_envelope({"head": (x + 0.3, 0.3, 0.7), "left_wrist": (x, 0.3, 0.3),
                               "right_wrist": (x + 0.2, 0.5, 0.2)}, hand_radius=HAND)

    env = _where_standing_crawls(q0, hand_at, 0.4, 1.3, t_r, z_d, params)  # the hand's x
    schedule = PostureSchedule.hold(HOME_POSTURE)
    away, towards = _trajectory(start, start - [0.25, 0.0, 0.0]), _trajectory(start, start + [0.1, 0.0, 0.0])
    crawl = predict_speed(away, predict(away, q0, schedule, env), env, t_r, z_d, params)
    assert crawl.stops_at is None and away.duration < crawl.duration < np.inf
    closing = predict_speed(towards, predict(towards, q0, schedule, env), env, t_r, z_d, params)
    assert closing.stops_at is not None and closing.duration == np.inf


def test_the_speed_prediction_counts_the_tools_share_as_the_monitor_does() -> None:
    """A tool heading at the person while the elbow nearest them backs off is no retreat: it stops, as the monitor."""
    q0, _ = ik.solve(START, HOME_POSTURE, HOME_POSTURE)
    t_r, z_d, params = 0.03, 0.02, SsmParameters()
    near = arm_separation(q0, build_envelope(BESIDE_THE_ELBOW, hand_radius=HAND))
    away_from_arm = near.direction  # the hand beside the elbow, moved straight off the arm

    def person_off(s: float) -> Envelope:
        return build_envelope({k: tuple(np.add(p, s * away_from_arm)) for k, p in BESIDE_THE_ELBOW.items()},
                              hand_radius=HAND)

    env = _where_standing_crawls(q0, person_off, 0.0, 0.5, t_r, z_d, params)  # the person's shift
    traj = _trajectory(START, START + [0.08, 0.0, 0.0])  # the tool's way: along x, towards the person's hand
    path = predict(traj, q0, PostureSchedule.hold(HOME_POSTURE), env)
    nearest = [arm_separation(q, env) for q in path.q]
    _, v_tool, _ = traj.at_time(path.tau)
    tool_share = [float(v @ s.direction) / max(float(np.linalg.norm(v)), 1e-9)
                  for v, s in zip(v_tool, nearest, strict=True)]
    backs_off = [float((b.robot_point - a.robot_point) @ a.direction) for a, b in itertools.pairwise(nearest)]
    assert max(tool_share) > 0.5 and max(backs_off) <= 0.0  # the tool closes in, the arm's closest point backs off
    prediction = predict_speed(traj, path, env, t_r, z_d, params)
    assert prediction.stops_at is not None and prediction.duration == np.inf
