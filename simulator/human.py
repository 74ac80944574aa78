"""`spader human`: plays a scenario's operator to the service as fused keypoints, in real time."""

from __future__ import annotations

import argparse
import os
import time

import httpx
import numpy as np

from service.core.fusion import simulate_reading

from .scenarios import SCENARIOS


def raw_readings(sc, t: float, rng: np.random.Generator, dt: float = 0.01) -> dict:  # noqa: ANN001
    """Raw IMU and RSSI readings of the head and wrist nodes at scenario time ``t`` (documented noise model)."""
    p0, p1, p2 = (sc.human_at(max(t + k * dt, 0.0)) for k in (-1, 0, 1))
    out = {}
    for name in ("head", "left_wrist", "right_wrist"):
        a = (np.array(p2[name]) - 2 * np.array(p1[name]) + np.array(p0[name])) / dt**2
        out[name] = simulate_reading(np.array(p1[name]), a, rng)
    return out


def play(url: str, scenario: str, t0: float, rate: float = 50.0, token: str | None = None, raw: bool = False) -> int:
    """PUT /v1/human at ``rate`` [Hz] from scenario time 0 (wall clock ``t0``) to its end; returns updates sent.

    ``raw`` sends the wearable nodes' IMU and RSSI readings instead of fused keypoints.
    """
    sc = SCENARIOS[scenario]
    rng = np.random.default_rng(0)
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
            if raw:
                body = {"nodes": raw_readings(sc, max(t, 0.0), rng), "timestamp": now}
            else:
                body = {"human": {k: list(v) for k, v in sc.human_at(max(t, 0.0)).items()}, "timestamp": now}
            try:
                client.put("/v1/human", json=body)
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
    p.add_argument("--raw", action="store_true", help="send raw IMU and RSSI node readings, fused by the service")
    a = p.parse_args(argv)
    token = os.environ.get("SPADER_TOKEN")  # from the environment, never on the command line
    play(a.url, a.scenario, a.t0 if a.t0 is not None else time.time(), a.rate, token=token, raw=a.raw)
    return 0
