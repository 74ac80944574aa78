"""Real-time scheduling: asked for per thread, refused without the privilege, reported as in effect.

These run the real system calls. The machines that run the suite run it as root (the Makefile installs
Debian packages with apt-get), where SCHED_FIFO is granted; the refusal is shown by a process without
CAP_SYS_NICE.
"""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from service.control import scheduling
from service.control.scheduling import Policy

ROOT = Path(__file__).parents[3]
privileged = pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO needs CAP_SYS_NICE; the suite runs as root")


def _in_a_thread(fn):  # noqa: ANN001, ANN202 - a callable and its result
    """``fn()`` in a new thread (scheduling is per thread: the test's own is left as it is)."""
    out = {}
    t = threading.Thread(target=lambda: out.setdefault("value", fn()))
    t.start()
    t.join()
    return out["value"]


@privileged
def test_a_thread_asks_for_fifo_and_gets_it_and_what_it_starts_starts_time_shared():
    def run() -> tuple:
        before = scheduling.describe()
        refused = scheduling.realtime(20, "the test's thread")
        child = _in_a_thread(scheduling.describe)
        script = "from service.control import scheduling; print(scheduling.describe())"
        process = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT,
                                 timeout=60, check=True).stdout.strip()
        return before, refused, scheduling.describe(), child, process

    before, refused, during, child, process = _in_a_thread(run)
    assert refused is None
    assert before == Policy("SCHED_OTHER", 0)
    assert during == Policy("SCHED_FIFO", 20) and str(during) == "SCHED_FIFO 20"
    assert child == Policy("SCHED_OTHER", 0) and process == "SCHED_OTHER"  # SCHED_RESET_ON_FORK
    assert scheduling.describe() == Policy("SCHED_OTHER", 0)  # the test's own thread was never touched


@privileged
def test_restore_puts_a_thread_back_as_it_was():
    def run() -> tuple:
        scheduling.realtime(7, "the test's thread")
        was = scheduling.describe()
        scheduling.realtime(30, "the test's thread")
        scheduling.restore(was)
        return was, scheduling.describe()

    was, now = _in_a_thread(run)
    assert was == now == Policy("SCHED_FIFO", 7)


@privileged
def test_without_the_privilege_the_refusal_is_logged_and_the_thread_stays_time_shared():
    script = ("import logging\n"
              "logging.basicConfig(level=logging.WARNING, format='%(message)s')\n"
              "from service.control import scheduling\n"
              "print('refused:', scheduling.realtime(20, 'the control loop'))\n"
              "print('now:', scheduling.describe())\n")
    # root without CAP_SYS_NICE (util-linux's setpriv drops it from the bounding set, so exec grants it not)
    r = subprocess.run(["setpriv", "--bounding-set", "-sys_nice", sys.executable, "-c", script], capture_output=True,
                       text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "refused: SCHED_FIFO 20 refused (Operation not permitted)" in r.stdout
    assert "now: SCHED_OTHER" in r.stdout
    assert "the control loop runs time-shared" in r.stderr and "CAP_SYS_NICE" in r.stderr


@privileged
def test_the_planner_process_runs_at_the_realtime_priority_asked_for():
    from service.control.replanner import PlannerProcess

    async def in_process() -> Policy:
        process = PlannerProcess(None, realtime_priority=19)
        try:
            await process.start()
            return await process.scheduling_policy()
        finally:
            process.close()

    assert asyncio.run(in_process()) == Policy("SCHED_FIFO", 19)


def test_a_realtime_priority_of_1_is_refused_naming_the_field():
    from pydantic import ValidationError

    from service.settings import Settings

    with pytest.raises(ValidationError, match="realtime_priority") as err:
        Settings(realtime_priority=1)
    assert "no real-time priority below it for the planner process" in str(err.value)
    with pytest.raises(ValidationError, match="realtime_priority"):
        Settings(realtime_priority=99)
    assert Settings().realtime_priority == 0  # time-shared unless asked for
