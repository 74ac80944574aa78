"""The replanner's record of plan jobs (SPADER_PLAN_RECORD): what the cell planned, replayed offline."""

import asyncio
import gc
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bench.replay_plans import replay
from service.control.replanner import PlanContext, PlanJob, Replanner, auto_planner, recorded_jobs
from service.core.arm import HOME_POSTURE
from service.core.arm_plan import ArmPlan, ArmProblem
from service.core.envelope import build_envelope
from service.core.ik import solve
from service.core.pipeline import PlanProblem

from ...helpers import ended, running

START, GOAL = np.array([0.1, 0.15, 0.3]), np.array([0.5, 0.15, 0.3])


def _job(k: int) -> PlanJob:
    person = build_envelope({"head": (0.3, 0.9, 0.62), "left_wrist": (0.3, 0.45, 0.3 + 0.01 * k),
                             "right_wrist": (0.05, 0.8, 0.12)}, hand_radius=0.165)
    seed, _ = solve(START, HOME_POSTURE, HOME_POSTURE)
    return PlanJob(PlanContext(k, 0, "new move", 0.0, start=START), PlanProblem(START, GOAL, person),
                   ArmProblem(seed=seed, posture=HOME_POSTURE, body=person, reaction_time=0.03, sensing_z=0.02))


def test_every_finished_job_is_recorded_in_order_and_replays_to_the_same_plan(tmp_path):
    planner = auto_planner(None)
    replanner = Replanner(planner, record=tmp_path / "plans")

    async def run_jobs() -> None:
        for k in range(3):
            replanner.submit(_job(k))
        while replanner.busy:
            await asyncio.sleep(0.01)

    asyncio.run(run_jobs())
    outcomes = replanner.take()
    records = recorded_jobs(tmp_path / "plans")
    assert [r["job"].context.move_id for r in records] == [0, 1, 2]  # as they finished
    for outcome, rec in zip(outcomes, records, strict=True):
        assert rec["cpu"] == outcome.cpu > 0.0 and rec["seconds"] == outcome.seconds and rec["error"] is None
        again = planner(rec["job"])  # the same problem, the same plan
        assert isinstance(again, ArmPlan) and isinstance(outcome.result, ArmPlan)
        np.testing.assert_allclose(again.trajectory.coeffs, outcome.result.trajectory.coeffs)
    out = replay([tmp_path / "plans"], repeat=1)
    assert out["alone_cpu"]["n"] == 3 and out["alone_cpu"]["p50"] > 0.0
    assert all(j["ok"] for j in out["jobs"])



def test_the_planner_process_runs_at_the_niceness_asked_for_and_plans_whole_arm():
    from service.control.replanner import PlannerProcess

    async def in_process() -> tuple[int, ArmPlan]:
        process = PlannerProcess(None, niceness=3)
        try:
            await process.start()
            niceness = await process.call(os.nice, 0)
            assert await process.call(gc.get_freeze_count) > 10_000  # its warm heap is out of the collector's scans
            before = time.perf_counter()
            result, seconds, cpu, began = await process.run(_job(0))
            assert cpu > 0.0 and seconds > 0.0 and before < began < time.perf_counter() - seconds
            return niceness, result
        finally:
            process.close()

    niceness, result = asyncio.run(in_process())
    assert niceness == os.nice(0) + 3
    assert isinstance(result, ArmPlan) and result.ok


def test_a_whole_arm_job_is_stamped_when_sent_and_its_outcome_and_record_keep_it_unstamped(tmp_path):
    """The budget counts from the send (``ArmProblem.sent``); a replay offline counts from its own start."""
    seen: list[tuple[float | None, float]] = []
    planner = auto_planner(None)

    def stamping(job: PlanJob):
        seen.append((job.arm.sent, time.perf_counter()))
        return planner(job)

    replanner = Replanner(stamping, record=tmp_path / "plans")

    async def run_jobs() -> float:
        submitted = time.perf_counter()
        replanner.submit(_job(0))
        replanner.submit(_job(1))  # waits behind the first: stamped when it is sent, not when submitted
        while replanner.busy:
            await asyncio.sleep(0.01)
        return submitted

    submitted = asyncio.run(run_jobs())
    (sent0, began0), (sent1, began1) = seen
    assert submitted <= sent0 <= began0 < sent1 <= began1
    assert all(o.job.arm.sent is None for o in replanner.take())
    assert all(r["job"].arm.sent is None for r in recorded_jobs(tmp_path / "plans"))


def test_the_planner_process_reads_the_clock_the_service_stamps_its_jobs_with():
    """``time.perf_counter`` is one clock (CLOCK_MONOTONIC) for the service and its planner process."""
    from service.control.replanner import PlannerProcess

    async def in_process() -> tuple[float, float, float]:
        process = PlannerProcess(None)
        try:
            await process.start()
            before = time.perf_counter()
            there = await process.call(time.perf_counter)
            return before, there, time.perf_counter()
        finally:
            process.close()

    before, there, after = asyncio.run(in_process())
    assert before <= there <= after


def test_a_planner_process_that_dies_fails_its_job_and_the_next_job_gets_a_new_one():
    from service.control.replanner import PlannerDied, PlannerProcess

    async def in_process() -> tuple[int, int, ArmPlan]:
        process = PlannerProcess(None)
        try:
            await process.start()
            first = await process.call(os.getpid)
            asyncio.get_running_loop().call_later(0.2, os.kill, first, signal.SIGKILL)
            with pytest.raises(PlannerDied):
                await process.call(time.sleep, 30.0)  # the job it has when it dies
            # its replacement is started at once, to be warm for the next plan
            live = [p.pid for p in multiprocessing.active_children() if p.name == "spader-planner"]
            assert live and first not in live
            second = await process.call(os.getpid)
            os.kill(second, signal.SIGKILL)  # and one that dies between two jobs
            assert ended([second])
            with pytest.raises(PlannerDied):
                await process.call(os.getpid)
            result, *_ = await process.run(_job(0))
            return first, second, result
        finally:
            process.close()

    first, second, result = asyncio.run(in_process())
    assert second != first and ended([first])
    assert isinstance(result, ArmPlan) and result.ok


def test_a_planner_call_that_raises_raises_in_the_service_and_the_process_goes_on():
    from service.control.replanner import PlannerProcess

    async def in_process() -> tuple[int, int]:
        process = PlannerProcess(None)
        try:
            before = await process.call(os.getpid)
            with pytest.raises(ZeroDivisionError):
                await process.call(divmod, 1, 0)
            return before, await process.call(os.getpid)
        finally:
            process.close()

    before, after = asyncio.run(in_process())
    assert before == after


def _refuse() -> None:
    raise ValueError("refused on load")


class _Unloadable:
    """Pickles in the planner process; unpickling it in the service raises."""

    def __reduce__(self) -> tuple:
        return (_refuse, ())


def _unloadable() -> _Unloadable:
    return _Unloadable()


def test_an_answer_that_does_not_unpickle_fails_its_call_and_the_next_call_still_answers():
    from service.control.replanner import PlannerProcess

    async def in_process() -> int:
        process = PlannerProcess(None)
        try:
            with pytest.raises(ValueError, match="refused on load"):
                await asyncio.wait_for(process.call(_unloadable), 30.0)  # not left waiting
            return await asyncio.wait_for(process.call(os.getpid), 30.0)
        finally:
            process.close()

    assert asyncio.run(in_process()) > 0


def test_a_closed_planner_process_fails_every_call_and_starts_nothing_again():
    from service.control.replanner import PlannerDied, PlannerProcess

    async def in_process() -> None:
        process = PlannerProcess(None)
        pid = await process.call(os.getpid)
        running = asyncio.ensure_future(process.call(time.sleep, 30.0))
        await asyncio.sleep(0.2)
        process.close()  # the service stops with a plan in the process
        with pytest.raises(PlannerDied):
            await asyncio.wait_for(running, 10.0)
        with pytest.raises(PlannerDied, match="closed"):
            await process.call(os.getpid)
        assert ended([pid])
        assert not [p for p in multiprocessing.active_children() if p.name == "spader-planner"]

    asyncio.run(in_process())


def test_a_planner_process_ends_with_a_service_killed_outright():
    # SIGKILL: no shutdown runs at all; the worker must not outlive the process that started it
    script = ("import asyncio, os, time\n"
              "from service.control.replanner import PlannerProcess\n"
              "async def main():\n"
              "    p = PlannerProcess(None)\n"
              "    await p.start()\n"
              "    print(await p.call(os.getpid), flush=True)\n"
              "    time.sleep(60)\n"
              "asyncio.run(main())\n")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                            cwd=Path(__file__).parents[3])
    try:
        worker = int(proc.stdout.readline())
        assert running(worker)
        proc.kill()
        proc.wait(timeout=10)
        assert ended([worker]), "the planner process outlived its service"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
