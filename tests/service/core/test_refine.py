import numpy as np

from service.core.envelope import DEFAULT_CLEARANCE, build_envelope
from service.core.grid import DEFAULT_GRID
from service.core.pipeline import PlanProblem, PlanStatus, plan
from service.core.refine import in_cell_moves, nearest

# A drawn scenario (models.validation, seed 1,000,003, scenario 122) whose grid label, the cell (3, 2, 5) over the
# operator's right hand, is right on the grid but passes too near him from these ends, off their cells' centres.
START = np.array([0.28368, 0.10248, 0.52682])
GOAL = np.array([0.28333, 0.16744, 0.16516])
HUMAN = {"head": [0.13935, 0.38493, 0.61641], "left_wrist": [0.35277, 0.33580, 0.21078],
         "right_wrist": [0.27655, 0.07659, 0.29155]}
CELL = (3, 2, 5)


def _problem() -> PlanProblem:
    return PlanProblem(START, GOAL, build_envelope(HUMAN), DEFAULT_CLEARANCE)


def test_a_proposal_right_on_the_grid_is_refined_within_its_cell_and_verified():
    problem = _problem()
    centre = DEFAULT_GRID.centre(CELL).reshape(1, 3)
    assert plan(problem, "mlp", lambda _p: [centre], refined=False).status == PlanStatus.NO_SAFE_PATH
    res = plan(problem, "mlp", lambda _p: [centre])
    assert res.ok and res.planner == "mlp" and res.verification.ok
    np.testing.assert_array_equal(res.proposed_waypoints, centre)  # what the model proposed, reported as such
    assert "refine" in res.timings_us
    # the realised path goes through the cell the model chose (its waypoint may then be shortened out of it)
    p, _, _ = res.trajectory.at_time(np.linspace(0.0, res.trajectory.duration, 4001))
    assert np.any(np.all(np.abs(p - centre) <= DEFAULT_GRID.pitch / 2 + 1e-9, axis=1))
    assert problem.envelope.distance(p).min() >= DEFAULT_CLEARANCE - 1e-6


def test_auto_and_a_proposal_that_verifies_are_not_refined():
    problem = _problem()
    assert "refine" not in plan(problem, "auto", lambda _p: [DEFAULT_GRID.centre(CELL)]).timings_us
    around = np.array([[0.45, 0.1, 0.5], [0.45, 0.2, 0.2]])
    res = plan(problem, "mlp", lambda _p: [around])
    assert res.ok and "refine" not in res.timings_us


def test_moves_stay_in_their_cell_are_clear_and_come_shortest_first():
    problem = _problem()
    centre = DEFAULT_GRID.centre(CELL).reshape(1, 3)
    calls = []

    def clear(cands):
        calls.append(len(cands))
        return [bool(problem.envelope.segment_distance(np.vstack([START, w]), np.vstack([w, GOAL])).min()
                     >= DEFAULT_CLEARANCE) for w in cands]

    moves = in_cell_moves(START, GOAL, centre, DEFAULT_GRID.pitch, DEFAULT_GRID.box_lo, DEFAULT_GRID.box_hi, clear)
    assert calls == [124] and moves  # one screen of the lattice's 5^3 - 1 moves
    assert all(np.all(np.abs(w - centre) <= DEFAULT_GRID.pitch / 2 + 1e-12) for w in moves)
    assert all(clear([w]) == [True] for w in moves)
    lengths = [np.linalg.norm(w[0] - START) + np.linalg.norm(GOAL - w[0]) for w in moves]
    assert lengths == sorted(lengths)


def test_a_cell_with_no_clear_place_stays_refused():
    env = build_envelope(HUMAN)
    inside = np.array([HUMAN["right_wrist"]])  # the cell around the hand itself
    res = plan(PlanProblem(START, GOAL, env), "mlp", lambda _p: [inside])
    assert res.status == PlanStatus.NO_SAFE_PATH and res.trajectory is None


def test_the_direct_move_is_given_a_waypoint_where_it_comes_nearest_the_person():
    env = build_envelope(HUMAN)
    w = nearest(START, GOAL, env.distance, lambda p: DEFAULT_GRID.centre(DEFAULT_GRID.cell_of(p)))
    line = START + np.linspace(0, 1, 1001)[:, None] * (GOAL - START)
    worst = line[np.argmin(env.distance(line))]
    np.testing.assert_allclose(w[0], DEFAULT_GRID.centre(DEFAULT_GRID.cell_of(worst)))
