"""The control task ends when it is cancelled, whatever the link it reads swallows (a real PlcLink, a dead port)."""

import asyncio
import random

from service.control import Controller, ControlLoop, PlcLink
from service.control.clock import SystemClock
from service.control.replanner import Replanner, auto_planner
from service.settings import Settings

from ...helpers import free_port


def _loop(link: PlcLink) -> ControlLoop:
    settings = Settings(model=None, tick_period=0.001)
    return ControlLoop(Controller(settings), link, Replanner(auto_planner(None)), SystemClock())


def test_a_cancelled_control_task_ends_even_when_the_link_read_swallowed_the_cancellation():
    # what pymodbus's connect does when a refusal and the cancel land together (Python 3.11's wait_for)
    class Swallowing(PlcLink):
        swallowed = read_after = False

        async def read(self):  # noqa: ANN202
            if self.swallowed:  # the task missed its cancellation and read on (ended here, so the test ends)
                self.read_after = True
                raise asyncio.CancelledError
            try:
                await asyncio.sleep(10.0)
            except asyncio.CancelledError:
                self.swallowed = True
            return None

    async def run() -> bool:
        link = Swallowing("127.0.0.1", free_port(), None)
        task = _loop(link).start()
        await asyncio.sleep(0.05)  # in its read
        task.cancel()
        done, _ = await asyncio.wait({task}, timeout=2.0)
        return task in done and task.cancelled() and link.swallowed and not link.read_after

    assert asyncio.run(run())


async def _cancelled() -> None:
    raise asyncio.CancelledError


def test_a_control_task_reading_a_dead_gateway_ends_at_every_cancel():
    # the real link to a port nobody listens on: each read tries to connect and is refused
    async def run() -> int:
        rng, hung = random.Random(3), 0
        for _ in range(40):
            loop = _loop(PlcLink("127.0.0.1", free_port(), None))
            task = loop.start()
            await asyncio.sleep(rng.uniform(0.0, 0.01))
            task.cancel()
            done, _ = await asyncio.wait({task}, timeout=1.0)
            hung += task not in done
            if not task.done():  # a swallowed cancel: end the task another way, so the test itself ends
                loop.link.read = _cancelled  # type: ignore[method-assign]
                await asyncio.wait({task}, timeout=1.0)
        return hung

    assert asyncio.run(run()) == 0
