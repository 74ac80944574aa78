"""The pybullet world of the cell: a KUKA iiwa driven by joint motors, the operator as capsules, the parts as boxes.

One physics client (DIRECT unless ``gui``), its id passed to every call; an explicit fixed
time step. The cell frame is the world frame (SI units, z up); the arm stands outside the
workspace box on its y- side so that the whole box is reachable.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as pb
import pybullet_data

from service.core import ik
from service.core.arm import HOME_POSTURE
from service.core.envelope import Envelope
from service.core.kinematics import ARM_BASE

TOOL_LINK = 6  # the flange link of kuka_iiwa/model.urdf
SUBSTEPS = 4  # physics steps per PLC scan [-]
MOTOR_FORCE = 400.0  # joint motor force limit [N m]
# pybullet's default position gain (0.1) leaves the joints two scans behind their targets; at 0.6 they reach
# them within the scan, as an industrial servo's 1 kHz position loop does within a 10 ms PLC cycle. The
# service measures the arm's response either way (its T_r); this is the plant's, not the monitor's, setting.
MOTOR_POSITION_GAIN = 0.6  # [-]
# The servo interpolates the PLC's joint target over its own faster loop (here: each physics step of the scan)
# instead of taking it as a step: a step per scan made the tool ripple and overshoot it (measured: 0.277 m/s at the
# tool over 20 ms under a 0.25 m/s target, 0.250 m/s with the target ramped).
PARKED = (0.0, 0.0, -100.0)  # where unused human bodies wait, far out of every distance query [m]
MIN_POOLED_LENGTH = 0.01  # capsules shorter than this get a body of their own length (rounded up to 1 mm) [m]
POOLED_LENGTH_RATIO = 1.5  # the pooled lengths: MIN_POOLED_LENGTH times its powers (at most 2: see set_human) [-]
PARKING_PITCH = 1.0  # ... each at its own spot this far apart, so the broadphase pairs none of them [m]


@dataclass
class CellWorld:
    """The physics client, the arm and the human capsule bodies."""

    client: int
    arm: int
    n_joints: int
    lower: list[float]
    upper: list[float]
    human_bodies: list[int]
    pool: dict[tuple[int, int], list[int]] = field(default_factory=dict)  # capsule size -> its bodies
    driven: np.ndarray | None = None  # the joint target the motors were last given [rad]
    part_bodies: dict[int, int] = field(default_factory=dict)  # part id -> its box body (kept while it is shown)

    @staticmethod
    def create(scan_period: float = 0.01, gui: bool = False) -> CellWorld:
        """Connect a physics client and load the arm at its rest pose."""
        cid = pb.connect(pb.GUI if gui else pb.DIRECT)
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
        pb.setTimeStep(scan_period / SUBSTEPS, physicsClientId=cid)
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        arm = pb.loadURDF("kuka_iiwa/model.urdf", ARM_BASE.tolist(), useFixedBase=True, physicsClientId=cid)
        n = pb.getNumJoints(arm, physicsClientId=cid)
        lower = [pb.getJointInfo(arm, j, physicsClientId=cid)[8] for j in range(n)]
        upper = [pb.getJointInfo(arm, j, physicsClientId=cid)[9] for j in range(n)]
        for j in range(n):
            pb.resetJointState(arm, j, float(HOME_POSTURE[j]), physicsClientId=cid)
        return CellWorld(cid, arm, n, lower, upper, [])

    def close(self) -> None:
        """Disconnect the physics client."""
        pb.disconnect(physicsClientId=self.client)

    def joints(self) -> np.ndarray:
        """Joint angles q1..q7 [rad]."""
        return np.array([pb.getJointState(self.arm, j, physicsClientId=self.client)[0] for j in range(self.n_joints)])

    def tool(self) -> np.ndarray:
        """Tool (flange) position [m] in the cell frame."""
        return np.array(pb.getLinkState(self.arm, TOOL_LINK, computeForwardKinematics=True,
                                        physicsClientId=self.client)[4])

    def reset_tool(self, target: np.ndarray, posture: np.ndarray = HOME_POSTURE) -> None:
        """Place the arm with the tool at ``target`` [m] at once (start-up): the core IK holding ``posture`` [rad]."""
        q, _ = ik.solve(np.asarray(target, float), posture, posture)
        self.reset_joints(q)

    def reset_joints(self, q: np.ndarray) -> None:
        """Place the arm at joints ``q`` [rad] at once."""
        for j in range(self.n_joints):
            pb.resetJointState(self.arm, j, float(q[j]), physicsClientId=self.client)
        self.driven = None

    def drive(self, q_target: np.ndarray, steps: int = SUBSTEPS) -> None:
        """One scan: ``steps`` physics steps (a late scan: more), the motors' target ramped to ``q_target`` [rad].

        From the target of the scan before, linearly over the steps: the servo's interpolation.
        """
        q_target = np.asarray(q_target, dtype=float)
        start = q_target if self.driven is None else self.driven
        joints = list(range(self.n_joints))
        for i in range(1, steps + 1):
            q = start + (q_target - start) * (i / steps)
            pb.setJointMotorControlArray(
                self.arm, joints, pb.POSITION_CONTROL, targetPositions=[float(v) for v in q],
                forces=[MOTOR_FORCE] * self.n_joints, positionGains=[MOTOR_POSITION_GAIN] * self.n_joints,
                physicsClientId=self.client,
            )
            pb.stepSimulation(physicsClientId=self.client)
        self.driven = q_target

    def set_human(self, envelope: Envelope) -> None:
        """Place human capsule bodies on ``envelope``'s capsules (collision only); the rest are parked away.

        Pybullet never frees what it creates, so nothing is created per scan: bodies come from
        a pool per size and are moved with ``resetBasePositionAndOrientation``. A capsule of
        length L is laid exactly as two capsules of its radius and a pooled length l with
        l <= L <= 2 l, one at each end (a capsule is the union of the spheres along its
        segment, and the two segments cover it): lengths vary with the pose, the pool does not.
        """
        used: dict[tuple[int, int], int] = {}
        active = []
        for a, b, r in zip(envelope.a, envelope.b, envelope.radius, strict=True):
            length = float(np.linalg.norm(b - a))
            radius_key = int(np.ceil(float(r) * 1e4))  # 0.1 mm, rounded up: the body covers the capsule
            if length < MIN_POOLED_LENGTH:
                key = (radius_key, 1000 * int(np.ceil(length * 1e3)) if length >= 1e-6 else 0)  # up to 1 mm [µm]
                pieces = [((a + b) / 2, key)]
            else:
                piece = MIN_POOLED_LENGTH * POOLED_LENGTH_RATIO ** int(np.log(length / MIN_POOLED_LENGTH)
                                                                       / np.log(POOLED_LENGTH_RATIO))
                piece = min(piece, length)
                key = (radius_key, int(round(piece * 1e6)))  # exact lengths of the geometric series [µm]
                d = (b - a) / length
                pieces = [(a + d * piece / 2, key), (b - d * piece / 2, key)]
            orn = (0.0, 0.0, 0.0, 1.0) if length < 1e-6 else _z_to(b - a)
            for centre, k in pieces:
                pool = self.pool.setdefault(k, [])
                n = used.get(k, 0)
                if n == len(pool):
                    pool.append(self._new_body(k))
                used[k] = n + 1
                body = pool[n]
                pb.resetBasePositionAndOrientation(body, [float(v) for v in centre], orn, physicsClientId=self.client)
                active.append(body)
        for body in set(self.human_bodies) - set(active):
            pb.resetBasePositionAndOrientation(body, _parking(body), (0.0, 0.0, 0.0, 1.0),
                                              physicsClientId=self.client)
        self.human_bodies = active

    def set_parts(self, parts: list[tuple[int, np.ndarray, np.ndarray]]) -> None:
        """Place a box body on each of ``parts`` (id, centre [m], size [m]); the bodies of parts gone are removed.

        A part keeps its body while it is shown (a box's size is its own), so bodies are created
        only as parts come on the belt: a few a minute. Like the human, parts are measured, not felt.
        """
        shown = set()
        for pid, centre, size in parts:
            body = self.part_bodies.get(pid)
            if body is None:
                shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[float(v) / 2 for v in size],
                                                physicsClientId=self.client)
                body = pb.createMultiBody(0, shape, -1, [float(v) for v in centre], physicsClientId=self.client)
                for j in range(-1, self.n_joints):
                    pb.setCollisionFilterPair(self.arm, body, j, -1, 0, physicsClientId=self.client)
                self.part_bodies[pid] = body
            pb.resetBasePositionAndOrientation(body, [float(v) for v in centre], (0.0, 0.0, 0.0, 1.0),
                                              physicsClientId=self.client)
            shown.add(pid)
        for pid in set(self.part_bodies) - shown:
            pb.removeBody(self.part_bodies.pop(pid), physicsClientId=self.client)

    def parts_distance(self, max_distance: float = 1.0, carried: int | None = None,
                       gripping: int | None = None) -> float:
        """True least distance [m] of the arm and the part it carries to every other part (getClosestPoints).

        Up to ``max_distance``; ``carried``: the id of the part in the gripper (it touches the flange);
        ``gripping``: the part the gripper is at, about to grasp it (a grasp, not a collision).
        """
        best = max_distance
        held = self.part_bodies.get(carried) if carried is not None else None
        for pid, body in self.part_bodies.items():
            if pid in (carried, gripping):
                continue
            for other in (self.arm, held):
                if other is None:
                    continue
                for pt in pb.getClosestPoints(other, body, best, physicsClientId=self.client):
                    best = min(best, float(pt[8]))
        return best

    def _new_body(self, key: tuple[int, int]) -> int:
        """A static body for a capsule of ``key`` = (radius [0.1 mm], length [µm]) (a sphere for length 0)."""
        r, h = key[0] / 1e4, key[1] / 1e6
        shape = (pb.createCollisionShape(pb.GEOM_CAPSULE, radius=r, height=h, physicsClientId=self.client) if h > 0
                 else pb.createCollisionShape(pb.GEOM_SPHERE, radius=r, physicsClientId=self.client))
        body = pb.createMultiBody(0, shape, -1, PARKED, physicsClientId=self.client)
        pb.resetBasePositionAndOrientation(body, _parking(body), (0.0, 0.0, 0.0, 1.0), physicsClientId=self.client)
        # The human is measured, not felt: no contact forces on the arm, distances still queried.
        for j in range(-1, self.n_joints):
            pb.setCollisionFilterPair(self.arm, body, j, -1, 0, physicsClientId=self.client)
        return body

    def human_distance(self, max_distance: float = 2.0, near: float | None = None) -> float:
        """True minimum distance [m] between any arm link and any human body (getClosestPoints), up to ``max_distance``.

        With ``near`` [m] (a distance known a moment ago, plus what can have changed since) the
        bodies are first queried only that far, which the broadphase answers from the bounding
        boxes; nothing found there, the full query: the same answer, usually for a fraction.
        """
        if near is not None and near < max_distance:
            best = self._closest(near)
            if best < near:
                return best
        return self._closest(max_distance)

    def _closest(self, max_distance: float) -> float:
        best = max_distance
        for body in self.human_bodies:
            for pt in pb.getClosestPoints(self.arm, body, best, physicsClientId=self.client):
                best = min(best, float(pt[8]))
        return best


def _parking(body: int) -> tuple[float, float, float]:
    """Where parked ``body`` waits [m]: off ``PARKED`` along x by its own pitch.

    Bodies parked together would be paired by the broadphase on every step, a cost that grows
    with the square of the pool.
    """
    return (PARKED[0] + PARKING_PITCH * body, PARKED[1], PARKED[2])


def _z_to(direction: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) rotating the z axis onto ``direction``."""
    z = np.array([0.0, 0.0, 1.0])
    d = direction / np.linalg.norm(direction)
    axis = np.cross(z, d)
    s = float(np.linalg.norm(axis))
    c = float(z @ d)
    if s < 1e-9:
        return (0.0, 0.0, 0.0, 1.0) if c > 0 else (1.0, 0.0, 0.0, 0.0)
    axis /= s
    half = np.arctan2(s, c) / 2
    return (*[float(v) for v in axis * np.sin(half)], float(np.cos(half)))  # type: ignore[return-value]
