"""The minimum distance between the arm's links and the human: the paper's Fig. 10, for every link.

Each link of the arm is a capsule (``kinematics.link_capsules``), each part of the human
envelope a capsule; the separation is the least surface-to-surface distance over every
pair of a moving link (1..7: the base on its pedestal never moves, ``kinematics.FIRST_MOVING_LINK``)
and a part, with the two closest points and the unit vector from the arm's to the human's.
Pure functions, SI units.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .envelope import Envelope
from .geometry import FloatArray, closest_points_segments
from .kinematics import FIRST_MOVING_LINK, moving_link_capsules


@dataclass(frozen=True, eq=False)
class ArmSeparation:
    """Least distance [m] between the arm's link capsules and the envelope, and where it is."""

    distance: float  # +inf with nobody in the cell; negative when they overlap [m]
    link: int  # index of the arm's closest link (1 .. 7 = flange; the base is not monitored), -1 with nobody [-]
    part: str  # name of the envelope's closest capsule, "" with nobody
    robot_point: FloatArray | None  # on the link's axis [m]
    human_point: FloatArray | None  # on the capsule's axis [m]

    @property
    def direction(self) -> FloatArray | None:
        """Unit vector from the arm's closest point to the human's, None when unknown."""
        if self.robot_point is None or self.human_point is None:
            return None
        d = self.human_point - self.robot_point
        n = float(np.linalg.norm(d))
        return d / n if n > 1e-9 else None


NOBODY = ArmSeparation(float("inf"), -1, "", None, None)


def capsules_separation(a: FloatArray, b: FloatArray, r: FloatArray, envelope: Envelope, first_link: int = 0
                        ) -> ArmSeparation:
    """Separation between robot capsules ``a``, ``b`` (n, 3), ``r`` (n,) [m] and ``envelope``.

    Capsule k is link ``k + first_link``.
    """
    if envelope.is_empty:
        return NOBODY
    s, t, d = closest_points_segments(a[:, None, :], b[:, None, :], envelope.a[None, :, :], envelope.b[None, :, :])
    gap = d - r[:, None] - envelope.radius[None, :]
    k, j = np.unravel_index(int(np.argmin(gap)), gap.shape)
    robot = a[k] + s[k, j] * (b[k] - a[k])
    human = envelope.a[j] + t[k, j] * (envelope.b[j] - envelope.a[j])
    return ArmSeparation(float(gap[k, j]), int(k) + first_link, envelope.names[j], robot, human)


def arm_separation(q: FloatArray, envelope: Envelope, carried: tuple[FloatArray, float] | None = None
                   ) -> ArmSeparation:
    """Separation between the moving links of the arm at joints ``q`` (7,) [rad] and ``envelope``.

    ``carried``: a part the tool carries, as the sphere (centre [m], radius [m]) that holds it: part
    of the arm for the separation; it moves with the flange (its closest link reads as the flange's).
    """
    if envelope.is_empty:
        return NOBODY
    a, b, r = moving_link_capsules(q)
    if carried is None:
        return capsules_separation(a, b, r, envelope, FIRST_MOVING_LINK)
    c = np.asarray(carried[0], float)[None]
    sep = capsules_separation(np.vstack([a, c]), np.vstack([b, c]), np.append(r, float(carried[1])), envelope,
                              FIRST_MOVING_LINK)
    flange = FIRST_MOVING_LINK + len(r) - 1
    return replace(sep, link=flange) if sep.link > flange else sep
