"""The service's side of the Modbus link: read the feedback and job blocks, write the setpoint and job-status blocks.

One connection, one request at a time on it (pymodbus 3.16 drops pipelined requests). Every
write advances the heartbeat; the command sequence advances when the position setpoint
changes, so the PLC applies a block once. ``submit`` coalesces: one write in flight, and the
latest block submitted meanwhile is the next written (older ones are dropped). A lost request
marks the link down; the client reconnects with backoff (``gateway.client``).
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable

import numpy as np
from pymodbus.exceptions import ModbusException

from gateway import tags
from gateway.blocks import Feedback, JobRequest, JobStatus, PartsBlock, SetpointBlock
from gateway.client import tag_client

log = logging.getLogger("spader.plc_link")


class PlcLink:
    """The Modbus client towards the gateway, the heartbeat and the command sequence."""

    def __init__(self, host: str, port: int, source_address: str | None) -> None:
        self.client = tag_client(host, port, source_address)
        self.connected = False
        self.heartbeat = 0
        self.command_seq = 0
        self._last_position: np.ndarray | None = None
        self._lock = asyncio.Lock()
        self._latest: SetpointBlock | None = None
        self._writer: asyncio.Task[None] | None = None
        self._submitted = 0.0
        # told how long each written block waited for the link and how long its write took [s]
        self.on_written: Callable[[float, float], None] | None = None

    def submit(self, block: SetpointBlock) -> None:
        """Write ``block`` as soon as the link is free; a block submitted before it was written is replaced."""
        self._latest = block
        self._submitted = time.perf_counter()
        if self._writer is None or self._writer.done():
            self._writer = asyncio.get_running_loop().create_task(self._flush(), name="setpoint-writer")

    async def _flush(self) -> None:
        while self._latest is not None:
            block, self._latest, submitted = self._latest, None, self._submitted
            t0 = time.perf_counter()
            if await self.write(block) and self.on_written is not None:
                self.on_written(t0 - submitted, time.perf_counter() - t0)

    async def read(self) -> Feedback | None:
        """The feedback block now, or None when the gateway does not answer."""
        async with self._lock:
            try:
                if not self.client.connected:
                    await self.client.connect()
                if self.client.connected:
                    r = await self.client.read_input_registers(tags.FEEDBACK_IR, count=tags.FEEDBACK_COUNT,
                                                               device_id=tags.DEVICE_ID)
                    if not r.isError():
                        self.connected = True
                        return Feedback.from_registers(list(r.registers))
                self._lost(None)
            except (ModbusException, OSError) as exc:
                self._lost(exc)
            return None

    async def read_jobs(self) -> JobRequest | None:
        """The PLC's job block now, or None when the gateway does not answer (the link's state is the feedback's)."""
        async with self._lock:
            if not self.client.connected:
                return None
            try:
                r = await self.client.read_holding_registers(tags.JOB_HR, count=tags.JOB_COUNT,
                                                             device_id=tags.DEVICE_ID)
                return None if r.isError() else JobRequest.from_registers(list(r.registers))
            except (ModbusException, OSError) as exc:
                self._lost(exc)
                return None

    async def read_parts(self) -> PartsBlock | None:
        """The PLC's parts block now, in as few requests as Modbus allows (None: no answer; ``whole`` False: torn)."""
        async with self._lock:
            if not self.client.connected:
                return None
            try:
                regs: list[int] = []
                while len(regs) < tags.PARTS_COUNT:
                    n = min(tags.MAX_REGISTERS_PER_READ, tags.PARTS_COUNT - len(regs))
                    r = await self.client.read_holding_registers(tags.PARTS_HR + len(regs), count=n,
                                                                 device_id=tags.DEVICE_ID)
                    if r.isError():
                        return None
                    regs += list(r.registers)
                return PartsBlock.from_registers(regs)
            except (ModbusException, OSError) as exc:
                self._lost(exc)
                return None

    async def write_status(self, status: JobStatus) -> bool:
        """Write the job-status block; False if it was not written."""
        async with self._lock:
            if not self.client.connected:
                return False
            try:
                r = await self.client.write_registers(tags.JOB_STATUS_HR, status.registers(),
                                                      device_id=tags.DEVICE_ID)
                if r.isError():
                    log.warning("the gateway refused the job-status block: %s", r)
                    return False
                return True
            except (ModbusException, OSError) as exc:
                self._lost(exc)
                return False

    async def write(self, block: SetpointBlock) -> bool:
        """Write ``block`` with the next heartbeat (and sequence, if the position changed); False if lost."""
        async with self._lock:
            if not self.client.connected:
                return False
            if self._last_position is None or not np.array_equal(self._last_position, block.position):
                self.command_seq = (self.command_seq + 1) & 0xFFFF
                self._last_position = np.array(block.position)
            self.heartbeat = (self.heartbeat + 1) & 0xFFFF
            try:
                r = await self.client.write_registers(tags.SETPOINT_HR, block.stamped(self.heartbeat, self.command_seq)
                                                      .registers(), device_id=tags.DEVICE_ID)
                if r.isError():
                    log.warning("the gateway refused the setpoint block: %s", r)
                    return False
                return True
            except (ModbusException, OSError) as exc:
                self._lost(exc)
                return False

    def _lost(self, exc: Exception | None) -> None:
        if self.connected and exc is not None:
            log.warning("controller link lost: %s", exc)
        self.connected = False

    def close(self) -> None:
        """Close the connection (a write in flight is dropped)."""
        if self._writer is not None:
            self._writer.cancel()
        self.client.close()
