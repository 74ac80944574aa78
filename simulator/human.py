"""`spader human`: plays an operator (a scenario's, or a file's) to the service as fused keypoints, in real time.

While the operator is out of the cell it reports ``present: false``: the service does not
take silence for an empty cell.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import httpx
import numpy as np

from service.core.fusion import simulate_reading

from . import operator as operator_file
from . import start as start_file
from .operator import Operator
from .scenarios import SCENARIOS


def raw_readings(sc: Operator, t: float, rng: np.random.Generator, dt: float = 0.01) -> dict | None:
    """Raw IMU and RSSI readings of the head and wrist nodes at scenario time ``t`` (documented noise model).

    None while the operator is out of the cell.
    """
    p0, p1, p2 = (sc.human_at(max(t + k * dt, 0.0)) for k in (-1, 0, 1))
    if p1 is None:
        return None
    p0, p2 = p0 or p1, p2 or p1
    out = {}
    for name in ("head", "left_wrist", "right_wrist"):
        a = (np.array(p2[name]) - 2 * np.array(p1[name]) + np.array(p0[name])) / dt**2
        out[name] = simulate_reading(np.array(p1[name]), a, rng)
    return out


def update_body(sc: Operator, t: float, stamp: float, rng: np.random.Generator, raw: bool = False) -> dict:
    """The ``PUT /v1/human`` body at scenario time ``t`` [s], stamped ``stamp`` (wall clock [s])."""
    pose = sc.human_at(t)
    if pose is None:
        return {"present": False, "timestamp": stamp}
    if raw:
        return {"nodes": raw_readings(sc, t, rng), "timestamp": stamp}
    return {"human": {k: list(v) for k, v in pose.items()}, "timestamp": stamp}


def play(url: str, operator: Operator, t0: float, rate: float = 100.0, token: str | None = None, raw: bool = False,
         duration: float | None = None) -> int:
    """PUT /v1/human at ``rate`` [Hz] from scenario time 0 (wall clock ``t0``); returns updates sent.

    It goes on until ``duration`` [s] of scenario time (None: until it is stopped), the
    operator holding the scenario's last pose: a tracker that falls silent is stale data to
    the service, not an empty cell. ``raw`` sends the wearable nodes' IMU and RSSI readings
    instead of fused keypoints.
    """
    sc = operator
    rng = np.random.default_rng(0)
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    sent = 0
    period = 1.0 / rate
    with httpx.Client(base_url=url, timeout=1.0, headers=headers) as client:
        next_t = max(time.time(), t0)
        while True:
            now = time.time()
            t = now - t0
            if duration is not None and t > duration:
                return sent
            body = update_body(sc, max(t, 0.0), now, rng, raw)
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
    p.add_argument("--operator", type=Path, help="play this operator file instead (.jsonl, .csv, .bvh)")
    p.add_argument("--t0", type=float, default=None, help="wall-clock time of scenario time 0 (default: now)")
    p.add_argument("--t0-file", type=Path, help="wait for the task runner to write scenario time 0 to this file")
    p.add_argument("--rate", type=float, default=100.0, help="updates per second")
    p.add_argument("--raw", action="store_true", help="send raw IMU and RSSI node readings, fused by the service")
    p.add_argument("--duration", type=float, help="stop after this much scenario time [s] (default: when stopped)")
    a = p.parse_args(argv)
    token = os.environ.get("SPADER_TOKEN")  # from the environment, never on the command line
    try:
        who: Operator = operator_file.load(a.operator) if a.operator else SCENARIOS[a.scenario]
    except operator_file.OperatorFileError as exc:
        p.error(str(exc))
    if a.t0 is not None:
        t0 = a.t0
    elif a.t0_file is not None:
        t0 = start_file.wait(a.t0_file)  # nothing is sent before it: the service knows nothing, and stops
    else:
        t0 = time.time()
    play(a.url, who, t0, a.rate, token=token, raw=a.raw, duration=a.duration)
    return 0
