"""Cell latencies with real processes: human update on HTTP to the tag seen by an independent poller,
and the service's control-tick lateness, while the operator streams updates at 100 Hz and the live
view's event stream is open (its frame rate is measured too)."""

from __future__ import annotations

import asyncio
import threading
import time
from pathlib import Path

import httpx
import numpy as np
from pymodbus.client import AsyncModbusTcpClient

from gateway import codec, tags
from service.core.envelope import build_envelope
from service.core.kinematics import link_capsules
from simulator.cell import free_port, processes

TOOL = np.array([0.1, 0.1, 0.5])
BASE = {"head": (0.3, 0.68, 0.62), "right_wrist": (0.05, 0.62, 0.12)}
# The probe moves the left wrist (the operator's part nearest the arm) by 1 cm and back: the
# separation between the arm's link capsules and the operator then changes by a known amount.
POSES = ({**BASE, "left_wrist": (0.25, 0.3, 0.3)}, {**BASE, "left_wrist": (0.25, 0.31, 0.3)})


def _body(pose: dict) -> dict:
    return {"human": {k: list(v) for k, v in pose.items()}}


def _separation_mm(pose: dict, q: np.ndarray) -> float:
    """What the service must report [mm]: link capsules at joints ``q`` [rad] to the operator's body."""
    a, b, r = link_capsules(q)
    return float(np.min(build_envelope(pose).segment_distance(a, b) - r)) * 1000.0


def measure(seconds: float, probes: int, logdir: Path) -> dict:
    """Update-to-tag latency samples [ms] and the service's tick lateness over ``seconds``."""
    gw, http = free_port(), free_port()
    cmds = {"gateway": ["gateway", "--port", str(gw)],
            "plc": ["plc", "--gateway-port", str(gw), "--start", ",".join(map(str, TOOL))],
            "serve": ["serve", "--port", str(http), "--gateway-port", str(gw), "--no-model"]}
    url = f"http://127.0.0.1:{http}"
    with processes(cmds, logdir):
        with httpx.Client(base_url=url, timeout=5) as c:
            deadline = time.time() + 30
            while time.time() < deadline:
                try:
                    if c.get("/v1/cell").json()["robot"]["tool"] is not None:
                        break
                except httpx.HTTPError:
                    pass
                time.sleep(0.1)
        stop = threading.Event()
        current = {"pose": POSES[0]}

        def stream() -> None:  # background load: the operator's current state at 100 Hz
            with httpx.Client(base_url=url, timeout=2) as c:
                nxt = time.time()
                while not stop.is_set():
                    c.put("/v1/human", json=_body(current["pose"]))
                    nxt += 0.01
                    time.sleep(max(0.0, nxt - time.time()))

        frames: list[float] = []

        def view() -> None:  # the live view open all along: count the frames it receives
            with httpx.Client(base_url=url, timeout=None) as c, c.stream("GET", "/v1/stream") as r:
                for line in r.iter_lines():
                    if line.startswith("data:"):
                        frames.append(time.monotonic())
                    if stop.is_set():
                        return

        loader = threading.Thread(target=stream, daemon=True)
        loader.start()
        viewer = threading.Thread(target=view, daemon=True)
        viewer.start()
        latencies = asyncio.run(_probe(url, gw, probes, seconds, current))
        stop.set()
        loader.join()
        viewer.join(timeout=2)
        with httpx.Client(base_url=url, timeout=5) as c:
            lateness = c.get("/v1/cell").json()["tick_lateness_ms"]
    rate = (len(frames) - 1) / (frames[-1] - frames[0]) if len(frames) > 1 else 0.0
    return {"latency_ms": latencies, "tick_lateness_ms": lateness, "view_fps": rate}


async def _probe(url: str, gw: int, probes: int, seconds: float, current: dict) -> list[float]:
    """Move the wrist by 1 cm and back; time each move from the PUT to the separation tag."""
    poller = AsyncModbusTcpClient("127.0.0.1", port=gw, retries=0)
    await poller.connect()
    fb = await poller.read_input_registers(tags.FEEDBACK_IR, count=tags.FEEDBACK_COUNT, device_id=tags.DEVICE_ID)
    joints = codec.decode_feedback(fb.registers)
    q = np.array([joints[f"q{j}"] for j in range(1, 8)])  # the arm holds still all along
    want_mm = [_separation_mm(p, q) for p in POSES]
    out: list[float] = []
    t_end = time.monotonic() + seconds
    async with httpx.AsyncClient(base_url=url, timeout=2) as c:
        k = 0
        while time.monotonic() < t_end:
            if len(out) < probes:
                pose, want = POSES[(k + 1) % 2], want_mm[(k + 1) % 2]
                t0 = time.perf_counter()
                current["pose"] = pose  # the load stream sends the same from now on
                await c.put("/v1/human", json=_body(pose))
                while time.perf_counter() - t0 < 1.0:
                    r = await poller.read_holding_registers(22, count=2, device_id=tags.DEVICE_ID)
                    got = codec.decode_setpoints([0] * 22 + r.registers + [0, 0])["min_separation"] * 1000
                    if abs(got - want) < 0.5:
                        out.append((time.perf_counter() - t0) * 1e3)
                        break
                k += 1
                await asyncio.sleep(0.05)
            else:
                await asyncio.sleep(0.2)
    poller.close()
    return out
