"""The labelling benchmark's section and projection, from the cards a run writes."""

from bench import labelling


def _card(workers: int, rate: float, sha: str = "ab" * 32) -> dict:
    return {"workers": workers, "samples_per_second": rate, "task_seconds_median": 0.5, "driver_seconds_per_task": 0.01,
            "sha256": sha, "seed": 7, "chunk": 256}


def test_the_projection_names_its_limit_and_the_section_its_ratio():
    p = labelling.projection(_card(2, 800.0), samples=10_000_000, cores=64)
    assert p["tasks"] == 39_063 and p["driver_s"] > p["work_s"] and "driver" in p["limit"]
    assert labelling.projection(_card(2, 800.0), samples=10_000_000, cores=8)["limit"] == "the cores' labelling work"
    lines = labelling.section([_card(1, 400.0), _card(2, 760.0)], 1000)
    assert lines[0] == labelling.BEGIN and lines[-1] == labelling.END
    assert any("| 2 | 760 | 1.90 |" in x for x in lines) and any("**yes**" in x for x in lines)
    assert any("**NO**" in x for x in labelling.section([_card(1, 400.0), _card(2, 760.0, "cd" * 32)], 1000))
