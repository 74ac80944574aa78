"""`spader plc`: the PLC emulator and its plant, a pybullet KUKA iiwa.

Every scan (default 10 ms) it reads the setpoint block in one request, applies the
controller's own rules, drives the arm and writes the feedback block in one request:

* communication watchdog: if the service heartbeat has not changed for ``watchdog``
  (default 100 ms) the arm holds in a protective stop with the watchdog bit set, until
  the heartbeat resumes *and* a new command sequence arrives;
* setpoints that are not finite, outside the workspace box or beyond the speed cap are
  rejected: the setpoint-rejected bit and a fault code are set and the arm holds;
* mode 0 holds, 2 is a protective stop (hold), 1 follows the position setpoint by inverse
  kinematics to joint targets;
* a setpoint block is applied once per command sequence.

With ``--scenario`` the operator's ground truth is in the same world as capsules and each
scan records the true minimum distance between every arm link and the human. With ``--task``
the PLC also runs a production: the task's moves through the job table (``simulator.plc_program``).
With ``--belt`` it drives a conveyor (``simulator.conveyor``): the parts ride it as boxes in the
world, the belt stops while the arm is in a protective stop or the watchdog has tripped (the
interlock), and every scan the PLC publishes the belt and its parts in the parts block.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import math
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict
from pymodbus.exceptions import ModbusException

from gateway import tags
from gateway.blocks import Feedback, PartRecord, PartsBlock, SetpointBlock
from gateway.client import EventLoop, Port, loop_factory, tag_client
from gateway.tags import CommandMode, Fault, GripperCommand, GripperStatus, Status
from service.core import ik
from service.core.arm import MAX_POSTURE_RATE

from . import conveyor as conveyor_file
from . import operator as operator_file
from . import start as start_file
from . import task as task_file
from .body import true_body
from .operator import Operator
from .parts_program import PickPlaceProgram
from .plc_program import Program
from .record import RECORD_FLUSH, SPEED_WINDOW, TIME_TOLERANCE
from .scenarios import SCENARIOS
from .world import SUBSTEPS, CellWorld

log = logging.getLogger("spader.plc")

BOX_TOLERANCE = 0.005  # setpoints this far outside the box are still accepted [m]
SPEED_TOLERANCE = 1.02  # setpoint speed accepted up to this share of the cap [-]
# The IK target moves at most this share of the cap: the servo's tracking error stays within the rest, so the
# tool's own speed keeps under the cap (measured over 20 ms, as the report does: at most 0.245 m/s).
SPEED_MARGIN = 0.98  # [-]
# ... and the governor on the measured tool: the IK target lies within this share of the cap times the window of
# where the tool was one window (``record.SPEED_WINDOW``, the report's) before the end of the scan. A tool that lags
# its target (the service's setpoint paused a scan, the arm stood) catches up no faster than the cap (measured
# before: 0.258 m/s over 20 ms in the cell).
SPEED_GOVERNOR = 0.98  # [-]
# The posture the IK holds moves at most this fast on any joint: the service's plans blend theirs at MAX_POSTURE_RATE
# (1 rad/s) at most, and send it every 10 ms; taken a step at a time, the elbow's null-space motion leaked into the
# tool (0.256 m/s over 20 ms with the governor); spread over the scans it does not, and a plan is never lagged.
POSTURE_RATE = 2.0 * MAX_POSTURE_RATE  # [rad/s]
AT_TARGET = 0.002  # tool within this of the setpoint, at rest, is at target [m]
MAX_CATCH_UP = 3  # a late scan advances the physics (and the arm's speed limit) by at most this many periods [-]
START_POLL = 0.02  # until the scenario's start is written, the scan looks for it this often [s]
DISTANCE_SLACK = 0.03  # the true separation is first sought this much beyond the last scan's (world.human_distance) [m]
# The tool this close to the grasp point of the part at the pick station is on its way down to grip it (the descent
# from the hover point, service.control.handling.APPROACH_HEIGHT 0.12 m above, the gripper's fingers reaching about
# the part), and so close to a part it has just placed it is letting go of it and rising: that contact is a grasp or
# a release, not a collision, in the record's true distance to the parts. The service exempts that part then only;
# every other part (the next in the queue is 0.16 m behind) is measured all along [m].
GRIP_ZONE = 0.13


class PlcSettings(BaseSettings):
    """Settings of the PLC emulator (environment prefix ``SPADER_PLC_``)."""

    model_config = SettingsConfigDict(env_prefix="SPADER_PLC_")

    gateway_host: str = "127.0.0.1"
    gateway_port: Port = 5020
    source_address: str = "127.0.0.3"
    scan_period: float = Field(default=0.004, gt=0.0, le=0.1)  # 250 Hz, as KUKA RSI's 4 ms cycle; 0.01 also runs [s]
    watchdog: float = Field(default=0.1, gt=0.0, le=5.0)  # [s]
    # The controller's own limits, set here and not taken from the planner it guards (a test checks they agree).
    box_lo: tuple[float, float, float] = (0.05, 0.05, 0.05)  # workspace box, lower corner [m]
    box_hi: tuple[float, float, float] = (0.55, 0.55, 0.55)  # workspace box, upper corner [m]
    speed_cap: float = Field(default=0.25, gt=0.0, le=1.0)  # ISO 10218-1 reduced speed [m/s]
    start: tuple[float, float, float] = (0.1, 0.1, 0.5)  # tool position at power-up [m]
    scenario: str | None = None
    operator: Path | None = None  # an operator file (instead of a scenario's)
    t0: float | None = None  # wall-clock time [s] at which the scenario clock is 0
    t0_file: Path | None = None  # ... or the file it will be written to once the cell is up (simulator.start)
    record: Path | None = None  # JSON Lines, one row per scan
    task: Path | None = None  # a task file the PLC's production program runs through the job table
    jobs_log: Path | None = None  # ... the log of its jobs (JSON Lines)
    belt: Path | None = None  # a conveyor's layout (JSON, ``simulator.conveyor.BeltLayout``) the PLC drives
    pick_place: bool = False  # with ``belt``: the PLC's program picks each part off it and places it in a slot
    duration: float | None = None  # how long the pick-and-place program runs [s] (None: until stopped)
    gui: bool = False
    event_loop: EventLoop = "uvloop"


@dataclass
class Plc:
    """The emulator's state between scans."""

    settings: PlcSettings
    world: CellWorld
    scan: int = 0
    tripped: bool = True  # at power-up nothing moves until a heartbeat and a command arrive
    trip_seq: int = 0  # a new command sequence (not the power-up 0) is needed to run
    last_hb: int = -1
    last_hb_change: float = field(default_factory=time.monotonic)
    applied_seq: int = -1
    q_hold: np.ndarray | None = None
    target: np.ndarray | None = None
    ik_target: np.ndarray | None = None  # the speed-limited point the arm is driven to [m]
    q_ik: np.ndarray | None = None  # the IK's last solution: the seed of the next [rad]
    held_posture: np.ndarray | None = None  # the posture the IK held last, rate-limited (None: the present joints)
    last_scan: float | None = None  # monotonic time of the last scan [s]
    elapsed: float = 0.0  # since the last scan, as the physics advances it: 1 to MAX_CATCH_UP periods (0: one) [s]
    sim_time: float = 0.0  # the physics' clock [s]
    status: int = 0
    fault: int = 0
    stop: asyncio.Event = field(default_factory=asyncio.Event)  # set by SIGTERM: finish the scan, then end
    # the measured tool at the start of each recent scan, on the physics clock: (sim_time [s], tool [m])
    tool_history: deque[tuple[float, np.ndarray]] = field(default_factory=deque)
    conveyor: conveyor_file.Conveyor | None = None
    parts_seq: int = 0
    gripper_wanted: GripperCommand = GripperCommand.OPEN  # the last command applied (at power-up: open)
    gripper: GripperStatus = GripperStatus(0)


def interlocked(plc: Plc) -> bool:
    """True when the belt must stand: the arm in a protective stop, the watchdog tripped (or never cleared), a fault."""
    return bool(plc.tripped or plc.status & (Status.PROTECTIVE_STOP | Status.WATCHDOG_TRIPPED) or plc.fault)


def apply_gripper(plc: Plc, sp: SetpointBlock) -> None:
    """A change of the gripper command: close grasps the part at the tool (if any), open places the one held.

    Applied while the controller is not tripped; without a conveyor there is nothing to grasp.
    """
    want = sp.gripper
    if want is GripperCommand.KEEP or want is plc.gripper_wanted or plc.tripped or plc.conveyor is None:
        return
    plc.gripper_wanted = want
    tool = plc.world.tool()
    if want is GripperCommand.CLOSE:
        pid = plc.conveyor.grasp(tool)
        plc.gripper = GripperStatus.CLOSED | (GripperStatus.GRASPED if pid is not None else GripperStatus.EMPTY)
        log.info("gripper closed: %s", f"part {pid} grasped" if pid is not None else "nothing to grasp")
    else:
        pid = plc.conveyor.release(tool)
        plc.gripper = GripperStatus(0)
        log.info("gripper open: %s", f"part {pid} placed" if pid is not None else "nothing held")


def carried_id(plc: Plc) -> int | None:
    """The id of the part in the gripper (None: none)."""
    return None if plc.conveyor is None or plc.conveyor.carried is None else plc.conveyor.carried[0]


def parts_block(plc: Plc) -> PartsBlock:
    """The parts block of this scan: the belt and each part on it, as the planner will predict them."""
    conv = plc.conveyor
    assert conv is not None
    plc.parts_seq = (plc.parts_seq + 1) & 0xFFFF
    parts = tuple(PartRecord(p.id, state, p.center, p.size, p.velocity, p.stops_at)
                  for p, state in conv.parts(plc.world.tool()))
    return PartsBlock(plc.parts_seq, conv.state, conv.position, conv.layout.speed, parts)


def build_plc(settings: PlcSettings) -> Plc:
    """The arm placed at the start position, tripped until the service speaks."""
    world = CellWorld.create(settings.scan_period, settings.gui)
    world.reset_tool(np.array(settings.start))
    belt = conveyor_file.Conveyor(conveyor_file.load(settings.belt)) if settings.belt is not None else None
    return Plc(settings, world, q_hold=world.joints(), conveyor=belt)


def check_setpoint(sp: SetpointBlock, settings: PlcSettings) -> Fault:
    """The controller's own validation of a setpoint block, against its own limits."""
    values = [*sp.position, *sp.velocity, *sp.acceleration, sp.speed_override, sp.min_separation,
              sp.protective_separation]
    if not all(math.isfinite(x) for x in values):
        return Fault.SETPOINT_NOT_FINITE
    lo, hi = np.array(settings.box_lo) - BOX_TOLERANCE, np.array(settings.box_hi) + BOX_TOLERANCE
    if np.any(sp.position < lo) or np.any(sp.position > hi):
        return Fault.SETPOINT_OUTSIDE_BOX
    if float(np.linalg.norm(sp.velocity)) > settings.speed_cap * SPEED_TOLERANCE:
        return Fault.SETPOINT_OVER_SPEED
    return Fault.NONE


def governed(plc: Plc, target: np.ndarray) -> np.ndarray:
    """``target`` [m] within ``SPEED_GOVERNOR`` of the cap times the window of where the tool was a window ago.

    The anchor is the latest measured tool at least ``SPEED_WINDOW`` of physics time before the end
    of this scan; none yet (the start): ``target`` as it is.
    """
    end = plc.sim_time + (plc.elapsed or plc.settings.scan_period)
    anchor = None
    for t, p in plc.tool_history:
        if t > end - SPEED_WINDOW + TIME_TOLERANCE:  # the physics clock is a sum of periods: exactly a window back
            break
        anchor = (t, p)
    if anchor is None:
        return target
    reach = SPEED_GOVERNOR * plc.settings.speed_cap * (end - anchor[0])
    d = target - anchor[1]
    n = float(np.linalg.norm(d))
    return target if n <= reach else anchor[1] + d * (reach / n)


def held_posture(plc: Plc, sent: np.ndarray, present: np.ndarray) -> np.ndarray:
    """The posture [rad] the IK holds this scan: the one ``sent`` (all 0: ``present``), at most ``POSTURE_RATE`` on."""
    target = np.asarray(sent, dtype=float) if np.any(sent != 0.0) else np.asarray(present, dtype=float)
    if plc.held_posture is None:
        return target
    step = POSTURE_RATE * (plc.elapsed or plc.settings.scan_period)
    return np.asarray(plc.held_posture + np.clip(target - plc.held_posture, -step, step))


def scan_logic(plc: Plc, sp: SetpointBlock, now: float) -> np.ndarray:
    """One scan of the controller rules; returns the joint targets [rad]."""
    hb, seq, mode = sp.heartbeat, sp.command_seq, sp.mode
    if hb != plc.last_hb:
        plc.last_hb, plc.last_hb_change = hb, now
    w = plc.world
    tool = w.tool()
    plc.tool_history.append((plc.sim_time, tool))
    while len(plc.tool_history) > 2 and plc.tool_history[1][0] <= plc.sim_time - 2 * SPEED_WINDOW:
        plc.tool_history.popleft()
    status = 0
    if now - plc.last_hb_change > plc.settings.watchdog and not plc.tripped:
        plc.tripped, plc.trip_seq = True, seq
        plc.fault = Fault.WATCHDOG
        log.warning("watchdog tripped: heartbeat silent for %.0f ms", (now - plc.last_hb_change) * 1e3)
    if plc.tripped and now - plc.last_hb_change <= plc.settings.watchdog and seq != plc.trip_seq:
        plc.tripped = False
        plc.fault = Fault.NONE
        log.info("watchdog cleared: heartbeat back and new command sequence %d", seq)
    hold = True
    if plc.tripped:
        status |= Status.PROTECTIVE_STOP | Status.WATCHDOG_TRIPPED
    elif mode == CommandMode.PROTECTIVE_STOP:
        status |= Status.PROTECTIVE_STOP
        plc.fault = Fault.COMMANDED_STOP
    elif mode == CommandMode.RUN:
        fault = check_setpoint(sp, plc.settings)
        if fault != Fault.NONE:
            status |= Status.SETPOINT_REJECTED
            plc.fault = fault
        else:
            plc.fault = Fault.NONE
            if seq != plc.applied_seq:
                plc.target = np.array(sp.position)
                plc.applied_seq = seq
            hold = plc.target is None
            status |= Status.RUNNING
    else:
        plc.fault = Fault.NONE
    if hold:
        if plc.q_hold is None:
            plc.q_hold = w.joints()
        plc.ik_target, plc.q_ik, plc.held_posture = None, None, None
        q = plc.q_hold
    else:
        plc.q_hold = None
        # The controller's own speed limit: the IK target moves at most the capped speed over the time since the
        # last scan (``elapsed``, which the physics advances too). Per scan, a late scan would leave the arm behind
        # for good when the setpoint itself moves at the cap (measured: 5 mm, 20 ms of T_r, after a few late scans).
        here = plc.ik_target if plc.ik_target is not None else tool
        step = plc.target - here
        limit = SPEED_MARGIN * plc.settings.speed_cap * (plc.elapsed or plc.settings.scan_period)
        n = float(np.linalg.norm(step))
        plc.ik_target = governed(plc, here + (step * (limit / n) if n > limit else step))
        # The core's IK, the one the service predicts the arm with: the posture it holds comes with the setpoint
        # (all zeros: none given, the present joints are held).
        seed = plc.q_ik if plc.q_ik is not None else w.joints()
        plc.held_posture = held_posture(plc, sp.posture, seed)
        plc.q_ik, _ = ik.solve(plc.ik_target, seed, plc.held_posture)
        q = plc.q_ik
    if plc.target is not None and float(np.linalg.norm(tool - plc.target)) < AT_TARGET:
        status |= Status.AT_TARGET
    plc.status = int(status)
    return q


def feedback(plc: Plc) -> Feedback:
    """The feedback block of this scan."""
    w = plc.world
    return Feedback(plc.scan & 0xFFFF, Status(plc.status), max(plc.applied_seq, 0), int(plc.fault), w.tool(),
                    w.joints(), plc.gripper, carried_id(plc) or 0)


LINK_DOWN = SetpointBlock(CommandMode.HOLD, np.zeros(3))  # what a scan sees when the gateway does not answer


async def run_plc(plc: Plc) -> None:
    """Scan until ``plc.stop``; reconnects to the gateway with backoff, holding the arm meanwhile.

    The record is written row by row as the scans go, so a run that is killed keeps its rows.
    """
    s = plc.settings
    scenario: Operator | None = operator_file.load(s.operator) if s.operator else (
        SCENARIOS[s.scenario] if s.scenario else None)
    client = tag_client(s.gateway_host, s.gateway_port, s.source_address)
    next_t = time.monotonic()
    record = None
    flushed = time.monotonic()
    if s.record is not None:
        s.record.parent.mkdir(parents=True, exist_ok=True)
        record = s.record.open("w")
    last_distance: float | None = None
    t0, t0_seen = s.t0, time.monotonic()
    try:
        while not plc.stop.is_set():
            now = time.monotonic()
            if t0 is None and s.t0_file is not None and now - t0_seen >= START_POLL:
                t0, t0_seen = start_file.read(s.t0_file), now
            sp = None
            try:
                if not client.connected:
                    await client.connect()
                if client.connected:
                    r = await client.read_holding_registers(tags.SETPOINT_HR, count=tags.SETPOINT_COUNT,
                                                            device_id=tags.DEVICE_ID)
                    if not r.isError():
                        sp = SetpointBlock.from_registers(list(r.registers))
            except (ModbusException, OSError) as exc:
                log.warning("gateway link: %s", exc)
            if sp is None:  # link down: the heartbeat cannot be seen, the watchdog decides
                sp = LINK_DOWN.stamped(max(plc.last_hb, 0), 0)
            # the plant keeps real time: a late scan steps the physics (and the arm's speed limit) further
            late = 1.0 if plc.last_scan is None else (now - plc.last_scan) / s.scan_period
            steps = min(max(round(late * SUBSTEPS), SUBSTEPS), MAX_CATCH_UP * SUBSTEPS)
            plc.elapsed, plc.last_scan = steps * s.scan_period / SUBSTEPS, now
            q = scan_logic(plc, sp, now)
            distance = None  # no operator in this world
            if scenario is not None and (t0 is not None or s.t0_file is not None):  # before the start: as at 0
                plc.world.set_human(true_body(scenario.human_at(0.0 if t0 is None else time.time() - t0)))
            plc.world.drive(q, steps)
            plc.sim_time += plc.elapsed
            part_distance = None
            if plc.conveyor is not None:
                apply_gripper(plc, sp)
                plc.conveyor.step(plc.elapsed, not interlocked(plc), plc.world.tool())
                plc.world.set_parts([(p.id, p.center, p.size) for p, _ in plc.conveyor.parts(plc.world.tool())])
                tool = plc.world.tool()
                part_distance = plc.world.parts_distance(carried=carried_id(plc),
                                                         gripping=plc.conveyor.at_grasp(tool, GRIP_ZONE))
            if scenario is not None:
                distance = plc.world.human_distance(near=None if last_distance is None else
                                                    last_distance + DISTANCE_SLACK)
                last_distance = distance
            plc.scan += 1
            fb = feedback(plc)
            if client.connected:
                with contextlib.suppress(ModbusException, OSError):
                    await client.write_registers(tags.FEEDBACK_HR, fb.registers(), device_id=tags.DEVICE_ID)
                    if plc.conveyor is not None:  # in two requests, parts_seq_end (the block's last) written last
                        regs, cut = parts_block(plc).registers(), tags.MAX_REGISTERS_PER_WRITE
                        await client.write_registers(tags.PARTS_HR, regs[:cut], device_id=tags.DEVICE_ID)
                        await client.write_registers(tags.PARTS_HR + cut, regs[cut:], device_id=tags.DEVICE_ID)
            if record is not None:
                record.write(json.dumps({"t": time.time(), "sim_t": plc.sim_time, "scan": plc.scan,
                                    "status": plc.status, "fault": int(plc.fault),
                                    "tool": fb.tool.tolist(), "joints": [round(float(v), 6) for v in fb.joints],
                                    "setpoint": sp.position.tolist(),
                                    "setpoint_v": sp.velocity.tolist(), "setpoint_a": sp.acceleration.tolist(),
                                    "posture": [round(float(v), 6) for v in (
                                        plc.held_posture if plc.held_posture is not None else np.zeros(7))],
                                    "separation": sp.min_separation, "s_p": sp.protective_separation,
                                    "override": sp.speed_override, "mode": int(sp.mode),
                                    "human_distance": distance, "lateness": max(now - next_t, 0.0),
                                    **({"part_distance": part_distance, "belt": int(plc.conveyor.state),
                                        "parts": [[p.id, int(s), *np.round(p.center, 5).tolist()]
                                                  for p, s in plc.conveyor.parts(fb.tool)]}
                                       if plc.conveyor is not None else {}),
                                    "busy": time.monotonic() - now}) + "\n")
                if now - flushed >= RECORD_FLUSH:  # a crash loses at most this much of the record
                    record.flush()
                    flushed = now
            next_t += s.scan_period
            if next_t < time.monotonic() - s.scan_period:  # scans missed: do not run them back to back
                next_t = time.monotonic()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(plc.stop.wait(), max(0.0, next_t - time.monotonic()))
    finally:
        client.close()
        if record is not None:
            record.close()


async def run_program(settings: PlcSettings, task: task_file.Task | None, stop: asyncio.Event) -> list:
    """The PLC's production program (``simulator.plc_program``) on a connection of its own, until done or ``stop``.

    Without a task, the pick-and-place program of the belt's layout (``simulator.parts_program``).
    """
    client = tag_client(settings.gateway_host, settings.gateway_port, settings.source_address)
    try:
        if task is None:
            assert settings.belt is not None
            program: Program = PickPlaceProgram(client, conveyor_file.load(settings.belt), settings.jobs_log,
                                                settings.duration)
        else:
            program = Program(client, task, settings.jobs_log)
        return await program.run(settings.t0 if settings.t0 is not None else settings.t0_file, stop)
    finally:
        client.close()


def _program_ended(task: asyncio.Task) -> None:
    """The production program ended: say how (the scan goes on, the arm held by the service)."""
    if not task.cancelled() and task.exception() is not None:
        log.error("the production program stopped: %s", task.exception())
    elif not task.cancelled():
        log.info("the production program is done: %d jobs", len(task.result()))


def guard_of(layout_file: Path) -> dict:
    """The PLC's guard settings (box, speed cap) from a layout file's own ``[plc]`` section.

    Never the workspace the planner plans in: a guard does not read the field it guards (the
    layout checks that the two agree). ``ValueError`` naming the problem when it has no such section.
    """
    from service.layout import load as load_layout

    layout = load_layout(layout_file)
    if layout.plc is None:
        raise ValueError(f"--cell {layout_file}: it has no [plc] section; the PLC's guard limits are its own settings")
    return {"box_lo": layout.plc.box_lower, "box_hi": layout.plc.box_upper, "speed_cap": layout.plc.speed_cap}


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``spader plc``."""
    p = argparse.ArgumentParser(prog="spader plc", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--gateway-port", type=int)
    p.add_argument("--scenario", choices=sorted(SCENARIOS))
    p.add_argument("--operator", type=Path, help="the operator of this file in the world instead (.jsonl, .csv, .bvh)")
    p.add_argument("--t0", type=float, help="wall-clock time of scenario time 0 [s since the epoch]")
    p.add_argument("--t0-file", type=Path, help="... or the file the task runner writes it to once the cell is up")
    p.add_argument("--start", help="tool position at power-up, x,y,z [m]")
    p.add_argument("--record", type=Path, help="the flight record: one JSON line per scan, written as the scans go "
                   "and flushed every second (schema: docs/record.md)")
    p.add_argument("--task", type=Path, help="run this task file's production through the job table (no HTTP)")
    p.add_argument("--jobs-log", type=Path, help="with --task: the log of its jobs, one JSON line per job")
    p.add_argument("--belt", type=Path, help="drive the conveyor of this layout file (JSON) and publish its parts")
    p.add_argument("--pick-place", action="store_true", help="with --belt: pick each part off the belt and place it "
                   "in the layout's slots, through the job table")
    p.add_argument("--duration", type=float, help="with --pick-place: how long the program runs [s]")
    p.add_argument("--gui", action="store_true")
    p.add_argument("--cell", type=Path, help="the cell's layout file: the guard's box and speed cap from its [plc] "
                   "section (docs/layout.md)")
    a = p.parse_args(argv)
    from service.layout import load as load_layout

    over: dict = {}
    if a.cell is not None:
        try:
            over.update(guard_of(a.cell))
        except ValueError as exc:
            p.error(str(exc))
    for key in ("gateway_port", "scenario", "operator", "t0", "t0_file", "record", "task", "jobs_log", "belt",
                "duration"):
        if getattr(a, key) is not None:
            over[key] = getattr(a, key)
    if a.start:
        over["start"] = tuple(float(v) for v in a.start.split(","))
    if a.scenario and not a.start:
        over["start"] = SCENARIOS[a.scenario].start
    if a.gui:
        over["gui"] = True
    if a.pick_place:
        if a.belt is None or a.task is not None:
            p.error("--pick-place: needs --belt, and no --task")
        over["pick_place"] = True
    settings = PlcSettings(**over)
    try:
        # the task's goals in the cell's own box (the layout's workspace, which its [plc] guard agrees with)
        layout = load_layout(a.cell) if a.cell is not None else None
        production = task_file.load(settings.task, layout) if settings.task is not None else None
        if settings.belt is not None:
            conveyor_file.load(settings.belt)
    except (task_file.TaskFileError, conveyor_file.BeltFileError) as exc:
        p.error(str(exc))
    plc = build_plc(settings)
    loop = loop_factory(plc.settings.event_loop)()
    task = loop.create_task(run_plc(plc), name="plc-scan")
    if production is not None or settings.pick_place:
        run = loop.create_task(run_program(settings, production, plc.stop), name="plc-program")
        run.add_done_callback(_program_ended)
    import signal

    loop.add_signal_handler(signal.SIGTERM, plc.stop.set)
    with contextlib.suppress(asyncio.CancelledError, KeyboardInterrupt):
        loop.run_until_complete(task)
    loop.close()
    plc.world.close()
    return 0
