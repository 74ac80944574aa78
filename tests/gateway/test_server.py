"""The gateway as a real process on an ephemeral port, with pymodbus clients and mbpoll."""

import asyncio
import shutil
import subprocess
import time

import numpy as np
import pytest
from pymodbus.client import AsyncModbusTcpClient

from gateway import codec, tags
from gateway.blocks import JobRequest, JobStatus, PartRecord, PartsBlock
from gateway.tags import BeltState, JobCommand, JobReason, JobState, MoveSource, PartState

from ..helpers import free_port, output_of, spader_process

pytestmark = pytest.mark.slow  # real processes and sockets


async def _clients(port):
    svc = AsyncModbusTcpClient("127.0.0.1", port=port, source_address=("127.0.0.2", 0), retries=0)
    plc = AsyncModbusTcpClient("127.0.0.1", port=port, source_address=("127.0.0.3", 0), retries=0)
    other = AsyncModbusTcpClient("127.0.0.1", port=port, retries=0)
    for c in (svc, plc, other):
        assert await c.connect()
    return svc, plc, other


def _setpoints(**kw):
    v = {t.name: 0.0 for t in tags.SETPOINT_TAGS}
    v.update(kw)
    return v


def test_access_per_block_mirror_and_identity():
    port = free_port()
    with spader_process("gateway", "--port", str(port), port=port):
        async def scenario():
            svc, plc, other = await _clients(port)
            try:
                ok = await svc.write_registers(0, codec.encode_setpoints(_setpoints(heartbeat=3, setpoint_x=0.2)),
                                               device_id=1)
                assert not ok.isError()
                # foreign writes: refused with exception 2, nothing changes
                for client, address in ((other, 0), (plc, 0), (svc, 100), (other, 100), (svc, tags.JOB_HR),
                                        (other, tags.JOB_HR), (plc, tags.JOB_STATUS_HR),
                                        (other, tags.JOB_STATUS_HR), (plc, tags.JOB_HR + tags.JOB_COUNT - 1),
                                        (svc, tags.SETPOINT_COUNT - 1)):  # the last two span past their block
                    r = await client.write_registers(address, [9, 9], device_id=1)
                    assert r.isError() and r.exception_code == 2, (address, r)
                # the job table: the PLC writes the job block, the service the status block
                job = JobRequest(7, 1, [[0.1, 0.12, 0.3], [0.45, 0.35, 0.4]])
                assert not (await plc.write_registers(tags.JOB_HR, job.registers(), device_id=1)).isError()
                status = JobStatus(7, JobState.MOVING, JobReason.NONE, 2, 1, 33, MoveSource.PLC)
                assert not (await svc.write_registers(tags.JOB_STATUS_HR, status.registers(), device_id=1)).isError()
                back_job = JobRequest.from_registers(
                    (await other.read_holding_registers(tags.JOB_HR, count=tags.JOB_COUNT, device_id=1)).registers)
                assert back_job.seq == 7 and back_job.known_command is JobCommand.MOVE and back_job.count == 2
                assert np.allclose(back_job.goals, job.goals, atol=1e-7)
                back = JobStatus.from_registers((await other.read_holding_registers(
                    tags.JOB_STATUS_HR, count=tags.JOB_STATUS_COUNT, device_id=1)).registers)
                assert back == status
                hr = await other.read_holding_registers(0, count=tags.SETPOINT_COUNT, device_id=1)
                got = codec.decode_setpoints(hr.registers)
                assert got["heartbeat"] == 3 and abs(got["setpoint_x"] - 0.2) < 1e-7
                fb = {t.name: 0.0 for t in tags.FEEDBACK_TAGS}
                fb.update(scan_counter=11, tool_z=0.3)
                assert not (await plc.write_registers(100, codec.encode_feedback(fb), device_id=1)).isError()
                ir = await other.read_input_registers(0, count=tags.FEEDBACK_COUNT, device_id=1)
                back = codec.decode_feedback(ir.registers)
                assert back["scan_counter"] == 11 and abs(back["tool_z"] - 0.3) < 1e-7
                info = await other.read_device_information(device_id=1)
                assert b"APAX" in info.information[1] and b"Advantech" in info.information[0]
            finally:
                for c in (svc, plc, other):
                    c.close()

        asyncio.run(scenario())


def _mbpoll(port, *args, write=None):
    """One mbpoll poll (or a write of ``write``, given after the host as mbpoll wants it)."""
    values = ["--", *map(str, write)] if write is not None else []
    return subprocess.run(["mbpoll", "-m", "tcp", "-p", str(port), "-0", "-1", "-a", "1", *args, "127.0.0.1", *values],
                          capture_output=True, text=True, timeout=20)


def _values(out: str, first: int, count: int, step: int = 1) -> list[float]:
    """Values mbpoll printed as ``[address]: value`` (a float32 takes two addresses)."""
    return [float(out.split(f"[{first + step * k}]:")[1].split()[0]) for k in range(count)]


def test_third_party_master_mbpoll_reads_the_running_cell():
    """mbpoll (Debian's third-party Modbus master) against gateway + PLC + service processes."""
    assert shutil.which("mbpoll"), "mbpoll is missing: `make install` installs it with apt-get"
    gw, http = free_port(), free_port()
    with spader_process("gateway", "--port", str(gw), port=gw) as gateway, \
            spader_process("plc", "--gateway-port", str(gw), "--start", "0.1,0.1,0.5"), \
            spader_process("serve", "--port", str(http), "--gateway-port", str(gw), "--no-model", port=http):
        deadline = time.time() + 20
        while time.time() < deadline:  # until the service writes heartbeats
            hb1 = _values(_mbpoll(gw, "-t", "4", "-r", "0", "-c", "1").stdout, 0, 1)[0]
            if hb1 > 0:
                break
            time.sleep(0.1)
        time.sleep(0.2)
        hb2 = _values(_mbpoll(gw, "-t", "4", "-r", "0", "-c", "1").stdout, 0, 1)[0]
        assert hb1 > 0 and hb2 != hb1  # the heartbeat advances (uint16, +1 per 10 ms tick)
        setpoint = _values(_mbpoll(gw, "-t", "4:float", "-B", "-r", "4", "-c", "3").stdout, 4, 3, 2)
        assert setpoint == pytest.approx([100.0, 100.0, 500.0], abs=2.0)  # mm: holding at the start
        tool = _values(_mbpoll(gw, "-t", "3:float", "-B", "-r", "4", "-c", "3").stdout, 4, 3, 2)
        assert tool == pytest.approx([100.0, 100.0, 500.0], abs=2.0)
        q = _values(_mbpoll(gw, "-t", "3:float", "-B", "-r", "10", "-c", "7").stdout, 10, 7, 2)
        assert any(abs(v) > 1.0 for v in q)  # joint angles in degrees
        refused = _mbpoll(gw, "-t", "4", "-r", "2", write=[1])  # try to set command_mode = run
        assert refused.returncode != 0 and "Illegal data address" in refused.stdout + refused.stderr, \
            output_of(gateway)[-2000:]
        refused = _mbpoll(gw, "-t", "4", "-r", "104", write=[7])  # feedback block: the PLC's only
        assert refused.returncode != 0 and "Illegal data address" in refused.stdout + refused.stderr


def _parts_block(seq: int) -> PartsBlock:
    return PartsBlock(seq, BeltState.RUNNING, 1.234, 0.1, (
        PartRecord(11, PartState.AT_PICK, np.array([0.45, 0.1, 0.1]), np.full(3, 0.04)),
        PartRecord(12, PartState.ON_BELT, np.array([0.3, 0.1, 0.1]), np.full(3, 0.04), np.array([0.1, 0.0, 0.0]),
                   np.array([0.38, 0.1, 0.1]))))


async def _write_parts(plc, block: PartsBlock, halves: tuple[bool, bool] = (True, True)) -> None:
    """The parts block as the PLC writes it: in requests of at most 123 registers, the sequence's copy last."""
    regs = block.registers()
    cut = tags.MAX_REGISTERS_PER_WRITE
    for first, (lo, hi) in zip(halves, ((0, cut), (cut, len(regs))), strict=True):
        if first:
            r = await plc.write_registers(tags.PARTS_HR + lo, regs[lo:hi], device_id=1)
            assert not r.isError(), r


async def _read_parts(client) -> PartsBlock:
    regs: list[int] = []
    while len(regs) < tags.PARTS_COUNT:
        n = min(tags.MAX_REGISTERS_PER_READ, tags.PARTS_COUNT - len(regs))
        r = await client.read_holding_registers(tags.PARTS_HR + len(regs), count=n, device_id=1)
        regs += r.registers
    return PartsBlock.from_registers(regs)


def test_the_parts_block_is_the_plcs_and_a_torn_read_shows():
    port = free_port()
    with spader_process("gateway", "--port", str(port), port=port):
        async def scenario():
            svc, plc, other = await _clients(port)
            try:
                for client in (svc, other):  # only the PLC writes the parts block
                    r = await client.write_registers(tags.PARTS_HR, [1, 1], device_id=1)
                    assert r.isError() and r.exception_code == 2
                await _write_parts(plc, _parts_block(5))
                back = await _read_parts(other)
                assert back.whole and back.seq == 5 and back.belt_state is BeltState.RUNNING
                assert abs(back.belt_position - 1.234) < 1e-6 and abs(back.belt_speed - 0.1) < 1e-7
                assert [(p.id, p.state) for p in back.parts] == [(11, PartState.AT_PICK), (12, PartState.ON_BELT)]
                np.testing.assert_allclose(back.parts[1].velocity, [0.1, 0.0, 0.0], atol=1e-7)
                np.testing.assert_allclose(back.parts[1].stop, [0.38, 0.1, 0.1], atol=1e-7)
                np.testing.assert_allclose(back.parts[0].stop, back.parts[0].center, atol=1e-7)  # it stands
                await _write_parts(plc, _parts_block(6), halves=(True, False))  # a publication half written
                assert not (await _read_parts(other)).whole
                await _write_parts(plc, _parts_block(6))
                assert (await _read_parts(other)).whole
            finally:
                for c in (svc, plc, other):
                    c.close()

        asyncio.run(scenario())
