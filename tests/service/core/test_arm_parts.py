"""Whole-arm planning with parts: every link keeps clear of each part's track, not the tool alone."""

from __future__ import annotations

import numpy as np

from service.core import ik
from service.core.arm import HOME_POSTURE, PostureSchedule, predict
from service.core.arm_plan import ArmProblem, plan_arm
from service.core.envelope import Envelope
from service.core.geometry import point_segment_distance
from service.core.kinematics import moving_link_capsules
from service.core.parts import Part, box_distance
from service.core.pipeline import PlanProblem, plan

START, GOAL = np.array([0.1, 0.2, 0.45]), np.array([0.5, 0.2, 0.45])
CLEARANCE = 0.02  # [m]


def _arm(parts: tuple[Part, ...]) -> ArmProblem:
    seed, _ = ik.solve(START, HOME_POSTURE, HOME_POSTURE)
    return ArmProblem(seed=seed, posture=HOME_POSTURE, body=Envelope.empty(), reaction_time=0.03, sensing_z=0.02,
                      parts=parts, part_clearance=CLEARANCE, part_stretch=2.0, part_lag=0.3)


def _links_to_part(q: np.ndarray, part: Part) -> float:
    """The least distance [m] of the moving links (capsules) at joints ``q`` (n, 7) to a standing part's box,
    from points along each capsule's axis (every 5 mm) less its radius."""
    a, b, r = moving_link_capsules(q)
    s = np.linspace(0.0, 1.0, 41)
    pts = a[..., None, :] + s[:, None] * (b - a)[..., None, :]  # (n, 7, 41, 3)
    d = box_distance(pts - part.center, part.half) - r[None, :, None]
    return float(d.min())


def test_a_part_beside_the_elbow_is_kept_clear_though_the_tool_passes_it_by():
    direct = plan(PlanProblem(START, GOAL), "direct").trajectory
    assert direct is not None
    path = predict(direct, _arm(()).seed, PostureSchedule(HOME_POSTURE, HOME_POSTURE, direct.duration),
                   Envelope.empty())
    # a part where a link passes half way, 0.01 m from its surface: the tool goes nowhere near it
    k = len(path.q) // 2
    a, b, r = moving_link_capsules(path.q[k:k + 1])
    link = 2  # the upper arm's capsule
    centre = 0.5 * (a[0, link] + b[0, link]) + np.array([0.0, 0.0, -(r[link] + 0.01 + 0.02)])
    part = Part(1, centre, np.full(3, 0.04))
    tool = direct.at_time(np.linspace(0, direct.duration, 500))[0]
    assert float(box_distance(tool - part.center, part.half).min()) > 0.1
    assert _links_to_part(path.q, part) < CLEARANCE
    result = plan_arm(PlanProblem(START, GOAL, parts=(part,), part_clearance=CLEARANCE), _arm((part,)))
    refused = [c for c in result.candidates if "part's track" in c.verdict]
    assert refused, result.candidates  # the tool's plan verified; the links did not
    if result.ok:
        assert result.path is not None and _links_to_part(result.path.q, part) >= CLEARANCE


def test_the_links_keep_off_a_riding_part_s_whole_track_over_the_stretched_window():
    part = Part(2, np.array([0.3, 0.05, 0.1]), np.full(3, 0.04), np.array([0.0, 0.1, 0.0]), np.array([0.3, 0.5, 0.1]))
    result = plan_arm(PlanProblem(START, GOAL, parts=(part,), part_clearance=CLEARANCE), _arm((part,)))
    assert result.ok, result.reason  # the belt runs below: nothing of the arm goes near its track
    assert result.path is not None
    until = 2.0 * result.trajectory.duration + 0.3
    track_a, track_b = part.center_at(0.0), part.center_at(until)
    a, b, r = moving_link_capsules(result.path.q)
    ends = np.concatenate([a, b], axis=1).reshape(-1, 3)
    assert float(point_segment_distance(ends, track_a[None], track_b[None]).min()) > 0.05
