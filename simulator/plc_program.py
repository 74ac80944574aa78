"""The PLC's production program (`spader plc --task FILE`): a task's moves through the job table, with no HTTP.

As a real cell's PLC runs its production, the emulated one commands the robot through the tag
map's job table (``gateway.tags``): it writes a ``move`` request with the candidate goals the
task's order gives (``simulator.production``: one goal, or with ``"order": "any"`` up to 8 still
pending in the cycle), reads the job-status block until the service reports the job done or
failed (or the task's ``move_timeout`` passes: it goes on with the next, which supersedes it),
dwells, and goes on. A refused request is acknowledged before the next. It starts once the
service answers in the status block and the scenario clock is at the task's ``first_move_at``.

Each job is written to a JSON Lines log as it ends (``JobLine``): what was offered, which goal the
service chose, how it ended and why (the reason codes of docs/tags.md), and how long it spent
waiting or stopped by reason; the last line says the program is done. ``spader cell
--move-source plc`` reads it for its report.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from pymodbus.client import AsyncModbusTcpClient
from pymodbus.exceptions import ModbusException

from gateway import tags
from gateway.blocks import JobRequest, JobStatus
from gateway.tags import JobCommand, JobReason, JobState, MoveSource

from . import start as start_file
from .production import Production
from .task import Task

log = logging.getLogger("spader.plc.program")

POLL = 0.05  # the job-status block is read this often [s]


@dataclass
class JobLine:
    """One job as the PLC's program saw it (wall-clock times [s]); ``state`` done, failed, timed out or cut."""

    seq: int
    offered: list[int]  # the task's goals offered (indexes)
    goal_index: int  # the task's goal it ended at (the service's choice)
    goal: list[float]  # ... its position [m]
    sent: float
    ended: float
    state: str
    reason: str  # the last job_reason, by name
    switches: int
    move_id: int
    waited: dict[str, float] = field(default_factory=dict)  # seconds waiting or stopped, by "state: reason"


async def _status(client: AsyncModbusTcpClient) -> JobStatus | None:
    try:
        r = await client.read_holding_registers(tags.JOB_STATUS_HR, count=tags.JOB_STATUS_COUNT,
                                                device_id=tags.DEVICE_ID)
    except (ModbusException, OSError):
        return None
    return None if r.isError() else JobStatus.from_registers(list(r.registers))


async def _request(client: AsyncModbusTcpClient, request: JobRequest) -> bool:
    try:
        r = await client.write_registers(tags.JOB_HR, request.registers(), device_id=tags.DEVICE_ID)
    except (ModbusException, OSError):
        return False
    return not r.isError()


class Program:
    """The production program: the task, the job sequence, the log."""

    def __init__(self, client: AsyncModbusTcpClient, task: Task, log_path: Path | None,
                 duration: float | None = None) -> None:
        self.client = client
        self.task = task
        self.production = Production(task, most=tags.MAX_JOB_GOALS)
        self.duration = duration if duration is not None else task.duration  # task time after the first move [s]
        self.log_path = log_path
        self.seq = 0
        self.lines: list[JobLine] = []

    async def _send(self, command: JobCommand, goals: list[tuple[float, float, float]] | np.ndarray | None = None,
                    part: int = 0) -> JobStatus:
        """Write the next request and wait until the service has taken it; its first answer."""
        self.seq = (self.seq + 1) & 0xFFFF
        targets = np.array([] if goals is None else goals, dtype=float).reshape(-1, 3)
        request = JobRequest(self.seq, int(command), targets, len(targets), part)
        while not await _request(self.client, request):
            await self._reconnect()
        while True:
            status = await _status(self.client)
            if status is not None and status.taken_seq == self.seq:
                return status
            await asyncio.sleep(POLL / 5)

    async def _follow(self, status: JobStatus, sent: float, timeout: float, end: float | None,
                      stop: asyncio.Event) -> tuple[str, JobStatus, dict[str, float]]:
        """Read the job-status block until the job ends.

        Returns how it ended (done, failed, timed out, cut), its last status, and the seconds it spent
        waiting or stopped, by "state: reason".
        """
        waited: dict[str, float] = {}
        last = time.time()
        while True:
            now = time.time()
            if status.state in (JobState.WAITING, JobState.STOPPED, JobState.PLANNING):
                key = f"{status.state.name.lower()}: {status.reason.name.lower()}"
                waited[key] = waited.get(key, 0.0) + (now - last)
            last = now
            if status.state in (JobState.DONE, JobState.FAILED):
                return status.state.name.lower(), status, waited
            if now - sent > timeout:
                return "timed out", status, waited
            if (end is not None and now >= end) or stop.is_set():
                return "cut", status, waited
            await asyncio.sleep(POLL)
            status = await _status(self.client) or status

    async def _reconnect(self) -> None:
        await asyncio.sleep(POLL)
        if not self.client.connected:
            await self.client.connect()

    async def _wait_for_service(self) -> None:
        """Until the service answers in the status block; the job sequence goes on from the table's."""
        while True:
            if not self.client.connected:
                await self.client.connect()
            status = await _status(self.client)
            if status is not None and status.source is MoveSource.HTTP:
                raise RuntimeError("the service takes its moves from HTTP (SPADER_MOVE_SOURCE=http): the job table "
                                   "would refuse every move; start it with SPADER_MOVE_SOURCE=plc")
            if status is not None and status.source is not MoveSource.UNKNOWN:
                try:
                    r = await self.client.read_holding_registers(tags.JOB_HR, count=1, device_id=tags.DEVICE_ID)
                    self.seq = int(r.registers[0]) if not r.isError() else status.taken_seq
                except (ModbusException, OSError):
                    continue
                return
            await asyncio.sleep(POLL)

    def _write(self, line: dict) -> None:
        if self.log_path is not None:
            with self.log_path.open("a") as f:
                f.write(json.dumps(line) + "\n")

    async def _start_window(self, t0: float | Path | None) -> float | None:
        """Wait for the service and for scenario time ``first_move_at``; the wall time [s] the production ends.

        The jobs log is begun first. ``t0``: the scenario's wall time, or the file it is written to (None: now).
        None back: it runs until stopped.
        """
        if self.log_path is not None:
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            self.log_path.write_text("")
        await self._wait_for_service()
        while isinstance(t0, Path) or t0 is None:
            read = start_file.read(t0) if isinstance(t0, Path) else None
            if read is not None or t0 is None:
                t0 = read if read is not None else time.time()
                break
            await asyncio.sleep(POLL)
        begin = t0 + self.task.first_move_at
        await asyncio.sleep(max(0.0, begin - time.time()))
        return None if self.duration is None else begin + self.duration

    async def run(self, t0: float | Path | None, stop: asyncio.Event) -> list[JobLine]:
        """Run the task from scenario time ``first_move_at`` (``t0`` wall time, or the file it is written to)."""
        end = await self._start_window(t0)
        while not stop.is_set() and (offer := self.production.offer()) is not None and \
                (end is None or time.time() < end):
            line = await self._job(offer, end, stop)
            self.lines.append(line)
            self._write(asdict(line))
            log.info("job %d: %s after %.1f s at goal %d (%s)", line.seq, line.state, line.ended - line.sent,
                     line.goal_index, line.reason)
            if line.state == "cut":
                break
            if line.reason in (JobReason.WRONG_SOURCE.name.lower(), JobReason.INVALID_REQUEST.name.lower(),
                               JobReason.NOT_ACKNOWLEDGED.name.lower()):
                await self._send(JobCommand.ACKNOWLEDGE)
            dwell = self.production.ended(line.goal_index, line.state == "done")
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), dwell)
        self._write({"end": True, "jobs": len(self.lines)})
        return self.lines

    async def _job(self, offer: list[int], end: float | None, stop: asyncio.Event) -> JobLine:
        """One move job: request it, follow its status until it ends."""
        goals = [self.production.goal(i) for i in offer]
        sent = time.time()
        status = await self._send(JobCommand.MOVE, goals)
        outcome, status, waited = await self._follow(status, sent, self.task.move_timeout, end, stop)
        chosen = offer[status.chosen - 1] if 1 <= status.chosen <= len(offer) else offer[0]
        return JobLine(self.seq, offer, chosen, list(self.production.goal(chosen)), sent, time.time(), outcome,
                       status.reason.name.lower(), status.switches, status.move_id, waited)
