"""The protective separation distance and its inverse."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from service.core.ssm import (
    CRAWL_SPEED,
    CREEP_SPEED,
    SsmParameters,
    allowed_speed,
    allowed_speeds,
    brakes_to_standstill,
    protective_separation,
    shares_towards,
)

P = SsmParameters()


def test_terms_by_hand() -> None:
    sp = protective_separation(0.2, 0.05, 0.02, P)
    t_s = 0.2 / 2.0
    assert math.isclose(sp.s_h, 2.0 * (0.05 + t_s))
    assert math.isclose(sp.s_r, 0.2 * 0.05)
    assert math.isclose(sp.s_s, 0.2**2 / 4.0)
    assert math.isclose(sp.total, sp.s_h + sp.s_r + sp.s_s + 0.05 + 0.02 + 0.005)


def test_at_rest_only_the_human_moves() -> None:
    sp = protective_separation(0.0, 0.05, 0.0, P)
    assert math.isclose(sp.total, 2.0 * 0.05 + 0.05 + 0.005)
    assert allowed_speed(sp.total - 1e-6, 0.05, 0.0, P) == 0.0
    assert allowed_speed(math.inf, 0.05, 0.0, P) == math.inf


@given(st.floats(0.0, 2.0), st.floats(0.0, 0.3), st.floats(0.0, 0.05))
def test_allowed_speed_inverts_sp(separation: float, t_r: float, z_d: float) -> None:
    v = allowed_speed(separation, t_r, z_d, P)
    if v > 0:
        assert np.isclose(protective_separation(v, t_r, z_d, P).total, separation, atol=1e-9)
        assert protective_separation(v * 1.01, t_r, z_d, P).total > separation
    else:
        assert protective_separation(0.0, t_r, z_d, P).total >= separation


@given(st.floats(0.0, 2.0), st.floats(0.0, 0.3), st.floats(0.0, 1.0))
def test_speed_away_from_the_human_costs_only_the_stopping_time(separation, t_r, towards):
    v = allowed_speed(separation, t_r, 0.02, P, towards)
    assert v >= allowed_speed(separation, t_r, 0.02, P, 1.0) - 1e-12  # never less than straight at the human
    if 0 < v < math.inf:
        assert np.isclose(protective_separation(v, t_r, 0.02, P, towards).total, separation, atol=1e-9)
    sp = protective_separation(0.25, t_r, 0.02, P, 0.0)
    assert sp.s_r == sp.s_s == 0.0 and sp.s_h >= sp.human_speed * (t_r + 0.25 / 2.0)


def test_iso_13855_picks_the_speed_by_the_distance_it_gives() -> None:
    # 2.0 m/s while that gives at most 0.5 m ...
    short = protective_separation(0.2, 0.05, 0.02, P)
    assert short.human_speed == 2.0 and short.total <= 0.5
    # ... beyond, 1.6 m/s, floored at 0.5 m ...
    floored = protective_separation(0.2, 0.1, 0.02, P)
    assert floored.human_speed == 1.6 and math.isclose(floored.total, 0.5)
    # ... and without the floor when 1.6 m/s itself needs more
    long = protective_separation(0.2, 0.4, 0.02, P)
    assert long.human_speed == 1.6 and math.isclose(long.s_h, 1.6 * (0.4 + 0.1)) and long.total > 0.5


@given(st.floats(0.0, 0.6), st.floats(0.0, 0.05), st.floats(0.0, 1.0))
def test_sp_is_continuous_and_increasing_in_the_robot_speed(t_r: float, z_d: float, towards: float) -> None:
    """No jump where the rule changes speed: a stopping arm's S_p only falls as it slows."""
    v = np.linspace(0.0, 1.5, 3001)
    sp = np.array([protective_separation(x, t_r, z_d, P, towards).total for x in v])
    step = np.diff(sp)
    assert np.all(step >= -1e-12)
    bound = (2.0 / 2.0 + towards * t_r + towards * 1.5 / 2.0) * (v[1] - v[0])  # the steepest slope of S_p(v) [m]
    assert np.all(step <= bound + 1e-12)


def test_a_measured_speed_bounds_the_human_term_with_the_acceleration() -> None:
    p = SsmParameters()
    t = 0.05 + 0.2 / p.stop_deceleration  # T_r + T_s at 0.2 m/s
    s = protective_separation(0.2, 0.05, 0.02, p, measured_speed=0.3)
    assert math.isclose(s.s_h, 0.3 * t + 0.5 * p.human_acceleration * t * t)
    iso = protective_separation(0.2, 0.05, 0.02, p)
    assert s.total < iso.total  # a slow operator, monitored, needs less room than the ISO 13855 speeds
    fast = protective_separation(0.2, 0.05, 0.02, p, measured_speed=2.5)
    assert fast.total > iso.total  # and one faster than they assume needs more: it replaces them both ways


@given(st.floats(0.0, 1.0), st.floats(0.01, 0.2), st.floats(0.0, 3.0), st.floats(0.0, 1.0))
def test_allowed_speed_inverts_sp_with_a_measured_speed(separation, t_r, v_m, towards) -> None:
    p = SsmParameters()
    v = allowed_speed(separation, t_r, 0.02, p, towards=towards, measured_speed=v_m)
    if v == 0.0:
        assert protective_separation(0.0, t_r, 0.02, p, towards, measured_speed=v_m).total >= separation - 1e-9
    else:
        assert math.isclose(protective_separation(v, t_r, 0.02, p, towards, measured_speed=v_m).total, separation,
                            abs_tol=1e-9)


@pytest.mark.parametrize("measured_speed", [None, 0.0, 0.7])
def test_allowed_speeds_for_arrays_equal_allowed_speed_one_at_a_time(measured_speed):
    rng = np.random.default_rng(5)
    sep = np.concatenate([rng.uniform(-0.1, 1.5, 500), [np.inf, 0.5, 0.0]])
    towards = rng.uniform(-0.2, 1.2, len(sep))
    towards[:20] = 0.0  # moving away: the linear case
    p = SsmParameters()
    many = allowed_speeds(sep, 0.03, 0.02, p, towards, measured_speed)
    one = [allowed_speed(float(s), 0.03, 0.02, p, towards=float(c), measured_speed=measured_speed)
           for s, c in zip(sep, towards, strict=True)]
    np.testing.assert_array_equal(many, one)
    assert (many == 0.0).any() and np.isinf(many[-3])


def test_the_stop_law_brakes_a_closing_motion_under_the_creep_speed_and_one_away_only_under_the_crawl() -> None:
    allowed = np.array([0.5 * CRAWL_SPEED, 0.5 * (CRAWL_SPEED + CREEP_SPEED), 2 * CREEP_SPEED])
    fast = np.full(3, 0.25)
    np.testing.assert_array_equal(brakes_to_standstill(allowed, fast, 1.0), [True, True, False])
    np.testing.assert_array_equal(brakes_to_standstill(allowed, fast, 0.3), [True, True, False])
    np.testing.assert_array_equal(brakes_to_standstill(allowed, fast, 0.0), [True, False, False])
    # a trajectory already slower than allowed (its last centimetres) goes on, whatever its direction
    np.testing.assert_array_equal(brakes_to_standstill(allowed, 0.5 * allowed, 1.0), [False, False, False])


def test_the_share_towards_the_operator_is_the_velocitys_cosine_at_them_and_nothing_at_rest_or_away() -> None:
    to_operator = np.array([[1.0, 0.0, 0.0]] * 5)
    velocity = np.array([[0.2, 0.0, 0.0], [0.1, 0.1, 0.0], [0.0, 0.3, 0.0], [-0.2, 0.0, 0.0], [1e-10, 0.0, 0.0]])
    assert shares_towards(to_operator, velocity) == pytest.approx([1.0, np.sqrt(0.5), 0.0, 0.0, 0.0])
    assert float(shares_towards(to_operator[0], velocity[1])) == pytest.approx(np.sqrt(0.5))  # one velocity alone
