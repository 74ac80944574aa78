"""The collaborative benchmark: stop time by separation, plans replayed after a pause, where each policy runs."""

import math

import pytest

from bench.collab import STOPPED_BINS, stopped_by_separation


def test_stopped_time_goes_to_the_bin_of_its_separation_and_running_scans_count_nowhere():
    # (time [s], command mode, monitored separation [m]); each row lasts until the next
    rows = [{"t": t, "mode": m, "separation": d} for t, m, d in [
        (0.0, 1, 0.01), (1.0, 2, 0.01), (1.5, 2, 0.05), (2.5, 2, 0.12), (2.75, 1, 0.3), (4.0, 2, 0.5), (4.25, 2, 0.0)]]
    secs = stopped_by_separation(rows)
    assert len(secs) == len(STOPPED_BINS) + 1
    # 0.01 m for 0.5 s; 0.05 m (a bound goes to the bin above it) for 1 s; 0.12 m for 0.25 s; 0.5 m for 0.25 s;
    # the last row has no duration, the running ones count nowhere
    assert secs == pytest.approx([0.5, 1.0, 0.25, 0.0, 0.25])


def test_the_scheduling_in_effect_is_said_once_per_kind_with_any_refusal():
    from bench.collab import _scheduling

    fifo = {"control_loop": "SCHED_FIFO 20", "planner": "SCHED_FIFO 19"}
    refused = {"control_loop": "SCHED_OTHER", "planner": "SCHED_OTHER", "refused": "SCHED_FIFO 20 refused (x)"}
    assert _scheduling([{"scheduling": fifo}, {"scheduling": fifo}]) == "loop SCHED_FIFO 20, planner SCHED_FIFO 19"
    assert _scheduling([{"scheduling": fifo}, {"scheduling": refused}]) == (
        "loop SCHED_FIFO 20, planner SCHED_FIFO 19 / loop SCHED_OTHER, planner SCHED_OTHER (SCHED_FIFO 20 refused (x))")


def test_ratios_are_to_the_operator_absent_at_the_same_order_on_the_same_benches():
    from bench.collab import ABSENT, BY_KEY, POLICIES, ratio_to_absent

    assert {p.order for p in POLICIES} == {"fixed", "any"} and set(ABSENT.values()) <= set(BY_KEY)
    assert all(not BY_KEY[k].operator for k in ABSENT.values())

    def run(mpm: float) -> dict:
        return {"moves_per_minute": mpm}

    variants = {"a": {"absent-fixed": run(20.0), "absent-any": run(24.0), "spader-fixed": run(10.0),
                      "spader-any": run(18.0)},
                "b": {"absent-fixed": run(30.0), "absent-any": run(30.0), "spader-any": run(21.0)}}
    assert ratio_to_absent(variants, "spader-any") == (18.0 + 21.0) / (24.0 + 30.0)
    assert ratio_to_absent(variants, "spader-fixed") == 10.0 / 20.0  # bench b has no run of it
    assert ratio_to_absent(variants, "absent-any") == 1.0
    assert math.isnan(ratio_to_absent({"a": {"spader-any": run(3.0)}}, "spader-any"))


def test_eight_alternatives_offers_every_goal_but_the_standing_one_every_move():
    from bench.collab import eight_alternatives
    from simulator.scenarios import production

    task = production(1, "y+").task
    prod = eight_alternatives(task)
    assert prod.offer() == list(range(8))  # from the start, no goal stood at: the first eight
    prod.ended(4, True)
    assert prod.offer() == [0, 1, 2, 3, 5, 6, 7, 8]
    for _ in range(30):
        g = prod.offer()[-1]
        prod.ended(g, True)
        assert len(prod.offer()) == 8 and g not in prod.offer()


def test_blocked_shares_count_the_time_the_envelope_is_within_s_p0_of_each_goal():
    from bench.collab import blocked_shares
    from simulator.scenarios import production

    sc = production(1, "y+", 30.0)
    goals = [g.at for g in sc.task.goals]
    shares = blocked_shares(sc, goals, {"reaction_time_s": {"reaction_time": 0.04}, "task_seconds": 29.0})
    assert len(shares) == 9 and all(0.0 <= v <= 1.0 for v in shares)
    fixture = [1, 3, 5]  # the goals above the fixture's slots
    assert min(shares[k] for k in fixture) > 0.0  # the hand comes there
    assert max(shares[k] for k in range(9) if k not in fixture) < min(shares[k] for k in fixture)
    assert max(shares[k] for k in (0, 2, 7)) == 0.0  # the feeders beside the robot's base never
