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
from simulator.cell import free_port, processes

TOOL = np.array([0.1, 0.1, 0.5])
POSE = {"head": (0.3, 0.68, 0.62), "left_wrist": (0.25, 0.3, 0.3), "right_wrist": (0.05, 0.62, 0.12)}
# The probe flips the reported uncertainty of the left wrist: the envelope grows by 3 sigma without
# any motion, so the new separation is known exactly and no velocity estimate is involved.
SIGMAS = ({"left_wrist": 0.0}, {"left_wrist": 0.02})


def _body(sigma: dict) -> dict:
    return {"human": {**{k: list(v) for k, v in POSE.items()}, "sigma": sigma}}


def _separation_mm(sigma: dict) -> float:
    return float(build_envelope(POSE, sigma).distance(TOOL)) * 1000.0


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
        current = {"sigma": SIGMAS[0]}

        def stream() -> None:  # background load: the operator's current state at 100 Hz
            with httpx.Client(base_url=url, timeout=2) as c:
                nxt = time.time()
                while not stop.is_set():
                    c.put("/v1/human", json=_body(current["sigma"]))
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
    """Flip the reported uncertainty; time each flip from the PUT to the separation tag."""
    poller = AsyncModbusTcpClient("127.0.0.1", port=gw, retries=0)
    await poller.connect()
    out: list[float] = []
    t_end = time.monotonic() + seconds
    async with httpx.AsyncClient(base_url=url, timeout=2) as c:
        k = 0
        while time.monotonic() < t_end:
            if len(out) < probes:
                sigma = SIGMAS[(k + 1) % 2]
                want = _separation_mm(sigma)
                t0 = time.perf_counter()
                current["sigma"] = sigma  # the load stream sends the same from now on
                await c.put("/v1/human", json=_body(sigma))
                while time.perf_counter() - t0 < 1.0:
                    r = await poller.read_holding_registers(22, count=2, device_id=tags.DEVICE_ID)
                    got = codec.decode_setpoints([0] * 22 + r.registers)["min_separation"] * 1000
                    if abs(got - want) < 0.5:
                        out.append((time.perf_counter() - t0) * 1e3)
                        break
                k += 1
                await asyncio.sleep(0.05)
            else:
                await asyncio.sleep(0.2)
    poller.close()
    return out
