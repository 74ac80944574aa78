"""The scenario's start shared through a file: all or nothing, waited for, and not left from an earlier run."""

import threading
import time

import pytest

from simulator import start


def test_a_start_is_none_until_written_then_exactly_what_was_written(tmp_path):
    path = tmp_path / "t0"
    assert start.read(path) is None
    t0 = time.time() + 0.5
    start.write(path, t0)
    assert start.read(path) == t0
    assert not (tmp_path / "t0.tmp").exists()  # written aside and renamed: never half a number
    before = time.time()
    begun = start.begin(path)  # the task runner's: a little ahead of now
    assert start.read(path) == begun and begun - before >= start.START_LEAD


def test_a_reader_waits_for_the_start_and_gives_up_after_its_timeout(tmp_path):
    path = tmp_path / "t0"
    writer = threading.Timer(0.1, start.write, (path, 123.25))
    writer.start()
    began = time.monotonic()
    assert start.wait(path, timeout=5.0) == 123.25
    assert time.monotonic() - began >= 0.09
    with pytest.raises(TimeoutError, match="not written within"):
        start.wait(tmp_path / "never", timeout=0.05)


def test_clearing_removes_an_earlier_runs_start(tmp_path):
    path = tmp_path / "t0"
    start.write(path, 1.0)
    start.clear(path)
    assert start.read(path) is None
    start.clear(path)  # and nothing to clear is no error
