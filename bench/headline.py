"""The README's headline table, generated from the last benchmark runs (their reports in ``out/bench``).

`make bench` and `make bench-parts` write it between the README's markers; every other figure
stays in docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from bench import collab
from bench.doc import write_between

BEGIN, END = "<!-- headline:begin -->", "<!-- headline:end -->"


def _row(what: str, value: str, goal: str, ok: bool) -> str:
    return f"| {what} | {value} | {goal} | {'met' if ok else 'not met'} |"


def rows(out: Path) -> list[str]:
    """The table's rows from the reports under ``out`` (none for a benchmark not run)."""
    lines = []
    path = out / "collab" / "collab.json"
    if path.exists():
        data = json.loads(path.read_text())
        summ = collab.summary(data["results"])
        prod, stress = summ.get("production", {}), summ.get("stress", {})
        if "spader-any" in prod:
            r = prod["spader-any"]["ratio_to_absent"]
            lines.append(_row("production operator: SPADER's moves a minute / the operator absent", f"{r:.2f}",
                              "0.8", r >= 0.8))
        if "spader-any" in stress and "cobot-fixed" in stress:
            r = stress["spader-any"]["moves_per_minute"] / max(stress["cobot-fixed"]["moves_per_minute"], 1e-9)
            lines.append(_row("stress operator: SPADER / the cobot program (SSM, direct path)", f"{r:.2f}x", "1.5x",
                              r >= 1.5))
        every = [v for kind in summ.values() for v in kind.values()]
        if every:
            contacts = sum(v["collisions"] for v in every)
            peak = max(v["peak_tool_speed_mps"] for v in every)
            lines.append(_row("contacts with the operator while moving, every policy", str(contacts), "0",
                              contacts == 0))
            lines.append(_row("peak tool speed at the PLC's measured tool [m/s]", f"{peak:.3f}", "0.25", peak <= 0.25))
        eight = (((data.get("latency") or {}).get("plan_ms") or {}).get("choice") or {}).get("8")
        if eight:
            lines.append(_row("choosing among 8 goals and planning, p99 in the cell [ms]", f"{eight['p99']:.1f}",
                              "10", eight["p99"] <= 10.0))
    path = out / "parts" / "parts.json"
    if path.exists():
        res = json.loads(path.read_text())
        s, b = res.get("spader-present"), res.get("stop-present")
        if s and b and b["parts_per_minute"]:
            r = s["parts_per_minute"] / b["parts_per_minute"]
            lines.append(_row("parts a minute, SPADER / stop for parts (operator present)", f"{r:.2f}x", "1.3x",
                              r >= 1.3))
        plans = [r["plan_ms"] for r in res.values() if r["policy"] == "spader" and r["plan_ms"]]
        if plans:
            p99 = max(p["p99_wall"] for p in plans)
            lines.append(_row("a plan with parts, p99 in the cell [ms]", f"{p99:.1f}", "10", p99 <= 10.0))
        hits = sum(r["part_collisions"] + r["collisions"] for r in res.values())
        lines.append(_row("collisions with parts or the operator, production with parts", str(hits), "0", hits == 0))
    return lines


def table(out: Path) -> str:
    """The section between the markers: the table, or a line saying no benchmark has run."""
    body = rows(out)
    if not body:
        return f"{BEGIN}\nNo benchmark has run here yet: `make bench`.\n{END}"
    return "\n".join([BEGIN, "From the last `make bench` (every figure, the machine and the commands: "
                      "[docs/benchmarks.md](docs/benchmarks.md)):", "",
                      "| measure | value | goal | |", "|---|---:|---:|---|", *body, END])


def write(readme: Path, out: Path = Path("out/bench")) -> None:
    """Put the table between the README's markers."""
    write_between(readme, BEGIN, END, table(out))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--readme", type=Path, default=Path("README.md"))
    ap.add_argument("--out", type=Path, default=Path("out/bench"))
    a = ap.parse_args(argv)
    write(a.readme, a.out)
    print(table(a.out))  # noqa: T201
    return 0


if __name__ == "__main__":
    sys.exit(main())
