"""One plan at a time off the event loop, its task kept and watched, its result handed back with its context.

The controller asks for a plan (``PlanJob``) with the context it was made in; the
replanner runs ``core.pipeline.plan`` (or ``core.arm_plan.plan_arm``) off the loop and hands
back a ``PlanOutcome``, the result or the exception. Whether the result is still of use is the
controller's decision, made in its tick from that context.

Off the loop is a worker thread, or in the service a worker process (``PlannerProcess``): a
plan holds the GIL between its numba kernels for tens of milliseconds, and the loop that
waits for it to read a feedback block or a human update adds that to the reaction time. A
process can run at a lower priority (``Settings.planner_niceness``; by default the same: a niced planner
waited for the CPU in the cell's bursts, and the control loop, which sleeps between ticks, kept them at either),
or at a real-time one, one below the control loop's (``Settings.realtime_priority``, ``control.scheduling``).
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import gc
import logging
import multiprocessing
import os
import pickle
import signal
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..core.arm_plan import ArmPlan, ArmProblem, plan_arm
from ..core.choice import Choice, MoveOff, choose
from ..core.geometry import FloatArray
from ..core.pipeline import PlanProblem, PlanResult, WaypointProposer, plan
from . import scheduling

SLOW_PLAN = 0.05  # plans slower than this are logged [s]
log = logging.getLogger("spader.replanner")


@dataclass(frozen=True, eq=False)
class PlanContext:
    """What a plan was made for: the move, the controller's generation, and where it starts."""

    move_id: int
    generation: int  # the controller's state generation when it was asked for
    purpose: str  # new move, resume, human update, shortcut...
    requested: float  # monotonic [s]
    traj_id: int | None = None  # in motion: the trajectory it continues
    tau_switch: float | None = None  # in motion: trajectory time of that trajectory it starts from [s]
    start: FloatArray | None = None  # from rest: where the arm stands [m]
    parts_at: float | None = None  # with parts: the monotonic time [s] the plan's t = 0 was verified against them for

    @property
    def from_rest(self) -> bool:
        """True for a plan from a standing arm."""
        return self.tau_switch is None


@dataclass(frozen=True, eq=False)
class PlanJob:
    """A planning problem and its context; with ``arm``, planned and verified whole-arm (``core.arm_plan``).

    With ``goals`` (and ``arm``), the planner chooses one of them (``core.choice``): ``problem.goal``
    is then the current choice, ``current`` its index when re-choosing, ``move_off`` the monitor's
    rule for a standing arm.
    """

    context: PlanContext
    problem: PlanProblem
    arm: ArmProblem | None = None
    strategy: str = "auto"  # the tool planner's strategy when not whole-arm; "direct" with goals: no planning
    goals: FloatArray | None = None  # (k, 3) [m]
    current: int | None = None
    move_off: MoveOff | None = None
    penalties: FloatArray | None = None  # (k,) the expected wait for the operator at each goal (core.reach) [s]


@dataclass(frozen=True, eq=False)
class PlanOutcome:
    """A finished job: its result, or the error the planner raised; how long it took [s], and in the planner [s]."""

    job: PlanJob
    result: PlanResult | ArmPlan | Choice | None
    error: str | None = None
    seconds: float = 0.0  # from the job's start to its result, the worker thread's scheduling included
    compute: float = 0.0  # in the planner itself, wall clock (its preemption by other processes included) [s]
    cpu: float = 0.0  # ... of which its thread ran on a CPU [s]
    way_there: float = 0.0  # from the job's start to the planner's (the pipe and the planner's wake-up) [s]


Planner = Callable[[PlanJob], "PlanResult | ArmPlan | Choice"]


def auto_planner(model: WaypointProposer | None) -> Planner:
    """The service's planner, with ``model`` for the learned proposals.

    Whole-arm (``plan_arm``) when the job says so, else the tool's ``strategy``.
    """

    def run(job: PlanJob) -> PlanResult | ArmPlan | Choice:
        if job.goals is not None and job.arm is not None:
            return choose(job.problem, job.goals, job.arm, model, job.current, direct_only=job.strategy == "direct",
                          move_off=job.move_off, penalties=job.penalties)
        if job.arm is not None:
            return plan_arm(job.problem, job.arm, model)
        return plan(job.problem, job.strategy, model)

    return run


def warm_up(model: WaypointProposer | None) -> float:
    """Plan once, whole-arm, around a person in the way; returns the seconds it took.

    The first plan of a process loads numba's kernels from their cache, builds the search's
    lattice and runs the model's session for the first time (a few hundred milliseconds): done
    here, before the control task starts, not in the first move.
    """
    from ..core import ik
    from ..core.arm import HOME_POSTURE
    from ..core.envelope import build_envelope

    t0 = time.perf_counter()
    person = build_envelope({"head": (0.3, 0.9, 0.62), "left_wrist": (0.3, 0.45, 0.3),
                             "right_wrist": (0.05, 0.8, 0.12)}, hand_radius=0.165)
    start, goal = np.array([0.1, 0.15, 0.3]), np.array([0.5, 0.15, 0.3])
    seed, _ = ik.solve(start, HOME_POSTURE, HOME_POSTURE)
    for clearance in (0.1, 0.2):  # the second one is solved by the search
        problem = PlanProblem(start, goal, person, clearance=clearance)
        plan_arm(problem, ArmProblem(seed=seed, posture=HOME_POSTURE, body=person, reaction_time=0.03,
                                     sensing_z=0.02), model)
        plan(problem, "search", model)
    return time.perf_counter() - t0


_WORKER_PLANNER: Planner | None = None  # in a planner process: its planner, made by ``_start_worker``


PR_SET_PDEATHSIG = 1  # prctl(2): the signal this process gets when the thread that made it ends [-]


def _end_with_parent(parent: int) -> None:
    """In a planner process: end when the service that started it ends, however it ends.

    Linux's parent-death signal (SIGTERM): a service killed outright (SIGKILL, the OOM killer) or
    one whose pool had no time to stop its worker (uvicorn re-raises SIGTERM once its shutdown is
    done) leaves no planner behind. Started from the service's main thread (``PlannerProcess.call``
    spawns it on the event loop), which lives as long as the service. Elsewhere, nothing.
    """
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:  # the service ended before the signal was asked for
        os._exit(0)


def _start_worker(model_path: str | None, niceness: int, parent: int, realtime_priority: int = 0,
                  cell: str | None = None) -> None:
    """In a new planner process: end with ``parent``, set its priority, load the model (for ``cell``), warm up.

    ``realtime_priority`` > 0: ``SCHED_FIFO`` at that priority (a refusal is logged, and it runs time-shared).
    """
    global _WORKER_PLANNER
    from ..layout import load
    from ..mlp import load_or_warn

    _end_with_parent(parent)
    with contextlib.suppress(OSError):
        os.nice(niceness)
    if realtime_priority > 0:
        scheduling.realtime(realtime_priority, "the planner process")
    layout = load(cell) if cell is not None else None
    model, _ = load_or_warn(model_path, layout) if model_path is not None else (None, "")
    warm_up(model)
    _WORKER_PLANNER = auto_planner(model)
    # What the process holds once warm (modules, the model, numba's kernels: ~140,000 objects) is kept out of the
    # collector's scans, as the service's own start-up does (``service.app``): a full collection of them costs ~90 ms
    # of CPU, which would land in whichever plan it came in.
    gc.collect()
    gc.freeze()


class Timed(NamedTuple):
    """A job's result, the seconds it took in the planner (wall clock), the CPU seconds of them, and when it began."""

    result: PlanResult | ArmPlan | Choice
    seconds: float
    cpu: float
    began: float  # ``time.perf_counter`` when the planner began it: one clock with the service's (CLOCK_MONOTONIC)


def _timed_plan(planner: Planner, job: PlanJob) -> Timed:
    """``job`` planned by ``planner``, timed."""
    t0, c0 = time.perf_counter(), time.thread_time()
    result = planner(job)
    return Timed(result, time.perf_counter() - t0, time.thread_time() - c0, t0)


def _plan_in_worker(job: PlanJob) -> Timed:
    """In the planner process: ``job`` planned there, timed."""
    assert _WORKER_PLANNER is not None, "the planner process was not started"
    return _timed_plan(_WORKER_PLANNER, job)


class PlannerDied(RuntimeError):
    """The planner process ended (killed, crashed) before it answered; the next call starts a new one."""


def _serve(conn: Connection, model_path: str | None, niceness: int, parent: int, realtime_priority: int,
           cell: str | None = None) -> None:
    """The planner process: start (``_start_worker``), then answer every call until the service closes its end.

    Each ``(fn, args)`` is answered with ``(True, fn(*args))`` or ``(False, the exception)``.
    """
    _start_worker(model_path, niceness, parent, realtime_priority, cell)
    while True:
        try:
            fn, args = conn.recv()
        except (EOFError, OSError):
            return  # the service closed the pipe, or ended
        try:
            answer: tuple[bool, object] = (True, fn(*args))
        except Exception as exc:  # the service's Replanner turns it into an error outcome: a protective stop
            answer = (False, exc)
        try:
            conn.send(answer)
        except (pickle.PicklingError, TypeError, AttributeError) as exc:  # an exception that does not pickle
            conn.send((False, RuntimeError(f"{answer[1]!r} (not picklable: {exc})")))


class PlannerProcess:
    """The planner in a process of its own (spawned, ``niceness`` nicer than this one), with the model ``model_path``.

    ``realtime_priority`` > 0: the process runs at ``SCHED_FIFO`` with that priority (``control.scheduling``).
    One pipe to it, read by the event loop itself when the answer is there (``add_reader``): no helper
    thread between the loop and the planner (a process pool's two took a median 2.6 ms, p99 5.7 ms, of a
    plan's time in the cell, waiting for the interpreter lock beside the loop: the jobs a ``make bench``
    recorded, their time to the result less their time in the planner; 1.2 ms, p99 3 to 3.6 ms, since). One
    call at a time. A process that dies is replaced at once, warm for the next call; the call it had fails
    (``PlannerDied``: a protective stop). Once closed, nothing is started again. It ends with the service,
    however that ends (``_end_with_parent``).
    """

    def __init__(self, model_path: Path | str | None, niceness: int = 0, realtime_priority: int = 0,
                 cell: Path | str | None = None) -> None:
        self.model_path = None if model_path is None else str(model_path)
        self.cell = None if cell is None else str(cell)  # the layout file the model is checked against
        self.niceness = niceness
        self.realtime_priority = realtime_priority
        self._process: BaseProcess | None = None
        self._conn: Connection | None = None
        self._lock = asyncio.Lock()
        self._closed = False
        self._fail_waiting: Callable[[BaseException], None] | None = None  # fails the call waiting for an answer

    def _spawn(self) -> Connection:
        ctx = multiprocessing.get_context("spawn")
        ours, theirs = ctx.Pipe(duplex=True)
        process = ctx.Process(target=_serve, name="spader-planner", daemon=True,
                              args=(theirs, self.model_path, self.niceness, os.getpid(), self.realtime_priority,
                                    self.cell))
        process.start()
        theirs.close()
        self._process, self._conn = process, ours
        return ours

    def _discard(self) -> None:
        """Stop and forget the process (a call it runs is dropped); the next call starts a new one."""
        conn, process, self._conn, self._process = self._conn, self._process, None, None
        if self._fail_waiting is not None:  # a closed pipe is never readable: fail the call rather than leave it
            self._fail_waiting(PlannerDied("the planner process was stopped under its call"))
        if conn is not None:
            conn.close()
        if process is not None and process.is_alive():
            process.kill()
            process.join(5.0)

    def _replace(self) -> None:
        """After a death: a new process, warming up while the controller handles the failed call; none once closed."""
        self._discard()
        if self._closed:
            return  # the service is stopping (``close`` ended the process under a call): nothing to start
        log.error("the planner process died: a new one is started for the next plan")
        self._spawn()

    async def call(self, fn: Callable, *args: object) -> Any:  # noqa: ANN401 - whatever ``fn`` returns
        """``fn(*args)`` in the planner process (started first if there is none); its exception is raised here."""
        async with self._lock:
            if self._closed:
                raise PlannerDied("the planner process was closed: the service is stopping")
            if self._process is not None and not self._process.is_alive():  # it died between two calls
                self._replace()
                raise PlannerDied("the planner process had ended; a new one is starting")
            conn = self._conn if self._conn is not None else self._spawn()
            loop = asyncio.get_running_loop()
            answer: asyncio.Future[tuple[bool, Any]] = loop.create_future()

            def readable() -> None:
                loop.remove_reader(conn.fileno())
                if answer.done():
                    return
                try:
                    answer.set_result(conn.recv())
                except (EOFError, OSError) as exc:
                    answer.set_exception(PlannerDied(f"the planner process ended ({exc or 'end of pipe'})"))
                except Exception as exc:  # an answer that does not unpickle: fail the call, never leave it waiting
                    answer.set_exception(exc)

            def fail(exc: BaseException) -> None:
                with contextlib.suppress(ValueError, OSError):
                    loop.remove_reader(conn.fileno())
                if not answer.done():
                    answer.set_exception(exc)

            loop.add_reader(conn.fileno(), readable)
            self._fail_waiting = fail
            try:
                conn.send((fn, args))  # a job is a few kB, well within the pipe's buffer
                ok, value = await answer
            except PlannerDied:
                self._replace()
                raise
            except BaseException:  # cancelled (the service stops) or the pipe broke: its answer would be stale
                self._discard()  # its reader goes with it (``fail``)
                raise
            finally:
                self._fail_waiting = None
        if not ok:
            raise value
        return value

    async def start(self) -> float:
        """Start the process and wait until it is warm; the seconds that took."""
        t0 = time.perf_counter()
        await self.call(os.getpid)
        return time.perf_counter() - t0

    async def scheduling_policy(self) -> scheduling.Policy:
        """The planner process's scheduling, as in effect."""
        return await self.call(scheduling.describe)

    async def run(self, job: PlanJob) -> Timed:
        """``job`` planned in the planner process, timed there."""
        return await self.call(_plan_in_worker, job)

    def close(self) -> None:
        """Stop the process (a plan it runs is dropped) for good: a later call fails with ``PlannerDied``."""
        self._closed = True
        self._discard()


def record_job(directory: Path, outcome: PlanOutcome) -> Path:
    """Write ``outcome``'s job and its measured times [s] to ``directory`` (one pickle per job, numbered)."""
    path = directory / f"{time.time_ns()}.pkl"
    with path.open("wb") as f:
        pickle.dump({"job": outcome.job, "seconds": outcome.seconds, "compute": outcome.compute,
                     "cpu": outcome.cpu, "way_there": outcome.way_there, "error": outcome.error}, f)
    return path


def recorded_jobs(directory: Path) -> list[dict]:
    """The jobs ``record_job`` wrote to ``directory``, in the order they finished."""
    out = []
    for path in sorted(directory.glob("*.pkl"), key=lambda p: int(p.stem)):
        with path.open("rb") as f:
            out.append(pickle.load(f))  # noqa: S301 - the service's own record, read by the same code
    return out


def _stamped(job: PlanJob) -> PlanJob:
    """``job`` as sent now: a whole-arm job's budget counts from this moment (``ArmProblem.sent``).

    The outcome keeps the job unstamped, so a recorded job replays with its budget from the replay's start.
    """
    return job if job.arm is None else replace(job, arm=replace(job.arm, sent=job.arm.clock()))


class Replanner:
    """Runs jobs one after the other in a worker thread (or ``process``); finished outcomes wait in ``take``."""

    def __init__(self, planner: Planner, on_done: Callable[[], None] | None = None,
                 process: PlannerProcess | None = None, record: Path | None = None) -> None:
        self.planner = planner
        self.process = process
        self.record = record  # a directory every finished job is written to (``record_job``), or None
        if record is not None:
            record.mkdir(parents=True, exist_ok=True)
        self.on_done = on_done  # called on the event loop when an outcome is ready (wakes the control loop)
        self._queue: deque[PlanJob] = deque()
        self._done: list[PlanOutcome] = []
        self._task: asyncio.Task[None] | None = None

    @property
    def busy(self) -> bool:
        """True while a job runs or waits."""
        return bool(self._queue) or (self._task is not None and not self._task.done())

    def submit(self, job: PlanJob) -> None:
        """Run ``job`` after the ones before it."""
        self._queue.append(job)
        if self._task is None or self._task.done():
            self._task = asyncio.get_running_loop().create_task(self._work(), name="replan")
            self._task.add_done_callback(self._watch)

    def take(self) -> tuple[PlanOutcome, ...]:
        """The outcomes finished since the last call."""
        out, self._done = tuple(self._done), []
        return out

    def _timed(self, job: PlanJob) -> Timed:
        return _timed_plan(self.planner, job)

    async def _work(self) -> None:
        while self._queue:
            job = self._queue.popleft()
            t0 = time.perf_counter()
            sent = _stamped(job)
            try:
                if self.process is not None:
                    result, compute, cpu, began = await self.process.run(sent)
                else:
                    result, compute, cpu, began = await asyncio.to_thread(self._timed, sent)
                outcome = PlanOutcome(job, result, None, time.perf_counter() - t0, compute, cpu, max(began - t0, 0.0))
                if outcome.seconds > SLOW_PLAN:
                    log.info("slow plan (%s): %.0f ms, %.0f ms of it in the planner, %.0f ms on a CPU",
                             job.context.purpose, outcome.seconds * 1e3, compute * 1e3, cpu * 1e3)
            except Exception as exc:  # any planner failure is a protective stop, reported
                log.error("planner raised for %s: %s\n%s", job.context.purpose, exc, traceback.format_exc())
                outcome = PlanOutcome(job, None, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)
            self._done.append(outcome)
            if self.on_done is not None:
                self.on_done()
            if self.record is not None:  # the file's I/O off the loop: the control task keeps its ticks
                await asyncio.to_thread(record_job, self.record, outcome)

    def _watch(self, task: asyncio.Task[None]) -> None:
        """A worker that died (not cancelled) fails every job it still had: each becomes an outcome with the error."""
        if task.cancelled():
            return
        exc = task.exception()
        if exc is not None:
            log.error("replanner task died: %r", exc)
            while self._queue:
                self._done.append(PlanOutcome(self._queue.popleft(), None, f"replanner died: {exc!r}"))
            if self.on_done is not None:
                self.on_done()

    async def close(self) -> None:
        """Cancel the worker (a plan running in its thread finishes there and is dropped)."""
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        if self.process is not None:
            self.process.close()
