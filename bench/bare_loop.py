"""A bare 100 Hz asyncio loop (stdlib or uvloop) that only measures its own lateness: the floor of the control loop.

Paced like the service's control task (sleep until the next period, skip missed periods);
prints one JSON line with the lateness figures at the end (or on SIGTERM).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import subprocess
import sys
import time

import numpy as np

from gateway.client import loop_factory


async def _run(seconds: float, period: float) -> dict:
    stop = asyncio.Event()
    asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, stop.set)
    late: list[float] = []
    missed = 0
    next_t = time.monotonic()
    end = next_t + seconds
    while time.monotonic() < end and not stop.is_set():
        late.append(max(0.0, time.monotonic() - next_t))
        next_t += period
        now = time.monotonic()
        if next_t < now - period:
            missed += int((now - next_t) / period)
            next_t = now
        await asyncio.sleep(max(0.0, next_t - time.monotonic()))
    x = np.array(late) * 1e3
    return {"samples": len(x), "p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)),
            "max": float(x.max()), "missed": missed}


def start(loop: str, seconds: float = 1e9) -> subprocess.Popen:
    """The bare loop as a process of its own beside a run; ``finish`` it for its figures."""
    return subprocess.Popen([sys.executable, "-m", "bench.bare_loop", "--loop", loop, "--seconds", str(seconds)],
                            stdout=subprocess.PIPE, text=True)


def finish(proc: subprocess.Popen) -> dict | None:
    """Stop a loop ``start`` began (SIGTERM) and read its figures [ms]; None if it printed none."""
    if proc.poll() is None:
        proc.terminate()
    out, _ = proc.communicate(timeout=10)
    return json.loads(out) if out.strip() else None


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--loop", choices=("uvloop", "asyncio"), default="asyncio")
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--period", type=float, default=0.01)
    a = p.parse_args(argv)
    with asyncio.Runner(loop_factory=loop_factory(a.loop)) as runner:
        out = runner.run(_run(a.seconds, a.period))
    print(json.dumps({"loop": a.loop, **out}))  # noqa: T201
    return 0


if __name__ == "__main__":
    sys.exit(main())
