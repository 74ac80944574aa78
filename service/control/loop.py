"""The control task: read, tick, write, wait; the reaction between ticks; and the health of the task.

Every ``tick_period`` it reads the feedback block, runs the controller's tick with the
outcomes of finished plans, starts the plan the tick asks for and hands the setpoint block to
the link's coalescing writer. Between ticks, whatever changes what the arm may do (a human
update, a move, an operator stop, a finished plan) calls ``react``: a tick at once on the
last feedback, its block submitted before the caller goes on, so a new separation, stop or
trajectory reaches the wire without waiting for the next period (the periodic tick stays as
the floor and the heartbeat).
"""

from __future__ import annotations

import asyncio
import logging
import time

from gateway.blocks import Feedback

from ..metrics import METRICS
from .clock import Clock
from .controller import Controller, TickInputs
from .plc_link import PlcLink
from .replanner import Replanner

log = logging.getLogger("spader.loop")

HEALTH_STALE_TICKS = 25  # /healthz fails when the last tick is older than this many periods [-]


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

    def _tick(self, lateness: float | None, missed: int, read: bool = True) -> None:
        c = self.controller
        t0 = time.perf_counter()
        out = c.tick(self.clock.now(), TickInputs(self._feedback, self.link.connected, read, self.replanner.take(),
                                                  lateness, missed))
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
                _raise_if_cancelled()
                self._tick(late, missed)
                next_t += self.period
                now = self.clock.now().mono
                missed = 0
                if next_t < now - self.period:
                    missed = int((now - next_t) / self.period)
                    next_t = now
                await asyncio.sleep(max(0.0, next_t - self.clock.now().mono))
        finally:
            self.link.close()
