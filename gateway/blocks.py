"""The blocks that cross the Modbus link as small typed objects, built and parsed here only.

``SetpointBlock`` is what the service writes (holding registers 0..), ``Feedback`` what the
PLC emulator writes and every client reads (input registers 0..); ``JobRequest`` is what the
PLC's production writes to the job table (holding registers 200..), ``JobStatus`` the service's
answer (300..), ``PartsBlock`` the conveyor and its parts as the PLC publishes them (400..). SI
units; the tag map and the codec (``gateway.tags``, ``gateway.codec``) fix the registers and the
wire units.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import codec
from .tags import (
    JOB_STATUS_TAGS,
    JOB_TAGS,
    MAX_JOB_GOALS,
    MAX_PARTS,
    PARTS_TAGS,
    BeltState,
    CommandMode,
    GripperCommand,
    GripperStatus,
    JobCommand,
    JobReason,
    JobState,
    MoveSource,
    PartState,
    Status,
)

Vec = NDArray[np.float64]
_ZERO = np.zeros(3)
SEPARATION_CAP = 10.0  # separations beyond this are written as this (no person near, or nobody) [m]


def _vec(x: object) -> Vec:
    return np.asarray(x, dtype=float).reshape(3)


def _gripper(raw: int) -> GripperCommand:
    """The gripper command on the wire (an unknown value: no change)."""
    return GripperCommand(raw) if raw in GripperCommand._value2member_map_ else GripperCommand.KEEP


@dataclass(frozen=True, eq=False)
class SetpointBlock:
    """The service's command: mode, speed override [0, 1], tool setpoint (p [m], v [m/s], a [m/s^2]), SSM figures."""

    mode: CommandMode
    position: Vec
    velocity: Vec = field(default_factory=lambda: _ZERO.copy())
    acceleration: Vec = field(default_factory=lambda: _ZERO.copy())
    speed_override: float = 0.0
    min_separation: float = SEPARATION_CAP  # [m]
    protective_separation: float = 0.0  # S_p [m]
    posture: Vec = field(default_factory=lambda: np.zeros(7))  # held by the PLC's IK (all 0: its present joints) [rad]
    heartbeat: int = 0  # stamped by the link on every write
    command_seq: int = 0  # stamped by the link: +1 when the position setpoint changes
    gripper: GripperCommand = GripperCommand.KEEP

    def stamped(self, heartbeat: int, command_seq: int) -> SetpointBlock:
        """The same command with the link's heartbeat and sequence."""
        return dataclasses.replace(self, heartbeat=heartbeat & 0xFFFF, command_seq=command_seq & 0xFFFF)

    def values(self) -> dict[str, float]:
        """SI values by tag name."""
        out = {"heartbeat": float(self.heartbeat), "command_seq": float(self.command_seq),
               "command_mode": float(int(self.mode)), "speed_override": float(self.speed_override),
               "min_separation": min(float(self.min_separation), SEPARATION_CAP),
               "protective_separation": min(float(self.protective_separation), SEPARATION_CAP)}
        vectors = (("setpoint", self.position), ("setpoint_v", self.velocity), ("setpoint_a", self.acceleration))
        for name, vec in vectors:
            out.update({f"{name}_{ax}": float(vec[k]) for k, ax in enumerate("xyz")})
        out.update({f"posture_q{j + 1}": float(q) for j, q in enumerate(self.posture)})
        out["gripper_command"] = float(int(self.gripper))
        return out

    def registers(self) -> list[int]:
        """The holding registers of the block."""
        return codec.encode_setpoints(self.values())

    @classmethod
    def from_values(cls, v: dict[str, float]) -> SetpointBlock:
        """Parse SI values by tag name (an unknown mode is a protective stop: the PLC then holds)."""
        raw_mode = int(v["command_mode"])
        mode = CommandMode(raw_mode) if raw_mode in CommandMode._value2member_map_ else CommandMode.PROTECTIVE_STOP
        return cls(mode, _vec([v[f"setpoint_{a}"] for a in "xyz"]), _vec([v[f"setpoint_v_{a}"] for a in "xyz"]),
                   _vec([v[f"setpoint_a_{a}"] for a in "xyz"]), v["speed_override"], v["min_separation"],
                   v["protective_separation"], np.array([v[f"posture_q{j}"] for j in range(1, 8)]),
                   int(v["heartbeat"]), int(v["command_seq"]), _gripper(int(v.get("gripper_command", 0))))

    @classmethod
    def from_registers(cls, regs: list[int]) -> SetpointBlock:
        """Parse the holding registers of the block."""
        return cls.from_values(codec.decode_setpoints(regs))


@dataclass(frozen=True, eq=False)
class Feedback:
    """The PLC's report of one scan: counter, status bits, applied sequence, fault, tool [m] and joints [rad]."""

    scan_counter: int
    status: Status
    applied_seq: int
    fault_code: int
    tool: Vec
    joints: Vec
    gripper: GripperStatus = GripperStatus(0)
    gripper_part: int = 0  # the id of the part held (0: none)

    def values(self) -> dict[str, float]:
        """SI values by tag name."""
        out = {"scan_counter": float(self.scan_counter & 0xFFFF), "status": float(int(self.status)),
               "applied_seq": float(self.applied_seq & 0xFFFF), "fault_code": float(self.fault_code),
               "gripper_status": float(int(self.gripper)), "gripper_part": float(self.gripper_part & 0xFFFF)}
        out.update({f"tool_{ax}": float(self.tool[k]) for k, ax in enumerate("xyz")})
        out.update({f"q{j + 1}": float(q) for j, q in enumerate(self.joints)})
        return out

    def registers(self) -> list[int]:
        """The feedback block's registers."""
        return codec.encode_feedback(self.values())

    @classmethod
    def from_registers(cls, regs: list[int]) -> Feedback:
        """Parse the feedback block."""
        v = codec.decode_feedback(regs)
        return cls(int(v["scan_counter"]), Status(int(v["status"]) & sum(Status)), int(v["applied_seq"]),
                   int(v["fault_code"]), _vec([v[f"tool_{a}"] for a in "xyz"]),
                   np.array([v[f"q{j}"] for j in range(1, 8)]),
                   GripperStatus(int(v["gripper_status"]) & sum(GripperStatus)), int(v["gripper_part"]))


@dataclass(frozen=True, eq=False)
class JobRequest:
    """The PLC's request: a sequence, a command (``JobCommand``'s value) and its candidate goals (k, 3) [m].

    ``command`` is the raw value on the wire (an unknown one is the service's to refuse), ``goals``
    the first ``job_count`` candidates (a count outside 1..8 gives what the wire holds, and
    ``count`` says what was asked).
    """

    seq: int
    command: int
    goals: Vec = field(default_factory=lambda: np.zeros((0, 3)))
    count: int = 0
    part: int = 0  # a pick's part id

    def registers(self) -> list[int]:
        """The job block's registers (unused candidates written as 0)."""
        v = {"job_seq": float(self.seq & 0xFFFF), "job_command": float(self.command),
             "job_count": float(self.count if self.count else len(self.goals)),
             "job_part": float(self.part & 0xFFFF)}
        goals = np.asarray(self.goals, dtype=float).reshape(-1, 3)
        for k in range(1, MAX_JOB_GOALS + 1):
            g = goals[k - 1] if k <= len(goals) else np.zeros(3)
            v.update({f"job_goal{k}_{a}": float(g[i]) for i, a in enumerate("xyz")})
        return codec.encode_block(JOB_TAGS, v)

    @classmethod
    def from_registers(cls, regs: list[int]) -> JobRequest:
        """Parse the job block."""
        v = codec.decode_block(JOB_TAGS, regs)
        count = int(v["job_count"])
        n = min(max(count, 0), MAX_JOB_GOALS)
        goals = np.array([[v[f"job_goal{k}_{a}"] for a in "xyz"] for k in range(1, n + 1)]).reshape(-1, 3)
        return cls(int(v["job_seq"]), int(v["job_command"]), goals, count, int(v["job_part"]))

    @property
    def known_command(self) -> JobCommand | None:
        """The command, or None when the wire holds a value the table does not know."""
        return JobCommand(self.command) if self.command in JobCommand._value2member_map_ else None


@dataclass(frozen=True)
class JobStatus:
    """The service's answer: the sequence taken, the job's state and reason, the candidate chosen (1-based, 0 none)."""

    taken_seq: int = 0
    state: JobState = JobState.IDLE
    reason: JobReason = JobReason.NONE
    chosen: int = 0
    switches: int = 0
    move_id: int = 0
    source: MoveSource = MoveSource.UNKNOWN

    def registers(self) -> list[int]:
        """The job-status block's registers."""
        return codec.encode_block(JOB_STATUS_TAGS, {
            "job_taken_seq": float(self.taken_seq & 0xFFFF), "job_state": float(int(self.state)),
            "job_reason": float(int(self.reason)), "job_chosen": float(self.chosen),
            "job_switches": float(min(self.switches, 0xFFFF)), "job_move_id": float(self.move_id & 0xFFFF),
            "move_source": float(int(self.source))})

    @classmethod
    def from_registers(cls, regs: list[int]) -> JobStatus:
        """Parse the job-status block (unknown codes read as OTHER, an unknown state as FAILED)."""
        v = codec.decode_block(JOB_STATUS_TAGS, regs)
        state, reason, source = int(v["job_state"]), int(v["job_reason"]), int(v["move_source"])
        return cls(int(v["job_taken_seq"]),
                   JobState(state) if state in JobState._value2member_map_ else JobState.FAILED,
                   JobReason(reason) if reason in JobReason._value2member_map_ else JobReason.OTHER,
                   int(v["job_chosen"]), int(v["job_switches"]), int(v["job_move_id"]),
                   MoveSource(source) if source in MoveSource._value2member_map_ else MoveSource.UNKNOWN)


@dataclass(frozen=True, eq=False)
class PartRecord:
    """One part as the parts block carries it: id, state, and its box's centre, size, velocity and stop (SI)."""

    id: int
    state: PartState
    center: Vec
    size: Vec
    velocity: Vec = field(default_factory=lambda: _ZERO.copy())
    stop: Vec | None = None  # where its centre stops [m] (None: where it is)


@dataclass(frozen=True, eq=False)
class PartsBlock:
    """The PLC's conveyor and parts: a sequence, the belt's state, travel [m] and speed [m/s], and the parts.

    ``whole`` is False for a read torn by a write (``parts_seq_end`` differs from ``parts_seq``).
    """

    seq: int
    belt_state: BeltState = BeltState.STOPPED
    belt_position: float = 0.0
    belt_speed: float = 0.0
    parts: tuple[PartRecord, ...] = ()
    whole: bool = True

    def registers(self) -> list[int]:
        """The parts block's registers (empty slots written as 0); ``parts_seq_end`` equal to ``parts_seq``."""
        if len(self.parts) > MAX_PARTS:
            raise ValueError(f"parts: {len(self.parts)} parts, the block holds {MAX_PARTS}")
        v = {"parts_seq": float(self.seq & 0xFFFF), "parts_seq_end": float(self.seq & 0xFFFF),
             "belt_state": float(int(self.belt_state)), "belt_position": self.belt_position,
             "belt_speed": self.belt_speed, "parts_count": float(len(self.parts))}
        for k in range(1, MAX_PARTS + 1):
            p = self.parts[k - 1] if k <= len(self.parts) else None
            v[f"part{k}_id"] = float(p.id) if p is not None else 0.0
            v[f"part{k}_state"] = float(int(p.state)) if p is not None else 0.0
            fields = {"center": p.center if p is not None else _ZERO, "size": p.size if p is not None else _ZERO,
                      "velocity": p.velocity if p is not None else _ZERO,
                      "stop": (p.center if p.stop is None else p.stop) if p is not None else _ZERO}
            for name, vec in fields.items():
                v.update({f"part{k}_{name}_{a}": float(_vec(vec)[i]) for i, a in enumerate("xyz")})
        return codec.encode_block(PARTS_TAGS, v)

    @classmethod
    def from_registers(cls, regs: list[int]) -> PartsBlock:
        """Parse the parts block; a slot with an unknown state reads as NONE and is left out."""
        v = codec.decode_block(PARTS_TAGS, regs)
        n = min(int(v["parts_count"]), MAX_PARTS)
        parts = []
        for k in range(1, n + 1):
            state = int(v[f"part{k}_state"])
            if state not in PartState._value2member_map_ or state == PartState.NONE:
                continue

            def xyz(name: str, k: int = k) -> Vec:
                return np.array([v[f"part{k}_{name}_{a}"] for a in "xyz"])

            parts.append(PartRecord(int(v[f"part{k}_id"]), PartState(state), xyz("center"), xyz("size"),
                                    xyz("velocity"), xyz("stop")))
        belt = int(v["belt_state"])
        return cls(int(v["parts_seq"]), BeltState(belt) if belt in BeltState._value2member_map_ else
                   BeltState.INTERLOCKED, v["belt_position"], v["belt_speed"], tuple(parts),
                   int(v["parts_seq"]) == int(v["parts_seq_end"]))
