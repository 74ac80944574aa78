"""The gateway as a real process on an ephemeral port, with pymodbus clients and mbpoll."""

import asyncio
import shutil
import subprocess

from pymodbus.client import AsyncModbusTcpClient

from gateway import codec, tags

from ..helpers import free_port, spader_process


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
                for client, address in ((other, 0), (plc, 0), (svc, 100), (other, 100)):
                    r = await client.write_registers(address, [9, 9], device_id=1)
                    assert r.isError() and r.exception_code == 2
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


def test_third_party_master_mbpoll():
    assert shutil.which("mbpoll"), "mbpoll is missing: `make install` installs it with apt-get"
    port = free_port()
    with spader_process("gateway", "--port", str(port), port=port):
        async def write(hb, x):
            svc = AsyncModbusTcpClient("127.0.0.1", port=port, source_address=("127.0.0.2", 0), retries=0)
            await svc.connect()
            await svc.write_registers(0, codec.encode_setpoints(_setpoints(heartbeat=hb, setpoint_x=x)), device_id=1)
            svc.close()

        def mbpoll(*args):
            p = subprocess.run(["mbpoll", "-m", "tcp", "-p", str(port), "-0", "-1", "-a", "1", *args, "127.0.0.1"],
                               capture_output=True, text=True, timeout=20)
            return p

        asyncio.run(write(5, 0.125))
        first = mbpoll("-t", "4", "-r", "0", "-c", "1")
        asyncio.run(write(6, 0.125))
        second = mbpoll("-t", "4", "-r", "0", "-c", "1")
        assert "[0]: \t5" in first.stdout.replace(" ", "\t") or "[0]:" in first.stdout
        hb1 = int(first.stdout.split("[0]:")[1].split()[0])
        hb2 = int(second.stdout.split("[0]:")[1].split()[0])
        assert (hb1, hb2) == (5, 6)
        f = mbpoll("-t", "4:float", "-B", "-r", "4", "-c", "1")
        assert float(f.stdout.split("[4]:")[1].split()[0]) == 125.0  # mm on the wire
        fi = mbpoll("-t", "3:float", "-B", "-r", "4", "-c", "1")
        assert "[4]:" in fi.stdout and float(fi.stdout.split("[4]:")[1].split()[0]) == 0.0
        refused = mbpoll("-t", "4", "-r", "0", "--", "77")
        assert refused.returncode != 0 or "Illegal data address" in (refused.stdout + refused.stderr)
        again = mbpoll("-t", "4", "-r", "0", "-c", "1")
        assert int(again.stdout.split("[0]:")[1].split()[0]) == 6  # the refused write changed nothing
