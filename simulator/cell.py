"""`spader cell`: the whole cell on loopback as separate processes, an operator, a task, a report.

Starts ``spader gateway``, ``spader plc``, ``spader serve`` and ``spader human`` (the same
commands as docker/compose.yaml). The operator is a built-in scenario's or a file's
(``--operator``, see ``simulator.operator``); it is written to ``out/operator.jsonl`` and both
the PLC's world (the truth) and the tracker (what the service is told) play that file. The
task is the scenario's or a file's (``--task``, see ``simulator.task``): the goals are
commanded one after another, with their dwell, until the task or the run's duration ends.
Every process is stopped at the end (also on failure or Ctrl-C). Written to ``out/``: the
report (``report.json``), the PLC's flight record (``plc.jsonl``), the processes' logs
(``logs/``) and the plots of paper Fig. 12 to 17. Exit status 0 only if every move of the task
ended at its goal (a run cut by its duration: every move but the one in progress) with no
collision and the tool under the speed cap at every scan.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np

from gateway.tags import JOB_STATUS_COUNT, JOB_STATUS_HR, SETPOINT_COUNT
from service.core.envelope import DEFAULT_CLEARANCE, build_envelope
from service.core.trajectory import MAX_SPEED_CAP
from service.layout import LayoutError
from service.layout import load as load_layout

from . import operator as operator_file
from . import start as start_file
from . import task as task_file
from .conveyor import BeltLayout
from .conveyor import dump as dump_belt
from .operator import Operator, Trace
from .production import Production
from .record import RECORD_FLUSH, arm_speed, contacts, in_motion, tool_speed, true_separation
from .record import load as record_rows
from .scenarios import SCENARIOS, Scenario, layout_production
from .task import Task

STARTUP_TIMEOUT = 60.0  # the longest the four processes may take to come up [s]
GOAL_TOLERANCE = 0.005  # the goal is reached when the tool is this close at the end [m]
POLL = 0.05  # the task runner polls its move this often [s]
EVENT_POLL = 0.5  # ... and the controller's events this often, for the console [s]
MODBUS_PORT, HTTP_PORT = 5020, 8000  # the documented ports of `make cell`

log = logging.getLogger("spader.cell")


def free_port() -> int:
    """An ephemeral TCP port that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# Settings of `spader serve` in the cell unless the environment or the run gives its own. On one machine the service
# shares its cores with the emulated plant (the PLC and the pybullet arm), which a real cell runs on hardware of its
# own: the control loop at SCHED_FIFO 20 and the planner at 19 (service/control/scheduling.py) stand for that.
CELL_SERVICE_DEFAULTS = {"SPADER_REALTIME_PRIORITY": "20"}


@contextlib.contextmanager
def processes(
    commands: dict[str, list[str]], logdir: Path, env: dict[str, str] | None = None
) -> Iterator[dict[str, subprocess.Popen]]:
    """Start every command as its own process group; stop them all at the end, whatever happens.

    Each gets this process's environment over ``CELL_SERVICE_DEFAULTS``, and ``env`` over both.
    """
    exe = str(Path(sys.executable).parent / "spader")
    logdir.mkdir(parents=True, exist_ok=True)
    procs: dict[str, subprocess.Popen] = {}
    logs = []
    try:
        for name, args in commands.items():
            log_file = (logdir / f"{name}.log").open("w")
            logs.append(log_file)
            procs[name] = subprocess.Popen([exe, *args], stdout=log_file, stderr=subprocess.STDOUT,
                                           start_new_session=True,
                                           env={**CELL_SERVICE_DEFAULTS, **os.environ, **(env or {})})
        yield procs
    finally:
        for p in procs.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        for log_file in logs:
            log_file.close()


def wait_ready(client: httpx.Client, procs: dict[str, subprocess.Popen], timeout: float = 30.0) -> None:
    """Block until the service is connected and knows the arm; raise if a process dies or it takes too long."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        for name, p in procs.items():
            if p.poll() is not None:
                raise RuntimeError(f"{name} exited with status {p.returncode} during start-up")
        with contextlib.suppress(httpx.HTTPError):
            cell = client.get("/v1/cell").json()
            if cell["connected"] and cell["robot"]["tool"] is not None:
                return
        time.sleep(0.1)
    raise TimeoutError("the cell did not come up")


@dataclass(frozen=True, eq=False)
class CellRun:
    """One run: the operator (None: nobody in the cell), the task, how long at most, the service's settings."""

    name: str
    operator: Operator | None
    task: Task
    duration: float | None = None  # task time after which no new move is commanded and the run ends [s]
    service_env: dict[str, str] = field(default_factory=dict)  # SPADER_* settings of `spader serve`
    operator_seconds: float = 20.0  # how much of a scenario's operator is written to the file [s]
    move_source: str = "http"  # who commands the task: the task runner over HTTP, or the PLC's job table ("plc")
    production: Callable[[Task], Production] = Production  # how the task runner offers the task's goals
    belt: BeltLayout | None = None  # a conveyor: the PLC's program picks its parts and places them (move source: plc)
    cell: Path | None = None  # the cell's layout file (docs/layout.md): the service's and the PLC's (None: the shipped)

    @staticmethod
    def of(sc: Scenario, timeout: float | None = None) -> CellRun:
        """A built-in scenario's run; ``timeout`` [s] overrides its single move's timeout."""
        task = sc.task
        if timeout is not None and not sc.goals:
            task = task.model_copy(update={"move_timeout": timeout})
        return CellRun(sc.name, sc, task, task.duration, operator_seconds=sc.duration + (10.0 if sc.goals else 0.0),
                       move_source="plc" if sc.belt is not None else "http", belt=sc.belt)


@dataclass
class MoveRecord:
    """One commanded move as the task runner saw it (wall-clock times [s])."""

    goal: tuple[float, float, float]  # the goal it ended at (of several offered: the one the service chose last)
    sent: float
    ended: float
    state: str  # done, failed, timed out, cut (the run's duration ended it)
    reason: str
    planner: str
    replans: int
    waited: dict[str, float]  # seconds the move spent waiting or stopped, by reason
    offered: list[int] = field(default_factory=list)  # the task's goals it offered (indexes)
    goal_index: int = 0  # the task's goal it ended at
    switches: int = 0  # changes of the chosen goal after the arm set off
    kind: str = "move"  # move, pick or place
    part: int | None = None  # a pick's or a place's part


def _ports(ports: tuple[int, int] | None) -> tuple[int, int]:
    return ports if ports is not None else (free_port(), free_port())


def _check_free(port: int) -> None:
    """Raise, naming the port and the option, when something already listens on ``port``.

    With SO_REUSEADDR, as the servers bind: connections of an earlier run still in TIME_WAIT
    (a cell just stopped, a compose run just before) do not count, a listener does.
    """
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            raise OSError(f"port {port} is in use on 127.0.0.1 (another cell running?); choose others with "
                          "--modbus-port and --http-port") from None


class EventPrinter:
    """Prints the controller's plans, replans and stops (``GET /v1/cell`` events) once each, as they happen."""

    def __init__(self) -> None:
        self.seen = 0.0  # wall time of the last event printed [s]
        self.polled = 0.0

    def poll(self, client: httpx.Client, say: Callable[[str], None]) -> None:
        """Say the events since the last poll."""
        self.polled = time.time()
        with contextlib.suppress(httpx.HTTPError):
            for e in client.get("/v1/cell").json().get("events", []):
                if e["t"] <= self.seen or e["kind"] not in ("plan", "replan", "stop", "switch"):
                    continue
                self.seen = e["t"]
                if e["kind"] == "stop":
                    say(f"  protective stop: {e['reason']}")
                elif e["kind"] == "switch":
                    say(f"  switch: {e['reason']}")
                else:
                    say(f"  {e['kind']} ({e['reason']}): {e['planner']}, {len(e['waypoints'])} waypoints")


def run_task(client: httpx.Client, run: CellRun, t0: float, say: Callable[[str], None],
             events: EventPrinter | None = None) -> list[MoveRecord]:
    """Command the task's moves in turn from task time ``first_move_at``; returns every move as it ended.

    Each move offers the goals the task's order gives (``simulator.production``): one, or with
    ``"order": "any"`` the goals pending in the cycle, as a move with alternatives. With
    ``events``, the controller's plans, replans, switches and stops are said as they happen.
    """
    task = run.task
    end = None if run.duration is None else t0 + task.first_move_at + run.duration
    time.sleep(max(0.0, t0 + task.first_move_at - time.time()))
    records: list[MoveRecord] = []
    production = run.production(task)
    k = 0
    while (offer := production.offer()) is not None and (end is None or time.time() < end):
        goals = [list(production.goal(i)) for i in offer]
        sent = time.time()
        move = client.post("/v1/moves", json={"goal": goals[0]} if len(goals) == 1 else {"goals": goals}).json()
        say(f"move {k + 1} to " + (_xyz(goals[0]) if len(goals) == 1 else f"one of {len(goals)} goals") + " commanded")
        waited: dict[str, float] = {}
        state = {"state": "sent", "reason": "", "planner": "none", "replans": 0, "goal_index": 0, "switches": []}
        outcome = "timed out"
        last = sent
        while True:
            time.sleep(POLL)
            now = time.time()
            if events is not None and now - events.polled >= EVENT_POLL:
                events.poll(client, say)
            state = client.get(f"/v1/moves/{move['id']}").json()
            if state["state"] in ("waiting", "stopped", "planning"):
                key = f"{state['state']}: {generic_reason(state['reason'])}"
                waited[key] = waited.get(key, 0.0) + (now - last)
            last = now
            if state["state"] in ("done", "failed"):
                outcome = state["state"]
                break
            if now - sent > task.move_timeout:
                break
            if end is not None and now >= end:
                outcome = "cut"
                break
        chosen = offer[int(state["goal_index"])]
        rec = MoveRecord(production.goal(chosen), sent, time.time(), outcome, state["reason"], state["planner"],
                         int(state["replans"]), waited, offer, chosen, len(state["switches"]))
        records.append(rec)
        if events is not None:
            events.poll(client, say)
        say(f"move {k + 1}: {outcome} after {rec.ended - rec.sent:.1f} s"
            + (f" at {_xyz(rec.goal)}" if len(offer) > 1 else "")
            + f" ({rec.planner}, {rec.replans} replans" + (f", {rec.switches} switches" if rec.switches else "")
            + (f"; {outcome}: {rec.reason}" if outcome in ("failed", "timed out") and rec.reason else "") + ")")
        if outcome == "cut":
            break
        dwell = production.ended(chosen, outcome == "done")
        time.sleep(dwell)
        k += 1
    return records


def _xyz(p: object) -> str:
    x, y, z = (float(v) for v in p)  # type: ignore[attr-defined]
    return f"({x:.2f}, {y:.2f}, {z:.2f}) m"


JOBS_LOG = "jobs.jsonl"  # the PLC's production program's log, in a run's output


def follow_jobs(path: Path, run: CellRun, t0: float, say: Callable[[str], None],
                procs: dict[str, subprocess.Popen] | None) -> list[MoveRecord]:
    """The moves of the PLC's production program, as its log (``simulator.plc_program``) says them, until it ends."""
    deadline = t0 + run.task.first_move_at + (run.duration or 3600.0) + run.task.move_timeout + 10.0
    seen: list[MoveRecord] = []
    while time.time() < deadline:
        lines = [json.loads(x) for x in path.read_text().splitlines() if x.strip()] if path.exists() else []
        for line in lines[len(seen):]:
            if line.get("end"):
                return seen
            rec = MoveRecord(tuple(line["goal"]), line["sent"], line["ended"], line["state"], line["reason"],  # type: ignore[arg-type]
                             "none", 0, line["waited"], line["offered"], line["goal_index"], line["switches"],
                             line.get("kind", "move"), line.get("part"))
            seen.append(rec)
            what = f"{rec.kind} of part {rec.part}" if rec.part is not None else "job"
            say(f"{what} {line['seq']}: {rec.state} after {rec.ended - rec.sent:.1f} s at {_xyz(rec.goal)}"
                + (f", {len(rec.offered)} offered" if rec.offered else "")
                + (f", {rec.switches} switches" if rec.switches else "")
                + (f" ({rec.reason})" if rec.reason != "none" else ""))
        if procs is not None and procs["plc"].poll() is not None:
            raise RuntimeError(f"the PLC exited with status {procs['plc'].returncode} during the production")
        time.sleep(POLL)
    raise TimeoutError("the PLC's production program did not end in time")


def generic_reason(reason: str) -> str:
    """A reason without its numbers, so that waits can be summed by kind."""
    import re

    return re.sub(r"-?\d+(\.\d+)?", "#", reason)[:120]


def run_cell(run: CellRun | str, out: Path, timeout: float | None = None, view: bool = False,
             ports: tuple[int, int] | None = None, say: Callable[[str], None] | None = None) -> dict:
    """Run the cell end to end on ``ports`` (Modbus, HTTP; default ephemeral); returns the report.

    ``say`` gets the run's console lines (processes up, moves, plans, replans, stops); none by default.
    """
    if isinstance(run, str):
        run = CellRun.of(SCENARIOS[run], timeout)
    printer = EventPrinter() if say is not None else None
    say = say or (lambda _line: None)
    out.mkdir(parents=True, exist_ok=True)
    gw_port, http_port = _ports(ports)
    for port in (gw_port, http_port):
        _check_free(port)
    url = f"http://127.0.0.1:{http_port}"
    token = secrets.token_urlsafe(24)  # a fresh bearer token per run, shared through the environment only
    record = out / "plc.jsonl"
    t0_file = out / "t0"  # scenario time 0, written once the cell is up (simulator.start)
    start_file.clear(t0_file)
    trace = _operator_trace(run)
    operator_path = out / "operator.jsonl"
    operator_file.write_jsonl(trace, operator_path)
    start = ",".join(repr(float(v)) for v in run.task.start)
    commands = {
        "gateway": ["gateway", "--port", str(gw_port)],
        "plc": ["plc", "--gateway-port", str(gw_port), "--operator", str(operator_path), "--start", start,
                "--t0-file", str(t0_file), "--record", str(record)],
        "serve": ["serve", "--port", str(http_port), "--gateway-port", str(gw_port)],
        "human": ["human", "--url", url, "--operator", str(operator_path), "--t0-file", str(t0_file)],
    }
    env = {"SPADER_TOKEN": token, "SPADER_VIEW_RECORD": str(out / "view.jsonl"), **run.service_env}
    if run.cell is not None:  # every process of the cell reads its layout: the planner's box and model, the PLC's guard
        env["SPADER_CELL"] = str(run.cell.resolve())
        commands["plc"] += ["--cell", str(run.cell.resolve())]
    if run.belt is not None:  # the PLC drives the conveyor and picks and places its parts through the job table
        belt_path = out / "belt.json"
        dump_belt(run.belt, belt_path)
        (out / JOBS_LOG).unlink(missing_ok=True)
        commands["plc"] += ["--belt", str(belt_path), "--pick-place", "--jobs-log", str(out / JOBS_LOG),
                            "--duration", repr(float(run.duration or run.task.duration or 60.0))]
        env["SPADER_MOVE_SOURCE"], env["SPADER_PARTS"] = "plc", "1"
    elif run.move_source == "plc":  # the PLC's program runs the task through the job table; the service takes it
        task_path = out / "task.json"
        task_path.write_text(task_file.dump(run.task.model_copy(update={"duration": run.duration})))
        (out / JOBS_LOG).unlink(missing_ok=True)
        commands["plc"] += ["--task", str(task_path), "--jobs-log", str(out / JOBS_LOG)]
        env["SPADER_MOVE_SOURCE"] = "plc"
    with processes(commands, out / "logs", env) as procs:
        moves, cell, t0 = _drive(run, out, url, token, t0_file, say, printer, procs, view=view, modbus_port=gw_port)
    return _report(run, out, record, moves, cell, t0)  # the PLC has closed its record


def attach_cell(run: CellRun, out: Path, url: str, token: str | None, t0: float | Path, record: Path,
                say: Callable[[str], None] | None = None, modbus_port: int = MODBUS_PORT) -> dict:
    """Run the task on a cell whose processes run elsewhere (docker compose); returns the report.

    The service at ``url``; the operator's and the PLC's scenario clock starts at wall time
    ``t0`` [s], or, given a path, when this writes it there once the cell is up; the PLC's
    flight record at ``record`` (a shared volume).
    """
    printer = EventPrinter() if say is not None else None
    moves, cell, t0 = _drive(run, out, url, token, t0, say or (lambda _line: None), printer, None,
                         modbus_port=modbus_port)
    time.sleep(2 * RECORD_FLUSH)  # the PLC, still running, flushes its record every second
    return _report(run, out, record, moves, cell, t0)


def _drive(run: CellRun, out: Path, url: str, token: str | None, t0: float | Path, say: Callable[[str], None],
           printer: EventPrinter | None, procs: dict[str, subprocess.Popen] | None, view: bool = False,
           modbus_port: int = MODBUS_PORT) -> tuple[list[MoveRecord], dict, float]:
    """Wait for the cell, start the scenario clock (``t0`` a path) and run the task.

    Returns the moves, the controller's last view of the cell and scenario time 0 [s since the epoch].
    """
    auth = {"Authorization": f"Bearer {token}"} if token else {}
    with httpx.Client(base_url=url, timeout=5.0, headers=auth) as client:
        wait_ready(client, procs or {}, timeout=STARTUP_TIMEOUT if procs is not None else 120.0)
        if isinstance(t0, Path):
            t0 = start_file.begin(t0)
        say(f"cell up: gateway (Modbus/TCP 127.0.0.1:{modbus_port}), PLC with the pybullet arm, service {url} "
            f"(live view {url}/, API {url}/docs), operator; logs in {out / 'logs'}/")
        say(f"  read the tags while it runs: mbpoll -m tcp -p {modbus_port} -0 -1 -t 4 -r 0 -c {SETPOINT_COUNT} "
            f"127.0.0.1 (setpoint block), mbpoll -m tcp -p {modbus_port} -0 -1 -t 3:float -B -r 4 -c 3 127.0.0.1 "
            "(tool position, mm)")
        if view:  # the live view; the token is for the page's controls, shown here only
            import webbrowser

            say(f"live view: {url}/  (token for the controls: {token})")
            webbrowser.open(f"{url}/")
        if run.move_source == "plc":
            say(f"  the PLC's job table: mbpoll -m tcp -p {modbus_port} -0 -1 -t 4 -r {JOB_STATUS_HR} "
                f"-c {JOB_STATUS_COUNT} 127.0.0.1 (job status: taken sequence, state, reason, chosen, switches, "
                "move id, source)")
            moves = follow_jobs(out / JOBS_LOG, run, t0, say, procs)
        else:
            moves = run_task(client, run, t0, say, printer)
        cell = client.get("/v1/cell").json()
        time.sleep(0.3)  # a few more scans of the arm at rest
    return moves, cell, t0


def _report(run: CellRun, out: Path, record: Path, moves: list[MoveRecord], cell: dict, t0: float) -> dict:
    """The report and the plots from the PLC's flight record and the task runner's moves."""
    rows = record_rows(record)
    report = summarise(run, rows, moves, cell, t0)
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    plot(run, rows, cell, out)
    return report


def _operator_trace(run: CellRun) -> Trace:
    """The operator of the run as the file both processes play (an absent operator: nobody, all along)."""
    if isinstance(run.operator, Trace):
        return run.operator
    if run.operator is None:
        return Trace(np.array([0.0]), np.zeros((1, 3, 3)), np.array([False]))
    return operator_file.sample(run.operator, run.operator_seconds)


def summarise(run: CellRun, rows: list[dict], moves: list[MoveRecord], cell: dict, t0: float) -> dict:
    """Figures of the run from the PLC's per-scan record, the task runner's moves and the service's events."""
    tool = np.array([r["tool"] for r in rows]).reshape(-1, 3)
    dist = true_separation(rows)
    moving = in_motion(rows)
    collisions, at_rest = contacts(rows)
    events = cell.get("events", [])
    final = tool[-1] if len(tool) else np.full(3, np.nan)
    lateness = np.array([r["lateness"] for r in rows]) if rows else np.zeros(1)
    busy = np.array([r.get("busy", 0.0) for r in rows]) if rows else np.zeros(1)
    wall = np.array([r["t"] for r in rows]) if rows else np.zeros(0)
    dt = np.diff(wall, append=wall[-1]) if len(wall) else np.zeros(0)
    active = np.zeros(len(rows), bool)
    for m in moves:
        active |= (wall >= m.sent) & (wall <= m.ended)
    standstill = float(np.sum(dt[active & ~moving]))
    done = [m for m in moves if m.state == "done"]
    last = moves[-1] if moves else None
    reached = bool(last is not None and last.state == "done"
                   and float(np.linalg.norm(final - np.array(last.goal))) <= GOAL_TOLERANCE)
    finished = [m for m in moves if m.state != "cut"]
    task_seconds = ((moves[-1].ended - (t0 + run.task.first_move_at)) if moves else 0.0)
    span = run.duration if run.duration is not None else task_seconds
    waited: dict[str, float] = {}
    for m in moves:
        for k, v in m.waited.items():
            waited[k] = waited.get(k, 0.0) + v
    speed = tool_speed(rows)
    return {
        "scenario": run.name,
        "t0": t0,  # the wall time the operator's clock started at [s]
        "start": list(run.task.start),
        "goal": list(last.goal) if last else None,
        "goal_reached": reached,
        "all_moves_done": bool(finished) and all(m.state == "done" for m in finished),
        "final_tool": final.tolist(),
        "move": last.__dict__ if last else None,
        "moves": [m.__dict__ | {"seconds": m.ended - m.sent} for m in moves],
        "moves_done": len(done),
        "moves_failed": sum(m.state == "failed" for m in moves),
        "moves_timed_out": sum(m.state == "timed out" for m in moves),
        "task_seconds": span,
        "moves_per_minute": 60.0 * len(done) / span if span > 0 else 0.0,
        "standstill_s": standstill,
        "waiting_s_by_reason": dict(sorted(waited.items(), key=lambda kv: -kv[1])),
        "replans": int(sum(e["kind"] == "replan" for e in events)),
        "protective_stops": [e["reason"] for e in events if e["kind"] == "stop"],
        "true_min_separation_m": _finite(dist.min()) if len(dist) else None,  # None: no operator in the world
        "true_min_separation_moving_m": _finite(dist[moving].min()) if moving.any() else None,
        "clearance_m": DEFAULT_CLEARANCE,
        "collisions": collisions,  # contact while the arm moves (pybullet, a body with hands)
        "contacts_with_the_arm_at_rest": at_rest,
        "peak_tool_speed_mps": float(speed.max()) if len(speed) else 0.0,
        "speed_cap_mps": MAX_SPEED_CAP,  # the tool's cap (ISO 10218-1 reduced speed), at the PLC's measured tool
        "speed_cap_held": bool(float(speed.max()) <= MAX_SPEED_CAP) if len(speed) else True,
        "peak_arm_speed_mps": float(arm_speed(rows).max()) if rows else 0.0,
        "slowed_scans": int(sum(1 for r in rows if r.get("mode") == 1 and 0.0 < r.get("override", 1.0) < 0.95)),
        "scans": len(rows),
        "plc_scan_lateness_ms": {"p50": float(np.percentile(lateness, 50) * 1e3),
                                 "p99": float(np.percentile(lateness, 99) * 1e3)},
        "plc_scan_busy_ms": {"p50": float(np.percentile(busy, 50) * 1e3), "p99": float(np.percentile(busy, 99) * 1e3)},
        "reaction_time_s": cell.get("reaction_time"),
        "plan_ms": cell.get("plan_ms"),
        "posture_deviation_m": cell.get("posture_deviation_m"),  # the controller's contract (docs/controller.md)
        "tick_lateness_ms": cell.get("tick_lateness_ms"),  # the service's control task, over the samples it keeps
        "scheduling": cell.get("scheduling"),  # the control loop's and the planner's, as in effect
        "service_settings": run.service_env,
        **(parts_figures(rows, moves, span, moving) if run.belt is not None else {}),
        "events": events,
    }


def parts_figures(rows: list[dict], moves: list[MoveRecord], span: float, moving: np.ndarray) -> dict:
    """Pick and place: parts placed (per minute), jobs failed, and the arm's true distance to the parts.

    A scan at a part distance of 0 or less is a collision of the arm or its carried part with a part
    (pybullet; the part the gripper goes down to or rises from, left out: ``simulator.plc.GRIP_ZONE``).
    """
    d = np.array([r.get("part_distance") if r.get("part_distance") is not None else np.inf for r in rows])
    placed = sum(1 for m in moves if m.kind == "place" and m.state == "done")
    return {
        "parts_placed": placed,
        "parts_per_minute": 60.0 * placed / span if span > 0 else 0.0,
        "picks_done": sum(1 for m in moves if m.kind == "pick" and m.state == "done"),
        "picks_failed": sum(1 for m in moves if m.kind == "pick" and m.state not in ("done", "cut")),
        "places_failed": sum(1 for m in moves if m.kind == "place" and m.state not in ("done", "cut")),
        "part_collisions": int(np.sum(d <= 0.0)),
        "least_part_distance_m": _finite(float(d.min())) if len(d) else None,
        "least_part_distance_moving_m": _finite(float(d[moving].min())) if moving.any() else None,
    }


def plot(run: CellRun, rows: list[dict], cell: dict, out: Path) -> None:
    """PNG plots like the paper's: 3D path with waypoints and the human; p, v, a per axis; separation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        return
    t = np.array([r["sim_t"] for r in rows])
    tool = np.array([r["tool"] for r in rows])
    sp = np.array([r["setpoint"] for r in rows])
    v = np.array([r["setpoint_v"] for r in rows])
    a = np.array([r["setpoint_a"] for r in rows])
    dist = true_separation(rows)
    s_p = np.array([r["s_p"] for r in rows])
    monitored = np.array([r["separation"] for r in rows])
    events = cell.get("events", [])

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*tool.T, color="tab:blue", label="tool (pybullet)")
    ax.scatter(*run.task.start, marker="o", s=60, color="k", label="start")
    for g in [goal.at for goal in run.task.goals]:
        ax.scatter(*g, marker="s", s=60, color="k")
    colours = plt.cm.viridis(np.linspace(0, 0.8, max(len(events), 1)))
    for e, c in zip(events[-12:], colours[-12:], strict=False):
        for w in e.get("waypoints", []):
            ax.scatter(*w, marker="+", s=80, color="red")
        human = e.get("human")
        if human:
            env = build_envelope(human["keypoints"], human.get("sigma"))
            for end_a, end_b, radius in zip(env.a, env.b, env.radius, strict=True):
                seg = np.linspace(end_a, end_b, 12)
                ax.plot(*seg.T, color=c, linewidth=3, alpha=0.6)
                ax.scatter(*end_b, color=c, s=(radius * 400) ** 2 / 40, alpha=0.25)
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", xlim=(0.05, 0.55), ylim=(0.05, 0.7), zlim=(0.05, 0.65),
           title=f"{run.name}: tool path, waypoints (+), operator at each (re)plan")
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(out / "path3d.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for k, axis in enumerate("xyz"):
        axes[0].plot(t, sp[:, k], label=axis)
        axes[1].plot(t, v[:, k], label=axis)
        axes[2].plot(t, a[:, k], label=axis)
    axes[1].plot(t, np.linalg.norm(v, axis=1), "k--", label="|v|")
    for ax_, name in zip(axes, ("position [m]", "velocity [m/s]", "acceleration [m/s²]"), strict=True):
        ax_.set_ylabel(name)
        ax_.grid(alpha=0.3)
        ax_.legend(fontsize=8, ncol=4)
    axes[2].set_xlabel("PLC time [s] (the setpoint block as the PLC read it each scan)")
    fig.tight_layout()
    fig.savefig(out / "pva.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t, dist, label="true min distance, arm links to the operator's body with hands (pybullet)")
    moving = np.array([r["mode"] == 1 for r in rows])
    ax.plot(t, np.where(moving, monitored, np.nan), color="tab:green", linewidth=0.8,
            label="monitored separation, arm links to the envelope (while moving)")
    ax.plot(t, np.where(moving, s_p, np.nan), color="tab:orange", linewidth=0.8, label="S_p (while moving)")
    ax.axhline(DEFAULT_CLEARANCE, color="r", linestyle="--", label="clearance")
    finite = dist[np.isfinite(dist)]
    ax.set(xlabel="PLC time [s]", ylabel="separation [m]",
           ylim=(0, min(1.0, float(np.max(finite)) + 0.05) if len(finite) else 1.0))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "separation.png", dpi=110)
    plt.close(fig)


def _exit_on_signal(signum: int, _frame: object) -> None:
    """SIGTERM or SIGHUP: leave through ``processes``' cleanup, which stops the cell's processes too."""
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``spader cell``."""
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _exit_on_signal)
    p = argparse.ArgumentParser(prog="spader cell", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="fig17", choices=sorted(SCENARIOS),
                   help="the built-in operator and task (collab: the collaborative task of docs/benchmarks.md)")
    p.add_argument("--operator", type=Path, help="an operator file instead of the scenario's (.jsonl, .csv, .bvh)")
    p.add_argument("--bvh-map", default="", metavar="KEY=JOINT,...",
                   help="a BVH operator's joints for head, left_wrist and right_wrist "
                        "(default head=Head,left_wrist=LeftHand,right_wrist=RightHand)")
    p.add_argument("--bvh-scale", type=float, default=0.01, help="a BVH operator's units in metres (0.01: cm)")
    p.add_argument("--bvh-offset", default="0,0,0", metavar="X,Y,Z",
                   help="where a BVH operator's origin is in the cell [m]")
    p.add_argument("--task", type=Path, help="a task file instead of the scenario's (JSON)")
    p.add_argument("--duration", type=float, help="end the task after this long [s] (default: the task's)")
    p.add_argument("--move-source", choices=("http", "plc"), default="http",
                   help="who commands the task: a task runner over HTTP (default), or the PLC's production program "
                        "through the job table (the service in PLC job mode)")
    p.add_argument("--cell", type=Path, help="the cell's layout file (TOML, docs/layout.md): the service plans in its "
                   "box with its model, the PLC guards its [plc] box (default: the shipped cell)")
    p.add_argument("--out", type=Path, default=Path("out"))
    p.add_argument("--timeout", type=float, default=None, help="longest wait for one move to end [s]")
    p.add_argument("--view", action="store_true", help="open the live view in a browser")
    p.add_argument("--modbus-port", type=int, default=MODBUS_PORT)
    p.add_argument("--http-port", type=int, default=HTTP_PORT)
    p.add_argument("--attach", metavar="URL", help="start no process: run the task on the cell whose service is "
                   "at URL (docker compose), with --t0 or --t0-file, and --record")
    p.add_argument("--t0", type=float, help="with --attach: the wall time the operator's clock started at [s]")
    p.add_argument("--t0-file", type=Path, help="with --attach: once the cell is up, start the operator's and the "
                   "PLC's clock by writing it to this file (theirs)")
    p.add_argument("--record", type=Path, help="with --attach: the PLC's flight record")
    a = p.parse_args(argv)
    if a.attach and ((a.t0 is None) == (a.t0_file is None) or a.record is None):
        p.error("--attach needs one of --t0 and --t0-file, and --record")
    logging.getLogger("httpx").setLevel(logging.WARNING)
    sc = SCENARIOS[a.scenario]
    try:
        layout = load_layout(a.cell) if a.cell is not None else None
        if layout is not None and a.scenario == "production":  # the layout's own: its station, fixture and box
            sc = layout_production(layout)
        run = CellRun.of(sc, a.timeout)
        if a.operator:
            trace = operator_file.load(a.operator, operator_file.parse_joint_map(a.bvh_map), a.bvh_scale,
                                       operator_file.parse_offset(a.bvh_offset))
            run = CellRun(a.operator.stem, trace, run.task, run.duration)
        if a.task:
            task = task_file.load(a.task, layout)
            if a.timeout is not None:
                task = task.model_copy(update={"move_timeout": a.timeout})
            run = CellRun(run.name if a.operator else a.task.stem, run.operator, task, task.duration,
                          operator_seconds=run.operator_seconds)
    except (operator_file.OperatorFileError, task_file.TaskFileError, LayoutError, ValueError) as exc:
        p.error(str(exc))
    if a.duration is not None:
        run = dataclasses.replace(run, duration=a.duration, operator_seconds=a.duration + 10.0)
    if a.cell is not None:
        if a.attach:
            p.error("--cell: the attached cell's processes read their own layout (SPADER_CELL, spader plc --cell)")
        run = dataclasses.replace(run, cell=a.cell)
    if a.move_source != "http":
        if a.attach:
            p.error("--move-source plc runs the PLC's program in the cell's PLC process: not with --attach")
        run = dataclasses.replace(run, move_source=a.move_source)
    a.out.mkdir(parents=True, exist_ok=True)

    def say(line: str) -> None:
        print(line, flush=True)  # noqa: T201 - the run's console

    try:
        if a.attach:
            report = attach_cell(run, a.out, a.attach, os.environ.get("SPADER_TOKEN"),
                                 a.t0 if a.t0 is not None else a.t0_file, a.record, say, a.modbus_port)
        else:
            report = run_cell(run, a.out, view=a.view, ports=(a.modbus_port, a.http_port), say=say)
    except (OSError, RuntimeError, TimeoutError) as exc:
        print(f"spader cell: {exc}", file=sys.stderr)  # noqa: T201
        return 1
    ok = report["all_moves_done"] and report["collisions"] == 0 and report["speed_cap_held"]
    if run.belt is not None:  # pick and place: a failed job is retried by the PLC's program, a collision is not
        ok = report["collisions"] == 0 and report["speed_cap_held"] and report["part_collisions"] == 0 and \
            report["parts_placed"] > 0
        print(f"parts: {report['parts_placed']} placed ({report['parts_per_minute']:.1f} a minute), picks failed "  # noqa: T201
              f"{report['picks_failed']}, places failed {report['places_failed']}, least distance to a part while "
              f"moving {_m(report['least_part_distance_moving_m'])}, collisions with parts {report['part_collisions']}")
    print(  # noqa: T201 - the command's summary
        f"{report['scenario']}: {report['moves_done']} of {len(report['moves'])} moves done, goal reached "
        f"{report['goal_reached']}, replans {report['replans']}, protective stops {len(report['protective_stops'])}, "
        f"true min separation while moving {_m(report['true_min_separation_moving_m'])} "
        f"(clearance {report['clearance_m']:.3f} m), peak tool speed {report['peak_tool_speed_mps']:.3f} m/s "
        f"(cap {report['speed_cap_mps']:.2f}{'' if report['speed_cap_held'] else ': NOT HELD'}), "
        f"collisions {report['collisions']}; report in {a.out}/report.json"
    )
    return 0 if ok else 1


def _finite(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def _m(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f} m"
