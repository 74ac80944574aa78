import numpy as np

from service.core.arm import HOME_POSTURE
from service.core.envelope import build_envelope
from service.core.geometry import closest_points_segments
from service.core.kinematics import ARM_BASE, FIRST_MOVING_LINK, link_capsules
from service.core.separation import arm_separation


def _gaps(q, env):
    a, b, r = link_capsules(q)
    _, _, d = closest_points_segments(a[:, None], b[:, None], env.a[None], env.b[None])
    return (d - r[:, None] - env.radius[None]).min(axis=1)


def test_the_fixed_base_is_not_monitored_but_every_moving_link_is():
    """A hand beside the pedestal is measured to link 1 and up, not to the base that no stop can move."""
    q = HOME_POSTURE
    wrist = ARM_BASE + np.array([0.0, -0.4, 0.06])  # level with the base's capsule, behind the arm
    env = build_envelope({"head": tuple(wrist + [0.0, -0.3, 0.6]), "left_wrist": tuple(wrist),
                          "right_wrist": tuple(wrist + [0.1, 0.0, 0.0])})
    gaps = _gaps(q, env)
    assert int(np.argmin(gaps)) == 0  # the base is the nearest link ...
    sep = arm_separation(q, env)
    assert sep.link >= FIRST_MOVING_LINK and sep.distance == np.min(gaps[FIRST_MOVING_LINK:])  # ... and not counted
    bent = HOME_POSTURE + np.array([0.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert abs(arm_separation(bent, env).distance - np.min(_gaps(bent, env)[FIRST_MOVING_LINK:])) < 1e-12


def test_a_carried_part_is_part_of_the_arm_for_the_separation():
    from service.core.envelope import build_envelope
    from service.core.kinematics import tool_position

    q = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.6, 0.0])
    tool = tool_position(q)
    env = build_envelope({"head": tuple(tool + [0.0, 0.0, -0.9]), "left_wrist": tuple(tool + [0.0, 0.0, -0.35]),
                          "right_wrist": tuple(tool + [0.3, 0.0, -0.6])})
    bare = arm_separation(q, env)
    held = arm_separation(q, env, (tool + np.array([0.0, 0.0, -0.1]), 0.05))  # a part hanging below the tool
    assert held.distance < bare.distance  # nearer the hand below it
    assert held.link == 7  # it moves with the flange
