"""The best order knowing the operator's future: each leg's earliest arrivals, and the search over the orders."""

import numpy as np
import pytest

from bench import oracle
from bench.reach_stall import STEP
from service.core.ssm import CREEP_SPEED

SAMPLES = 9


def _arrivals(v: np.ndarray, duration: float = 1.0, length: float = 0.2) -> np.ndarray:
    return oracle._arrivals(np.ascontiguousarray(v, dtype=float), duration, length, STEP, CREEP_SPEED)


def test_a_free_leg_takes_its_duration_and_a_stalled_one_waits_out_the_stall():
    steps = 200
    free = _arrivals(np.full((steps, SAMPLES), np.inf))
    assert free[0] == pytest.approx(1.0, abs=STEP) and free[100] == pytest.approx(100 * STEP + 1.0, abs=STEP)
    assert np.isinf(free[-1])  # it cannot arrive within the run
    v = np.full((steps, SAMPLES), np.inf)
    v[10:60, SAMPLES // 2] = 0.0  # its middle blocked from 0.5 s to 3 s
    stalled = _arrivals(v)
    assert stalled[0] >= 60 * STEP + 0.4  # the half after its middle still to go once he has gone
    assert np.all(np.diff(stalled[np.isfinite(stalled)]) >= -1e-12)  # a later start never arrives sooner
    slow = _arrivals(np.full((steps, SAMPLES), 0.1), length=0.3)  # under the profile's peak of 0.56 m/s
    assert slow[0] > free[0] + 1.0 and np.isfinite(slow[0])
    creeping = _arrivals(np.full((steps, SAMPLES), 0.5 * CREEP_SPEED))  # the monitor's standstill
    assert np.isinf(creeping[0])


def test_the_search_finds_the_order_a_fixed_one_cannot_beat():
    rng = np.random.default_rng(3)
    n, steps = 4, 400
    arrive, free = {}, {}
    for a in range(n + 1):
        for b in range(n):
            if a != b:
                v = np.full((steps, SAMPLES), np.inf)
                duration = float(rng.uniform(0.5, 1.5))
                free[a, b] = _arrivals(v, duration=duration)
                k = int(rng.integers(0, steps - 40))
                v[k:k + int(rng.integers(5, 40))] = 0.0  # each leg blocked once, somewhere
                arrive[a, b] = _arrivals(v, duration=duration)
    horizon = steps * STEP - 1.0
    best = oracle.search(arrive, n, 0.5, horizon)
    for order in ([0, 1, 2, 3], [3, 2, 1, 0], [1, 3, 0, 2]):  # each a fixed order, as early as it can go
        at, t, done = n, 0.5, 0
        while True:
            b = order[done % n]
            k = int(np.ceil(t / STEP - 1e-9))
            if b == at or k >= steps or arrive[at, b][k] > horizon:
                break
            t, at, done = float(arrive[at, b][k]) + oracle.COLLAB_DWELL, b, done + 1
        assert done <= best
    assert oracle.search(free, n, 0.5, horizon) >= best  # nobody in the way: at least as many


def test_the_operator_costs_moves_his_monitored_speed_fewer_and_detours_win_some_back():
    seconds = 20.0
    absent = oracle.most_moves(seconds, "y+", 4, False, nobody=True)
    assert absent[0] == absent[1]  # nobody in the way: no detour is sooner than the straight leg
    iso, measured = oracle.most_moves(seconds, "y+", 4, False), oracle.most_moves(seconds, "y+", 4, True)
    assert 0 < iso[0] <= measured[0] <= absent[0]
    assert iso[0] <= iso[1] <= absent[0] and measured[0] <= measured[1] <= absent[0]
    lines = oracle.section([("production", "ISO 13855", oracle.Bound("y+-4", *iso, absent[0]))], seconds)
    assert lines[0] == oracle.BEGIN and lines[-1] == oracle.END and any("y+-4" in x for x in lines)
