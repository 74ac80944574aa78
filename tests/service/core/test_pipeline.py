import numpy as np
import pytest

from service.core.envelope import build_envelope
from service.core.pipeline import PlanProblem, PlanStatus, plan
from service.core.quintic import evaluate

# Paper Fig. 12: from (100, 100, 500) mm to (500, 400, 300) mm; the operator reaches into the
# straight path with the left hand.
PAPER_START = np.array([0.1, 0.1, 0.5])
PAPER_GOAL = np.array([0.5, 0.4, 0.3])
PAPER_HUMAN = {"head": [0.25, 0.6, 0.62], "left_wrist": [0.3, 0.25, 0.4], "right_wrist": [0.1, 0.45, 0.25]}


def _junction_jumps(traj):
    worst = 0.0
    for k in range(1, len(traj.T)):
        left = evaluate(traj.coeffs[k - 1], np.array([traj.T[k - 1]]))
        right = evaluate(traj.coeffs[k], np.array([0.0]))
        worst = max(worst, *(float(np.abs(a - b).max()) for a, b in zip(left, right, strict=True)))
    return worst


def test_paper_first_configuration_goes_around_smoothly():
    env = build_envelope(PAPER_HUMAN)
    problem = PlanProblem(PAPER_START, PAPER_GOAL, env)
    assert plan(problem, "direct").status == PlanStatus.NO_SAFE_PATH  # the straight path is blocked
    res = plan(problem)
    assert res.ok and res.planner == "search"
    traj = res.trajectory
    assert len(res.waypoints) >= 1
    # around the obstacle: clearance verified and measured independently on a dense sampling
    t = np.linspace(0.0, traj.duration, 20001)
    p, v, a = traj.at_time(t)
    assert env.distance(p).min() >= 0.05
    # continuous velocity and acceleration everywhere, at rest at both ends
    assert _junction_jumps(traj) < 1e-8
    # no step anywhere: halving the sampling period halves the largest change of a and v
    # (a jump would stay the same size)
    _, v2, a2 = traj.at_time(np.linspace(0.0, traj.duration, 10001))
    assert np.abs(np.diff(a, axis=0)).max() < 0.6 * np.abs(np.diff(a2, axis=0)).max()
    assert np.abs(np.diff(v, axis=0)).max() < 0.6 * np.abs(np.diff(v2, axis=0)).max()
    np.testing.assert_allclose(p[0], PAPER_START, atol=1e-9)
    np.testing.assert_allclose(p[-1], PAPER_GOAL, atol=1e-9)
    np.testing.assert_allclose(v[[0, -1]], 0.0, atol=1e-9)
    np.testing.assert_allclose(a[[0, -1]], 0.0, atol=1e-8)
    assert np.linalg.norm(v, axis=1).max() <= 0.25 * 1.001
    assert res.path_length <= res.path_length_unoptimized + 1e-9
    assert res.path_length > np.linalg.norm(PAPER_GOAL - PAPER_START)


def test_auto_takes_direct_when_it_is_safe():
    res = plan(PlanProblem(PAPER_START, PAPER_GOAL))
    assert res.ok and res.planner == "direct" and len(res.waypoints) == 0
    assert res.path_length == pytest.approx(np.linalg.norm(PAPER_GOAL - PAPER_START), rel=1e-4)


def test_start_inside_the_envelope_is_a_reason_not_an_error():
    env = build_envelope(PAPER_HUMAN)
    res = plan(PlanProblem(np.array(PAPER_HUMAN["left_wrist"]), PAPER_GOAL, env))
    assert res.status == PlanStatus.START_IN_ENVELOPE and res.trajectory is None
    res = plan(PlanProblem(PAPER_GOAL, np.array([0.3, 0.25, 0.42]), env))
    assert res.status == PlanStatus.GOAL_IN_ENVELOPE


def test_forced_strategies_and_invalid_input():
    env = build_envelope(PAPER_HUMAN)
    assert plan(PlanProblem(PAPER_START, PAPER_GOAL, env), "search").planner == "search"
    assert plan(PlanProblem(PAPER_START, PAPER_GOAL, env), "mlp").status == PlanStatus.MODEL_UNAVAILABLE
    assert plan(PlanProblem(np.array([0.0, 0.1, 0.1]), PAPER_GOAL)).status == PlanStatus.INVALID_INPUT
    assert plan(PlanProblem(PAPER_START, PAPER_GOAL, max_speed=0.3)).status == PlanStatus.INVALID_INPUT
    assert plan(PlanProblem(PAPER_START, PAPER_GOAL), "teleport").status == PlanStatus.INVALID_INPUT


def test_a_proposer_is_tried_and_verified_before_search():
    env = build_envelope(PAPER_HUMAN)
    problem = PlanProblem(PAPER_START, PAPER_GOAL, env)
    through_arm = np.array([[0.3, 0.25, 0.4]])  # unsafe proposal: must be refused
    around = np.array([[0.5, 0.1, 0.5]])

    res = plan(problem, "mlp", lambda _p: [through_arm])
    assert res.status == PlanStatus.NO_SAFE_PATH
    res = plan(problem, "mlp", lambda _p: [through_arm, around])
    assert res.ok and res.planner == "mlp"
    res = plan(problem, "auto", lambda _p: [through_arm])
    assert res.ok and res.planner == "search"


def test_random_scenarios_are_safe_or_refused():
    """Seeded invariant test in ruckig's manner: every returned trajectory is verified safe."""
    rng = np.random.default_rng(7)
    planned = 0
    for _ in range(25):
        human = {k: rng.uniform(0.05, 0.55, 3).tolist() for k in ("head", "left_wrist", "right_wrist")}
        human["head"][2] = rng.uniform(0.5, 0.7)
        env = build_envelope(human)
        start, goal = rng.uniform(0.05, 0.55, (2, 3))
        res = plan(PlanProblem(start, goal, env))
        if not res.ok:
            # every refusal is true: the end really is in the envelope, or the search found no way
            ends_clear = env.distance(start) >= 0.05 and env.distance(goal) >= 0.05
            assert (res.status == PlanStatus.START_IN_ENVELOPE and env.distance(start) < 0.05) or \
                (res.status == PlanStatus.GOAL_IN_ENVELOPE and env.distance(goal) < 0.05) or \
                (res.status == PlanStatus.NO_SAFE_PATH and ends_clear), (res.status, res.reason)
            continue
        planned += 1
        p, v, _ = res.trajectory.at_time(np.linspace(0, res.trajectory.duration, 5000))
        assert env.distance(p).min() >= 0.05 - 1e-6
        assert p.min() >= 0.05 - 1e-9 and p.max() <= 0.55 + 1e-9
        assert np.linalg.norm(v, axis=1).max() <= 0.25 * 1.001
    assert planned >= 10, planned  # the cell is not so crowded that nothing can be planned


def test_the_polyline_screen_drops_without_building_and_never_admits(monkeypatch):
    """A proposal whose polyline crosses the envelope is refused before any trajectory is built."""
    import service.core.pipeline as pipeline

    built = []
    real_check = pipeline._check
    monkeypatch.setattr(pipeline, "_check", lambda *a: built.append(a[1]) or real_check(*a))
    problem = PlanProblem(PAPER_START, PAPER_GOAL, build_envelope(PAPER_HUMAN))
    assert pipeline.realise(problem, np.array([[0.3, 0.25, 0.4]])) is None  # through the left wrist
    assert built == []
    r = pipeline.realise(problem, np.array([[0.5, 0.1, 0.5]]))
    assert r is not None and r.verification.ok and len(built) >= 1  # a clear proposal is built and verified
    p, _, _ = r.trajectory.at_time(np.linspace(0, r.trajectory.duration, 5000))
    assert problem.envelope.distance(p).min() >= problem.clearance - 1e-9


def test_a_plan_builds_each_trajectory_once_and_plans_what_it_planned_building_them_again(monkeypatch):
    """``_Checks``: the straight line, tried first and proposed again, is not built twice; the plans do not change."""
    import service.core.pipeline as pipeline

    rng = np.random.default_rng(3)
    problems = []
    while len(problems) < 40:  # replans in motion beside a hand: the straight line is built, and often refused
        start, goal, v = rng.uniform(0.1, 0.45, 3), rng.uniform(0.1, 0.45, 3), rng.normal(0.0, 0.12, 3)
        env = build_envelope({"head": [0.3, 0.8, 0.62], "left_wrist": list(rng.uniform(0.1, 0.45, 3)),
                              "right_wrist": [0.05, 0.8, 0.12]})
        if min(env.distance(start), env.distance(goal)) >= 0.08:
            problems.append(PlanProblem(start, goal, env, start_velocity=v))

    def proposer(p: PlanProblem) -> list[np.ndarray]:  # the straight line again, then a way over
        return [np.zeros((0, 3)), ((p.start + p.goal) / 2 + np.array([0.0, -0.15, 0.1]))[None, :]]

    built: list[tuple[bytes, float]] = []
    real_check = pipeline._check

    def counted(problem, waypoints, corner):
        built.append((np.asarray(waypoints).tobytes(), corner if len(waypoints) else -1.0))
        return real_check(problem, waypoints, corner)

    monkeypatch.setattr(pipeline, "_check", counted)

    def plans() -> tuple[list, int]:
        out, repeats = [], 0
        for problem in problems:
            built.clear()
            r = plan(problem, "auto", proposer)
            repeats += len(built) - len(set(built))
            out.append((r.status, r.planner, None if r.trajectory is None else r.trajectory.coeffs.tobytes()))
        return out, repeats

    memoised, none_repeated = plans()
    monkeypatch.setattr(pipeline._Checks, "__call__", lambda self, w, c: counted(self.problem, w, c))  # no memo
    again, repeated = plans()
    assert none_repeated == 0 and repeated > 0
    assert memoised == again
