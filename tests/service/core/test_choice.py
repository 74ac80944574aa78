"""A move with alternatives: the goal predicted soonest under the monitor, blocked goals, the budget, hysteresis."""

import math

import numpy as np
import pytest

from service.core import ik
from service.core.arm import HOME_POSTURE
from service.core.arm_plan import ArmProblem, plan_arm
from service.core.choice import (
    OVER_BUDGET,
    SWITCH_GAIN,
    blocking,
    blocking_distance,
    choose,
    time_bound,
)
from service.core.envelope import Envelope, build_envelope
from service.core.pipeline import PlanProblem
from service.core.verify import verify

START = np.array([0.1, 0.12, 0.3])
GOALS = np.array([(0.45, 0.35, 0.4), (0.45, 0.12, 0.45), (0.15, 0.34, 0.4), (0.3, 0.3, 0.2), (0.5, 0.5, 0.5),
                  (0.2, 0.2, 0.5), (0.35, 0.1, 0.1), (0.1, 0.45, 0.2)])
AT_BENCH = {"head": (0.22, 0.85, 0.62), "left_wrist": (0.3, 0.8, 0.2), "right_wrist": (0.05, 0.78, 0.12)}
HAND_RADIUS = 0.165  # the cell's hand sphere at each wrist [m]


def _arm(person: dict | None, budget: float = math.inf, seed: np.ndarray | None = None) -> tuple[ArmProblem, Envelope]:
    env = Envelope.empty() if person is None else build_envelope(person, hand_radius=HAND_RADIUS)
    q = ik.solve(START, HOME_POSTURE, HOME_POSTURE)[0] if seed is None else seed
    return ArmProblem(seed=q, posture=HOME_POSTURE, body=env, reaction_time=0.035, sensing_z=0.02, band=0.02,
                      budget=budget), env


def _problem(env: Envelope, start: np.ndarray = START) -> PlanProblem:
    return PlanProblem(start, GOALS[0], env, clearance=0.1)


def _assert_verified(choice, env: Envelope, goal: np.ndarray, start: np.ndarray = START) -> None:
    """The chosen plan ends at ``goal``, keeps the clearance, and its whole arm is certified."""
    traj = choice.trajectory
    assert choice.ok and traj is not None and choice.path is not None and choice.path.certified
    assert choice.path.bound >= 0.0
    p_end, v_end, _ = traj.at_time(traj.duration)
    assert np.allclose(p_end, goal, atol=1e-6) and np.allclose(v_end, 0.0, atol=1e-6)
    ver = verify(traj, env, 0.1, np.full(3, 0.05), np.full(3, 0.55), 0.25, 0.5, start, goal)
    assert ver.ok


def test_with_nobody_in_the_cell_the_soonest_goal_is_chosen_and_the_rest_need_not_be_judged():
    arm, env = _arm(None)
    c = choose(_problem(env), GOALS, arm)
    bounds = [time_bound(_problem(env), g) for g in GOALS]
    assert c.index == int(np.argmin(bounds))
    _assert_verified(c, env, GOALS[c.index])
    assert c.judged == 1  # no other goal's bound beats the chosen one's time, unslowed
    assert all("no plan reaches it sooner" in a.verdict for a in c.alternatives if a.index != c.index)


# A start beside the arm's base and a hand reaching in from the bench (y+ side) over a goal in its half.
SIDE_START = np.array([0.3, 0.1, 0.3])
SIDE_SEED = ik.solve(SIDE_START, HOME_POSTURE, HOME_POSTURE)[0]


def test_a_goal_the_hand_is_at_is_blocked_and_another_is_chosen():
    goals = np.array([(0.3, 0.35, 0.3), (0.08, 0.1, 0.1), (0.52, 0.1, 0.1)])
    person = {**AT_BENCH, "left_wrist": (0.3, 0.7, 0.3)}
    arm, env = _arm(person, seed=SIDE_SEED)
    problem = PlanProblem(SIDE_START, goals[0], env, clearance=0.1)
    assert int(np.argmin([time_bound(problem, g) for g in goals])) == 0  # the nearest in time
    assert blocking(goals[0], arm) is not None and blocking(goals[1], arm) is None
    c = choose(problem, goals, arm)
    assert c.ok and c.index in (1, 2)
    assert c.alternatives[0].verdict.startswith("blocked") and not c.alternatives[0].judged
    _assert_verified(c, env, goals[c.index], SIDE_START)


def test_the_choice_is_by_the_time_the_monitor_allows_not_by_distance():
    # The hand reaching in over the x- side: the goal nearest in time lies that way, and the monitor slows the
    # move there; the other, farther, is reached sooner.
    goals = np.array([(0.1, 0.1, 0.12), (0.52, 0.08, 0.08)])
    person = {**AT_BENCH, "left_wrist": (0.15, 0.6, 0.4)}
    arm, env = _arm(person, seed=SIDE_SEED)
    problem = PlanProblem(SIDE_START, goals[0], env, clearance=0.1)
    bounds = [time_bound(problem, g) for g in goals]
    assert bounds[0] < bounds[1] and not any(blocking(g, arm) for g in goals)
    c = choose(problem, goals, arm)
    assert c.ok and c.index == 1
    slowed, chosen = c.alternatives
    assert slowed.judged and slowed.verdict == "slower" and slowed.predicted > chosen.predicted
    assert chosen.predicted > bounds[1]  # its prediction is the monitor's, not the bound
    _assert_verified(c, env, goals[1], SIDE_START)


def test_a_single_goal_is_planned_as_plan_arm_plans_it():
    arm, env = _arm(AT_BENCH)
    for goal in GOALS[:3]:
        c = choose(replace_goal(_problem(env), goal), goal[None], arm)
        p = plan_arm(replace_goal(_problem(env), goal), arm)
        assert c.index == 0 and c.ok == p.ok
        assert np.allclose(c.trajectory.coeffs, p.trajectory.coeffs)
        assert c.reason == p.reason


def replace_goal(problem: PlanProblem, goal: np.ndarray) -> PlanProblem:
    from dataclasses import replace

    return replace(problem, goal=np.asarray(goal, float))


def test_the_budget_cuts_the_choice_short_and_says_so():
    arm, env = _arm(AT_BENCH, budget=1e-9)
    c = choose(_problem(env), GOALS, arm)
    assert c.judged == 1 and c.ok  # the first is always judged, and it is a verified plan
    cut = [a for a in c.alternatives if a.verdict.startswith(OVER_BUDGET)]
    assert cut and c.budget_cut


def test_the_current_goal_is_kept_unless_another_is_much_sooner_or_it_is_blocked():
    arm, env = _arm(AT_BENCH)
    bounds = [time_bound(_problem(env), g) for g in GOALS]
    fastest = int(np.argmin(bounds))
    runner_up = int(np.argsort(bounds)[1])
    assert bounds[runner_up] - bounds[fastest] < SWITCH_GAIN
    kept = choose(_problem(env), GOALS, arm, current=runner_up)
    assert kept.index == runner_up and kept.switch == ""
    slowest = int(np.argmax(bounds))
    assert bounds[slowest] - bounds[fastest] > SWITCH_GAIN + 0.2
    switched = choose(_problem(env), GOALS, arm, current=slowest)
    assert switched.index != slowest and "predicted" in switched.switch
    # the current goal blocked: any goal with a verified plan beats it
    goals = np.array([(0.3, 0.35, 0.3), (0.08, 0.1, 0.1), (0.52, 0.1, 0.1)])
    arm2, env2 = _arm({**AT_BENCH, "left_wrist": (0.3, 0.7, 0.3)}, seed=SIDE_SEED)
    away = choose(PlanProblem(SIDE_START, goals[0], env2, clearance=0.1), goals, arm2, current=0)
    assert away.ok and away.index != 0 and "goal 0 blocked" in away.switch
    _assert_verified(away, env2, goals[away.index], SIDE_START)


def test_every_goal_blocked_is_judged_as_a_single_goal_would_be():
    person = {"head": (0.3, 0.7, 0.6), "left_wrist": (0.3, 0.3, 0.3), "right_wrist": (0.3, 0.3, 0.35)}
    arm, env = _arm(person, seed=ik.solve(np.array([0.1, 0.1, 0.55]), HOME_POSTURE, HOME_POSTURE)[0])
    goals = np.array([(0.3, 0.25, 0.3), (0.3, 0.35, 0.3)])
    assert all(blocking(g, arm) for g in goals)
    c = choose(PlanProblem(np.array([0.1, 0.1, 0.55]), goals[0], env, clearance=0.1), goals, arm)
    assert not any(a.verdict.startswith("blocked") for a in c.alternatives)


def test_a_goal_the_monitor_would_not_let_the_arm_move_off_to_ranks_after_one_it_may():
    arm, env = _arm(AT_BENCH)
    bounds = [time_bound(_problem(env), g) for g in GOALS]
    fastest = int(np.argmin(bounds))
    towards = GOALS[fastest] - START

    def refuse_that_way(direction: np.ndarray, _peak: float) -> str | None:
        return "too close to move off that way" if float(direction @ towards) > 0.0 else None

    c = choose(_problem(env), GOALS, arm, move_off=refuse_that_way)
    assert c.ok and c.index != fastest
    assert c.alternatives[fastest].verdict.startswith("refused")
    assert float((GOALS[c.index] - START) @ towards) <= 0.0 or c.alternatives[c.index].verdict == "chosen"


def test_the_program_without_planning_judges_the_straight_move_only():
    arm, env = _arm(AT_BENCH)
    c = choose(PlanProblem(START, GOALS[0], Envelope.empty(), clearance=0.1), GOALS, arm, direct_only=True)
    assert c.ok and c.planner == "direct"
    assert c.path is not None and np.allclose(c.path.schedule.start, c.path.schedule.end)  # no posture planned


@pytest.mark.parametrize("seed", range(6))
def test_seeded_random_choices_are_verified_and_never_unjudged(seed):
    rng = np.random.default_rng(seed)
    goals = rng.uniform(0.1, 0.5, (8, 3))
    person = {"head": (0.3, 0.85, 0.62), "left_wrist": tuple(rng.uniform([0.05, 0.3, 0.1], [0.5, 0.5, 0.4])),
              "right_wrist": tuple(rng.uniform([0.05, 0.3, 0.1], [0.5, 0.5, 0.4]))}
    arm, env = _arm(person)
    c = choose(_problem(env), goals, arm)
    if c.ok:
        assert c.alternatives[c.index].judged and c.alternatives[c.index].verdict == "chosen"
        _assert_verified(c, env, goals[c.index])
        # nothing judged and free was predicted sooner than the chosen one
        chosen = c.alternatives[c.index].predicted
        assert all(a.predicted >= chosen - 1e-9 for a in c.alternatives if a.judged and a.verdict == "slower")
    assert blocking_distance(arm) > 0.15


def test_two_goals_that_both_stop_are_no_reason_to_switch():
    # From a moving start, the hand beside both ways: the monitor is predicted to stop the arm on either. The one
    # that gets farther ranks first for a free choice, but a current goal is kept: turning gains nothing.
    goals = np.array([(0.08, 0.1, 0.1), (0.52, 0.1, 0.1)])
    arm, env = _arm({**AT_BENCH, "left_wrist": (0.355, 0.381, 0.116)}, seed=SIDE_SEED)
    problem = PlanProblem(SIDE_START, goals[0], env, clearance=0.1, start_velocity=np.array([0.0, 0.0, -0.05]))
    free = choose(problem, goals, arm)
    assert all(a.judged and a.predicted == np.inf for a in free.alternatives) and free.ok
    for current in (0, 1):
        kept = choose(problem, goals, arm, current=current)
        assert kept.ok and kept.index == current and kept.switch == ""


def test_a_penalty_for_the_operators_coming_back_makes_another_goal_sooner():
    # nobody near now: the soonest goal wins, unless the operator is expected back there within its visit
    arm, env = _arm(None)
    bounds = [time_bound(_problem(env), g) for g in GOALS]
    soonest = int(np.argmin(bounds))
    free = choose(_problem(env), GOALS, arm)
    assert free.index == soonest
    penalties = np.zeros(len(GOALS))
    penalties[soonest] = 5.0
    c = choose(_problem(env), GOALS, arm, penalties=penalties)
    assert c.ok and c.index != soonest and c.alternatives[soonest].penalty == 5.0
    # its bound and its penalty do not beat the chosen one's time: not even judged
    assert not c.alternatives[soonest].judged and "sooner" in c.alternatives[soonest].verdict
    # re-choosing: the penalty counts against the current goal as against any
    kept = choose(_problem(env), GOALS, arm, current=soonest, penalties=penalties)
    assert kept.index != soonest and "predicted" in kept.switch


def test_the_time_bound_is_never_above_the_time_law_and_close_to_it():
    from service.core.trajectory import via_points

    rng = np.random.default_rng(11)
    for _ in range(200):
        a, b = rng.uniform(0.05, 0.55, 3), rng.uniform(0.05, 0.55, 3)
        exact = via_points(np.stack([a, b]), 0.25, 0.5).duration
        bound = time_bound(PlanProblem(a, b), b)
        assert bound <= exact + 1e-9 and bound >= 0.96 * exact


def test_a_goal_whose_links_fail_against_a_part_gives_way_to_one_not_judged_for_its_time():
    """The soonest goal's tool keeps clear of a part standing under it, its flange does not: its certification
    fails after the judging, and the goals passed over for its time are judged then, one of them chosen."""
    from dataclasses import replace

    from service.core.parts import Part

    arm, env = _arm(None)
    goals = GOALS[[6, 3, 7]]
    soonest = int(np.argmin([time_bound(_problem(env), g) for g in goals]))
    under = Part(1, goals[soonest] - np.array([0.0, 0.0, 0.05]), np.full(3, 0.04))  # its top 0.03 m below the tool
    c = choose(replace(_problem(env), parts=(under,)), goals, replace(arm, parts=(under,), part_clearance=0.02))
    assert c.ok and c.index != soonest
    assert "links too close to a part" in c.alternatives[soonest].verdict
    _assert_verified(c, env, goals[c.index])
