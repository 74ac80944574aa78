import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from service.core import bernstein
from service.core.envelope import Envelope, build_envelope
from service.core.grid import DEFAULT_GRID
from service.core.quintic import evaluate
from service.core.trajectory import Trajectory, via_points
from service.core.verify import SCREEN_SHARES, screen, verify

BOX = (DEFAULT_GRID.box_lo, DEFAULT_GRID.box_hi)


def _verify(traj, env, clearance=0.05, vmax=0.25, amax=0.5):
    return verify(traj, env, clearance, *BOX, vmax, amax)


def test_clear_straight_move_verifies():
    traj = via_points([[0.1, 0.1, 0.1], [0.5, 0.1, 0.1]])
    env = build_envelope({"head": [0.3, 0.5, 0.6], "left_wrist": [0.5, 0.5, 0.3], "right_wrist": [0.1, 0.5, 0.3]})
    v = _verify(traj, env)
    assert v.ok, v.reason
    assert v.clearance_bound <= v.min_clearance


def test_a_path_through_the_arm_is_refused():
    traj = via_points([[0.1, 0.3, 0.3], [0.5, 0.3, 0.3]])
    env = build_envelope({"head": [0.3, 0.6, 0.6], "left_wrist": [0.3, 0.3, 0.35], "right_wrist": [0.1, 0.6, 0.3]})
    v = _verify(traj, env)
    assert not v.ok and "clearance" in v.reason


def test_a_thin_obstacle_between_samples_is_caught():
    # A wrist sphere grazing the path: any sampling coarser than the bound could miss it.
    traj = via_points([[0.1, 0.3, 0.3], [0.5, 0.3, 0.3]])
    centre = np.array([[0.3, 0.3, 0.3 + 0.06 + 0.0495]])
    env = Envelope(centre, centre, np.array([0.06]), ("wrist",))
    assert not _verify(traj, env).ok
    v = _verify(traj, env, clearance=0.049)
    assert v.ok and 0.049 <= v.clearance_bound <= v.min_clearance <= 0.0495 + 1e-6


def test_limits_and_box_are_checked():
    traj = via_points([[0.1, 0.1, 0.1], [0.5, 0.1, 0.1]], max_speed=0.25)
    empty = build_envelope(None)
    assert not _verify(traj, empty, vmax=0.2).ok
    assert not _verify(traj, empty, amax=0.3).ok
    outside = via_points([[0.1, 0.1, 0.1], [0.5, 0.1, 0.1]]).scaled(1.0)
    v = verify(outside, empty, 0.05, np.array([0.2, 0.0, 0.0]), np.array([0.6, 0.6, 0.6]), 0.25, 0.5)
    assert not v.ok and "box" in v.reason


def test_moves_along_and_between_the_faces_of_the_box_verify():
    lo, hi = BOX
    for path in ([lo, hi], [[0.05, 0.05, 0.3], [0.45, 0.45, 0.3]], [[0.05, 0.3, 0.3], [0.05, 0.1, 0.5]]):
        v = _verify(via_points(np.array(path, dtype=float)), Envelope.empty())
        assert v.ok, (path, v.reason)
    outside = via_points(np.array([[0.05, 0.3, 0.3], [0.0499, 0.1, 0.3]]))
    assert not _verify(outside, Envelope.empty()).ok


def _random_move(seed: int, corner: float) -> tuple[np.ndarray, Trajectory, Envelope]:
    """Points in the box, the trajectory through them at ``corner`` and an operator somewhere in the cell."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.05, 0.55, (rng.integers(2, 5), 3))
    traj = via_points(pts, corner_speed=corner)
    keypoints = {k: rng.uniform(0.0, 0.6, 3).tolist() for k in ("head", "left_wrist", "right_wrist")}
    return pts, traj, build_envelope(keypoints)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0.0, 0.6]))
def test_verify_agrees_with_a_dense_oracle(seed, corner):
    """Accepted only if dense samples keep the clearance; refused only if they come within 1 mm of it."""
    pts, traj, env = _random_move(seed, corner)
    v = verify(traj, env, 0.05, *BOX, 0.25, 0.5, pts[0], pts[-1])
    p, _, _ = traj.at_time(traj.sample_times(0.0005))
    dense = float(env.distance(p).min())
    if v.ok:
        assert dense >= 0.05 and v.clearance_bound <= dense + 1e-9
    else:
        assert dense < 0.05 + 1e-3, v.reason


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0.0, 0.6]))
def test_the_screen_measures_points_the_tool_reaches_and_never_lets_a_trajectory_through(seed, corner):
    """The screen's figure is the distance at its times in each piece; with it, verify refuses what the bound does."""
    pts, traj, env = _random_move(seed, corner)
    # each piece's own polynomial at its local times, not the trajectory's evaluation the screen uses
    p = np.concatenate([evaluate(c, T * SCREEN_SHARES)[0] for c, T in zip(traj.coeffs, traj.T, strict=True)])
    assert screen(traj, env) == pytest.approx(float(env.distance(p).min()), abs=1e-9)
    v = verify(traj, env, 0.05, *BOX, 0.25, 0.5, pts[0], pts[-1])
    bound, _ = bernstein.clearance(traj.control_points()[0], env, 0.05)
    if bound < 0.05:  # the certified bound alone refuses it, and so does verify, by the screen or the bound
        assert not v.ok
    if screen(traj, env) < 0.05:
        assert not v.ok and v.reason.endswith("(reached)") and v.min_clearance < 0.05


def test_a_replan_in_motion_into_the_arm_is_refused_at_the_screen():
    # Leaving the start at speed toward a wrist: the first piece itself comes too close.
    start, goal = np.array([0.1, 0.3, 0.3]), np.array([0.1, 0.1, 0.3])
    traj = via_points([start, goal], start_velocity=[0.2, 0.0, 0.0], start_acceleration=[0.0, 0.0, 0.0])
    centre = np.array([[0.2, 0.3, 0.3]])
    env = Envelope(centre, centre, np.array([0.03]), ("wrist",))
    v = verify(traj, env, 0.05, *BOX, 0.25, 0.5, start, goal, np.array([0.2, 0.0, 0.0]))
    assert not v.ok and "(reached)" in v.reason and np.isnan(v.clearance_bound)
