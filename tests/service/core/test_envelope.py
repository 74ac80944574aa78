import numpy as np
import pytest

from service.core.envelope import (
    ARM_RADIUS,
    HEAD_RADIUS,
    build_envelope,
    estimate_shoulders,
)

HUMAN = {"head": [0.3, 0.6, 0.6], "left_wrist": [0.45, 0.35, 0.3], "right_wrist": [0.15, 0.35, 0.3]}


def test_default_model_shapes_and_radii():
    env = build_envelope(HUMAN)
    assert env.names == ("head", "left_arm", "right_arm")
    np.testing.assert_allclose(env.radius, [HEAD_RADIUS, ARM_RADIUS, ARM_RADIUS])
    np.testing.assert_allclose(env.a[0], env.b[0])  # head is a sphere


def test_estimated_shoulders_follow_the_contract():
    left, right = estimate_shoulders(np.array(HUMAN["head"]), np.array(HUMAN["left_wrist"]),
                                     np.array(HUMAN["right_wrist"]))
    # u points from the right wrist to the left wrist: +x here
    np.testing.assert_allclose(left, [0.3 + 0.18, 0.6, 0.35])
    np.testing.assert_allclose(right, [0.3 - 0.18, 0.6, 0.35])


def test_coincident_wrists_use_the_y_axis():
    head = np.array([0.3, 0.3, 0.6])
    w = np.array([0.3, 0.3, 0.2])
    left, right = estimate_shoulders(head, w, w + [0, 0, 0.1])
    np.testing.assert_allclose(left, [0.3, 0.48, 0.35])
    np.testing.assert_allclose(right, [0.3, 0.12, 0.35])


def test_elbows_split_the_arm_and_measured_shoulders_are_used():
    kp = dict(HUMAN, left_elbow=[0.5, 0.5, 0.4], left_shoulder=[0.45, 0.6, 0.4])
    env = build_envelope(kp)
    assert env.names == ("head", "left_upper_arm", "left_forearm", "right_arm")
    np.testing.assert_allclose(env.a[1], kp["left_shoulder"])
    np.testing.assert_allclose(env.b[1], kp["left_elbow"])
    np.testing.assert_allclose(env.b[2], kp["left_wrist"])


def test_sigma_inflates_by_three_sigma():
    env = build_envelope(HUMAN, {"head": 0.01, "left_wrist": 0.02})
    np.testing.assert_allclose(env.radius, [HEAD_RADIUS + 0.03, ARM_RADIUS + 0.06, ARM_RADIUS + 0.03])


def test_distance_is_to_the_surface():
    env = build_envelope(HUMAN)
    p = np.array(HUMAN["head"]) + [0.0, 0.0, 0.5]
    assert float(env.distance(p)) == pytest.approx(0.5 - HEAD_RADIUS)
    assert float(env.distance(np.array(HUMAN["left_wrist"]))) == pytest.approx(-ARM_RADIUS)


def test_missing_required_keypoint_is_named():
    with pytest.raises(ValueError, match="human.left_wrist"):
        build_envelope({"head": [0, 0, 0], "right_wrist": [0, 0, 0]})


def test_empty_cell():
    env = build_envelope(None)
    assert env.is_empty
    assert np.isinf(env.distance(np.zeros((4, 3)))).all()
