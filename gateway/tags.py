"""The tag map: the one declarative table of the controller's Modbus registers.

The gateway builds its memory from it, the PLC emulator and the service's Modbus client
encode and decode with it, ``docs/tags.md`` is generated from it. Addresses are 0-based
Modbus addresses; float32 takes two registers, big-endian words (ABCD). On the wire the
units are millimetres, millimetres per second (squared) and degrees; ``scale`` converts
from SI (wire = SI * scale) and is applied only in ``gateway.codec``.

Blocks:

* ``setpoint`` holding registers 0..40, written by the service only;
* ``feedback`` holding registers 100..125, written by the PLC emulator only, and mirrored
  by the gateway into the input registers 0..25 that every client reads;
* ``job`` holding registers 200..251, written by the PLC only: the production's request to the
  service (a sequence, a command, a count and up to ``MAX_JOB_GOALS`` candidate goals);
* ``job_status`` holding registers 300..306, written by the service only: its answer (the
  sequence it took, the chosen candidate, the move's state and a reason code, ``JobReason``);
* ``parts`` holding registers 400..615, written by the PLC only: the conveyor (its state, travel
  and speed) and up to ``MAX_PARTS`` parts (id, state, centre, size, velocity, where it stops),
  between a sequence and its copy (``parts_seq`` and ``parts_seq_end``): it takes two requests to
  read, and a read whose two differ was torn by a write and is discarded.

A tag's ``address`` is its offset in its block; ``BLOCK_BASE`` gives each block's first register.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum, IntFlag
from typing import Literal

MM = 1000.0  # wire millimetres per SI metre
DEG = 180.0 / math.pi  # wire degrees per SI radian


@dataclass(frozen=True)
class Tag:
    """One tag: where it lives, how it is encoded, who writes it, and its wire unit."""

    name: str
    block: Literal["setpoint", "feedback", "job", "job_status", "parts"]
    address: int  # 0-based offset in its block (``BLOCK_BASE`` gives the block's first register)
    dtype: Literal["uint16", "float32"]
    unit: str  # unit on the wire
    scale: float  # wire value = SI value * scale
    description: str

    @property
    def width(self) -> int:
        """Registers taken by the tag."""
        return 2 if self.dtype == "float32" else 1


class CommandMode(IntEnum):
    """Values of the ``command_mode`` tag."""

    HOLD = 0
    RUN = 1
    PROTECTIVE_STOP = 2


class Status(IntFlag):
    """Bits of the ``status`` tag written by the PLC emulator."""

    RUNNING = 1 << 0
    PROTECTIVE_STOP = 1 << 1
    WATCHDOG_TRIPPED = 1 << 2
    SETPOINT_REJECTED = 1 << 3
    AT_TARGET = 1 << 4


class Fault(IntEnum):
    """Values of the ``fault_code`` tag: why the PLC holds or stopped the arm."""

    NONE = 0
    WATCHDOG = 1
    SETPOINT_NOT_FINITE = 2
    SETPOINT_OUTSIDE_BOX = 3
    SETPOINT_OVER_SPEED = 4
    COMMANDED_STOP = 5


class GripperCommand(IntEnum):
    """Values of the ``gripper_command`` tag: what the service wants of the gripper."""

    KEEP = 0  # no change
    CLOSE = 1  # grasp: the PLC confirms a part in the gripper (``GripperStatus.GRASPED``) or reports none
    OPEN = 2  # release: a part held is placed where it is


class GripperStatus(IntFlag):
    """Bits of the ``gripper_status`` tag written by the PLC."""

    CLOSED = 1 << 0
    GRASPED = 1 << 1  # a part is held: grasp confirmed (``gripper_part`` names it)
    EMPTY = 1 << 2  # closed on nothing: the grasp failed


class JobCommand(IntEnum):
    """Values of the ``job_command`` tag: what the PLC asks of the service with a new ``job_seq``."""

    NONE = 0
    MOVE = 1  # a move to one of the job_count candidates: the service chooses
    STOP = 2  # an operator stop: the arm holds until RESUME
    RESUME = 3  # release a STOP
    CANCEL = 4  # end the running job (failed, cancelled): a moving arm stops where it is
    ACKNOWLEDGE = 5  # acknowledge a failed job: the status goes back to idle, and a new MOVE is taken again
    PICK = 6  # pick the part job_part standing at the pick station: down to it, close the gripper, confirm, up
    PLACE = 7  # place the part the gripper holds at one of the job_count candidates (tool points): the service chooses


class JobState(IntEnum):
    """Values of the ``job_state`` tag: the job's move, in the states of the HTTP API."""

    IDLE = 0  # no job (none yet, or a failure acknowledged)
    PLANNING = 1
    WAITING = 2
    MOVING = 3
    STOPPED = 4
    DONE = 5
    FAILED = 6


class JobReason(IntEnum):
    """Values of the ``job_reason`` tag: why a job waits, stopped or failed (0: nothing to say)."""

    NONE = 0
    NO_HUMAN_DATA = 1  # nothing received from the operator's tracker since the service started
    HUMAN_DATA_STALE = 2  # the tracker's last sample is too old
    HUMAN_SENSING_FAULT = 3  # an untrusted sample (a keypoint faster than a person, nodes that do not fuse)
    TOO_CLOSE_TO_MOVE_OFF = 4  # the operator is within S_p of the standing arm (ISO/TS 15066)
    MONITORED_STANDSTILL = 5  # the separation allows under the creep speed: the monitor braked the arm
    TOO_CLOSE_TO_THE_TOOL = 6  # the commanded tool point came within the stop distance of the operator
    NO_SAFE_TRAJECTORY = 7  # no verified plan to any candidate from where the arm is
    LINK_FAULT = 8  # the controller link is down, or the robot's state is not yet known
    PLC_FAULT = 9  # the PLC does not scan
    PLANNER_FAULT = 10  # the planner failed or did not answer
    OPERATOR_STOP = 11  # a STOP (or the live view's): the arm holds until RESUME
    CANCELLED = 12  # a CANCEL ended the job
    SUPERSEDED = 13  # a newer MOVE replaced the job
    WRONG_SOURCE = 14  # the cell takes its moves from HTTP (SPADER_MOVE_SOURCE=http): the request was refused
    INVALID_REQUEST = 15  # job_count not 1..8, a goal not finite, outside the box or out of reach, an unknown command
    NOT_ACKNOWLEDGED = 16  # a MOVE after a failed job, before its ACKNOWLEDGE: refused
    NO_PARTS_DATA = 17  # a cell with a conveyor: the PLC's parts block has not been read yet
    PARTS_DATA_STALE = 18  # ... it has stopped changing
    LATE_AGAINST_PARTS = 19  # the monitor slowed the arm past the timing its trajectory was verified for against parts
    GRASP_NOT_CONFIRMED = 20  # a pick's gripper closed on nothing, or did not confirm in time
    PART_NOT_READY = 21  # a pick of a part that is not standing at the pick station, or a place with nothing held
    OTHER = 99  # any other reason (the HTTP API's move reason names it)


class BeltState(IntEnum):
    """Values of the ``belt_state`` tag: the conveyor."""

    STOPPED = 0  # not started
    RUNNING = 1
    INTERLOCKED = 2  # stopped by the interlock: a protective stop, a watchdog trip, an operator stop


class PartState(IntEnum):
    """Values of the ``part{k}_state`` tags: where a part is."""

    NONE = 0  # no part in this slot
    ON_BELT = 1  # riding to where it stops
    AT_PICK = 2  # standing at the pick station, ready to be picked
    QUEUED = 3  # standing behind the part ahead
    CARRIED = 4  # in the gripper
    PLACED = 5  # put down in the fixture or a slot


class MoveSource(IntEnum):
    """Values of the ``move_source`` tag: where the cell takes its moves from (0: the service has not written yet)."""

    UNKNOWN = 0
    HTTP = 1
    PLC = 2


def _xyz(
    block: Literal["setpoint", "feedback", "job", "job_status", "parts"], name: str, address: int, unit: str,
    scale: float,
    what: str,
) -> list[Tag]:
    return [Tag(f"{name}_{axis}", block, address + 2 * k, "float32", unit, scale, f"{what} {axis}")
            for k, axis in enumerate("xyz")]


SETPOINT_TAGS: tuple[Tag, ...] = (
    Tag("heartbeat", "setpoint", 0, "uint16", "count", 1.0, "service heartbeat, +1 per service tick"),
    Tag("command_seq", "setpoint", 1, "uint16", "count", 1.0, "command sequence, +1 per new setpoint block"),
    Tag("command_mode", "setpoint", 2, "uint16", "enum", 1.0, "0 hold, 1 run, 2 protective stop"),
    Tag("speed_override", "setpoint", 3, "uint16", "0.01 %", 10000.0, "speed override, 0..10000 = 0..100.00 %"),
    *_xyz("setpoint", "setpoint", 4, "mm", MM, "tool position setpoint"),
    *_xyz("setpoint", "setpoint_v", 10, "mm/s", MM, "tool velocity setpoint"),
    *_xyz("setpoint", "setpoint_a", 16, "mm/s^2", MM, "tool acceleration setpoint"),
    Tag("min_separation", "setpoint", 22, "float32", "mm", MM,
        "minimum separation between the arm's link capsules and the human envelope"),
    Tag("protective_separation", "setpoint", 24, "float32", "mm", MM,
        "ISO/TS 15066 protective separation distance S_p at the commanded speed"),
    *[Tag(f"posture_q{j}", "setpoint", 26 + 2 * (j - 1), "float32", "deg", DEG,
          f"joint {j} of the posture the PLC's IK holds the arm's redundancy to (all 0: the present joints)")
      for j in range(1, 8)],
    Tag("gripper_command", "setpoint", 40, "uint16", "enum", 1.0, "0 no change, 1 close (grasp), 2 open (release)"),
)

FEEDBACK_TAGS: tuple[Tag, ...] = (
    Tag("scan_counter", "feedback", 0, "uint16", "count", 1.0, "PLC scan counter, +1 per scan"),
    Tag("status", "feedback", 1, "uint16", "bits", 1.0,
        "bit 0 running, 1 protective stop, 2 watchdog tripped, 3 setpoint rejected, 4 at target"),
    Tag("applied_seq", "feedback", 2, "uint16", "count", 1.0, "last applied command sequence"),
    Tag("fault_code", "feedback", 3, "uint16", "enum", 1.0, "0 none, 1 watchdog, 2 not finite, 3 outside box, "
        "4 over speed, 5 commanded stop"),
    *_xyz("feedback", "tool", 4, "mm", MM, "actual tool position"),
    *[Tag(f"q{j}", "feedback", 10 + 2 * (j - 1), "float32", "deg", DEG, f"joint angle {j}") for j in range(1, 8)],
    Tag("gripper_status", "feedback", 24, "uint16", "bits", 1.0, "bit 0 closed, 1 grasp confirmed (a part held), "
        "2 closed on nothing"),
    Tag("gripper_part", "feedback", 25, "uint16", "count", 1.0, "the id of the part held (0: none)"),
)

MAX_JOB_GOALS = 8  # candidate goals a job offers at most [-]

JOB_TAGS: tuple[Tag, ...] = (
    Tag("job_seq", "job", 0, "uint16", "count", 1.0, "request sequence: +1 per new request (the service takes "
        "each once)"),
    Tag("job_command", "job", 1, "uint16", "enum", 1.0, "0 none, 1 move, 2 stop, 3 resume, 4 cancel, "
        "5 acknowledge a failed job, 6 pick job_part, 7 place at one of the candidates"),
    Tag("job_count", "job", 2, "uint16", "count", 1.0, f"candidate goals of a move, 1..{MAX_JOB_GOALS}"),
    *[tag for k in range(1, MAX_JOB_GOALS + 1)
      for tag in _xyz("job", f"job_goal{k}", 3 + 6 * (k - 1), "mm", MM, f"candidate goal {k}")],
    Tag("job_part", "job", 3 + 6 * MAX_JOB_GOALS, "uint16", "count", 1.0, "a pick's part: its id in the parts "
        "block"),
)

JOB_STATUS_TAGS: tuple[Tag, ...] = (
    Tag("job_taken_seq", "job_status", 0, "uint16", "count", 1.0, "the last job_seq the service took"),
    Tag("job_state", "job_status", 1, "uint16", "enum", 1.0, "0 idle, 1 planning, 2 waiting, 3 moving, "
        "4 stopped, 5 done, 6 failed (the HTTP API's move states)"),
    Tag("job_reason", "job_status", 2, "uint16", "enum", 1.0, "why it waits, stopped or failed: the reason "
        "table below (0 none)"),
    Tag("job_chosen", "job_status", 3, "uint16", "count", 1.0, "the candidate chosen, 1..job_count (0: none)"),
    Tag("job_switches", "job_status", 4, "uint16", "count", 1.0, "changes of the chosen candidate after the arm "
        "set off"),
    Tag("job_move_id", "job_status", 5, "uint16", "count", 1.0, "the job's move id in the HTTP API "
        "(GET /v1/moves/{id}), its low 16 bits"),
    Tag("move_source", "job_status", 6, "uint16", "enum", 1.0, "where the cell takes its moves from: 1 HTTP, 2 the "
        "PLC's job table (0: the service has not written yet)"),
)

MAX_PARTS = 8  # parts the parts block holds [-]
PART_WIDTH = 26  # registers per part [-]
PARTS_HEADER = 7  # registers before the first part [-]


def _part_tags(k: int) -> list[Tag]:
    base = PARTS_HEADER + PART_WIDTH * (k - 1)
    return [
        Tag(f"part{k}_id", "parts", base, "uint16", "count", 1.0, f"part {k}: its id (0: no part in slot {k})"),
        Tag(f"part{k}_state", "parts", base + 1, "uint16", "enum", 1.0, f"part {k}: 0 none, 1 on the belt, 2 at the "
            "pick station, 3 queued, 4 carried, 5 placed"),
        *_xyz("parts", f"part{k}_center", base + 2, "mm", MM, f"part {k}: its box's centre now,"),
        *_xyz("parts", f"part{k}_size", base + 8, "mm", MM, f"part {k}: its box's edge along"),
        *_xyz("parts", f"part{k}_velocity", base + 14, "mm/s", MM, f"part {k}: its velocity now,"),
        *_xyz("parts", f"part{k}_stop", base + 20, "mm", MM, f"part {k}: where its centre stops (its centre now "
              "when it stands),"),
    ]


PARTS_TAGS: tuple[Tag, ...] = (
    Tag("parts_seq", "parts", 0, "uint16", "count", 1.0, "+1 per publication; the block is whole when "
        "parts_seq_end equals it"),
    Tag("belt_state", "parts", 1, "uint16", "enum", 1.0, "the conveyor: 0 stopped, 1 running, 2 interlocked"),
    Tag("belt_position", "parts", 2, "float32", "mm", MM, "the belt's travel since the PLC started"),
    Tag("belt_speed", "parts", 4, "float32", "mm/s", MM, "the belt's speed while it runs"),
    Tag("parts_count", "parts", 6, "uint16", "count", 1.0, f"parts in the block, 0..{MAX_PARTS}"),
    *[tag for k in range(1, MAX_PARTS + 1) for tag in _part_tags(k)],
    Tag("parts_seq_end", "parts", PARTS_HEADER + PART_WIDTH * MAX_PARTS, "uint16", "count", 1.0,
        "parts_seq again, written last"),
)

TAGS: tuple[Tag, ...] = SETPOINT_TAGS + FEEDBACK_TAGS + JOB_TAGS + JOB_STATUS_TAGS + PARTS_TAGS
BY_NAME: dict[str, Tag] = {t.name: t for t in TAGS}

SETPOINT_COUNT = sum(t.width for t in SETPOINT_TAGS)  # registers of the setpoint block
FEEDBACK_COUNT = sum(t.width for t in FEEDBACK_TAGS)  # registers of the feedback block
JOB_COUNT = sum(t.width for t in JOB_TAGS)  # registers of the job block
JOB_STATUS_COUNT = sum(t.width for t in JOB_STATUS_TAGS)  # registers of the job-status block
PARTS_COUNT = sum(t.width for t in PARTS_TAGS)  # registers of the parts block
SETPOINT_HR = 0  # first holding register of the setpoint block
FEEDBACK_HR = 100  # first holding register the PLC writes its feedback to
FEEDBACK_IR = 0  # first input register the feedback is mirrored to
JOB_HR = 200  # first holding register of the job block
JOB_STATUS_HR = 300  # first holding register of the job-status block
PARTS_HR = 400  # first holding register of the parts block
MAX_REGISTERS_PER_READ = 125  # Modbus: holding registers one FC 3 reads at most
MAX_REGISTERS_PER_WRITE = 123  # Modbus: registers one FC 16 writes at most
DEVICE_ID = 1  # Modbus device (unit) id of the controller
#: Each block's first holding register (the feedback's mirror is in the input registers from ``FEEDBACK_IR``).
BLOCK_BASE = {"setpoint": SETPOINT_HR, "feedback": FEEDBACK_HR, "job": JOB_HR, "job_status": JOB_STATUS_HR,
              "parts": PARTS_HR}


def render_markdown() -> str:
    """The tag map as the Markdown of ``docs/tags.md``."""
    lines = [
        "# Tag map",
        "",
        "Generated from `gateway/tags.py` (`spader tags > docs/tags.md`); a test checks it is current.",
        "0-based Modbus addresses, device id 1; float32 is two registers, big-endian words (ABCD).",
        "",
        f"Setpoint block: holding registers {SETPOINT_HR}..{SETPOINT_HR + SETPOINT_COUNT - 1}, written only by the "
        "service's address. Feedback block: written by the PLC emulator's address to holding registers "
        f"{FEEDBACK_HR}..{FEEDBACK_HR + FEEDBACK_COUNT - 1} and mirrored into input registers "
        f"{FEEDBACK_IR}..{FEEDBACK_IR + FEEDBACK_COUNT - 1}. Job block: holding registers "
        f"{JOB_HR}..{JOB_HR + JOB_COUNT - 1}, written only by the PLC's address. Job-status block: holding registers "
        f"{JOB_STATUS_HR}..{JOB_STATUS_HR + JOB_STATUS_COUNT - 1}, written only by the service's address. "
        f"Parts block: holding registers {PARTS_HR}..{PARTS_HR + PARTS_COUNT - 1}, written only by the PLC's "
        "address. "
        "Everything is readable by anyone; a write from another address gets exception 2 (illegal data address) and "
        "changes nothing.",
        "",
        "| table | address | name | type | unit | scale from SI | description |",
        "|---|---:|---|---|---|---:|---|",
    ]
    for t in TAGS:
        if t.block == "feedback":
            table, address = f"input (holding {FEEDBACK_HR + t.address})", FEEDBACK_IR + t.address
        else:
            table, address = "holding", BLOCK_BASE[t.block] + t.address
        lines.append(f"| {table} | {address} | `{t.name}` | {t.dtype} | {t.unit} | {t.scale:g} | {t.description} |")
    lines += [
        "",
        "## The job table",
        "",
        "In PLC job mode (`SPADER_MOVE_SOURCE=plc`) the service reads the job block every control tick. The PLC "
        "writes the whole block in one request (FC 16) with `job_seq` one more than before; the service takes each "
        "sequence once and answers in the job-status block (`job_taken_seq` equal to it). A `move` offers "
        f"`job_count` candidate goals (1 to {MAX_JOB_GOALS}, in mm); the service chooses the one it predicts to reach "
        "soonest and may switch while it is blocked (`job_chosen`, `job_switches`). A new `move` supersedes the "
        "running job. In HTTP mode every request is refused (`job_state` 6, reason 14), and in PLC job mode "
        "`POST /v1/moves` answers 409: one source of moves at a time. A job that failed for a reason other than "
        "being superseded or cancelled must be acknowledged (command 5) before the next `move` is taken.",
        "",
        "| `job_command` | meaning |",
        "|---:|---|",
        *[f"| {c.value} | {c.name.lower()} |" for c in JobCommand],
        "",
        "| `job_state` | meaning |",
        "|---:|---|",
        *[f"| {c.value} | {c.name.lower()} |" for c in JobState],
        "",
        "| `job_reason` | name |",
        "|---:|---|",
        *[f"| {c.value} | {c.name.lower()} |" for c in JobReason],
        "",
        "## The parts block",
        "",
        "The PLC publishes the conveyor and the parts on it, or carried and placed, every scan it changes them: "
        f"`parts_seq` +1, the block in {math.ceil(PARTS_COUNT / MAX_REGISTERS_PER_WRITE)} requests (FC 16, at most "
        f"{MAX_REGISTERS_PER_WRITE} registers each), `parts_seq_end` = `parts_seq` written last. A reader needs "
        f"{math.ceil(PARTS_COUNT / MAX_REGISTERS_PER_READ)} requests (at most {MAX_REGISTERS_PER_READ} registers "
        "each) and keeps a read only when `parts_seq_end` equals `parts_seq`: any other was torn by a write. "
        "At time t from now a part's centre is `center + velocity * t` until it reaches `stop`, where it stays "
        "(the planning contract's `parts`); a standing part has a zero velocity and its centre as `stop`. "
        "Positions are the cell frame's, in mm.",
        "",
        "| `belt_state` | meaning |",
        "|---:|---|",
        *[f"| {c.value} | {c.name.lower()} |" for c in BeltState],
        "",
        "| `part{k}_state` | meaning |",
        "|---:|---|",
        *[f"| {c.value} | {c.name.lower()} |" for c in PartState],
    ]
    return "\n".join(lines) + "\n"
