import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from service.core import bernstein
from service.core.envelope import build_envelope
from service.core.trajectory import Trajectory

seeds = st.integers(0, 2**32 - 1)


def _pieces(seed, m=3, scale=0.3):
    """Random quintic pieces: power coefficients (m, 6, 3) in local time and durations (m,) [s]."""
    rng = np.random.default_rng(seed)
    T = rng.uniform(0.2, 2.0, m)
    coeffs = rng.normal(0, scale, (m, 6, 3)) / np.power(T[:, None, None], np.arange(6.0)[None, :, None])
    coeffs[:, 0] += 0.3
    return coeffs, T


def _dense(coeffs, T, n=4001):
    """The pieces evaluated at n local times each: positions and velocities (m n, 3)."""
    s = np.linspace(0.0, 1.0, n)
    p, v = [], []
    for c, dur in zip(coeffs, T, strict=True):
        t = s * dur
        P = np.power(t[:, None], np.arange(6.0))
        p.append(P @ c)
        v.append(P[:, :5] @ (c[1:] * np.arange(1.0, 6.0)[:, None]))
    return np.concatenate(p), np.concatenate(v)


@given(seeds)
def test_control_points_and_halves_reproduce_the_curve(seed):
    coeffs, T = _pieces(seed, m=1)
    ctrl = bernstein.control_points(coeffs, T)
    traj = Trajectory(np.zeros(1), T, coeffs)
    p, _, _ = traj.at_time(np.array([0.0, 0.5 * T[0], T[0]]))
    np.testing.assert_allclose(ctrl[0, 0], p[0], atol=1e-12)
    np.testing.assert_allclose(ctrl[0, -1], p[2], atol=1e-12)
    halves = bernstein.split(ctrl)
    np.testing.assert_allclose(halves[0, -1], p[1], atol=1e-12)
    np.testing.assert_allclose(halves[1, 0], p[1], atol=1e-12)
    eight = bernstein.presplit(ctrl, 3)
    np.testing.assert_allclose(eight[3, -1], p[1], atol=1e-12)
    np.testing.assert_allclose(eight[:-1, -1], eight[1:, 0], atol=1e-12)  # in time order, joined


@given(seeds)
def test_max_norm_brackets_the_dense_maximum(seed):
    coeffs, T = _pieces(seed)
    _, v = _dense(coeffs, T)
    dense = float(np.linalg.norm(v, axis=1).max())
    vel = bernstein.derivative(bernstein.control_points(coeffs, T), T)
    upper, reached = bernstein.max_norm(vel, 1e-5)
    assert reached <= dense + 1e-12
    assert dense <= upper + 1e-12
    assert upper <= dense * (1 + 1e-4)


@given(seeds, st.floats(0.5, 1.5))
def test_max_norm_with_a_threshold_decides_it(seed, share):
    coeffs, T = _pieces(seed)
    _, v = _dense(coeffs, T)
    dense = float(np.linalg.norm(v, axis=1).max())
    vel = bernstein.derivative(bernstein.control_points(coeffs, T), T)
    threshold = share * dense
    upper, reached = bernstein.max_norm(vel, 1e-5, threshold)
    assert reached <= dense + 1e-12 and dense <= upper + 1e-12  # still a certified bracket
    if dense < threshold * (1 - 1e-4):
        assert upper <= threshold  # decided: under
    if dense > threshold * (1 + 1e-4):
        assert upper > threshold  # decided: over


@settings(max_examples=60)
@given(seeds, st.floats(0.0, 0.2))
def test_clearance_bound_never_exceeds_the_true_distance(seed, threshold):
    coeffs, T = _pieces(seed, scale=0.1)
    rng = np.random.default_rng(seed + 1)
    env = build_envelope({k: rng.uniform(0.1, 0.5, 3).tolist() for k in ("head", "left_wrist", "right_wrist")})
    p, _ = _dense(coeffs, T)
    dense = float(env.distance(p).min())
    ctrl = bernstein.control_points(coeffs, T)
    lower, reached = bernstein.clearance(ctrl, env, threshold, atol=1e-3)
    assert lower <= dense + 1e-9  # certified: never over the truth
    assert reached >= dense - 1e-9  # a distance the curve really has
    if lower >= threshold:
        assert dense >= threshold
        assert reached - lower <= 1e-3 + 1e-9
    else:  # refused: the curve does come closer than the threshold (or within 0.1 mm of it)
        assert dense < threshold + 1e-4


@given(seeds)
def test_box_is_certified_only_when_the_curve_stays_inside(seed):
    coeffs, T = _pieces(seed, scale=0.05)
    p, _ = _dense(coeffs, T)
    lo, hi = np.full(3, 0.2), np.full(3, 0.4)
    inside = bernstein.within_box(bernstein.control_points(coeffs, T), lo, hi, 1e-9)
    dense_inside = bool(np.all(p >= lo - 1e-9) and np.all(p <= hi + 1e-9))
    if inside:
        assert dense_inside
    if not dense_inside:
        assert not inside
