"""Following a trajectory: the predicted velocity of a point on the arm's links, as the monitor takes it."""

from __future__ import annotations

import numpy as np
import pytest

from service.control.follower import LINK_VELOCITY_STEP, TrajectoryFollower
from service.core import ik
from service.core.arm import HOME_POSTURE, PostureSchedule, predict
from service.core.envelope import Envelope
from service.core.kinematics import link_capsules
from service.core.separation import ArmSeparation
from service.core.trajectory import from_knots

ELBOW = 4  # the link whose end the swivel sweeps fastest


def _swivelling_move() -> tuple[TrajectoryFollower, np.ndarray]:
    """A 6 mm tool move in 0.2 s while the posture swivels the elbow by 1.5 rad; the follower and the start joints."""
    z = np.zeros(3)
    start, goal = np.array([0.35, 0.15, 0.4]), np.array([0.356, 0.15, 0.4])
    traj = from_knots([(start, z, z), (goal, z, z)], [0.2])
    swivelled = HOME_POSTURE.copy()
    swivelled[2] += 1.5
    seed, _ = ik.solve(start, HOME_POSTURE, HOME_POSTURE)
    path = predict(traj, seed, PostureSchedule(HOME_POSTURE, swivelled, traj.duration), Envelope.empty())
    follower = TrajectoryFollower()
    follower.start(traj, path)
    return follower, seed


@pytest.mark.parametrize("tau", [0.05, 0.1, 0.15])
def test_a_links_velocity_is_the_one_the_plcs_ik_gives_not_the_chord_between_samples(tau: float) -> None:
    """The elbow's end, swept by the posture far faster than the tool, moves as the IK solved every millisecond does."""
    follower, seed = _swivelling_move()
    assert follower.traj is not None and follower.arm is not None
    follower.tau = tau
    # what the PLC does: the IK every scan, each seeded from the one before, here every millisecond
    dense = np.arange(0.0, tau + LINK_VELOCITY_STEP + 5e-4, 1e-3)
    q, err = ik.solve_path(follower.traj.at_time(dense)[0], seed, follower.arm.schedule.at(dense))
    assert err < 1e-6
    i0, i1 = int(round(tau / 1e-3)), int(round((tau + LINK_VELOCITY_STEP) / 1e-3))
    _, b, _ = link_capsules(q[[i0, i1]])
    truth = (b[1, ELBOW] - b[0, ELBOW]) / (dense[i1] - dense[i0])
    tool_speed = float(np.linalg.norm(follower.traj.at_time(np.array([tau]))[1]))
    assert float(np.linalg.norm(truth)) > 5 * tool_speed  # the case: the link outruns the tool
    v = follower.link_velocity(ELBOW, b[0, ELBOW])
    assert v is not None
    assert float(np.linalg.norm(v - truth)) <= 0.02 * float(np.linalg.norm(truth))


def test_a_links_velocity_scales_with_the_override_and_is_zero_at_the_end() -> None:
    follower, _ = _swivelling_move()
    assert follower.traj is not None
    follower.tau = 0.1
    point = link_capsules(follower.joints_at(0.1)[None])[1][0, ELBOW]  # type: ignore[index]
    full = follower.link_velocity(ELBOW, point)
    follower.override = 0.5
    half = follower.link_velocity(ELBOW, point)
    assert full is not None and half is not None
    np.testing.assert_allclose(half, 0.5 * full, atol=1e-9)
    follower.tau = follower.traj.duration
    at_end = follower.link_velocity(ELBOW, point)
    assert at_end is not None and np.all(at_end == 0.0)


def test_the_monitor_gets_the_closest_points_planned_velocity_whichever_is_faster() -> None:
    """The closest point's planned motion comes with the tool's, even at override 0, so its share is judged."""
    follower, _ = _swivelling_move()
    assert follower.traj is not None
    follower.tau, follower.override = 0.1, 0.0
    point = link_capsules(follower.joints_at(0.1)[None])[1][0, ELBOW]  # type: ignore[index]
    sep = ArmSeparation(0.2, ELBOW, "left_hand", point, np.array([1.0, 0.0, 0.0]))
    commanded = follower.commanded()
    motion = follower.monitored_velocities(commanded, sep)
    planned = follower.link_velocity(ELBOW, point, scaled=False)
    assert motion.closest is not None and planned is not None and float(np.linalg.norm(planned)) > 0.1
    np.testing.assert_allclose(motion.closest, planned)
    np.testing.assert_array_equal(motion.commanded, commanded[1])  # standing: the tool's (zero) speed
    follower.override = 1.0  # moving: the elbow outruns the tool and is the robot speed of S_p
    motion = follower.monitored_velocities(follower.commanded(), sep)
    np.testing.assert_allclose(motion.commanded, planned)
    tool_only = TrajectoryFollower()
    tool_only.start(follower.traj, None)
    assert tool_only.monitored_velocities(tool_only.commanded(), sep).closest is None
