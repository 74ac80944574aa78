"""Forward kinematics of the cell's KUKA LBR iiwa 7 and the capsules that enclose its links.

The one source of truth for the arm's geometry: where it stands in the cell, its joint
origins (copied from pybullet_data's ``kuka_iiwa/model.urdf``) and one capsule per link.
Each capsule encloses every vertex of that link's collision mesh (``meshes/link_k.stl``),
with its segment fitted to the least capsule volume; ``tests/service/core/test_kinematics``
re-checks the enclosure against the meshes and the chain against pybullet.

Frames follow URDF: link k's frame is its parent's frame moved by joint k's origin (xyz,
then fixed roll-pitch-yaw), then rotated by q_k about its z axis.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .geometry import FloatArray

ARM_BASE = np.array([0.3, -0.25, 0.0])  # iiwa base (link 0 frame) in the cell frame [m]; base axes = cell axes

# Joint k origin in link k-1's frame: xyz [m], rpy [rad] (model.urdf, joints 1..7).
_HALF_PI, _PI = np.pi / 2, np.pi
JOINT_ORIGINS: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.0, 0.0, 0.1575), (0.0, 0.0, 0.0)),
    ((0.0, 0.0, 0.2025), (_HALF_PI, 0.0, _PI)),
    ((0.0, 0.2045, 0.0), (_HALF_PI, 0.0, _PI)),
    ((0.0, 0.0, 0.2155), (_HALF_PI, 0.0, 0.0)),
    ((0.0, 0.1845, 0.0), (-_HALF_PI, _PI, 0.0)),
    ((0.0, 0.0, 0.2155), (_HALF_PI, 0.0, 0.0)),
    ((0.0, 0.081, 0.0), (-_HALF_PI, _PI, 0.0)),
)
N_JOINTS = len(JOINT_ORIGINS)
# Joint limits of model.urdf: +-170, +-120, +-170, +-120, +-170, +-120, +-175 degrees [rad].
JOINT_UPPER = np.array([2.96705972839, 2.09439510239, 2.96705972839, 2.09439510239, 2.96705972839, 2.09439510239,
                        3.05432619099])
JOINT_LOWER = -JOINT_UPPER

# Capsule of link k (0 = base .. 7 = flange) in link k's frame: segment ends [m] and radius [m].
LINK_CAPSULES: tuple[tuple[tuple[float, float, float], tuple[float, float, float], float], ...] = (
    ((-0.053, 0.022, 0.063), (0.000, 0.000, 0.055), 0.135),
    ((0.000, 0.000, 0.035), (0.000, -0.028, 0.200), 0.094),
    ((0.001, -0.001, 0.038), (0.002, 0.154, 0.011), 0.096),
    ((0.000, 0.041, 0.217), (-0.005, -0.004, 0.025), 0.080),
    ((0.004, 0.150, 0.001), (0.000, -0.001, 0.041), 0.081),
    ((0.006, 0.056, 0.198), (0.000, -0.002, 0.016), 0.073),
    ((0.001, -0.030, -0.005), (0.004, 0.039, -0.010), 0.077),
    ((0.000, 0.000, 0.006), (0.001, -0.002, 0.007), 0.054),
)
LINK_NAMES = tuple(f"link_{k}" for k in range(len(LINK_CAPSULES)))
# Link 0 is the base bolted to its pedestal: no joint moves it, so no stop of the arm changes a contact with it
# (it is fixed equipment, like the bench). The separation that is monitored and planned for is the moving links'.
FIRST_MOVING_LINK = 1


def _rpy(roll: float, pitch: float, yaw: float) -> FloatArray:
    """URDF fixed-axis rotation Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


_ORIGIN_R = np.array([_rpy(*rpy) for _, rpy in JOINT_ORIGINS])  # (7, 3, 3)
_ORIGIN_P = np.array([xyz for xyz, _ in JOINT_ORIGINS], dtype=float)  # (7, 3)
_LOCAL_A = np.array([c[0] for c in LINK_CAPSULES], dtype=float)  # (8, 3)
_LOCAL_B = np.array([c[1] for c in LINK_CAPSULES], dtype=float)  # (8, 3)
LINK_RADII = np.array([c[2] for c in LINK_CAPSULES], dtype=float)  # (8,) [m]


# The chain as a numba kernel over a batch of configurations: the arm's forward kinematics is
# evaluated every control tick and, in whole-arm planning, at every sample of a trajectory; as
# numpy 3x3 products it costs tens of microseconds a configuration, here well under one.
@njit("void(float64[:, :], float64[:], float64[:, :], float64[:, :, :], float64[:, :, :], float64[:, :, :, :])",
      cache=True, nogil=True)
def _frames(q, base, origin_p, origin_r, origins, rotations):  # type: ignore[no-untyped-def]  # noqa: ANN001
    m = np.empty((3, 3))
    for i in range(q.shape[0]):
        p = base.copy()
        r = np.eye(3)
        origins[i, 0] = p
        rotations[i, 0] = r
        for k in range(q.shape[1]):
            c, s = math.cos(q[i, k]), math.sin(q[i, k])
            for row in range(3):
                p[row] += r[row, 0] * origin_p[k, 0] + r[row, 1] * origin_p[k, 1] + r[row, 2] * origin_p[k, 2]
            for row in range(3):  # m = r @ origin_r[k]
                for col in range(3):
                    m[row, col] = (r[row, 0] * origin_r[k, 0, col] + r[row, 1] * origin_r[k, 1, col]
                                   + r[row, 2] * origin_r[k, 2, col])
            for row in range(3):  # r = m @ Rz(q)
                r[row, 0] = m[row, 0] * c + m[row, 1] * s
                r[row, 1] = -m[row, 0] * s + m[row, 1] * c
                r[row, 2] = m[row, 2]
            origins[i, k + 1] = p
            rotations[i, k + 1] = r


def link_frames(q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Origins (..., 8, 3) [m] and rotations (..., 8, 3, 3) of links 0..7 in the cell frame.

    ``q`` is (7,) joint angles [rad], or (n, 7) for a batch of configurations.
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (N_JOINTS,) or q.ndim > 2:
        raise ValueError(f"q: expected {N_JOINTS} joint angles (or n rows of them), got shape {q.shape}")
    batch = np.ascontiguousarray(q.reshape(-1, N_JOINTS))
    origins = np.empty((len(batch), N_JOINTS + 1, 3))
    rotations = np.empty((len(batch), N_JOINTS + 1, 3, 3))
    _frames(batch, ARM_BASE, _ORIGIN_P, _ORIGIN_R, origins, rotations)
    if q.ndim == 1:
        return origins[0], rotations[0]
    return origins, rotations


def tool_position(q: FloatArray) -> FloatArray:
    """The flange (link 7 frame origin) in the cell frame [m] for ``q`` (7,) or (n, 7): the tool point of the cell."""
    return link_frames(q)[0][..., -1, :]


def link_capsules(q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Segment ends ``a``, ``b`` (..., 8, 3) [m] and radii (8,) [m] of the link capsules for joints ``q`` [rad].

    ``q`` is (7,), or (n, 7) for a batch.
    """
    origins, rotations = link_frames(q)
    a = origins + np.einsum("...kij,kj->...ki", rotations, _LOCAL_A)
    b = origins + np.einsum("...kij,kj->...ki", rotations, _LOCAL_B)
    return a, b, LINK_RADII


def moving_link_capsules(q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``link_capsules`` of the links a joint moves, 1..7: (..., 7, 3), (..., 7, 3) [m] and (7,) [m].

    Their index k is link ``k + FIRST_MOVING_LINK``.
    """
    a, b, r = link_capsules(q)
    m = FIRST_MOVING_LINK
    return a[..., m:, :], b[..., m:, :], r[m:]
