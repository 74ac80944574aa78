"""`spader human`: plays a scenario's operator to the service as fused keypoints, in real time."""

from __future__ import annotations

import argparse
import time

import httpx

from .scenarios import SCENARIOS


def play(url: str, scenario: str, t0: float, rate: float = 50.0, token: str | None = None) -> int:
    """PUT /v1/human at ``rate`` [Hz] from scenario time 0 (wall clock ``t0``) to its end; returns updates sent."""
    sc = SCENARIOS[scenario]
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    sent = 0
    period = 1.0 / rate
    with httpx.Client(base_url=url, timeout=1.0, headers=headers) as client:
        next_t = max(time.time(), t0)
        while True:
            now = time.time()
            t = now - t0
            if t > sc.duration:
                return sent
            pose = sc.human_at(max(t, 0.0))
            try:
                client.put("/v1/human", json={"human": {k: list(v) for k, v in pose.items()}, "timestamp": now})
                sent += 1
            except httpx.HTTPError:
                pass  # the service may not be up yet, or restarting: keep the clock
            next_t += period
            time.sleep(max(0.0, next_t - time.time()))


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``spader human``."""
    p = argparse.ArgumentParser(prog="spader human", description=__doc__)
    p.add_argument("--url", default="http://127.0.0.1:8000")
    p.add_argument("--scenario", default="fig17", choices=sorted(SCENARIOS))
    p.add_argument("--t0", type=float, default=None, help="wall-clock time of scenario time 0 (default: now)")
    p.add_argument("--rate", type=float, default=50.0, help="updates per second")
    a = p.parse_args(argv)
    play(a.url, a.scenario, a.t0 if a.t0 is not None else time.time(), a.rate)
    return 0
