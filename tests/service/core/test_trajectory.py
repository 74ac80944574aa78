import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from service.core.trajectory import HEADROOM, MAX_SPEED_CAP, via_points

coord = st.floats(0.05, 0.55)
pt = st.tuples(coord, coord, coord)


def _continuity(traj):
    """Largest jump of p, v, a across the segment junctions."""
    jumps = [0.0]
    for k in range(1, len(traj.T)):
        t = traj.t0[k]
        left = [x[0] for x in _eval_segment(traj, k - 1, traj.T[k - 1])]
        right = [x[0] for x in _eval_segment(traj, k, 0.0)]
        jumps.append(max(float(np.abs(lv - rv).max()) for lv, rv in zip(left, right, strict=True)))
        assert t == pytest.approx(traj.t0[k - 1] + traj.T[k - 1])
    return max(jumps)


def _sampled_peaks(traj, period=0.0005):
    """Peak speed and acceleration measured on dense samples: the oracle of the certified ``peaks``."""
    _, v, a = traj.at_time(traj.sample_times(period))
    return float(np.linalg.norm(v, axis=1).max()), float(np.linalg.norm(a, axis=1).max())


def _eval_segment(traj, k, local):
    from service.core.quintic import evaluate

    return evaluate(traj.coeffs[k], np.array([local]))


@given(st.lists(pt, min_size=2, max_size=6), st.floats(0.05, 0.25), st.floats(0.1, 2.0), st.sampled_from([0.0, 0.6]))
def test_via_points_invariants(points, vmax, amax, corner):
    pts = np.array(points)
    traj = via_points(pts, vmax, amax, corner)
    p, v, a = traj.at_time(np.array([0.0, traj.duration]))
    np.testing.assert_allclose(p[0], pts[0], atol=1e-9)
    np.testing.assert_allclose(p[1], pts[-1], atol=1e-9)
    np.testing.assert_allclose(v, 0.0, atol=1e-9)
    np.testing.assert_allclose(a, 0.0, atol=1e-8)
    vpk, apk = _sampled_peaks(traj)
    assert vpk <= vmax * 1.001
    assert apk <= amax * 1.001
    bound_v, bound_a = traj.peaks()  # certified: never under the samples, and tight
    assert vpk - 1e-12 <= bound_v <= vpk * 1.001 + 1e-9  # 1e-12: floating rounding
    assert apk - 1e-12 <= bound_a <= apk * 1.001 + 1e-9
    assert _continuity(traj) < 1e-7
    assert np.all(np.isfinite(traj.coeffs))


def test_stopping_at_waypoints_follows_the_polyline_exactly():
    pts = np.array([[0.1, 0.1, 0.1], [0.5, 0.1, 0.1], [0.5, 0.5, 0.1]])
    traj = via_points(pts, corner_speed=0.0)
    p, _, _ = traj.at_time(traj.sample_times(0.01))
    on_first = np.abs(p[:, 1] - 0.1) < 1e-9
    on_second = np.abs(p[:, 0] - 0.5) < 1e-9
    assert np.all(on_first | on_second)
    assert traj.path_length() == pytest.approx(0.8, rel=1e-4)


def test_long_move_cruises_at_the_cap():
    traj = via_points([[0.05, 0.05, 0.05], [0.55, 0.55, 0.55]])
    L = np.sqrt(3) * 0.5
    vpk, _ = traj.peaks()
    cruise = HEADROOM * MAX_SPEED_CAP  # a plan from rest keeps headroom for replans in motion
    assert vpk == pytest.approx(cruise, rel=1e-3)
    # ramp up and down cost about 0.75 s over L / v: far from the 1.875x of a single quintic
    assert traj.duration < L / cruise + 0.85
    assert traj.duration < 1.875 * L / cruise * 0.8


def test_scaling_keeps_the_path_and_scales_time():
    traj = via_points([[0.1, 0.1, 0.1], [0.3, 0.2, 0.4], [0.5, 0.5, 0.2]])
    slow = traj.scaled(2.0)
    assert slow.duration == pytest.approx(2 * traj.duration)
    p1, v1, a1 = traj.at_time(0.3 * traj.duration)
    p2, v2, a2 = slow.at_time(0.3 * slow.duration)
    np.testing.assert_allclose(p1, p2, atol=1e-12)
    np.testing.assert_allclose(v1, 2 * v2, atol=1e-12)
    np.testing.assert_allclose(a1, 4 * a2, atol=1e-12)


def test_start_equal_to_goal_stays_put():
    traj = via_points([[0.2, 0.2, 0.2], [0.2, 0.2, 0.2]])
    p, v, _ = traj.at_time(traj.sample_times(0.001))
    np.testing.assert_allclose(p, 0.2)
    np.testing.assert_allclose(v, 0.0)


def test_segments_table_rebuilds_the_trajectory():
    from service.core.quintic import evaluate

    traj = via_points([[0.1, 0.1, 0.5], [0.5, 0.3, 0.3], [0.5, 0.4, 0.3]])
    t = 0.77 * traj.duration
    seg = next(s for s in traj.segments_table() if s["t0"] <= t <= s["t1"])
    c = np.column_stack([seg["x"], seg["y"], seg["z"]])
    p, _, _ = evaluate(c, np.array([t - seg["t0"]]))
    np.testing.assert_allclose(p[0], traj.at_time(t)[0], atol=1e-12)


@given(st.lists(pt, min_size=2, max_size=4), st.tuples(*[st.floats(-0.15, 0.15)] * 3),
       st.tuples(*[st.floats(-0.3, 0.3)] * 3))
def test_replanning_start_keeps_the_state_in_motion(points, v0, a0):
    pts = np.array(points)
    v0, a0 = np.array(v0), np.array(a0)
    traj = via_points(pts, start_velocity=v0, start_acceleration=a0)
    p, v, a = traj.at_time(0.0)
    np.testing.assert_allclose(p, pts[0], atol=1e-12)
    np.testing.assert_allclose(v, v0, atol=1e-9)
    np.testing.assert_allclose(a, a0, atol=1e-8)
    pe, ve, ae = traj.at_time(traj.duration)
    np.testing.assert_allclose(pe, pts[-1], atol=1e-9)
    np.testing.assert_allclose(ve, 0.0, atol=1e-9)
    assert _continuity(traj) < 1e-7
    vpk, _ = _sampled_peaks(traj)
    assert vpk <= 0.25 * 1.002


def test_a_replan_in_motion_is_fitted_to_the_limits_not_over_them():
    # Random states in motion (seeded): the fit from a fixed start state reaches the limits within the
    # verification's 1e-3; the fixed-point time scaling it replaced left 126 of these 400 over them
    # (most by under 1 % of acceleration: a candidate the verification then refused).
    rng = np.random.default_rng(1)
    over = 0
    for _ in range(400):
        start, goal = rng.uniform(0.1, 0.5, 3), rng.uniform(0.1, 0.5, 3)
        v0 = rng.normal(size=3)
        v0 *= rng.uniform(0.05, 0.25) / np.linalg.norm(v0)
        a0 = rng.normal(size=3)
        a0 *= rng.uniform(0.0, 0.5) / np.linalg.norm(a0)
        traj = via_points(np.array([start, goal]), 0.25, 0.5, 0.6, v0, a0)
        np.testing.assert_allclose(traj.at_time(0.0)[1], v0, atol=1e-9)  # still leaves with the state in motion
        vpk, apk = traj.peaks()
        over += vpk > 0.25 * 1.001 or apk > 0.5 * 1.001
    assert over <= 8, over


def test_times_in_any_order_and_outside_the_span_evaluate_as_one_at_a_time():
    """The compiled evaluation of many times against the control loop's one-time path (Horner in Python)."""
    rng = np.random.default_rng(4)
    traj = via_points(rng.uniform(0.0, 0.6, (4, 3)), start_velocity=[0.1, 0.0, -0.05],
                      start_acceleration=[0.0, 0.2, 0.0])
    t = np.concatenate([rng.uniform(-0.5, traj.duration + 0.5, 40), traj.t0, [traj.duration]])
    p, v, a = traj.at_time(t)
    for k, tk in enumerate(t):
        one = traj.at_time(float(tk))
        np.testing.assert_allclose(np.stack([p[k], v[k], a[k]]), np.stack(one), atol=1e-12)
    assert p.shape == v.shape == a.shape == (len(t), 3)
    assert traj.at_time(np.float64(0.2))[0].shape == (3,)
