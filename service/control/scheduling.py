"""Real-time scheduling of the control loop and the planner (Linux ``SCHED_FIFO``), asked for, never assumed.

With ``Settings.realtime_priority`` N > 0 the thread that runs the control loop takes
``SCHED_FIFO`` priority N and the planner process N - 1: the tick preempts the planner, and
the planner preempts every time-shared process (in the simulated cell: the PLC emulator with
the pybullet arm, the operator's stream, the gateway) instead of waiting for them. Measured
in the collaborative cell on 2 cores (docs/benchmarks.md): time-shared, the planner's p99
wall clock was 13.0 ms against 10.1 ms of CPU time; at ``SCHED_FIFO`` the two are the same.

Only the loop's thread is real time: it is set with ``SCHED_RESET_ON_FORK``, so every thread
and process it starts afterwards (the helper pool of ``asyncio.to_thread``: ``POST /v1/plan``,
file I/O; uvloop's lookup threads; a replacement planner process) starts time-shared. Keep N under
50, where a PREEMPT_RT kernel runs its interrupt threads (the sockets' among them), as
ros2_control advises. The kernel's real-time throttling (``sched_rt_runtime_us``, 95 % by
default) leaves every core to the time-shared processes for at least 5 % of each second.

Not a safety function: T_r is measured and S_p takes it, and a late tick is caught by the
PLC's watchdog. So a refusal (no ``CAP_SYS_NICE`` and no ``RLIMIT_RTPRIO``; in a container,
``cap_add: [SYS_NICE]`` and, under cgroup v1, a real-time runtime for it: dockerd's
``--cpu-rt-runtime``) is logged and the process runs time-shared; ``describe`` says what is
in effect (``GET /v1/cell`` ``scheduling``).
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

log = logging.getLogger("spader.scheduling")


@dataclass(frozen=True)
class Policy:
    """A thread's scheduling: the policy's name and its real-time priority (0 when time-shared)."""

    name: str
    priority: int

    def __str__(self) -> str:
        return f"{self.name} {self.priority}" if self.priority else self.name


_NAMES = {getattr(os, n): n for n in ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH", "SCHED_IDLE")
          if hasattr(os, n)}


_RESET_ON_FORK = getattr(os, "SCHED_RESET_ON_FORK", 0)


def describe(thread: int = 0) -> Policy:
    """The scheduling of ``thread`` (a Linux thread id; 0: the calling thread)."""
    if not hasattr(os, "sched_getscheduler"):
        return Policy("SCHED_OTHER", 0)
    policy = os.sched_getscheduler(thread) & ~_RESET_ON_FORK
    return Policy(_NAMES.get(policy, str(policy)), os.sched_getparam(thread).sched_priority)


def realtime(priority: int, who: str) -> str | None:
    """Put the calling thread at ``SCHED_FIFO`` ``priority`` (1 to 99); None, or why it stays as it is.

    The threads and processes it starts afterwards start time-shared (``SCHED_RESET_ON_FORK``).
    ``who`` names the thread in the warning a refusal logs.
    """
    if not hasattr(os, "sched_setscheduler"):
        reason = "this operating system has no SCHED_FIFO"
    else:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO | _RESET_ON_FORK, os.sched_param(priority))
            return None
        except OSError as exc:  # EPERM: neither CAP_SYS_NICE nor an RLIMIT_RTPRIO of at least ``priority``
            reason = f"SCHED_FIFO {priority} refused ({exc.strerror})"
    log.warning("%s runs time-shared: %s; give the service CAP_SYS_NICE or an RLIMIT_RTPRIO of at least %d (a "
                "container: cap_add SYS_NICE and, under cgroup v1, a real-time runtime: dockerd --cpu-rt-runtime), or "
                "set SPADER_REALTIME_PRIORITY=0", who, reason, priority)
    return reason


def restore(policy: Policy) -> None:
    """Put the calling thread back at ``policy`` (as ``describe`` gave it)."""
    number = next((k for k, v in _NAMES.items() if v == policy.name), None)
    if number is not None and hasattr(os, "sched_setscheduler"):
        os.sched_setscheduler(0, number, os.sched_param(policy.priority))
