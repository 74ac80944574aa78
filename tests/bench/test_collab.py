"""The collaborative benchmark: stop time by separation, plans replayed after a pause, where each policy runs."""

import math

import pytest

from bench.collab import STOPPED_BINS, _idle_replay, stopped_by_separation


def test_stopped_time_goes_to_the_bin_of_its_separation_and_running_scans_count_nowhere():
    # (time [s], command mode, monitored separation [m]); each row lasts until the next
    rows = [{"t": t, "mode": m, "separation": d} for t, m, d in [
        (0.0, 1, 0.01), (1.0, 2, 0.01), (1.5, 2, 0.05), (2.5, 2, 0.12), (2.75, 1, 0.3), (4.0, 2, 0.5), (4.25, 2, 0.0)]]
    secs = stopped_by_separation(rows)
    assert len(secs) == len(STOPPED_BINS) + 1
    # 0.01 m for 0.5 s; 0.05 m (a bound goes to the bin above it) for 1 s; 0.12 m for 0.25 s; 0.5 m for 0.25 s;
    # the last row has no duration, the running ones count nowhere
    assert secs == pytest.approx([0.5, 1.0, 0.25, 0.0, 0.25])


def test_the_idle_replay_is_reported_only_for_runs_that_measured_it():
    summ = {
        "SPADER": {"plans_idle": {"p50": 3.0, "p90": 4.7, "p99": 11.3, "max": 12.5, "n": 128},
                   "plans_cell_gap_s": 1.19},
        "operator absent": {"plans_idle": None, "plans_cell_gap_s": None},  # a report written before the replay
    }
    (blank, line) = _idle_replay(summ)
    assert blank == ""
    assert "SPADER: p50 3.0 ms, p90 4.7 ms, p99 11.3 ms, max 12.5 ms (128 plans, 1.19 s apart in the cell)" in line
    assert "operator absent" not in line
    assert _idle_replay({"operator absent": summ["operator absent"]}) == []


def test_the_scheduling_in_effect_is_said_once_per_kind_with_any_refusal():
    from bench.collab import _scheduling

    fifo = {"control_loop": "SCHED_FIFO 20", "planner": "SCHED_FIFO 19"}
    refused = {"control_loop": "SCHED_OTHER", "planner": "SCHED_OTHER", "refused": "SCHED_FIFO 20 refused (x)"}
    assert _scheduling([{"scheduling": fifo}, {"scheduling": fifo}]) == "loop SCHED_FIFO 20, planner SCHED_FIFO 19"
    assert _scheduling([{"scheduling": fifo}, {"scheduling": refused}]) == (
        "loop SCHED_FIFO 20, planner SCHED_FIFO 19 / loop SCHED_OTHER, planner SCHED_OTHER (SCHED_FIFO 20 refused (x))")


def test_the_ablations_run_on_the_first_benches_and_are_compared_with_the_operator_absent_there():
    from bench.collab import ABLATION_VARIANTS, ABSENT, POLICIES, STOP5, VARIANTS, policies_on, ratio_to_absent

    assert len(VARIANTS) > ABLATION_VARIANTS
    everywhere = {p.name for p in policies_on(len(VARIANTS) - 1)}
    assert {p.name for p in policies_on(0)} == {p.name for p in POLICIES}
    assert STOP5 not in everywhere and {ABSENT, "SPADER", "SSM, direct path", "stop-only"} <= everywhere

    def run(mpm: float) -> dict:
        return {"moves_per_minute": mpm}

    results = {"a": {ABSENT: run(20.0), "SPADER": run(10.0), STOP5: run(15.0)},
               "b": {ABSENT: run(30.0), "SPADER": run(12.0)}}
    assert ratio_to_absent(results, STOP5) == 15.0 / 20.0  # bench b has no run of it
    assert ratio_to_absent(results, "SPADER") == 11.0 / 25.0
    assert math.isnan(ratio_to_absent(results, "nobody"))
