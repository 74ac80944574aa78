import fcl
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from service.core.geometry import (
    capsule_capsule_distance,
    closest_points_segments,
    min_point_capsule_distance,
    min_segment_capsule_distance,
    nearest_capsule_pairs,
    point_capsule_distance,
    point_segment_distance,
    segment_segment_distance,
)

coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord, coord).map(np.array)


def brute_segment_distance(p1, q1, p2, q2, n=401):
    """Dense sampling of both segments, then a local refinement of the best pair."""
    s = np.linspace(0, 1, n)
    a = p1 + s[:, None] * (q1 - p1)
    b = p2 + s[:, None] * (q2 - p2)
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    i, j = np.unravel_index(np.argmin(d), d.shape)
    # refine on a fine patch around the best pair
    s1 = np.clip(np.linspace(s[max(i - 1, 0)], s[min(i + 1, n - 1)], 201), 0, 1)
    s2 = np.clip(np.linspace(s[max(j - 1, 0)], s[min(j + 1, n - 1)], 201), 0, 1)
    a = p1 + s1[:, None] * (q1 - p1)
    b = p2 + s2[:, None] * (q2 - p2)
    return np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1).min()


@given(point, point, point, point)
def test_segment_distance_matches_brute_force(p1, q1, p2, q2):
    d = float(segment_segment_distance(p1, q1, p2, q2))
    brute = brute_segment_distance(p1, q1, p2, q2)
    assert d <= brute + 1e-9  # exact minimum is never above any sampled pair
    assert d >= brute - 1e-4 * max(1.0, np.linalg.norm(q1 - p1) + np.linalg.norm(q2 - p2))


@given(point, point, point, point)
def test_closest_points_realise_the_distance(p1, q1, p2, q2):
    s, t, d = closest_points_segments(p1, q1, p2, q2)
    assert 0 <= s <= 1 and 0 <= t <= 1
    c1, c2 = p1 + s * (q1 - p1), p2 + t * (q2 - p2)
    assert np.linalg.norm(c1 - c2) == pytest.approx(float(d), abs=1e-12)


@given(point, point, point, st.floats(0.0, 1.0))
def test_parallel_and_collinear_segments(p, direction, offset, shift):
    u = direction if np.linalg.norm(direction) > 1e-3 else np.array([1.0, 0.0, 0.0])
    p1, q1 = p, p + u
    p2, q2 = p + offset + shift * u, p + offset + (shift + 0.5) * u  # parallel copy, shifted
    assert float(segment_segment_distance(p1, q1, p2, q2)) == pytest.approx(
        brute_segment_distance(p1, q1, p2, q2), abs=1e-4
    )
    # collinear overlap: zero distance
    assert float(segment_segment_distance(p1, q1, p + 0.5 * u, p + 2 * u)) == pytest.approx(0.0, abs=1e-9)


def test_point_like_segments():
    a = np.array([0.0, 0.0, 0.0])
    b = np.array([3.0, 4.0, 0.0])
    assert float(segment_segment_distance(a, a, b, b)) == pytest.approx(5.0)
    assert float(segment_segment_distance(a, a, b, b + [0, 0, 1])) == pytest.approx(5.0)
    assert float(segment_segment_distance(b, b + [0, 0, 1], a, a)) == pytest.approx(5.0)
    assert float(point_segment_distance(a, b, b)) == pytest.approx(5.0)


def test_segment_distance_is_vectorised():
    rng = np.random.default_rng(1)
    p1, q1, p2, q2 = (rng.uniform(-1, 1, (50, 3)) for _ in range(4))
    batch = segment_segment_distance(p1, q1, p2, q2)
    one_by_one = [float(segment_segment_distance(*x)) for x in zip(p1, q1, p2, q2, strict=True)]
    np.testing.assert_allclose(batch, one_by_one, rtol=0, atol=1e-14)
    # broadcasting: one point against many capsules
    d = point_capsule_distance(p1[0], p2, q2, 0.1)
    assert d.shape == (50,)


def _fcl_capsule(a, b, r):
    """An fcl collision object for the capsule a-b of radius r (fcl capsules lie on their local z)."""
    axis = b - a
    length = float(np.linalg.norm(axis))
    if length < 1e-9:
        return fcl.CollisionObject(fcl.Sphere(r), fcl.Transform(a))
    z = axis / length
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rot = np.column_stack([x, y, z])
    return fcl.CollisionObject(fcl.Capsule(r, length), fcl.Transform(rot, (a + b) / 2))


radius = st.floats(0.01, 0.2)


@given(point, point, radius, point, point, radius)
def test_capsule_distance_matches_fcl(a1, b1, r1, a2, b2, r2):
    ours = float(capsule_capsule_distance(a1, b1, r1, a2, b2, r2))
    if ours < 1e-3:
        return  # fcl reports penetration differently; overlap is covered by the sign test below
    req, res = fcl.DistanceRequest(), fcl.DistanceResult()
    theirs = fcl.distance(_fcl_capsule(a1, b1, r1), _fcl_capsule(a2, b2, r2), req, res)
    assert ours == pytest.approx(theirs, abs=2e-5)


def test_overlapping_capsules_have_negative_distance():
    d = capsule_capsule_distance([0, 0, 0], [1, 0, 0], 0.1, [0.5, 0.05, -1], [0.5, 0.05, 1], 0.1)
    assert float(d) == pytest.approx(0.05 - 0.2)


def _capsule_set(rng, m):
    a = rng.uniform(-1, 1, (m, 3))
    b = a + rng.uniform(-0.4, 0.4, (m, 3))
    b[0] = a[0]  # a sphere among them
    return a, b, rng.uniform(0.0, 0.2, m)


def test_fused_capsule_set_distances_equal_the_broadcast_pairwise_ones():
    """The one-pass kernels against a capsule set give what the pairwise kernels and a min over the set give."""
    rng = np.random.default_rng(7)
    a, b, r = _capsule_set(rng, 9)
    p = rng.uniform(-1.2, 1.2, (4, 50, 3))  # inside some capsules too
    q = p + rng.uniform(-0.3, 0.3, p.shape)
    q[0, :5] = p[0, :5]  # point-like segments
    pairwise = (point_segment_distance(p[..., None, :], a, b) - r).min(axis=-1)
    np.testing.assert_array_equal(min_point_capsule_distance(p, a, b, r), pairwise)
    assert (pairwise < 0).any() and (pairwise > 0).any()
    pairwise = (segment_segment_distance(p[..., None, :], q[..., None, :], a, b) - r).min(axis=-1)
    np.testing.assert_array_equal(min_segment_capsule_distance(p, q, a, b, r), pairwise)
    # broadcast (read-only views) inputs: one start against many ends
    one = np.broadcast_to(p[0, 0], (50, 3))
    np.testing.assert_array_equal(min_segment_capsule_distance(one, q[1], a, b, r),
                                  (segment_segment_distance(one[:, None], q[1][:, None], a, b) - r).min(axis=-1))


def test_nearest_capsule_pairs_find_the_least_gap_and_its_closest_points():
    rng = np.random.default_rng(8)
    a2, b2, r2 = _capsule_set(rng, 6)
    a1 = rng.uniform(-1, 1, (30, 4, 3))
    b1 = a1 + rng.uniform(-0.3, 0.3, a1.shape)
    r1 = rng.uniform(0.0, 0.1, 4)
    gap, first, second = nearest_capsule_pairs(a1, b1, r1, a2, b2, r2)
    s, t, d = closest_points_segments(a1[:, :, None], b1[:, :, None], a2[None, None], b2[None, None])
    g = d - r1[None, :, None] - r2[None, None, :]
    np.testing.assert_array_equal(gap, g.reshape(30, -1).min(axis=1))
    # the points are on the two axes and as far apart as the gap says
    np.testing.assert_allclose(np.linalg.norm(first - second, axis=1) - gap,
                               [r1[k] + r2[j] for k, j in zip(*np.unravel_index(g.reshape(30, -1).argmin(axis=1),
                                                                              g.shape[1:]), strict=True)],
                               atol=1e-12)


def test_points_without_three_coordinates_are_refused_by_name():
    with pytest.raises(ValueError, match="3 coordinates"):
        point_segment_distance(np.zeros(2), np.zeros(2), np.ones(2))
    with pytest.raises(ValueError, match="3 coordinates"):
        closest_points_segments(np.zeros((4, 3)), np.ones((4, 3)), np.zeros((1, 4)), np.ones((1, 4)))
