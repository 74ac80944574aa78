"""Reaction time with real processes: a human step to the speed override on the wire, tick lateness against
bare loops, update to tag, and T_r, for several configurations of the cell side by side in one run.

Each configuration runs `spader gateway`, `spader plc` and `spader serve` (the shipped model loaded), an
operator streaming keypoints over HTTP, the live view's event stream open, a driver moving the arm back
and forth along x, and two bare 100 Hz loops (stdlib asyncio, uvloop) as separate processes beside them
under the same load. An independent pymodbus poller reads the wire.

* update to tag: with the arm at rest, the wrist moves by 1 cm and back; from sending the PUT until the
  poller sees the new ``min_separation`` (computed beforehand from the arm's joints);
* human step to override: with the arm cruising, the operator's left forearm (a capsule along x, beside the
  arm's path) steps 2.5 cm closer in one update, from just outside the distance where the monitor starts to
  slow the arm; from sending that PUT until the poller sees holding register 3 (speed override) drop or
  register 2 (command mode) become 2;
* tick lateness of the service's control task (its own record) and of the bare loops over the same seconds;
* T_r and its terms as the service measured them, and S_p(0) = v_h T_r + C + Z_d + Z_r.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np
from pymodbus.client import AsyncModbusTcpClient

from bench import bare_loop
from gateway import tags
from gateway.blocks import Feedback, SetpointBlock
from gateway.tags import CommandMode
from service.core.envelope import build_envelope
from service.core.kinematics import link_capsules
from service.settings import Settings
from simulator.cell import free_port, processes

SEPARATION = next(t for t in tags.SETPOINT_TAGS if t.name == "min_separation")  # the tag update-to-tag waits for
A, B = (0.12, 0.15, 0.35), (0.42, 0.15, 0.35)  # the arm cruises between these [m]
Z = 0.35  # height of the operator's forearm, level with the arm's path [m]
FAR = 1.0  # the forearm's y while the arm only moves [m]
STEP = 0.05  # the step towards the arm, one update 25 ms after the one before (2 m/s) [m]
STEP_GAP = 0.025  # the operator's stream pauses this long before the step, so the step is no jump [s]
BASE_MARGIN = 0.02  # the base pose stands this far outside the distance where slowing starts [m]
CRUISE = 0.2  # the arm cruises when the commanded speed exceeds this [m/s]
POLL_PERIOD = 0.0005  # the wire poller's period [s]
STEADY = 8.0  # seconds of the arm cruising to and fro before T_r is read [s]


@dataclass(frozen=True)
class Config:
    """One configuration of the cell."""

    name: str
    event_loop: str  # uvloop or asyncio, for every process
    scan_period: float  # the PLC's [s]
    rate: float  # human updates [Hz]


CONFIGS = (
    Config("before: stdlib asyncio, 10 ms scans, 50 Hz sensing", "asyncio", 0.01, 50.0),
    Config("stdlib asyncio, 4 ms scans, 100 Hz sensing", "asyncio", 0.004, 100.0),
    Config("uvloop, 4 ms scans, 100 Hz sensing (the default)", "uvloop", 0.004, 100.0),
)


def pose(y: float, wrist: tuple[float, float, float] = (0.75, 0.0, Z)) -> dict:
    """The operator with the left forearm along x at ``y`` [m]; head and right arm far away."""
    return {"head": [0.25, 1.0, 0.62], "left_shoulder": [-0.2, y, Z], "left_wrist": [wrist[0], y, wrist[2]],
            "right_shoulder": [0.05, 1.0, 0.4], "right_wrist": [0.05, 0.95, 0.15]}


@dataclass
class Operator:
    """Streams ``current`` at ``rate`` over HTTP until ``stop``."""

    url: str
    rate: float
    current: dict = field(default_factory=lambda: pose(FAR))
    stop: threading.Event = field(default_factory=threading.Event)
    lock: threading.Lock = field(default_factory=threading.Lock)
    last_stamp: float = 0.0

    def send(self, c: httpx.Client) -> None:
        with self.lock:
            stamp = max(time.time(), self.last_stamp + 1e-4)
            self.last_stamp = stamp
            body = {"human": self.current, "timestamp": stamp}
        c.put("/v1/human", json=body)

    def run(self) -> None:
        with httpx.Client(base_url=self.url, timeout=2) as c:
            nxt = time.time()
            while not self.stop.is_set():
                with contextlib.suppress(httpx.HTTPError):
                    self.send(c)
                nxt += 1.0 / self.rate
                time.sleep(max(0.0, nxt - time.time()))


class RawHttp:
    """A keep-alive HTTP/1.1 connection that writes a prepared PUT in one call: the step's clock starts when its
    bytes are written, with no client library in between; the answer is read afterwards."""

    def __init__(self, host: str, port: int) -> None:
        self.host, self.port = host, port
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def connect(self) -> None:
        """A fresh connection (uvicorn closes one idle for 5 s)."""
        self.close()
        self.reader, self.writer = await asyncio.open_connection(self.host, self.port)

    def request(self, method: str, path: str, body: dict | None = None) -> bytes:
        """The bytes of one request."""
        data = json.dumps(body).encode() if body is not None else b""
        return (f"{method} {path} HTTP/1.1\r\nhost: {self.host}\r\ncontent-type: application/json\r\n"
                f"content-length: {len(data)}\r\n\r\n").encode() + data

    def send(self, request: bytes) -> None:
        """Write one prepared request."""
        assert self.writer is not None
        self.writer.write(request)

    async def answer(self) -> int:
        """Read one answer; its status code."""
        assert self.reader is not None
        head = await self.reader.readuntil(b"\r\n\r\n")
        lines = head.decode().split("\r\n")
        length = next(int(x.split(":")[1]) for x in lines if x.lower().startswith("content-length"))
        await self.reader.readexactly(length)
        return int(lines[0].split()[1])

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def _driver(url: str, stop: threading.Event) -> None:
    """Moves the arm from A to B and back, again and again."""
    with httpx.Client(base_url=url, timeout=5) as c:
        goal = B
        while not stop.is_set():
            with contextlib.suppress(httpx.HTTPError):
                move = c.post("/v1/moves", json={"goal": list(goal)}).json()
                while not stop.is_set() and c.get(f"/v1/moves/{move['id']}").json()["state"] not in ("done",
                                                                                                      "failed"):
                    time.sleep(0.05)
            goal = A if goal == B else B


def _viewer(url: str, stop: threading.Event, frames: list[float]) -> None:
    """The live view's event stream open all along; the time of every frame received."""
    with contextlib.suppress(httpx.HTTPError), httpx.Client(base_url=url, timeout=None) as c, \
            c.stream("GET", "/v1/stream") as r:
        for line in r.iter_lines():
            if line.startswith("data:"):
                frames.append(time.monotonic())
            if stop.is_set():
                return


async def _read(poller: AsyncModbusTcpClient) -> tuple[SetpointBlock, Feedback]:
    sp = await poller.read_holding_registers(tags.SETPOINT_HR, count=tags.SETPOINT_COUNT, device_id=tags.DEVICE_ID)
    fb = await poller.read_input_registers(tags.FEEDBACK_IR, count=tags.FEEDBACK_COUNT, device_id=tags.DEVICE_ID)
    return SetpointBlock.from_registers(list(sp.registers)), Feedback.from_registers(list(fb.registers))


async def _mode_override(poller: AsyncModbusTcpClient) -> tuple[int, int]:
    r = await poller.read_holding_registers(2, count=2, device_id=tags.DEVICE_ID)
    return int(r.registers[0]), int(r.registers[1])


class WirePoller:
    """``bench/wire_poller.py`` as a process: the wire's changes of command mode and override, timed."""

    def __init__(self, port: int) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "bench.wire_poller", "--port", str(port), "--period",
                                      repr(POLL_PERIOD)], stdout=subprocess.PIPE, text=True)
        self.changes: list[tuple[float, int, int]] = []
        self.rtt: tuple[float, float, int] | None = None  # p50, p99 [ms] and reads
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            parts = line.split()
            if parts and parts[0] == "rtt":
                self.rtt = (float(parts[1]), float(parts[2]), int(parts[3]))
            elif len(parts) == 3:
                self.changes.append((float(parts[0]), int(parts[1]), int(parts[2])))

    def reaction_after(self, t0: float) -> float | None:
        """When the override first dropped or the mode became 2 after ``t0`` (perf_counter) [s], or None."""
        for t, mode, override in list(self.changes):
            if t > t0 and (mode == CommandMode.PROTECTIVE_STOP or override < 10000):
                return t
        return None

    def close(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=5)
        self.thread.join(timeout=2)


async def _update_to_tag(url: str, gw: int, op: Operator, probes: int) -> list[float]:
    """With the arm at rest: the wrist by 1 cm and back; PUT to the new min_separation on the wire [ms]."""
    poller = AsyncModbusTcpClient("127.0.0.1", port=gw, retries=0)
    await poller.connect()
    _, fb = await _read(poller)
    a, b, r = link_capsules(fb.joints)
    hand = Settings().hand_radius
    poses = [pose(0.62, (0.75, 0.0, Z)), pose(0.63, (0.75, 0.0, Z))]
    want = [float(np.min(build_envelope(p, None, hand).segment_distance(a, b) - r)) * 1e3 for p in poses]
    with op.lock:  # the operator walks up to where the probe starts (a jump there would be refused)
        far = op.current
    for s in np.linspace(0.0, 1.0, 60):
        with op.lock:
            op.current = {k: list((1 - s) * np.array(far[k]) + s * np.array(poses[0][k])) for k in far}
        await asyncio.sleep(0.01)
    await asyncio.sleep(0.5)
    out: list[float] = []
    async with httpx.AsyncClient(base_url=url, timeout=2) as c:
        for k in range(probes):
            p, w = poses[(k + 1) % 2], want[(k + 1) % 2]
            with op.lock:
                op.current = p
                stamp = max(time.time(), op.last_stamp + 1e-4)
                op.last_stamp = stamp
            t0 = time.perf_counter()
            await c.put("/v1/human", json={"human": p, "timestamp": stamp})
            while time.perf_counter() - t0 < 1.0:
                r22 = await poller.read_holding_registers(SEPARATION.address, count=2, device_id=tags.DEVICE_ID)
                regs = [0] * tags.SETPOINT_COUNT
                regs[SEPARATION.address:SEPARATION.address + 2] = list(r22.registers)  # decoded by the one codec
                got = SetpointBlock.from_registers(regs).min_separation * 1e3
                if abs(got - w) < 0.5:
                    out.append((time.perf_counter() - t0) * 1e3)
                    break
            await asyncio.sleep(0.05)
    poller.close()
    return out


async def _cruising(poller: AsyncModbusTcpClient, timeout: float = 10.0, full: bool = True) -> bool:
    """Wait until the arm cruises (commanded speed over CRUISE; at full speed, override 100 %, if ``full``)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        sp, _ = await _read(poller)
        if sp.mode == CommandMode.RUN and (sp.speed_override >= 0.9999 or not full) and \
                float(np.linalg.norm(sp.velocity)) > CRUISE:
            return True
        await asyncio.sleep(0.002)
    return False


async def _threshold(poller: AsyncModbusTcpClient, op: Operator) -> float | None:
    """The forearm's y where the monitor starts to slow the cruising arm: approach at 0.3 m/s until it does."""
    y = 1.0
    with op.lock:
        op.current = pose(y)
    await asyncio.sleep(0.3)
    while y > 0.2:
        if not await _cruising(poller, 10.0, full=False):  # the hand moves on only while the arm cruises
            return None
        y -= 0.003
        with op.lock:
            op.current = pose(y)
        await asyncio.sleep(0.01)
        mode, override = await _mode_override(poller)
        if mode != CommandMode.RUN or override < 10000:
            return y
    return None


async def _steps(url: str, gw: int, op: Operator, steps: int) -> dict:
    """Human step to override on the wire [ms], ``steps`` times."""
    poller = AsyncModbusTcpClient("127.0.0.1", port=gw, retries=0)
    await poller.connect()
    out: list[float] = []
    answered: list[float] = []  # a bare HTTP round trip (GET /healthz) after each step [ms]
    missed = 0
    y_star = await _threshold(poller, op)
    if y_star is None:
        poller.close()
        return {"latency_ms": out, "no_reaction": steps, "threshold_y": None, "http_rtt_ms": [], "modbus_rtt_ms": None}
    base = y_star + BASE_MARGIN
    host, port = url.removeprefix("http://").split(":")
    raw = RawHttp(host, int(port))
    await raw.connect()
    wire = WirePoller(gw)
    try:
        while len(out) + missed < steps:
            with op.lock:
                op.current = pose(base)
            await asyncio.sleep(0.3)
            if not await _cruising(poller):
                missed += 1
                continue
            step = pose(base - STEP)
            await raw.connect()
            with op.lock:  # the stream pauses while the lock is held; the step goes 25 ms after its last sample
                await asyncio.sleep(max(0.0, op.last_stamp + STEP_GAP - time.time()))
                op.current = step
                stamp = max(time.time(), op.last_stamp + 1e-4)
                op.last_stamp = stamp
                request = raw.request("PUT", "/v1/human", {"human": step, "timestamp": stamp})
                t0 = time.perf_counter()
                raw.send(request)
            status = await raw.answer()
            while (t_seen := wire.reaction_after(t0)) is None and time.perf_counter() - t0 < 0.5:
                await asyncio.sleep(0.005)
            seen = None if t_seen is None else (t_seen - t0) * 1e3
            if seen is None or status != 200:
                missed += 1
            else:
                out.append(seen)
            health = raw.request("GET", "/healthz")
            t1 = time.perf_counter()
            raw.send(health)  # the floor: a bare HTTP round trip to the same server, now
            await raw.answer()
            answered.append((time.perf_counter() - t1) * 1e3)
    finally:
        raw.close()
        wire.close()
    poller.close()
    return {"latency_ms": out, "no_reaction": missed, "threshold_y": y_star, "modbus_rtt_ms": wire.rtt,
            "http_rtt_ms": answered}


def run(cfg: Config, probes: int, steps: int, logdir: Path) -> dict:
    """One configuration end to end."""
    gw, http = free_port(), free_port()
    url = f"http://127.0.0.1:{http}"
    env = {"SPADER_EVENT_LOOP": cfg.event_loop, "SPADER_GATEWAY_EVENT_LOOP": cfg.event_loop,
           # one name for both: the PLC's scan (SPADER_PLC_ + scan_period) and the service's prior for it
           # (SPADER_ + plc_scan_period)
           "SPADER_PLC_EVENT_LOOP": cfg.event_loop, "SPADER_PLC_SCAN_PERIOD": repr(cfg.scan_period)}
    record = logdir / "plc.jsonl"
    cmds = {"gateway": ["gateway", "--port", str(gw)],
            "plc": ["plc", "--gateway-port", str(gw), "--start", ",".join(map(str, A)), "--record", str(record)],
            "serve": ["serve", "--port", str(http), "--gateway-port", str(gw)]}
    stop = threading.Event()
    op = Operator(url, cfg.rate, stop=stop)
    with processes(cmds, logdir, env) as procs, httpx.Client(base_url=url, timeout=5) as c:
        deadline = time.time() + 30
        while time.time() < deadline:
            with contextlib.suppress(httpx.HTTPError):
                if c.get("/v1/cell").json()["robot"]["tool"] is not None:
                    break
            time.sleep(0.1)
        frames: list[float] = []
        threads = [threading.Thread(target=op.run, daemon=True),
                   threading.Thread(target=_viewer, args=(url, stop, frames), daemon=True)]
        for th in threads:
            th.start()
        time.sleep(1.0)
        tag = asyncio.run(_update_to_tag(url, gw, op, probes))  # the arm at rest at A
        t_load = time.monotonic()
        bare = {name: bare_loop.start(name) for name in ("asyncio", "uvloop")}
        try:
            driver = threading.Thread(target=_driver, args=(url, stop), daemon=True)
            driver.start()
            time.sleep(STEADY)  # the arm going to and fro, the operator streaming: T_r as the cell measures it
            steady = c.get("/v1/cell").json()
            stepped = asyncio.run(_steps(url, gw, op, steps))
            seconds = time.monotonic() - t_load
            cell = c.get("/v1/cell", params={"lateness_window": seconds}).json()
        finally:  # the bare loops never outlive the run, whatever fails
            for p in bare.values():
                p.terminate()
        floors = {name: bare_loop.finish(p) for name, p in bare.items()}
        stop.set()
        for th in (*threads, driver):
            th.join(timeout=5)
        alive = all(p.poll() is None for p in procs.values())
    rows = [json.loads(line) for line in record.read_text().splitlines() if line.strip()] if record.exists() else []
    scan_late = np.array([r["lateness"] for r in rows]) * 1e3 if rows else np.zeros(1)
    terms = steady["reaction_time"]
    ssm = steady["ssm"] or {}
    s_p0 = 2.0 * terms["reaction_time"] + ssm.get("c", 0.05) + ssm.get("z_d", 0.02) + ssm.get("z_r", 0.005)
    return {"config": cfg.name, "update_to_tag_ms": tag, "step": stepped, "tick_lateness_ms": cell["tick_lateness_ms"],
            "floors": floors, "reaction_time": terms, "s_p0_m": s_p0,
            "reaction_path_us": cell.get("reaction_path_us"),
            "view_fps": (len(frames) - 1) / (frames[-1] - frames[0]) if len(frames) > 1 else 0.0,
            "plc_scan_lateness_ms": {"p50": float(np.percentile(scan_late, 50)),
                                     "p99": float(np.percentile(scan_late, 99)), "max": float(scan_late.max())},
            "seconds_under_load": seconds, "processes_alive": alive}


def measure(probes: int = 100, steps: int = 60, logdir: Path = Path("out/bench-logs/reaction"),
            only: int | None = None) -> list[dict]:
    """Every configuration (or only the one numbered ``only``), one after the other."""
    out = []
    for k, cfg in enumerate(CONFIGS):
        if only is not None and k != only:
            continue
        d = logdir / str(k)
        d.mkdir(parents=True, exist_ok=True)
        out.append(run(cfg, probes, steps, d))
    return out


def _pct(x: list[float], q: float) -> float:
    return float(np.percentile(x, q)) if x else float("nan")


def section(results: list[dict]) -> list[str]:
    """The reaction-time section of docs/benchmarks.md."""
    lines = [
        "## Reaction time (issue 8): human step to override, tick lateness, T_r",
        "",
        "Real processes on loopback (`bench/reaction.py`): gateway, PLC (pybullet), service with the shipped "
        "model, an operator streaming keypoints over HTTP, the live view's stream open, a driver moving the arm "
        f"between {A} and {B} m; the bare loops (`bench/bare_loop.py`) and the wire poller (`bench/wire_poller.py`, "
        "a pymodbus master polling holding registers 2-3 every 0.5 ms) run as their own processes beside them. "
        "Human step to override: the operator's forearm (a capsule along x beside the arm's path) steps 5 cm "
        "towards the cruising arm in one update (25 ms after the one before: 2 m/s), from 2 cm outside where the "
        "monitor starts slowing it; the time from writing that `PUT /v1/human` on a raw keep-alive socket until "
        "the poller reads holding register 3 (speed override, 0.01 %) dropping or register 2 (command mode) at 2. "
        "Beside it, the floors in the same run: a bare HTTP round trip to the same server (`GET /healthz` on the "
        "same socket after each step) and the poller's bare Modbus round trip. Update to tag: the arm at rest, the "
        "wrist by 1 cm; until a poller reads the new `min_separation`. Tick lateness: the service's control task "
        "and the bare loops over the same seconds of load.",
        "",
        "| configuration | step to override p50 / p99 [ms] (n) | floor: HTTP round trip p50 / p99 [ms] | floor: Modbus "
        "round trip p50 / p99 [ms] | update to tag p50 / p99 [ms] (n) | control tick lateness p50 / p99 / max "
        "[ms], missed | bare stdlib loop | bare uvloop loop | PLC scan lateness p50 / p99 [ms] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def lat(d: dict | None) -> str:
        return "-" if not d else f"{d['p50']:.2f} / {d['p99']:.2f} / {d['max']:.2f}, {d['missed']:.0f}"

    for r in results:
        s, t, h = r["step"]["latency_ms"], r["update_to_tag_ms"], r["step"]["http_rtt_ms"]
        m = r["step"]["modbus_rtt_ms"] or (float("nan"), float("nan"), 0)
        lines.append(
            f"| {r['config']} | {_pct(s, 50):.2f} / {_pct(s, 99):.2f} ({len(s)}; {r['step']['no_reaction']} "
            f"without) | {_pct(h, 50):.2f} / {_pct(h, 99):.2f} | {m[0]:.2f} / {m[1]:.2f} | {_pct(t, 50):.2f} / "
            f"{_pct(t, 99):.2f} ({len(t)}) | {lat(r['tick_lateness_ms'])} | {lat(r['floors'].get('asyncio'))} | "
            f"{lat(r['floors'].get('uvloop'))} | {r['plc_scan_lateness_ms']['p50']:.2f} / "
            f"{r['plc_scan_lateness_ms']['p99']:.2f} |")
    stages = ("framework", "route", "tick", "queued", "write")
    lines += ["", "Where the time goes in the service (its own timers on the reaction path, p50 / p99 [us]): "
              "`framework` from the app receiving the request to the handler (FastAPI's routing, dependencies, "
              "validation), `route` the handler (the tracker's checks and envelopes), `tick` the controller's tick, "
              "`queued` the block waiting for the link, `write` the Modbus write until the gateway acknowledges.",
              "", "| configuration | " + " | ".join(stages) + " |", "|---|" + "---:|" * len(stages)]
    for r in results:
        st = r.get("reaction_path_us") or {}
        lines.append(f"| {r['config']} | " + " | ".join(
            f"{st[k]['p50']:.0f} / {st[k]['p99']:.0f}" if k in st else "-" for k in stages) + " |")
    lines += ["", "T_r as the service measured it (p99 terms, read after 8 s of the arm cruising) and S_p(0) = "
              "2.0 m/s T_r + C + Z_d + Z_r:", "",
              "| configuration | sensing [ms] | processing [ms] | arm response [ms] | T_r [ms] | update interval p99 "
              "[ms] | S_p(0) [m] |", "|---|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        x = r["reaction_time"]
        lines.append(f"| {r['config']} | {x['sensing'] * 1e3:.1f} | {x['processing'] * 1e3:.1f} | "
                     f"{x['arm_response'] * 1e3:.1f} | {x['reaction_time'] * 1e3:.1f} | "
                     f"{x['update_interval'] * 1e3:.1f} | {r['s_p0_m']:.3f} |")
    d = results[-1]
    lines += ["", f"The live view's event stream, open all along: {d['view_fps']:.1f} frames/s received (goal: at "
              f"least 20: **{'met' if d['view_fps'] >= 20 else 'NOT met'}**)."]
    s = d["step"]["latency_ms"]
    floor = d["floors"].get("uvloop") or {"p99": float("nan"), "missed": 0}
    tick = d["tick_lateness_ms"]
    lines += [
        "",
        "Goals (issue 8), for the default configuration (the last row) in this run: human step to override p99 at "
        f"most 5 ms: **{'met' if _pct(s, 99) <= 5 else 'NOT met'}** ({_pct(s, 99):.2f}); p50 at most 2 ms: "
        f"**{'met' if _pct(s, 50) <= 2 else 'NOT met'}** ({_pct(s, 50):.2f}); tick lateness p99 at most 1.3x the "
        f"bare uvloop loop's: **{'met' if tick['p99'] <= 1.3 * floor['p99'] else 'NOT met'}** "
        f"({tick['p99']:.2f} against {floor['p99']:.2f} ms); missed ticks no more than the bare loop's: "
        f"**{'met' if tick['missed'] <= floor['missed'] else 'NOT met'}** ({tick['missed']:.0f} against "
        f"{floor['missed']:.0f}); T_r at most 25 ms: "
        f"**{'met' if d['reaction_time']['reaction_time'] <= 0.025 else 'NOT met'}** "
        f"({d['reaction_time']['reaction_time'] * 1e3:.1f} ms).",
        "",
    ]
    return lines


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--probes", type=int, default=100)
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--out", type=Path, default=Path("out/bench-logs/reaction.json"))
    p.add_argument("--only", type=int, help="run only this configuration (0-based)")
    a = p.parse_args(argv)
    results = measure(a.probes, a.steps, only=a.only)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(results, indent=2) + "\n")
    print("\n".join(section(results)))  # noqa: T201
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
