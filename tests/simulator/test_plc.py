"""The PLC emulator's own rules, with real processes and sockets."""

import asyncio
import json
import math
import os
import signal
import time

import httpx
import numpy as np
import pytest
from pymodbus.client import AsyncModbusTcpClient

from gateway import codec, tags
from gateway.blocks import SetpointBlock
from gateway.tags import Fault, Status
from service.core.trajectory import MAX_SPEED_CAP
from simulator.plc import PlcSettings, check_setpoint

from ..helpers import free_port, spader_process, wait_port

pytestmark = pytest.mark.slow  # real processes and sockets

SCAN_PERIOD = PlcSettings.model_fields["scan_period"].default  # the PLC's default scan period [s]


def _nobody(http):
    """The tracker of an empty cell: `spader human` reporting present: false to the service on ``http``."""
    return spader_process("human", "--url", f"http://127.0.0.1:{http}", "--scenario", "empty")


def _until_moving(c, timeout=20.0):
    """Wait until the service's move is under way (it waits for the tracker's first reports)."""
    deadline = time.time() + timeout
    while (cell := c.get("/v1/cell").json())["mode"] != "moving" and time.time() < deadline:
        time.sleep(0.02)
    assert cell["mode"] == "moving", cell["move"]


def _sp(**kw):
    v = {t.name: 0.0 for t in tags.SETPOINT_TAGS}
    v.update(setpoint_x=0.1, setpoint_y=0.1, setpoint_z=0.5, speed_override=1.0)
    v.update(kw)
    return v


def _block(**kw):
    return SetpointBlock.from_values(_sp(**kw))


def test_setpoint_validation_rules():
    s = PlcSettings()
    assert check_setpoint(_block(), s) == Fault.NONE
    assert check_setpoint(_block(setpoint_y=math.nan), s) == Fault.SETPOINT_NOT_FINITE
    assert check_setpoint(_block(setpoint_z=0.7), s) == Fault.SETPOINT_OUTSIDE_BOX
    assert check_setpoint(_block(setpoint_v_x=0.3), s) == Fault.SETPOINT_OVER_SPEED
    assert check_setpoint(_block(setpoint_v_x=0.3), PlcSettings(speed_cap=0.5)) == Fault.NONE  # its own limit


def test_the_plc_limits_agree_with_the_planner_it_guards():
    from service.core.grid import DEFAULT_GRID

    s = PlcSettings()
    np.testing.assert_allclose(s.box_lo, DEFAULT_GRID.box_lo, atol=1e-12)
    np.testing.assert_allclose(s.box_hi, DEFAULT_GRID.box_hi, atol=1e-12)
    assert s.speed_cap == MAX_SPEED_CAP


async def _feedback(client):
    r = await client.read_input_registers(0, count=tags.FEEDBACK_COUNT, device_id=1)
    return codec.decode_feedback(r.registers)


def test_rejected_setpoints_hold_the_arm():
    port = free_port()
    with spader_process("gateway", "--port", str(port), port=port), \
            spader_process("plc", "--gateway-port", str(port), "--start", "0.3,0.3,0.3"):
        async def scenario():
            svc = AsyncModbusTcpClient("127.0.0.1", port=port, source_address=("127.0.0.2", 0), retries=0)
            await svc.connect()
            hb = 0
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:  # wait for the PLC's first scans
                if (await _feedback(svc))["scan_counter"] > 5:
                    break
                await asyncio.sleep(0.05)
            start = await _feedback(svc)
            for k, bad in enumerate(({"setpoint_x": math.nan}, {"setpoint_z": 0.9}, {"setpoint_v_y": 0.5})):
                for _ in range(15):  # 150 ms of a live heartbeat and a new sequence
                    hb += 1
                    block = _sp(heartbeat=hb, command_seq=10 + k, command_mode=1, setpoint_x=0.32)
                    block.update(bad)
                    await svc.write_registers(0, codec.encode_setpoints(block), device_id=1)
                    await asyncio.sleep(0.01)
                fb = await _feedback(svc)
                assert int(fb["status"]) & Status.SETPOINT_REJECTED
                assert int(fb["fault_code"]) in (Fault.SETPOINT_NOT_FINITE, Fault.SETPOINT_OUTSIDE_BOX,
                                                 Fault.SETPOINT_OVER_SPEED)
                moved = np.linalg.norm(np.array([fb["tool_x"] - start["tool_x"], fb["tool_y"] - start["tool_y"]]))
                assert moved < 1e-3  # the arm held
            svc.close()

        asyncio.run(scenario())


def test_watchdog_stops_the_arm_when_the_service_dies_and_a_restarted_service_holds_it():
    gw, http = free_port(), free_port()
    with spader_process("gateway", "--port", str(gw), port=gw), \
            spader_process("plc", "--gateway-port", str(gw), "--start", "0.1,0.1,0.5"), \
            spader_process("serve", "--port", str(http), "--gateway-port", str(gw), "--no-model", port=http) as svc, \
            _nobody(http):
        wait_port(http)
        with httpx.Client(base_url=f"http://127.0.0.1:{http}", timeout=5) as c:
            deadline = time.time() + 20
            while c.get("/v1/cell").json()["robot"]["tool"] is None and time.time() < deadline:
                time.sleep(0.05)
            assert c.post("/v1/moves", json={"goal": [0.5, 0.4, 0.3]}).status_code == 201
            _until_moving(c)
            time.sleep(1.0)  # mid-move

        async def watch():
            poller = AsyncModbusTcpClient("127.0.0.1", port=gw, retries=0)
            await poller.connect()
            before = await _feedback(poller)
            assert int(before["status"]) & Status.RUNNING
            os.killpg(svc.pid, signal.SIGKILL)
            t_kill = time.monotonic()
            tripped_at, rows = None, []
            while time.monotonic() - t_kill < 1.0:
                fb = await _feedback(poller)
                rows.append((time.monotonic() - t_kill, fb))
                if tripped_at is None and int(fb["status"]) & Status.WATCHDOG_TRIPPED:
                    tripped_at = time.monotonic() - t_kill
                await asyncio.sleep(0.005)
            poller.close()
            return before, tripped_at, rows

        before, tripped_at, rows = asyncio.run(watch())
        # watchdog 100 ms + two 10 ms scans, plus the poller's own 5 ms period and one round trip
        assert tripped_at is not None and tripped_at <= 0.1 + 0.02 + 0.03
        at_rest = [np.array([fb["tool_x"], fb["tool_y"], fb["tool_z"]]) for t, fb in rows if t >= tripped_at]
        assert max(np.linalg.norm(p - at_rest[0]) for p in at_rest) < 2e-3  # at rest from the trip on
        assert int(rows[-1][1]["fault_code"]) == Fault.WATCHDOG
        assert int(rows[-1][1]["status"]) & Status.PROTECTIVE_STOP
        held = at_rest[-1]

        # Restarted, the service finds the arm stopped and holds it there until a new command.
        with spader_process("serve", "--port", str(http), "--gateway-port", str(gw), "--no-model", port=http), \
                _nobody(http), httpx.Client(base_url=f"http://127.0.0.1:{http}", timeout=5) as c:
            deadline = time.time() + 20
            while not c.get("/v1/cell").json()["connected"] and time.time() < deadline:
                time.sleep(0.05)
            seen = []
            for _ in range(15):
                cell = c.get("/v1/cell").json()
                seen.append(np.array(cell["robot"]["tool"]))
                assert cell["mode"] == "idle" and cell["move"] is None
                time.sleep(0.1)
            assert max(np.linalg.norm(p - held) for p in seen) < 2e-3  # still where the watchdog stopped it
            move = c.post("/v1/moves", json={"goal": [0.3, 0.3, 0.3]}).json()
            while c.get(f"/v1/moves/{move['id']}").json()["state"] not in ("done", "failed") and time.time() < deadline:
                time.sleep(0.1)
            assert c.get(f"/v1/moves/{move['id']}").json()["state"] == "done"  # and a new command moves it


def test_gateway_restart_nothing_moves_while_the_link_is_down_then_both_reconnect(tmp_path):
    gw, http = free_port(), free_port()
    record = tmp_path / "plc.jsonl"
    with spader_process("plc", "--gateway-port", str(gw), "--start", "0.1,0.1,0.5", "--record", str(record)), \
            spader_process("serve", "--port", str(http), "--gateway-port", str(gw), "--no-model", port=http), \
            _nobody(http):
        with spader_process("gateway", "--port", str(gw), port=gw), \
                httpx.Client(base_url=f"http://127.0.0.1:{http}", timeout=5) as c:
            deadline = time.time() + 20
            while c.get("/v1/cell").json()["robot"]["tool"] is None and time.time() < deadline:
                time.sleep(0.05)
            assert c.post("/v1/moves", json={"goal": [0.5, 0.4, 0.3]}).status_code == 201
            _until_moving(c)
            time.sleep(1.0)  # mid-move, then the gateway goes away
        with httpx.Client(base_url=f"http://127.0.0.1:{http}", timeout=5) as c:
            time.sleep(0.5)
            down = c.get("/v1/cell").json()
            assert down["mode"] == "stopped" and down["last_stop_reason"] == "controller link lost"
            assert not down["connected"]
            held = np.array(down["robot"]["tool"])
            with spader_process("gateway", "--port", str(gw), port=gw):
                async def first_feedback():
                    poller = AsyncModbusTcpClient("127.0.0.1", port=gw, retries=0)
                    await poller.connect()
                    for _ in range(300):
                        fb = await _feedback(poller)
                        if fb["scan_counter"] > 0:
                            break
                        await asyncio.sleep(0.01)
                    poller.close()
                    return fb

                fb = asyncio.run(first_feedback())
                # where the service last saw the arm (up to a tick and a scan before the loss, at <= 0.25 m/s)
                assert np.linalg.norm(np.array([fb["tool_x"], fb["tool_y"], fb["tool_z"]]) - held) < 6e-3
                deadline = time.time() + 10
                while time.time() < deadline:  # both reconnect with backoff; the move resumes by itself
                    cell = c.get("/v1/cell").json()
                    if cell["connected"] and cell["mode"] == "moving":
                        break
                    time.sleep(0.1)
                assert cell["connected"] and cell["mode"] == "moving"
    # The PLC's own record: every scan without a setpoint block (link down) has the arm where it stopped.
    # The hold may begin at speed (up to the 0.25 m/s cap): the joint motors then brake within a few
    # millimetres (measured: 2.0 to 2.6 mm, whatever the scan period), so the bound is 5 mm (20 ms at the cap).
    # An arm that kept moving would pass it within the first 0.2 s of the outage.
    rows = [json.loads(line) for line in record.read_text().splitlines()]
    moving = [k for k, r in enumerate(rows) if any(r["setpoint"])]
    down = [r for r in rows[moving[0]:] if not any(r["setpoint"])]
    assert len(down) > 20  # the outage lasted many scans
    first = np.array(down[0]["tool"])
    assert max(np.linalg.norm(np.array(r["tool"]) - first) for r in down) < 0.02 * MAX_SPEED_CAP


def test_a_stalled_plc_stops_the_move_and_it_resumes_when_the_plc_does():
    gw, http = free_port(), free_port()
    with spader_process("gateway", "--port", str(gw), port=gw), \
            spader_process("plc", "--gateway-port", str(gw), "--start", "0.1,0.1,0.5") as plc, \
            spader_process("serve", "--port", str(http), "--gateway-port", str(gw), "--no-model", port=http), \
            _nobody(http), httpx.Client(base_url=f"http://127.0.0.1:{http}", timeout=5) as c:
        deadline = time.time() + 20
        while c.get("/v1/cell").json()["robot"]["tool"] is None and time.time() < deadline:
            time.sleep(0.05)
        assert c.post("/v1/moves", json={"goal": [0.5, 0.4, 0.3]}).status_code == 201
        _until_moving(c)
        time.sleep(0.8)
        os.killpg(plc.pid, signal.SIGSTOP)  # the PLC hangs: no scans, no feedback
        try:
            time.sleep(0.4)
            cell = c.get("/v1/cell").json()
            assert cell["mode"] == "stopped" and cell["last_stop_reason"] == "PLC not scanning"
        finally:
            os.killpg(plc.pid, signal.SIGCONT)
        deadline = time.time() + 10
        while time.time() < deadline and c.get("/v1/cell").json()["mode"] != "moving":
            time.sleep(0.1)
        assert c.get("/v1/cell").json()["mode"] == "moving"  # resumed by itself


def test_slow_and_dead_http_clients_do_not_disturb_the_control_loop():
    import socket

    gw, http = free_port(), free_port()
    with spader_process("gateway", "--port", str(gw), port=gw), \
            spader_process("plc", "--gateway-port", str(gw), "--start", "0.1,0.1,0.5"), \
            spader_process("serve", "--port", str(http), "--gateway-port", str(gw), "--no-model", port=http), \
            _nobody(http), httpx.Client(base_url=f"http://127.0.0.1:{http}", timeout=5) as c:
        deadline = time.time() + 20
        while c.get("/v1/cell").json()["robot"]["tool"] is None and time.time() < deadline:
            time.sleep(0.05)
        stuck = []
        for _ in range(30):  # clients that start a request and never finish it
            s = socket.create_connection(("127.0.0.1", http))
            s.sendall(b"PUT /v1/human HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                      b"Content-Length: 5000\r\n\r\n{\"human\": ")
            stuck.append(s)
        try:
            async def heartbeats():
                poller = AsyncModbusTcpClient("127.0.0.1", port=gw, retries=0)
                await poller.connect()
                r0 = await poller.read_holding_registers(0, count=1, device_id=1)
                await asyncio.sleep(2.0)
                r1 = await poller.read_holding_registers(0, count=1, device_id=1)
                poller.close()
                return (r1.registers[0] - r0.registers[0]) & 0xFFFF

            ticks = asyncio.run(heartbeats())
            assert ticks >= 170  # 100 Hz for 2 s, with some slack for the loaded machine
            assert c.get("/healthz").json()["ok"]  # and the API still answers others
        finally:
            for s in stuck:
                s.close()


def test_a_setpoint_block_is_applied_once_per_command_sequence():
    from simulator.plc import PlcSettings, build_plc, scan_logic

    plc = build_plc(PlcSettings(start=(0.1, 0.1, 0.5)))
    try:
        now = time.monotonic()
        for k in range(3):  # heartbeat and a first command clear the power-up trip
            scan_logic(plc, _block(heartbeat=k, command_seq=7, command_mode=1), now + 0.01 * k)
        assert plc.applied_seq == 7 and np.allclose(plc.target, [0.1, 0.1, 0.5])
        # the same sequence again (a retried write) with other values: nothing new is applied
        scan_logic(plc, _block(heartbeat=3, command_seq=7, command_mode=1, setpoint_x=0.2), now + 0.03)
        assert np.allclose(plc.target, [0.1, 0.1, 0.5])
        scan_logic(plc, _block(heartbeat=4, command_seq=8, command_mode=1, setpoint_x=0.2), now + 0.04)
        assert plc.applied_seq == 8 and np.allclose(plc.target, [0.2, 0.1, 0.5])
    finally:
        plc.world.close()


def test_the_guard_of_a_layout_is_its_own_plc_section(tmp_path):
    from simulator.plc import guard_of
    from tests.service.test_layout import TODAY, WIDE
    (tmp_path / "wide.toml").write_text(WIDE)
    guard = guard_of(tmp_path / "wide.toml")
    assert guard == {"box_lo": (-0.1, -0.1, 0.05), "box_hi": (0.7, 0.5, 0.55), "speed_cap": 0.25}
    s = PlcSettings(**guard)
    assert s.box_lo == (-0.1, -0.1, 0.05) and s.speed_cap == 0.25
    (tmp_path / "today.toml").write_text(TODAY)
    with pytest.raises(ValueError, match=r"no \[plc\] section"):
        guard_of(tmp_path / "today.toml")
