"""The real controller's contract, checked at run time: the links where the service's IK puts them.

The whole-arm verification assumes that the controller resolves the arm's redundancy as the
service's IK does (``core.ik.solve``: among the configurations with the flange at the setpoint,
the one nearest the posture sent with it). A controller with its own redundancy resolution would
move the links where nothing verified them. So, every tick of a moving arm, the fed-back joints
are compared with the IK's for the fed-back flange and the posture on the wire: a point of a link
farther than ``POSTURE_TOLERANCE`` from where the IK puts it, for ``POSTURE_GRACE`` on end, is a
protective stop that names the joint. Comparing at the fed-back flange, not the setpoint, leaves
the servo's lag out: a following arm stays on the IK's configurations (measured in the cell: at
most 0.6 mm off). See docs/controller.md.
"""

from __future__ import annotations

import numpy as np

from ..core import ik
from ..core.geometry import FloatArray
from ..core.kinematics import link_capsules

POSTURE_TOLERANCE = 0.02  # a link point this far from where the IK puts it is off the contract [m]
POSTURE_GRACE = 0.1  # ... once it has stayed so this long (a posture sent while the controller ramps to it) [s]


def link_deviation(joints: FloatArray, tool: FloatArray, posture: FloatArray) -> tuple[float, int, float]:
    """How far the arm at ``joints`` [rad] is from the IK's configuration for flange ``tool`` [m] and ``posture``.

    Returns the largest displacement of a link capsule's end [m], the joint (1..7) most off, and by how much [rad].
    """
    q = np.asarray(joints, float)
    q_ik, _ = ik.solve(np.asarray(tool, float), q, np.asarray(posture, float))
    a, b, _ = link_capsules(np.stack([q, q_ik]))
    moved = max(float(np.linalg.norm(a[0] - a[1], axis=1).max()), float(np.linalg.norm(b[0] - b[1], axis=1).max()))
    off = np.abs(q - q_ik)
    joint = int(np.argmax(off))
    return moved, joint + 1, float(off[joint])


class PostureWatch:
    """The posture on the wire, and whether the controller follows it (``check`` each tick of a moving arm)."""

    def __init__(self, tolerance: float = POSTURE_TOLERANCE, grace: float = POSTURE_GRACE) -> None:
        self.tolerance, self.grace = tolerance, grace
        self.posture: FloatArray | None = None  # the posture the last block sent (None: none, the PLC keeps its own)
        self._off_since: float | None = None  # monotonic [s]
        self.worst = 0.0  # the largest deviation seen while moving [m], for the cell's view

    def sent(self, posture: FloatArray | None) -> None:
        """The posture [rad] of the block just written (None or all zeros: none)."""
        self.posture = None if posture is None or not np.any(posture) else np.asarray(posture, float)
        if self.posture is None:
            self._off_since = None

    def check(self, joints: FloatArray, tool: FloatArray, now: float) -> str | None:
        """Why the fed-back ``joints`` [rad] at flange ``tool`` [m] break the contract at ``now`` [s] (None: not)."""
        if self.posture is None:
            return None
        moved, joint, off = link_deviation(joints, tool, self.posture)
        self.worst = max(self.worst, moved)
        if moved <= self.tolerance:
            self._off_since = None
            return None
        if self._off_since is None:
            self._off_since = now
        if now - self._off_since < self.grace:
            return None
        return (f"controller off the posture: a link {moved:.3f} m from where the IK puts it (joint {joint} "
                f"{off:.2f} rad off, tolerance {self.tolerance:.3f} m; docs/controller.md)")
