"""The PLC's pick-and-place program (`spader plc --belt FILE --pick-place`): parts off the belt into the slots.

The FMS's production: the belt brings parts to the pick station (``simulator.conveyor``); each
time one stands there, the program writes a ``pick`` job for it to the job table, follows the
job-status block until the service reports it done or failed, then a ``place`` job offering the
layout's free slots (the service chooses among them, ``core.choice``), and so on. A failed job is
acknowledged and the part tried again. A slot is free again once its part has been taken away
(the layout's ``placed_kept``). Each job is a line of the jobs log (``plc_program.JobLine``), as
the move program's are, with the part's id; ``spader cell`` reads it for the parts per minute.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
from pymodbus.client import AsyncModbusTcpClient
from pymodbus.exceptions import ModbusException

from gateway import tags
from gateway.blocks import Feedback, PartsBlock
from gateway.tags import JobCommand, JobReason, PartState

from .conveyor import BeltLayout
from .plc_program import POLL, JobLine, Program
from .task import Task

log = logging.getLogger("spader.plc.parts")

JOB_TIMEOUT = 30.0  # a job not done by then is cancelled [s]
RETRY_AFTER = 1.0  # after a failed job, the program waits this long before the next [s]


async def held_part(client: AsyncModbusTcpClient) -> int | None:
    """The id of the part the gripper holds, from the feedback (0: none; None: no answer)."""
    try:
        r = await client.read_input_registers(tags.FEEDBACK_IR, count=tags.FEEDBACK_COUNT, device_id=tags.DEVICE_ID)
    except (ModbusException, OSError):
        return None
    return None if r.isError() else Feedback.from_registers(list(r.registers)).gripper_part


async def read_parts(client: AsyncModbusTcpClient) -> PartsBlock | None:
    """The parts block, whole (None: no answer, or torn twice)."""
    for _ in range(2):
        regs: list[int] = []
        try:
            while len(regs) < tags.PARTS_COUNT:
                n = min(tags.MAX_REGISTERS_PER_READ, tags.PARTS_COUNT - len(regs))
                r = await client.read_holding_registers(tags.PARTS_HR + len(regs), count=n, device_id=tags.DEVICE_ID)
                if r.isError():
                    return None
                regs += list(r.registers)
        except (ModbusException, OSError):
            return None
        block = PartsBlock.from_registers(regs)
        if block.whole:
            return block
    return None


class PickPlaceProgram(Program):
    """Pick each part that stands at the pick station, place it in a free slot; the jobs log as the move program's."""

    def __init__(self, client: AsyncModbusTcpClient, layout: BeltLayout, log_path: Path | None,
                 duration: float | None = None, first_move_at: float = 0.5) -> None:
        slots = [list(s) for s in layout.slots] or [list(layout.pick)]
        task = Task.model_validate({"start": slots[0], "goals": slots, "first_move_at": first_move_at,
                                    "move_timeout": JOB_TIMEOUT, "repeats": None, "duration": duration or 86400.0})
        super().__init__(client, task, log_path, duration)
        self.layout = layout
        self.slots = np.array(layout.slots, dtype=float).reshape(-1, 3)
        self.filled: dict[int, float] = {}  # slot -> when its part was placed (wall clock [s])
        self.parts_done = 0

    def _free_slots(self) -> list[int]:
        now = time.time()
        self.filled = {k: t for k, t in self.filled.items() if now - t < self.layout.placed_kept}
        return [k for k in range(len(self.slots)) if k not in self.filled]

    async def _handling_job(self, command: JobCommand, part: int, offer: list[int] | None, end: float | None,
                            stop: asyncio.Event) -> JobLine:
        """One pick or place job: request it, follow its status until it ends (as ``Program._job``)."""
        sent = time.time()
        status = await self._send(command, self.slots[offer] if offer else None, part)
        outcome, status, waited = await self._follow(status, sent, JOB_TIMEOUT, end, stop)
        chosen = (offer[status.chosen - 1] if offer and 1 <= status.chosen <= len(offer) else
                  (offer[0] if offer else -1))
        goal = self.slots[chosen].tolist() if chosen >= 0 else list(self.layout.pick)  # a pick: at the station
        return JobLine(self.seq, offer or [], chosen, goal, sent, time.time(), outcome, status.reason.name.lower(),
                       status.switches, status.move_id, waited)

    async def run(self, t0: float | Path | None, stop: asyncio.Event) -> list[JobLine]:
        """Pick and place from scenario time ``first_move_at`` until ``duration`` or ``stop``."""
        end = await self._start_window(t0)
        while not stop.is_set() and (end is None or time.time() < end):
            holding = await held_part(self.client)
            if holding:  # a part in the gripper (a pick that ended late): put it down first
                if not await self._place(holding, end, stop):
                    break
                continue
            block = await read_parts(self.client)
            ready = [p for p in (block.parts if block is not None else ()) if p.state is PartState.AT_PICK]
            free = self._free_slots()
            if not ready or not free:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(stop.wait(), POLL)
                continue
            part = ready[0].id
            pick = await self._handling_job(JobCommand.PICK, part, None, end, stop)
            self._log(pick, "pick", part)
            if pick.state == "cut":
                break
            if pick.state != "done":
                await self._after_failure(pick, stop)
                continue
            if not await self._place(part, end, stop):
                break
        self._write({"end": True, "jobs": len(self.lines), "parts": self.parts_done})
        return self.lines

    async def _place(self, part: int, end: float | None, stop: asyncio.Event) -> bool:
        """Place ``part`` in a free slot (waiting for one); False when the run was cut."""
        while not (free := self._free_slots()):
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), POLL)
            if stop.is_set() or (end is not None and time.time() >= end):
                return False
        place = await self._handling_job(JobCommand.PLACE, part, free, end, stop)
        self._log(place, "place", part)
        if place.state == "done":
            self.filled[place.goal_index] = time.time()
            self.parts_done += 1
        elif place.state == "cut":
            return False
        else:
            await self._after_failure(place, stop)
        return True

    async def _after_failure(self, line: JobLine, stop: asyncio.Event) -> None:
        """A job that failed or timed out: cancelled if it runs on, acknowledged, and a pause before the next."""
        if line.state == "timed out":
            await self._send(JobCommand.CANCEL)
        if line.reason not in (JobReason.NONE.name.lower(), JobReason.CANCELLED.name.lower(),
                               JobReason.SUPERSEDED.name.lower()) or line.state == "timed out":
            await self._send(JobCommand.ACKNOWLEDGE)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), RETRY_AFTER)

    def _log(self, line: JobLine, kind: str, part: int) -> None:
        self.lines.append(line)
        self._write({**asdict(line), "kind": kind, "part": part})
        log.info("%s job %d (part %d): %s after %.1f s (%s)", kind, line.seq, part, line.state,
                 line.ended - line.sent, line.reason)


def jobs_summary(path: Path) -> dict[str, float]:
    """Parts placed and jobs by kind and outcome from a pick-and-place jobs log."""
    rows = [json.loads(s) for s in Path(path).read_text().splitlines() if s.strip()]
    jobs = [r for r in rows if "kind" in r]
    out: dict[str, float] = {"parts_placed": sum(1 for r in jobs if r["kind"] == "place" and r["state"] == "done")}
    for r in jobs:
        key = f"{r['kind']}_{r['state'].replace(' ', '_')}"
        out[key] = out.get(key, 0) + 1
    return out
