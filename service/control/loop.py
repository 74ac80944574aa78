"""The control task: read, tick, write, wait; the reaction between ticks; and the health of the task.

Every ``tick_period`` it reads the feedback block (and the PLC's job block: every tick in PLC job
mode, every ``HTTP_MODE_JOB_TICKS`` in HTTP mode, where it only refuses), hands a new job request
to the job table, runs the controller's tick with the outcomes of finished plans, starts the plan
the tick asks for, hands the setpoint block to the link's coalescing writer and writes the
job-status block when it changed (and every ``STATUS_REFRESH``). Between ticks, whatever changes
what the arm may do (a human update, a move, an operator stop, a finished plan) calls ``react``: a tick at once on the
last feedback, its block submitted before the caller goes on, so a new separation, stop or
trajectory reaches the wire without waiting for the next period (the periodic tick stays as
the floor and the heartbeat).
"""

from __future__ import annotations

import asyncio
import logging
import time

from gateway.blocks import Feedback, JobStatus, PartsBlock

from ..metrics import METRICS
from .clock import Clock
from .controller import Controller, TickInputs
from .jobs import JobTable
from .plc_link import PlcLink
from .replanner import Replanner

log = logging.getLogger("spader.loop")

HEALTH_STALE_TICKS = 25  # /healthz fails when the last tick is older than this many periods [-]
HTTP_MODE_JOB_TICKS = 5  # in HTTP mode the job block is read every this many ticks (to refuse its moves) [-]
STATUS_REFRESH = 0.5  # the job-status block is written at least this often, changed or not [s]


def _raise_if_cancelled() -> None:
    """Raise ``CancelledError`` if this task was cancelled, even when what it awaited swallowed the cancellation.

    With the link down, pymodbus's ``connect`` is an ``asyncio.wait_for`` whose refused connection and a
    cancellation can land together; Python 3.11's ``wait_for`` then raises the refusal, which the library
    turns into ``False``, and the cancellation is lost (121 of 300 cancels of a task reading a dead link, by
    hand). The control task would then tick on, and the service's shutdown wait for it forever.
    """
    task = asyncio.current_task()
    if task is not None and task.cancelling():
        raise asyncio.CancelledError


class ControlLoop:
    """The controller driven in real time over the PLC link, with its replanner."""

    def __init__(self, controller: Controller, link: PlcLink, replanner: Replanner, clock: Clock) -> None:
        self.controller = controller
        self.link = link
        self.replanner = replanner
        self.clock = clock
        self.period = controller.settings.tick_period
        self.task: asyncio.Task[None] | None = None
        self._feedback: Feedback | None = None
        self._parts: PartsBlock | None = None  # the parts block read this period, for its tick only
        self.jobs = JobTable(controller)
        self._status: JobStatus | None = None  # the job-status block last written, and when (monotonic [s])
        self._status_at = -float("inf")
        self._ticks = 0
        # how the loop's thread and the planner are scheduled, as in effect (``control.scheduling``), with any refusal
        self.scheduling: dict[str, str] = {}
        link.on_written = self._written

    def _written(self, waited: float, took: float) -> None:
        self.controller.latency.record_stage("queued", waited)
        self.controller.latency.record_stage("write", took)

    def start(self) -> asyncio.Task[None]:
        """Run the loop as the named task ``control-loop``."""
        self.task = asyncio.get_running_loop().create_task(self.run(), name="control-loop")
        self.task.add_done_callback(self._died)
        return self.task

    @staticmethod
    def _died(task: asyncio.Task[None]) -> None:
        if not task.cancelled() and task.exception() is not None:
            log.critical("the control task died: %r; the PLC watchdog stops the arm, /healthz answers 503",
                         task.exception())

    def health(self) -> str | None:
        """Why the control task is not healthy (dead, or its last tick is stale), or None."""
        if self.task is None or self.task.done():
            exc = None if self.task is None or self.task.cancelled() else self.task.exception()
            return f"the control task is not running{f': {exc!r}' if exc else ''}"
        last = self.controller.last_tick
        if last is None or self.clock.now().mono - last > HEALTH_STALE_TICKS * self.period:
            return "the control task has not ticked for a while"
        return None

    def react(self) -> None:
        """A tick now, on the last feedback read; its block goes to the writer at once.

        A tick that raises here is a controller fault like one in the task: the task is
        cancelled (the heartbeat stops, the PLC's watchdog stops the arm, /healthz says why).
        """
        if self.task is None or self.task.done():
            return
        try:
            self._tick(None, 0, read=False)
        except Exception:
            log.exception("the controller failed between ticks")
            self.task.cancel()
            raise

    async def _write_status(self) -> None:
        """The job-status block, when it changed or ``STATUS_REFRESH`` has passed (once the job table was read)."""
        if self.jobs.taken_seq is None:
            return
        status = self.jobs.status()
        now = self.clock.now().mono
        if status == self._status and now - self._status_at < STATUS_REFRESH:
            return
        if await self.link.write_status(status):
            self._status, self._status_at = status, now

    def _tick(self, lateness: float | None, missed: int, read: bool = True) -> None:
        c = self.controller
        t0 = time.perf_counter()
        out = c.tick(self.clock.now(), TickInputs(self._feedback, self.link.connected, read, self.replanner.take(),
                                                  lateness, missed, self._parts if read else None))
        if out.setpoint is not None:
            self.link.submit(out.setpoint)
            METRICS.separation.set(min(out.setpoint.min_separation, 10.0))
            METRICS.protective_separation.set(out.setpoint.protective_separation)
            METRICS.speed_override.set(out.setpoint.speed_override)
            METRICS.heartbeat.set(self.link.heartbeat)
        if out.plan is not None:
            self.replanner.submit(out.plan)
        c.latency.record_stage("tick", time.perf_counter() - t0)

    async def run(self) -> None:
        """Read and tick every period until cancelled; a missed period is skipped, not caught up."""
        next_t = self.clock.now().mono
        missed = 0
        try:
            while True:
                late = max(0.0, self.clock.now().mono - next_t)
                METRICS.tick_lateness.observe(late)
                METRICS.ticks.inc()
                self._feedback = await self.link.read()
                self._parts = None
                if self._feedback is not None and self.controller.settings.parts:
                    self._parts = await self.link.read_parts()
                    _raise_if_cancelled()
                _raise_if_cancelled()
                self._ticks += 1
                plc_mode = self.controller.settings.move_source == "plc"
                if self._feedback is not None and (plc_mode or self._ticks % HTTP_MODE_JOB_TICKS == 0):
                    request = await self.link.read_jobs()
                    _raise_if_cancelled()
                    if request is not None:
                        self.jobs.take(request, self.clock.now())
                self._tick(late, missed)
                await self._write_status()
                next_t += self.period
                now = self.clock.now().mono
                missed = 0
                if next_t < now - self.period:
                    missed = int((now - next_t) / self.period)
                    next_t = now
                await asyncio.sleep(max(0.0, next_t - self.clock.now().mono))
        finally:
            self.link.close()
