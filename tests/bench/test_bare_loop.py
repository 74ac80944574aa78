"""The bare event loop, the floor measured beside a benchmark's run, as a process of its own."""

import time

from bench import bare_loop


def test_a_bare_loop_stopped_beside_a_run_reports_its_lateness():
    proc = bare_loop.start("uvloop")
    time.sleep(3.0)  # its interpreter starts, then it ticks at 100 Hz
    floor = bare_loop.finish(proc)
    assert proc.returncode == 0 and floor is not None
    assert floor["loop"] == "uvloop" and floor["samples"] >= 20
    assert 0.0 <= floor["p50"] <= floor["p99"] <= floor["max"] and floor["missed"] >= 0


def test_a_bare_loop_that_ended_by_itself_is_read_as_it_is():
    proc = bare_loop.start("asyncio", seconds=0.2)
    proc.wait(timeout=30)
    floor = bare_loop.finish(proc)
    assert floor is not None and floor["loop"] == "asyncio" and 1 <= floor["samples"] <= 21  # 0.2 s at 100 Hz at most
