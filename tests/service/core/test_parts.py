"""The space-time clearance to parts with known motion (core.parts), against dense sampling."""

from __future__ import annotations

import numpy as np
import pytest

from service.core.parts import Part, Payload, _taylor_shift, box_distance, part_clearance, parts_clearance
from service.core.trajectory import via_points
from service.core.verify import verify

CLEARANCE = 0.02  # [m]
DENSE = 1e-3  # the oracle's sampling period [s]
LO, HI = np.full(3, 0.05), np.full(3, 0.55)


def _dense_min(traj, part: Part, payload: Payload | None = None) -> float:
    """The least distance [m] to ``part`` at 1 ms samples (and the trajectory's end)."""
    t = np.append(np.arange(0.0, traj.duration, DENSE), traj.duration)
    p = traj.at_time(t)[0] + (0.0 if payload is None else payload.offset)
    return float(part.distance(p, t, None if payload is None else payload.half).min())


def _case(rng: np.random.Generator):
    """A random trajectory (straight, or through one or two waypoints) and a part moving near it."""
    pts = rng.uniform(LO, HI, size=(2 + int(rng.integers(0, 3)), 3))
    traj = via_points(pts, float(rng.uniform(0.1, 0.25)), float(rng.uniform(0.5, 2.0)), float(rng.choice([0.0, 0.6])))
    t_meet = float(rng.uniform(0.0, traj.duration))
    size = rng.uniform(0.02, 0.12, 3)
    velocity = rng.uniform(-0.3, 0.3, 3) * (rng.random(3) < 0.5) if rng.random() < 0.85 else np.zeros(3)
    # where it would be at t_meet: near the tool then (the cases that decide), or anywhere
    near = traj.at_time(np.array([t_meet]))[0][0] + rng.normal(0.0, 0.06, 3)
    center = near - velocity * t_meet
    stops_at = None
    if np.any(velocity) and rng.random() < 0.5:
        stops_at = center + velocity * float(rng.uniform(0.0, 1.5 * traj.duration))
    return traj, Part(1, center, size, velocity, stops_at)


def test_the_taylor_shift_is_the_same_polynomial():
    rng = np.random.default_rng(3)
    c = rng.normal(size=(6, 3))
    s = 0.37
    shifted = _taylor_shift(c, s)
    u = np.linspace(0.0, 1.0, 7)
    at = lambda coeffs, x: np.stack([np.polynomial.polynomial.polyval(x, coeffs[:, k]) for k in range(3)], -1)  # noqa: E731
    np.testing.assert_allclose(at(shifted, u), at(c, s + u), atol=1e-12)


def test_a_part_moves_then_stops_where_it_is_told():
    part = Part(7, np.array([0.1, 0.3, 0.1]), np.full(3, 0.05), np.array([0.2, 0.0, 0.0]), np.array([0.3, 0.3, 0.1]))
    assert part.stop_time == pytest.approx(1.0)
    np.testing.assert_allclose(part.center_at(np.array([0.5, 1.0, 3.0])),
                               [[0.2, 0.3, 0.1], [0.3, 0.3, 0.1], [0.3, 0.3, 0.1]])
    later = part.after(0.5)
    np.testing.assert_allclose(later.center, [0.2, 0.3, 0.1])
    assert later.stop_time == pytest.approx(0.5)
    assert part.after(2.0).stop_time == 0.0


@pytest.mark.slow  # 10,000 cases: half a minute
def test_the_bound_never_admits_what_dense_sampling_finds_too_close_and_admits_the_clear():
    """10,000 random belts and trajectories: never unsafe; at least 90 % of those clear by twice the clearance pass."""
    rng = np.random.default_rng(20261224)
    unsafe, clear, clear_admitted, admitted = 0, 0, 0, 0
    for _ in range(10_000):
        traj, part = _case(rng)
        lower, reached = part_clearance(traj, part, CLEARANCE)
        dense = _dense_min(traj, part)
        assert lower <= dense + 1e-9, "the bound is not under a distance the tool reaches"
        assert reached >= lower - 1e-9
        ok = lower >= CLEARANCE
        admitted += ok
        unsafe += ok and dense < CLEARANCE
        if dense >= 2 * CLEARANCE:
            clear += 1
            clear_admitted += ok
    assert unsafe == 0
    assert clear > 2000 and admitted > 2000, (clear, admitted)  # the cases decide both ways
    assert clear_admitted >= 0.9 * clear, (clear_admitted, clear)


def test_a_carried_box_keeps_the_clearance_too():
    rng = np.random.default_rng(5)
    payload = Payload(np.array([0.06, 0.04, 0.08]), np.array([0.0, 0.0, -0.04]))
    for _ in range(500):
        traj, part = _case(rng)
        lower, _ = part_clearance(traj, part, CLEARANCE, payload)
        dense = _dense_min(traj, part, payload)
        assert lower <= dense + 1e-9
        # the carried box is farther out than the tool point: never nearer to admit
        assert lower <= part_clearance(traj, part, CLEARANCE)[0] + 1e-9


def test_a_belt_that_brings_the_part_into_the_path_later_is_refused_though_it_starts_clear():
    """The snapshot at t = 0 is clear; the part arrives where the tool will be: space-time refuses it."""
    traj = via_points(np.array([[0.1, 0.3, 0.2], [0.5, 0.3, 0.2]]), 0.25, 1.0, 0.0)
    t_half = traj.duration / 2  # the tool is at (0.3, 0.3, 0.2) then
    part = Part(3, np.array([0.3, 0.3 - 0.1 * t_half, 0.2]), np.full(3, 0.04), np.array([0.0, 0.1, 0.0]))
    assert box_distance(traj.at_time(np.array([0.0]))[0] - part.center_at(0.0), part.half)[0] > 0.1
    assert part.distance(np.array([[0.3, 0.3, 0.2]]), t_half)[0] == 0.0
    near = parts_clearance(traj, [part], CLEARANCE)
    assert near.bound < CLEARANCE and near.part == 3
    ver = verify(traj, _nobody(), 0.05, LO, HI, 0.25, 1.0, parts=[part], part_clearance=CLEARANCE)
    assert not ver.ok and "part 3" in ver.reason
    # the same part, stopped short of the path by its indexing station, lets it through
    stopped = Part(3, part.center, part.size, part.velocity, np.array([0.3, 0.2, 0.2]))
    ver = verify(traj, _nobody(), 0.05, LO, HI, 0.25, 1.0, parts=[stopped], part_clearance=CLEARANCE)
    assert ver.ok and ver.part_bound >= CLEARANCE


def _nobody():
    from service.core.envelope import Envelope

    return Envelope.empty()


def _window_min(traj, part: Part, stretch: float, lag: float) -> float:
    """The least distance [m] of the tool at each 1 ms sample tau to the part at any time of [tau, stretch tau + lag].

    The distance of a point to a box moving along a line is convex in time: 17 samples of the window
    and its ends, and the part's stop, come within the sampling of its least.
    """
    taus = np.append(np.arange(0.0, traj.duration, DENSE), traj.duration)
    p = traj.at_time(taus)[0]
    share = np.linspace(0.0, 1.0, 17)
    times = taus[:, None] + share[None, :] * ((stretch - 1.0) * taus + lag)[:, None]
    if np.isfinite(part.stop_time):
        inside = (times[:, :1] <= part.stop_time) & (part.stop_time <= times[:, -1:])
        times = np.concatenate([times, np.where(inside, part.stop_time, times[:, :1])], axis=1)
    centres = part.center_at(times.reshape(-1)).reshape(*times.shape, 3)
    return float(box_distance(p[:, None, :] - centres, part.half).min())


@pytest.mark.slow  # 2,000 cases, each window sampled
def test_the_bound_holds_for_every_timing_the_monitor_may_stretch_the_move_to():
    """2,000 random belts, trajectories and windows: a slowed arm, late against the part, still keeps clear."""
    rng = np.random.default_rng(1225)
    admitted, along_axis, along_axis_clear, along_axis_admitted = 0, 0, 0, 0
    for _ in range(2000):
        traj, part = _case(rng)
        stretch, lag = float(rng.uniform(1.0, 3.0)), float(rng.uniform(0.0, 0.3))
        lower, _ = part_clearance(traj, part, CLEARANCE, stretch=stretch, lag=lag)
        assert lower <= _dense_min(traj, part) + 1e-9  # the window holds the trajectory's own timing
        window = _window_min(traj, part, stretch, lag)
        assert lower <= window + 1e-9
        admitted += lower >= CLEARANCE
        if np.count_nonzero(part.velocity) <= 1:  # a belt along an axis: the track's box is the track itself
            along_axis += 1
            if window >= 2 * CLEARANCE:
                along_axis_clear += 1
                along_axis_admitted += lower >= CLEARANCE
    assert admitted > 300 and along_axis_clear > 300, (admitted, along_axis_clear)
    assert along_axis_admitted >= 0.9 * along_axis_clear, (along_axis_admitted, along_axis_clear)
