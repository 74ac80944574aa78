"""The operator's reach learned online: visits of a goal, the hazard of the next one, and the expected wait."""

import numpy as np
import pytest

from service.core.envelope import Envelope, build_envelope
from service.core.reach import OVERDUE, PRIOR_GAPS, RESTART, ReachModel

BENCH = {"head": (0.3, 1.2, 0.62), "left_wrist": (0.42, 1.0, 0.2), "right_wrist": (0.18, 1.0, 0.2)}
FIXTURE = np.array([0.3, 0.45, 0.2])  # a goal the hand comes to
FEEDER = np.array([0.1, 0.1, 0.15])  # one it never does
BLOCKING = 0.2  # [m]


def _operator(t: float, period: float = 8.0, stay: float = 2.0) -> Envelope:
    """At the bench, and for ``stay`` of every ``period`` seconds the left hand at the fixture."""
    reaching = (t % period) < stay
    pose = {**BENCH, "left_wrist": tuple(FIXTURE + [0.0, 0.05, 0.0]) if reaching else BENCH["left_wrist"]}
    return build_envelope(pose, hand_radius=0.165)


def _watched(seconds: float, **kw) -> ReachModel:
    model = ReachModel()
    for t in np.arange(0.0, seconds, 0.01):
        model.observe(float(t), _operator(float(t), **kw))
    return model


def test_the_visits_of_a_goal_are_where_the_envelope_came_within_the_blocking_distance():
    model = _watched(40.0)
    v = model.visits(FIXTURE, BLOCKING)
    assert len(v.starts) == 5 and np.allclose(v.starts, [0.0, 8.0, 16.0, 24.0, 32.0], atol=0.06)
    assert v.mean_length == pytest.approx(2.0, abs=0.1) and np.allclose(v.gaps, 6.0, atol=0.1)
    assert len(model.visits(FEEDER, BLOCKING).starts) == 0


def test_the_risk_follows_the_rhythm_of_the_visits():
    model = _watched(38.0)  # the last visit ended at 34 s; every gap seen is 6 s
    left = model.risk(FIXTURE, BLOCKING, 3.0, now=34.5)  # just left: the gaps seen say not yet, the prior a little
    due = model.risk(FIXTURE, BLOCKING, 3.0, now=37.5)  # due within 3 s
    assert left == pytest.approx(1 / (4 + len(PRIOR_GAPS)))  # of all the gaps, the prior's 2 s alone is that short
    assert due > 0.7 > 3 * left
    assert model.risk(FEEDER, BLOCKING, 30.0, now=37.5) == 0.0  # never visited: no wait expected
    assert model.risk(FIXTURE, BLOCKING, 3.0, now=50.0) == OVERDUE  # longer than any gap seen or assumed: overdue
    busy = _watched(33.0)  # within a visit now
    assert busy.risk(FIXTURE, BLOCKING, 0.1, now=33.0) == 1.0
    waits = model.penalties(np.stack([FIXTURE, FEEDER]), BLOCKING, np.array([3.0, 3.0]), now=37.5)
    assert waits[0] == pytest.approx(due * (2.0 + RESTART), abs=0.1) and waits[1] == 0.0


def test_a_place_visited_once_is_taken_to_be_visited_again_within_seconds():
    model = _watched(7.0)  # one visit, 0 to 2 s: no gap seen yet
    assert len(model.visits(FIXTURE, BLOCKING).gaps) == 0
    expected = np.mean([(1.0 < g <= 4.0) for g in PRIOR_GAPS if g > 1.0])
    assert model.risk(FIXTURE, BLOCKING, 3.0, now=3.0) == pytest.approx(expected)  # since 1 s, the prior's hazard
    assert model.risk(FEEDER, BLOCKING, 3.0, now=3.0) == 0.0


def test_a_goal_asked_about_late_reads_the_history_and_then_follows_it_sample_by_sample():
    early, late = ReachModel(), ReachModel()
    early.visits(FIXTURE, BLOCKING)  # asked before anything was seen: its series grows with each sample
    for t in np.arange(0.0, 50.0, 0.01):
        for m in (early, late):
            m.observe(float(t), _operator(float(t)))
    a, b = early.visits(FIXTURE, BLOCKING), late.visits(FIXTURE, BLOCKING)
    assert np.array_equal(a.starts, b.starts) and np.array_equal(a.ends, b.ends)


def test_the_history_is_bounded_and_an_empty_cell_is_no_visit():
    model = ReachModel(history=10.0)
    for t in np.arange(0.0, 30.0, 0.01):
        model.observe(float(t), None if t > 20.0 else _operator(float(t)))
    assert model.span <= 10.0 + 1e-9
    assert len(model.visits(FIXTURE, BLOCKING).starts) == 0  # the last 10 s: nobody in the cell


def test_the_excess_is_negative_just_after_a_visit_and_positive_when_the_next_is_due():
    model = _watched(38.0)  # the last visit ended at 34 s, every 8 s for 2 s
    usual = model.usual(FIXTURE, BLOCKING, 3.0)  # five visits in 38 s, a window of 3 s and a visit of 2 s
    assert usual == pytest.approx(5 / 38.0 * (3.0 + 2.0) * (2.0 + RESTART), rel=0.05)
    just_left = model.excess(FIXTURE, BLOCKING, 3.0, now=34.5)
    assert just_left == pytest.approx(model.penalty(FIXTURE, BLOCKING, 3.0, now=34.5) - usual)
    assert just_left < -0.5 * usual  # a better time than most
    assert model.excess(FIXTURE, BLOCKING, 3.0, now=37.5) > 0.0  # he is due back
    assert model.excess(FEEDER, BLOCKING, 3.0, now=37.5) == 0.0  # a place he never comes to: no better, no worse
