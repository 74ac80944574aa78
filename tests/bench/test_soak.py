"""The soak's section of docs/benchmarks.md: where the moves that timed out waited."""

from __future__ import annotations

from bench.soak import markdown


def _report(waits: dict[str, float] | None) -> dict:
    r = {
        "seconds": 600.0, "moves": {"done": 9, "failed": 0, "timed_out": 2}, "move_seconds_p50": 3.9,
        "collisions": 0, "contacts_with_the_arm_at_rest": 10, "true_min_separation_m": -0.1,
        "true_min_separation_arm_in_motion_m": 0.14, "worst_separation_minus_s_p_while_moving_m": 0.001,
        "protective_stops": 1, "stop_reasons": {"separation # m allows under # m/s": 1},
        "tick_lateness_ms": {"p50": 0.2, "p99": 3.0, "max": 9.0, "missed": 1.0},
        "rss_mib_after_warm_up": {"serve": 250.0, "plc": 240.0}, "rss_mib_end": {"serve": 251.0, "plc": 240.0},
        "scans": 1000, "http_polls": 100, "view_frames": 500, "mbpoll_masters": 2,
        "processes_alive_at_end": {"serve": True},
    }
    if waits is not None:
        r["timed_out_waits_s"] = waits
    return r


def test_the_timed_out_moves_waits_are_tabled_by_reason() -> None:
    text = markdown(_report({"stopped: separation # m too close to move off": 31.5, "waiting: no plan": 2.0}))
    assert "Where the 2 moves that timed out spent their 25 s" in text
    assert "| stopped: separation # m too close to move off | 31.5 |" in text
    assert "| waiting: no plan | 2.0 |" in text


def test_a_report_written_before_the_waits_were_kept_renders_without_them() -> None:
    text = markdown(_report(None))
    assert "timed out spent" not in text and text.endswith("<!-- soak:end -->")
