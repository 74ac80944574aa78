"""When the scenario clock starts: a wall-clock time written to a file once the cell is up.

The task runner waits until the service is connected and knows the arm, then writes scenario
time 0 a little ahead (``START_LEAD``); the PLC (which places the operator's true body) and the
operator's tracker (which sends the keypoints) read it from the same file. A start fixed at
launch instead (``--t0``) begins the scenario on a loaded machine before the cell is up.

    t0 = begin(path)                         # the task runner, once: now + START_LEAD
    t0 = wait(path)                          # the operator's tracker: blocks until written
    t0 = read(path)                          # the PLC, between scans: None until written
"""

from __future__ import annotations

import os
import time
from pathlib import Path

START_LEAD = 0.5  # scenario time 0 is this long after the file is written: both readers see it first [s]
POLL = 0.01  # a waiting reader looks this often [s]


def write(path: Path, t0: float) -> None:
    """Write scenario time 0 (wall clock [s since the epoch]) atomically: a reader sees all of it or nothing."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(f"{t0!r}\n")
    os.replace(tmp, path)


def begin(path: Path) -> float:
    """Start the scenario clock ``START_LEAD`` from now: write it to ``path`` and return it [s since the epoch]."""
    t0 = time.time() + START_LEAD
    write(path, t0)
    return t0


def read(path: Path) -> float | None:
    """Scenario time 0 [s since the epoch] if it has been written, else None."""
    try:
        return float(path.read_text())
    except FileNotFoundError:
        return None


def wait(path: Path, timeout: float | None = None) -> float:
    """Block until scenario time 0 is written; TimeoutError after ``timeout`` [s] (None: no limit)."""
    deadline = None if timeout is None else time.monotonic() + timeout
    while (t0 := read(path)) is None:
        if deadline is not None and time.monotonic() > deadline:
            raise TimeoutError(f"{path}: the scenario's start was not written within {timeout} s")
        time.sleep(POLL)
    return t0


def clear(path: Path) -> None:
    """Remove a start left by an earlier run, before its processes are launched."""
    path.unlink(missing_ok=True)
