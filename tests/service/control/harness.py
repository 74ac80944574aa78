"""A controller on a fake clock with a fake PLC scan: every race is a unit test, with no sleep.

The fake PLC answers each tick with the feedback of the block written at the tick before
(as a real scan does): the tool goes to the setpoint at once, the status bits follow the
mode. Joint angles are the iiwa's at the tool position by the core IK the PLC emulator
runs (holding its home posture), so the monitor's whole-arm separation is the real one.
"""

from __future__ import annotations

import numpy as np

from gateway.blocks import Feedback, PartRecord, PartsBlock, SetpointBlock
from gateway.tags import CommandMode, GripperCommand, GripperStatus, PartState, Status
from service.control import Controller, HumanSample, Now, TickInputs, TickOutputs
from service.control.replanner import PlanJob, PlanOutcome, auto_planner
from service.core import ik
from service.core.arm import HOME_POSTURE
from service.settings import Settings

HOME = np.array([0.1, 0.1, 0.5])
GOAL = np.array([0.5, 0.4, 0.3])
AWAY = {"head": (0.22, 0.85, 0.62), "left_wrist": (0.3, 0.8, 0.2), "right_wrist": (0.05, 0.78, 0.12)}
# A hand in the direct path HOME -> GOAL (with the hand sphere, the straight move is no longer safe).
BLOCKING = {**AWAY, "left_wrist": (0.25, 0.3, 0.15)}
_Q: dict[tuple, np.ndarray] = {}


def joints_at(tool: np.ndarray, posture: np.ndarray = HOME_POSTURE) -> np.ndarray:
    """The iiwa's joint angles [rad] with the flange at ``tool`` [m], holding ``posture`` (cached per mm, mrad)."""
    key = (tuple(np.round(tool, 3)), tuple(np.round(posture, 3)))
    if key not in _Q:
        _Q[key] = ik.solve(np.array(key[0]), np.array(key[1]), np.array(key[1]))[0]
    return _Q[key]


class FakeClock:
    """Both clocks, advanced by hand."""

    def __init__(self, wall: float = 1.8e9) -> None:
        self.mono, self.wall = 100.0, wall

    def now(self) -> Now:
        return Now(self.mono, self.wall)

    def advance(self, dt: float) -> None:
        self.mono += dt
        self.wall += dt


class Cell:
    """A controller, a fake clock and a fake PLC scan; the jobs it asked for wait in ``jobs``."""

    def __init__(self, **settings: object) -> None:
        self.clock = FakeClock()
        self.c = Controller(Settings(model=None, **settings))  # type: ignore[arg-type]
        self.scan = 0
        self.tool = HOME.copy()
        self.status = Status(0)
        self.link = True
        self.jobs: list[PlanJob] = []
        self.blocks: list[SetpointBlock] = []
        self.parts: list[PartRecord] | None = None  # a conveyor's parts the fake PLC publishes (None: no block)
        self.parts_seq = 0
        self.publishing = True  # False: the PLC's parts block stops changing (stale)
        self.gripper = GripperStatus(0)  # the fake PLC's gripper, and the part it holds (id, centre less the tool)
        self.held: tuple[int, np.ndarray] | None = None
        self.grasp_works = True  # False: the gripper closes on nothing whatever is there
        self.gripper_applied = GripperCommand.OPEN
        self.posture = HOME_POSTURE.copy()  # the posture the fake PLC's IK holds: the one sent while running
        self.own_posture: np.ndarray | None = None  # a controller with its own redundancy resolution (not ours)

    def now(self) -> Now:
        return self.clock.now()

    def tick(self, plans: tuple[PlanOutcome, ...] = (), dt: float = 0.01) -> TickOutputs:
        self.clock.advance(dt)
        self.scan += 1
        held = self.posture if self.own_posture is None else self.own_posture
        fb = Feedback(self.scan, self.status, 0, 0, self.tool.copy(), joints_at(self.tool, held), self.gripper,
                      self.held[0] if self.held is not None else 0)
        out = self.c.tick(self.now(), TickInputs(fb if self.link else None, self.link, plans=plans,
                                                 parts=self._parts_block(dt)))
        if out.setpoint is not None:
            self.blocks.append(out.setpoint)
            self._scan(out.setpoint)
        if out.plan is not None:
            self.jobs.append(out.plan)
        return out

    def _parts_block(self, dt: float) -> PartsBlock | None:
        """The parts block this scan: each riding part moved on by ``dt`` [s] to its stop (None: no conveyor)."""
        if self.parts is None:
            return None
        if self.publishing:
            self.parts_seq += 1
            moved = []
            for r in self.parts:
                if r.stop is not None and np.any(r.velocity):
                    step, left = r.velocity * dt, r.stop - r.center
                    if float(np.linalg.norm(step)) >= float(np.linalg.norm(left)):
                        r = PartRecord(r.id, r.state, r.stop.copy(), r.size)
                    else:
                        r = PartRecord(r.id, r.state, r.center + step, r.size, r.velocity, r.stop)
                moved.append(r)
            self.parts = moved
        return PartsBlock(self.parts_seq, parts=tuple(self.parts))

    def _grip(self, sp: SetpointBlock) -> None:
        """The fake PLC's gripper: close grasps a standing part by its top at the tool, open places the one held."""
        if sp.gripper is GripperCommand.KEEP or sp.gripper is self.gripper_applied or self.parts is None:
            return
        self.gripper_applied = sp.gripper
        if sp.gripper is GripperCommand.CLOSE:
            for k, r in enumerate(self.parts):
                top = r.center + np.array([0.0, 0.0, r.size[2] / 2])
                if self.grasp_works and r.state is PartState.AT_PICK and np.linalg.norm(self.tool - top) <= 0.01:
                    self.held = (r.id, r.center - self.tool)
                    self.parts[k] = PartRecord(r.id, PartState.CARRIED, r.center.copy(), r.size)
                    self.gripper = GripperStatus.CLOSED | GripperStatus.GRASPED
                    return
            self.gripper = GripperStatus.CLOSED | GripperStatus.EMPTY
        else:
            if self.held is not None:
                self.parts = [PartRecord(r.id, PartState.PLACED, r.center, r.size) if r.id == self.held[0] else r
                              for r in self.parts]
            self.held, self.gripper = None, GripperStatus(0)

    def _scan(self, sp: SetpointBlock) -> None:
        self._grip(sp)
        status = Status(0)
        if sp.mode == CommandMode.PROTECTIVE_STOP:
            status |= Status.PROTECTIVE_STOP
        elif sp.mode == CommandMode.RUN:
            status |= Status.RUNNING
            self.tool = sp.position.copy()
            if np.any(sp.posture):
                self.posture = np.array(sp.posture, dtype=float)
            if self.held is not None and self.parts is not None:  # the part held goes with the tool
                self.parts = [PartRecord(r.id, r.state, self.tool + self.held[1], r.size) if r.id == self.held[0]
                              else r for r in self.parts]
        if np.allclose(self.tool, sp.position, atol=2e-3):
            status |= Status.AT_TARGET
        self.status = status

    def ticks(self, n: int, dt: float = 0.01, human: dict | None = None, present: bool = True) -> None:
        """``n`` ticks, with a fresh human sample before each when ``human`` is given (or present is False)."""
        for _ in range(n):
            if human is not None or not present:
                self.human(human, present=present, dt=0.0)
            self.tick(dt=dt)

    def reach(self, pose: dict, seconds: float = 0.4, start: dict | None = None, until_plan: bool = True) -> bool:
        """The operator moves from ``start`` (default the last pose) to ``pose`` at human speed.

        A sample and a tick every 10 ms, until the controller asks for a plan (with
        ``until_plan``); True if it did.
        """
        begin = start or self.c.tracker.estimate.keypoints
        assert begin is not None
        n = int(seconds / 0.01)
        for k in range(1, n + 1):
            s = k / n
            self.human({name: tuple((1 - s) * np.array(begin[name]) + s * np.array(pose[name])) for name in pose})
            if self.tick().plan is not None and until_plan:
                return True
        return False

    def serve(self, n: int, human: dict | None = None) -> None:
        """``n`` ticks, each plan asked for run at once and handed back at the next tick (a fast replanner)."""
        pending: tuple[PlanOutcome, ...] = ()
        for _ in range(n):
            if human is not None:
                self.human(human)
            out = self.tick(pending)
            pending = ()
            if out.plan is not None:
                pending = (self.run(self.jobs.pop()),)

    def hold(self, n: int) -> None:
        """``n`` ticks with the operator still where the last sample had them."""
        pose = self.c.tracker.estimate.keypoints
        self.ticks(n, human=dict(pose) if pose is not None else None, present=pose is not None)

    def human(self, pose: dict | None, present: bool = True, dt: float = 0.0, stamp: float | None = None) -> None:
        self.clock.advance(dt)
        now = self.now()
        sample = HumanSample(now.wall if stamp is None else stamp,
                             {k: tuple(v) for k, v in pose.items()} if present and pose else None, present=present)
        self.c.report_human(sample, now)

    def run(self, job: PlanJob | None = None) -> PlanOutcome:
        """Plan ``job`` (default the oldest waiting) with the real planner, as the replanner would."""
        job = job if job is not None else self.jobs.pop(0)
        return PlanOutcome(job, auto_planner(None)(job))

    @property
    def wire(self) -> CommandMode:
        return self.blocks[-1].mode
