"""`make soak`: the cell for ten minutes under load, with a randomly working operator, counted.

Real processes (gateway, PLC with the pybullet arm, service, operator at 100 Hz), two mbpoll
masters polling both tag blocks every 100 ms, an HTTP client polling ``/v1/cell`` at 5 Hz and
the live view's event stream open. A driver commands one random goal after another. Counted:
moves done, failed or timed out, collisions in pybullet (must be 0), protective stops by
reason, the service's tick lateness, and the memory of the service and the PLC. The figures go
to ``out/soak/soak.json`` and to the soak section of ``docs/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np
from tqdm import tqdm

from bench.doc import write_between
from gateway.tags import FEEDBACK_COUNT, SETPOINT_COUNT
from service.core.grid import DEFAULT_GRID
from simulator import start as start_file
from simulator.cell import STARTUP_TIMEOUT, free_port, generic_reason, processes, wait_ready
from simulator.record import contacts, tool_speed, true_separation
from simulator.record import in_motion as arm_in_motion
from simulator.scenarios import SOAK, SOAK_SECONDS

WARM_UP = 60.0  # memory is compared from here on [s]
MOVE_TIMEOUT = 25.0  # a move not done by then counts as timed out and the next goal is sent [s]
BEGIN, END = "<!-- soak:begin -->", "<!-- soak:end -->"


def _rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def run(seconds: float, out: Path) -> dict:
    """Soak for ``seconds`` of moves; returns the figures."""
    out.mkdir(parents=True, exist_ok=True)
    gw, http = free_port(), free_port()
    url = f"http://127.0.0.1:{http}"
    record = out / "plc.jsonl"
    t0_file = out / "t0"  # scenario time 0, written once the cell is up
    start_file.clear(t0_file)
    cmds = {
        "gateway": ["gateway", "--port", str(gw)],
        "plc": ["plc", "--gateway-port", str(gw), "--scenario", SOAK.name, "--t0-file", str(t0_file),
                "--record", str(record)],
        "serve": ["serve", "--port", str(http), "--gateway-port", str(gw)],
        "human": ["human", "--url", url, "--scenario", SOAK.name, "--t0-file", str(t0_file),
                  "--rate", "100"],
    }
    rng = np.random.default_rng(11)
    moves = {"done": 0, "failed": 0, "timed_out": 0}
    timed_out_waits: dict[str, float] = {}  # where the moves that timed out spent their time, by reason [s]
    durations: list[float] = []
    stop = threading.Event()
    polls = {"cell": 0, "frames": 0}
    mbpoll = shutil.which("mbpoll")
    with processes(cmds, out / "logs") as procs, httpx.Client(base_url=url, timeout=5.0) as client:
        wait_ready(client, procs, timeout=STARTUP_TIMEOUT)
        t0 = start_file.begin(t0_file)
        masters = [subprocess.Popen([mbpoll, "-m", "tcp", "-p", str(gw), "-a", "1", "-0", "-t", table, "-r", "0",
                                     "-c", str(count), "-l", "100", "127.0.0.1"],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                   for table, count in (("3", FEEDBACK_COUNT), ("4", SETPOINT_COUNT))] if mbpoll else []

        def poll_cell() -> None:
            with httpx.Client(base_url=url, timeout=5.0) as c:
                while not stop.is_set():
                    with contextlib.suppress(httpx.HTTPError):
                        c.get("/v1/cell")
                        polls["cell"] += 1
                    time.sleep(0.2)

        def view() -> None:
            with contextlib.suppress(httpx.HTTPError), httpx.Client(base_url=url, timeout=None) as c, \
                    c.stream("GET", "/v1/stream") as r:
                for line in r.iter_lines():
                    polls["frames"] += line.startswith("data:")
                    if stop.is_set():
                        return

        threads = [threading.Thread(target=f, daemon=True) for f in (poll_cell, view)]
        for th in threads:
            th.start()
        time.sleep(max(0.0, t0 - time.time()))
        start = time.time()
        rss0: dict[str, float] = {}
        with tqdm(total=int(seconds), desc="soak [s]", disable=not sys.stderr.isatty()) as bar:
            while (elapsed := time.time() - start) < seconds:
                if not rss0 and elapsed > WARM_UP:
                    rss0 = {n: _rss_mib(procs[n].pid) for n in ("serve", "plc")}
                goal = rng.uniform(DEFAULT_GRID.box_lo + 0.05, DEFAULT_GRID.box_hi - 0.05)
                sent = time.time()
                move = client.post("/v1/moves", json={"goal": goal.tolist()}).json()
                state, waited, last = "sent", {}, sent
                while time.time() - sent < MOVE_TIMEOUT:
                    now_state = client.get(f"/v1/moves/{move['id']}").json()
                    state, now = now_state["state"], time.time()
                    if state in ("waiting", "stopped", "planning"):
                        why = f"{state}: {generic_reason(now_state['reason'])}"
                        waited[why] = waited.get(why, 0.0) + (now - last)
                    last = now
                    if state in ("done", "failed"):
                        break
                    time.sleep(0.1)
                key = state if state in ("done", "failed") else "timed_out"
                moves[key] += 1
                if key == "timed_out":
                    for why, secs in waited.items():
                        timed_out_waits[why] = timed_out_waits.get(why, 0.0) + secs
                if key == "done":
                    durations.append(time.time() - sent)
                bar.n = int(min(time.time() - start, seconds))
                bar.refresh()
        rss1 = {n: _rss_mib(procs[n].pid) for n in ("serve", "plc")}
        cell = client.get("/v1/cell").json()
        stop.set()
        for m in masters:
            m.terminate()
        alive = {n: p.poll() is None for n, p in procs.items()}
    rows = [json.loads(line) for line in record.read_text().splitlines() if line.strip()]
    dist = true_separation(rows)
    speed = tool_speed(rows)
    moving = (speed > 0.05) & np.array([r["mode"] == 1 for r in rows])
    margin = np.array([r["separation"] - r["s_p"] for r in rows])[moving]
    in_motion = arm_in_motion(rows)
    collisions, at_rest = contacts(rows)
    return {
        "seconds": seconds, "moves": moves, "move_seconds_p50": float(np.median(durations)) if durations else None,
        "collisions": collisions,
        "contacts_with_the_arm_at_rest": at_rest,
        "true_min_separation_m": float(dist.min()),
        "true_min_separation_arm_in_motion_m": float(dist[in_motion].min()) if in_motion.any() else None,
        "worst_separation_minus_s_p_while_moving_m": float(margin.min()) if len(margin) else None,
        "protective_stops": int(sum(cell["stop_counts"].values())), "stop_reasons": cell["stop_counts"],
        "tick_lateness_ms": cell["tick_lateness_ms"], "rss_mib_after_warm_up": rss0, "rss_mib_end": rss1,
        "scans": len(rows), "http_polls": polls["cell"], "view_frames": polls["frames"],
        "mbpoll_masters": len(masters), "processes_alive_at_end": alive,
        "timed_out_waits_s": dict(sorted(timed_out_waits.items(), key=lambda kv: -kv[1])),
    }


def markdown(r: dict) -> str:
    """The soak section of docs/benchmarks.md."""
    grow = {n: r["rss_mib_end"][n] - r["rss_mib_after_warm_up"].get(n, float("nan")) for n in r["rss_mib_end"]}
    lines = [
        BEGIN,
        "## Soak: ten minutes of the cell under load",
        "",
        f"`make soak` on {time.strftime('%Y-%m-%d')}: {r['seconds']:.0f} s of random moves with a randomly working "
        "operator (scenario `soak`: every 1.5 to 4 s each hand rests or reaches into the cell), human updates at "
        f"100 Hz, {r['mbpoll_masters']} mbpoll masters polling both blocks every 100 ms, `/v1/cell` polled at 5 Hz "
        "and the live view's stream open.",
        "",
        "| figure | value |",
        "|---|---:|",
        f"| moves done / failed / timed out (25 s) | {r['moves']['done']} / {r['moves']['failed']} / "
        f"{r['moves']['timed_out']} |",
        f"| move time p50 [s] | {r['move_seconds_p50']:.2f} |" if r["move_seconds_p50"] else "| move time | - |",
        f"| collisions: contact in pybullet while the arm moves (scans) | {r['collisions']} |",
        f"| the operator's hand reaching into the arm at rest (scans) | {r['contacts_with_the_arm_at_rest']} |",
        f"| true minimum separation while the arm moves [m] | {r['true_min_separation_arm_in_motion_m']:.3f} |",
        f"| true minimum separation at any time [m] | {r['true_min_separation_m']:.3f} |",
        f"| worst separation - S_p while moving [m] | {r['worst_separation_minus_s_p_while_moving_m']:.3f} |",
        f"| protective stops | {r['protective_stops']} |",
        f"| tick lateness p50 / p99 / max [ms] (last 200 s) | {r['tick_lateness_ms']['p50']:.2f} / "
        f"{r['tick_lateness_ms']['p99']:.2f} / {r['tick_lateness_ms']['max']:.2f} |",
        f"| missed ticks | {r['tick_lateness_ms']['missed']:.0f} |",
        f"| service memory after warm-up -> end [MiB] | {r['rss_mib_after_warm_up'].get('serve', 0):.1f} -> "
        f"{r['rss_mib_end']['serve']:.1f} ({grow['serve']:+.1f}) |",
        f"| PLC memory after warm-up -> end [MiB] | {r['rss_mib_after_warm_up'].get('plc', 0):.1f} -> "
        f"{r['rss_mib_end']['plc']:.1f} ({grow['plc']:+.1f}) |",
        f"| PLC scans / HTTP polls / view frames | {r['scans']} / {r['http_polls']} / {r['view_frames']} |",
        f"| every process alive at the end | {all(r['processes_alive_at_end'].values())} |",
        "",
        "The random operator reaches to random points of the cell, sometimes where the arm stands; a contact "
        "then is the hand meeting an arm that had already stopped (the arm moved at most 5 mm/s over the 10 scans "
        "before), counted apart from collisions.",
        "",
        "Protective stops by reason (numbers left out):",
        "",
        "| reason | count |",
        "|---|---:|",
        *[f"| {k} | {v} |" for k, v in sorted(r["stop_reasons"].items(), key=lambda kv: -kv[1])],
        "",
        *([f"Where the {r['moves']['timed_out']} moves that timed out spent their {MOVE_TIMEOUT:.0f} s (seconds over "
           "all of them, by the move's state and reason, numbers left out):",
           "",
           "| state: reason | seconds |",
           "|---|---:|",
           *[f"| {k} | {v:.1f} |" for k, v in r["timed_out_waits_s"].items()],
           ""] if r.get("timed_out_waits_s") else []),
        END,
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=SOAK_SECONDS - WARM_UP)
    ap.add_argument("--out", type=Path, default=Path("out/soak"))
    ap.add_argument("--doc", type=Path, default=Path("docs/benchmarks.md"))
    a = ap.parse_args(argv)
    r = run(a.seconds, a.out)
    (a.out / "soak.json").write_text(json.dumps(r, indent=2) + "\n")
    section = markdown(r)
    write_between(a.doc, BEGIN, END, section)
    print(section)  # noqa: T201
    ok = r["collisions"] == 0 and all(r["processes_alive_at_end"].values())
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
