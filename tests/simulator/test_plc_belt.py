"""The PLC drives the conveyor: parts ride as published, the interlock stops the belt (real processes, mbpoll)."""

import asyncio
import shutil
import subprocess
import time

import numpy as np
import pytest
from pymodbus.client import AsyncModbusTcpClient

from gateway import codec, tags
from gateway.blocks import Feedback, PartsBlock
from gateway.tags import BeltState, GripperCommand, GripperStatus, PartState
from simulator.conveyor import BeltLayout, dump

from ..helpers import free_port, spader_process
from .test_plc import _sp

pytestmark = pytest.mark.slow  # real processes and sockets

BELT = BeltLayout(entry=(0.05, 0.45, 0.08), pick=(0.45, 0.45, 0.08), speed=0.2, period=0.5, spacing=0.07,
                  capacity=4)


async def _parts(client) -> PartsBlock:
    """The parts block, read as the service will: two requests, again while a write tore it."""
    for _ in range(50):
        regs: list[int] = []
        while len(regs) < tags.PARTS_COUNT:
            n = min(tags.MAX_REGISTERS_PER_READ, tags.PARTS_COUNT - len(regs))
            r = await client.read_holding_registers(tags.PARTS_HR + len(regs), count=n, device_id=1)
            assert not r.isError(), r
            regs += r.registers
        block = PartsBlock.from_registers(regs)
        if block.whole:
            return block
    raise AssertionError("every read of the parts block was torn")


def test_the_belt_runs_only_while_the_plc_runs_and_its_parts_move_as_published(tmp_path):
    belt = tmp_path / "belt.json"
    dump(BELT, belt)
    port = free_port()
    with spader_process("gateway", "--port", str(port), port=port), \
            spader_process("plc", "--gateway-port", str(port), "--start", "0.3,0.2,0.35", "--belt", str(belt)):
        async def scenario():
            svc = AsyncModbusTcpClient("127.0.0.1", port=port, source_address=("127.0.0.2", 0), retries=0)
            assert await svc.connect()
            try:
                deadline = time.monotonic() + 20
                while (block := await _parts(svc)).seq < 5 and time.monotonic() < deadline:
                    await asyncio.sleep(0.05)
                # knowing nothing of the service, the PLC holds the arm: the belt does not start
                assert block.belt_state is BeltState.STOPPED and not block.parts
                hb = 0

                async def service_alive(seconds: float) -> None:
                    nonlocal hb
                    for _ in range(round(seconds / 0.01)):
                        hb += 1
                        await svc.write_registers(0, codec.encode_setpoints(_sp(heartbeat=hb, command_seq=3,
                                                                                command_mode=0)), device_id=1)
                        await asyncio.sleep(0.01)

                await service_alive(1.2)
                running = await _parts(svc)
                assert running.belt_state is BeltState.RUNNING and running.parts
                riding = [p for p in running.parts if p.state is PartState.ON_BELT]
                assert riding, running.parts
                part = riding[-1]
                np.testing.assert_allclose(part.velocity, [BELT.speed, 0.0, 0.0], atol=1e-6)
                np.testing.assert_allclose(part.stop[1:], BELT.pick[1:], atol=1e-6)
                t0 = time.monotonic()
                await service_alive(0.3)
                later = next(p for p in (await _parts(svc)).parts if p.id == part.id)
                dt = time.monotonic() - t0
                predicted = min(part.center[0] + BELT.speed * dt, part.stop[0])
                assert abs(later.center[0] - predicted) < BELT.speed * 0.06  # within 60 ms of the prediction
                # the service falls silent: the watchdog trips, the interlock stops the belt where it is
                await asyncio.sleep(0.4)
                stopped = await _parts(svc)
                assert stopped.belt_state is BeltState.INTERLOCKED
                assert all(not np.any(p.velocity) for p in stopped.parts)
                await asyncio.sleep(0.5)
                still = await _parts(svc)
                assert [p.id for p in still.parts] == [p.id for p in stopped.parts]
                for a, b in zip(still.parts, stopped.parts, strict=True):
                    np.testing.assert_allclose(a.center, b.center, atol=1e-7)
                assert still.belt_position == stopped.belt_position
            finally:
                svc.close()

        asyncio.run(scenario())
        if shutil.which("mbpoll"):  # a third-party master reads the parts block's header: the belt interlocked
            out = subprocess.run(["mbpoll", "-m", "tcp", "-p", str(port), "-0", "-1", "-a", "1", "-t", "4", "-r",
                                  str(tags.PARTS_HR), "-c", "7", "127.0.0.1"], capture_output=True, text=True,
                                 timeout=20).stdout
            assert f"[{tags.PARTS_HR + 1}]: \t{int(BeltState.INTERLOCKED)}" in out, out


def test_the_gripper_grasps_the_part_at_the_pick_station_and_places_it_and_the_feedback_says_so(tmp_path):
    belt = tmp_path / "belt.json"
    dump(BELT, belt)
    top = np.array(BELT.pick) + np.array([0.0, 0.0, BELT.part_size[2] / 2])  # the grasp point at the pick station
    port = free_port()
    with spader_process("gateway", "--port", str(port), port=port), \
            spader_process("plc", "--gateway-port", str(port), "--start", ",".join(map(str, top)), "--belt",
                           str(belt)):
        async def scenario():
            svc = AsyncModbusTcpClient("127.0.0.1", port=port, source_address=("127.0.0.2", 0), retries=0)
            assert await svc.connect()
            hb = 0

            async def command(seconds: float, gripper: GripperCommand, mode: int = 0, at=top) -> None:
                nonlocal hb
                for _ in range(round(seconds / 0.01)):
                    hb += 1
                    sp = _sp(heartbeat=hb, command_seq=4, command_mode=mode, gripper_command=int(gripper),
                             setpoint_x=at[0], setpoint_y=at[1], setpoint_z=at[2])
                    await svc.write_registers(0, codec.encode_setpoints(sp), device_id=1)
                    await asyncio.sleep(0.01)

            try:
                deadline = time.monotonic() + 30
                while time.monotonic() < deadline:  # the belt runs while the service speaks; a part comes to rest
                    await command(0.2, GripperCommand.KEEP)
                    block = await _parts(svc)
                    if block.parts and block.parts[0].state is PartState.AT_PICK:
                        break
                first = block.parts[0]
                await command(0.1, GripperCommand.CLOSE)
                fb = await _feedback(svc)
                assert fb.gripper & GripperStatus.GRASPED and fb.gripper_part == first.id, fb
                held = next(p for p in (await _parts(svc)).parts if p.id == first.id)
                assert held.state is PartState.CARRIED
                np.testing.assert_allclose(held.center, fb.tool - np.array([0.0, 0.0, BELT.part_size[2] / 2]),
                                           atol=2e-3)
                await command(0.1, GripperCommand.OPEN)
                fb = await _feedback(svc)
                assert fb.gripper == GripperStatus(0) and fb.gripper_part == 0
                placed = next(p for p in (await _parts(svc)).parts if p.id == first.id)
                assert placed.state is PartState.PLACED and not np.any(placed.velocity)
                # closing on nothing says so: no part is at the tool now
                await command(0.1, GripperCommand.CLOSE, at=top + np.array([0.0, 0.0, 0.1]))
                fb = await _feedback(svc)
                assert fb.gripper & GripperStatus.EMPTY and not fb.gripper & GripperStatus.GRASPED
            finally:
                svc.close()

        asyncio.run(scenario())


async def _feedback(client) -> Feedback:
    r = await client.read_input_registers(tags.FEEDBACK_IR, count=tags.FEEDBACK_COUNT, device_id=1)
    return Feedback.from_registers(list(r.registers))
