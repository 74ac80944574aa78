"""The protective separation distance and its inverse."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from service.core.ssm import SsmParameters, allowed_speed, approach_speed, protective_separation

P = SsmParameters()


def test_terms_by_hand() -> None:
    sp = protective_separation(0.2, 0.3, 0.05, 0.02, P)
    t_s = 0.2 / 2.0
    assert math.isclose(sp.s_h, 2.0 * (0.05 + t_s))
    assert math.isclose(sp.s_r, 0.2 * 0.05)
    assert math.isclose(sp.s_s, 0.2**2 / 4.0)
    assert math.isclose(sp.total, sp.s_h + sp.s_r + sp.s_s + 0.05 + 0.02 + 0.005)
    assert protective_separation(0.2, 0.6, 0.05, 0.02, P).human_speed == 1.6  # ISO 13855 beyond 0.5 m


def test_at_rest_only_the_human_moves() -> None:
    sp = protective_separation(0.0, 0.3, 0.05, 0.0, P)
    assert math.isclose(sp.total, 2.0 * 0.05 + 0.05 + 0.005)
    assert allowed_speed(sp.total - 1e-6, 0.05, 0.0, P) == 0.0
    assert allowed_speed(math.inf, 0.05, 0.0, P) == math.inf


@given(st.floats(0.0, 2.0), st.floats(0.0, 0.3), st.floats(0.0, 0.05))
def test_allowed_speed_inverts_sp(separation: float, t_r: float, z_d: float) -> None:
    v = allowed_speed(separation, t_r, z_d, P)
    if v > 0:
        assert np.isclose(protective_separation(v, separation, t_r, z_d, P).total, separation, atol=1e-9)
        assert protective_separation(v * 1.01, separation, t_r, z_d, P).total > separation
    else:
        assert protective_separation(0.0, separation, t_r, z_d, P).total >= separation


@given(st.floats(0.0, 2.0), st.floats(0.0, 0.3), st.floats(0.0, 1.0))
def test_speed_away_from_the_human_costs_only_the_stopping_time(separation, t_r, towards):
    v = allowed_speed(separation, t_r, 0.02, P, towards)
    assert v >= allowed_speed(separation, t_r, 0.02, P, 1.0) - 1e-12  # never less than straight at the human
    if 0 < v < math.inf:
        assert np.isclose(protective_separation(v, separation, t_r, 0.02, P, towards).total, separation, atol=1e-9)
    sp = protective_separation(0.25, separation, t_r, 0.02, P, 0.0)
    assert sp.s_r == sp.s_s == 0.0 and sp.s_h == approach_speed(separation, P) * (t_r + 0.25 / 2.0)
