"""The human envelope: a head sphere and two arm capsules built from body keypoints.

This module is the one source of truth for the default envelope model (the
`spader plan` contract):

* head: a sphere of radius ``HEAD_RADIUS`` around ``head``;
* each arm: a capsule of radius ``ARM_RADIUS`` from the shoulder to the wrist, through
  the elbow when the elbow is given (then two capsules);
* an unmeasured shoulder is estimated as ``head + SHOULDER_DROP`` (0, 0, -0.25) m
  ``± SHOULDER_HALF_WIDTH`` (0.18 m) along ``u``, the horizontal unit vector from the
  right wrist to the left wrist (the y axis when the wrists coincide in x and y),
  ``+`` for the left shoulder;
* an optional per-keypoint standard deviation ``sigma`` [m] inflates that keypoint's
  radius by ``SIGMA_FACTOR`` (3) sigma; a capsule between two keypoints takes the larger
  inflation of its two ends, an estimated shoulder inherits the head's.

The planned tool path keeps at least ``clearance`` [m] from the envelope surface.

The hands are not part of the contract's envelope: a wrist-worn node does not see the
hand, which reaches ``HAND_REACH`` past the wrist keypoint in whatever direction the wrist
is flexed. The cell's service adds them (``hand_radius``): a sphere around each wrist
keypoint, so that the sphere and the intrusion distance C of the separation monitoring
together reach as far as the largest hand (``hand_sphere_radius``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .geometry import FloatArray, min_point_capsule_distance, min_segment_capsule_distance

HEAD_RADIUS = 0.12  # head sphere radius [m]
ARM_RADIUS = 0.06  # arm capsule radius [m]
SHOULDER_DROP = np.array([0.0, 0.0, -0.25])  # estimated shoulder below the head [m]
SHOULDER_HALF_WIDTH = 0.18  # estimated shoulder offset from the body axis [m]
SIGMA_FACTOR = 3.0  # radius inflation per standard deviation of a keypoint [-]
DEFAULT_CLEARANCE = 0.05  # tool radius plus margin [m]
# The hand beyond the wrist keypoint, 95th-percentile adult male (Pheasant and Haslegrave, Bodyspace, 3rd ed.,
# British adults 19-65: hand length P95 205 mm, SD 10 mm; hand breadth P95 95 mm; DIN 33402-2 agrees within 5 mm).
HAND_LENGTH = 0.205  # wrist crease to the tip of the middle finger [m]
HAND_BREADTH = 0.095  # across the palm at the metacarpal heads [m]
GLOVE_ALLOWANCE = 0.010  # a work glove past the fingertips [m]
HAND_REACH = HAND_LENGTH + GLOVE_ALLOWANCE  # farthest a hand reaches from its wrist keypoint, any flexion [m]

REQUIRED_KEYPOINTS = ("head", "left_wrist", "right_wrist")
OPTIONAL_KEYPOINTS = ("left_shoulder", "right_shoulder", "left_elbow", "right_elbow")
KEYPOINTS = REQUIRED_KEYPOINTS + OPTIONAL_KEYPOINTS


@dataclass(frozen=True, eq=False)
class Envelope:
    """A union of capsules [m]: ``a``, ``b`` of shape (n, 3), ``radius`` of shape (n,).

    ``names`` labels each capsule (``head``, ``left_upper_arm``...). An empty envelope
    (nobody in the cell) has n = 0 and every distance is +inf.
    """

    a: FloatArray
    b: FloatArray
    radius: FloatArray
    names: tuple[str, ...]

    @staticmethod
    def empty() -> Envelope:
        """The envelope of an empty cell."""
        z = np.zeros((0, 3))
        return Envelope(z, z.copy(), np.zeros(0), ())

    @property
    def is_empty(self) -> bool:
        """True when nobody is in the cell."""
        return len(self.names) == 0

    def distance(self, points: FloatArray) -> FloatArray:
        """Distance [m] from points (..., 3) to the envelope surface; +inf for an empty cell."""
        p = np.asarray(points, dtype=float)
        if self.is_empty:
            return np.full(p.shape[:-1], np.inf)
        return min_point_capsule_distance(p, self.a, self.b, self.radius)

    def segment_distance(self, p: FloatArray, q: FloatArray) -> FloatArray:
        """Minimum distance [m] from segments p-q (..., 3) to the envelope surface."""
        p = np.asarray(p, dtype=float)
        q = np.asarray(q, dtype=float)
        if self.is_empty:
            return np.full(np.broadcast_shapes(p.shape, q.shape)[:-1], np.inf)
        return min_segment_capsule_distance(p, q, self.a, self.b, self.radius)

    def inflated(self, margin: float) -> Envelope:
        """The same envelope with every radius grown by ``margin`` [m]."""
        return Envelope(self.a, self.b, self.radius + margin, self.names)

    def union(self, other: Envelope) -> Envelope:
        """The envelope covering both."""
        return Envelope(np.vstack([self.a, other.a]), np.vstack([self.b, other.b]),
                        np.concatenate([self.radius, other.radius]), self.names + other.names)


def estimate_shoulders(head: FloatArray, left_wrist: FloatArray, right_wrist: FloatArray) -> tuple[
    FloatArray, FloatArray
]:
    """Estimated (left, right) shoulders [m] from the head and the two wrists."""
    u = np.array([left_wrist[0] - right_wrist[0], left_wrist[1] - right_wrist[1], 0.0])
    n = float(np.linalg.norm(u))
    u = u / n if n > 1e-9 else np.array([0.0, 1.0, 0.0])
    base = head + SHOULDER_DROP
    return base + SHOULDER_HALF_WIDTH * u, base - SHOULDER_HALF_WIDTH * u


def hand_sphere_radius(intrusion: float) -> float:
    """Radius [m] of the sphere around a wrist keypoint that, with the intrusion distance C [m], covers the hand.

    A hand reaches at most ``HAND_REACH`` from its wrist keypoint, in any direction the wrist
    can flex or deviate (and a sideways reach is as long as a straight one): a point farther
    than the sphere's radius plus C from the keypoint is farther than the hand.
    """
    return max(HAND_REACH - intrusion, 0.0)


def build_envelope(
    keypoints: Mapping[str, Sequence[float]] | None,
    sigma: Mapping[str, float] | None = None,
    hand_radius: float | None = None,
) -> Envelope:
    """The default envelope from keypoints [m] and optional standard deviations [m].

    ``keypoints`` maps names of ``KEYPOINTS`` to [x, y, z]; ``None`` means nobody is in
    the cell. With ``hand_radius`` [m] a sphere of that radius (inflated like its wrist)
    around each wrist keypoint stands for the hand (``left_hand``, ``right_hand``); without
    it the envelope is the contract's. Raises ``ValueError`` naming the keypoint when a
    required one is missing.
    """
    if keypoints is None:
        return Envelope.empty()
    for name in REQUIRED_KEYPOINTS:
        if keypoints.get(name) is None:
            raise ValueError(f"human.{name}: required keypoint is missing")
    kp = {k: np.asarray(v, dtype=float) for k, v in keypoints.items() if v is not None}
    sig = dict(sigma or {})

    def inflation(name: str) -> float:
        return SIGMA_FACTOR * float(sig.get(name, 0.0))

    est_left, est_right = estimate_shoulders(kp["head"], kp["left_wrist"], kp["right_wrist"])
    a: list[FloatArray] = [kp["head"]]
    b: list[FloatArray] = [kp["head"]]
    radius = [HEAD_RADIUS + inflation("head")]
    names = ["head"]
    for side, est in (("left", est_left), ("right", est_right)):
        shoulder_name = f"{side}_shoulder"
        shoulder = kp.get(shoulder_name)
        shoulder_infl = inflation(shoulder_name) if shoulder is not None else inflation("head")
        if shoulder is None:
            shoulder = est
        chain = [(shoulder, shoulder_infl)]
        elbow = kp.get(f"{side}_elbow")
        if elbow is not None:
            chain.append((elbow, inflation(f"{side}_elbow")))
        chain.append((kp[f"{side}_wrist"], inflation(f"{side}_wrist")))
        part_names = ["upper_arm", "forearm"] if len(chain) == 3 else ["arm"]
        for (p, ip), (q, iq), part in zip(chain[:-1], chain[1:], part_names, strict=True):
            a.append(p)
            b.append(q)
            radius.append(ARM_RADIUS + max(ip, iq))
            names.append(f"{side}_{part}")
    if hand_radius is not None:
        for side in ("left", "right"):
            wrist = kp[f"{side}_wrist"]
            a.append(wrist)
            b.append(wrist)
            radius.append(hand_radius + inflation(f"{side}_wrist"))
            names.append(f"{side}_hand")
    return Envelope(np.array(a), np.array(b), np.array(radius), tuple(names))


def predicted_envelope(
    keypoints: Mapping[str, Sequence[float]], velocity: Mapping[str, ArrayLike],
    sigma: Mapping[str, float] | None, horizon: float, steps: int = 2, hand_radius: float | None = None,
    now: Envelope | None = None,
) -> Envelope:
    """The envelope now and at ``steps`` instants up to ``horizon`` [s] ahead, keypoints moving at ``velocity`` [m/s].

    Constant velocity from the recent track; the union covers where the human will be.
    ``now``: the envelope of ``keypoints`` (with ``sigma`` and ``hand_radius``), if already built.
    """
    env = now if now is not None else build_envelope(keypoints, sigma, hand_radius)
    if not any(np.any(np.asarray(v, float) != 0.0) for v in velocity.values()):
        return env  # standing still: where the human will be is where they are
    for k in range(1, steps + 1):
        tau = horizon * k / steps
        moved = {n: (np.asarray(p, float) + tau * np.asarray(velocity.get(n, (0.0, 0.0, 0.0)), float)).tolist()
                 for n, p in keypoints.items()}
        env = env.union(build_envelope(moved, sigma, hand_radius))
    return env
