"""`spader scenario`: the built-in scenarios as the files an integrator writes for their own cell.

``spader scenario list`` names them; ``spader scenario export NAME`` writes the scenario's
operator as an operator file (``simulator.operator``: JSON Lines, or CSV with ``--format csv``,
sampled at ``--rate``) and its task as a task file (``simulator.task``), so that
``spader cell --operator NAME.operator.jsonl --task NAME.task.json`` runs what
``spader cell --scenario NAME`` runs. A scenario drawn from an operator's station
(``production``) also writes ``NAME.station.json`` (``simulator.station``: the bench, the
fixture, the timing and the seed); ``--station FILE`` draws the operator from a station file of
your own instead, ``--seed`` and ``--side`` from the built-in station on another seed or side.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from service.layout import LayoutError
from service.layout import load as load_layout

from . import operator as operator_file
from . import station as station_file
from . import task as task_file
from .scenarios import SCENARIOS, SIDES, Scenario, layout_production, production


def export(name: str, out: Path, rate: float = 100.0, fmt: str = "jsonl", sc: Scenario | None = None
           ) -> tuple[Path, Path]:
    """Write scenario ``name``'s (or ``sc``'s) operator and task files into ``out``; returns their paths.

    A scenario drawn from a station also gets its station file, ``NAME.station.json``.
    """
    sc = sc if sc is not None else SCENARIOS[name]
    out.mkdir(parents=True, exist_ok=True)
    if sc.station is not None:
        (out / f"{name}.station.json").write_text(station_file.dump(sc.station))
    trace = operator_file.sample(sc, sc.duration + (10.0 if sc.goals else 0.0), rate)
    operator_path = out / f"{name}.operator.{fmt}"
    lines = operator_file.jsonl_lines(trace) if fmt == "jsonl" else operator_file.csv_lines(trace)
    operator_path.write_text("".join(line + "\n" for line in lines))
    task = sc.task
    task_path = out / f"{name}.task.json"
    task_path.write_text(task_file.dump(task))
    return operator_path, task_path


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``spader scenario``."""
    p = argparse.ArgumentParser(prog="spader scenario", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="action", required=True)
    sub.add_parser("list", help="the built-in scenarios")
    e = sub.add_parser("export", help="write a scenario's operator file and task file")
    e.add_argument("name", choices=sorted(SCENARIOS))
    e.add_argument("--out", type=Path, default=Path("."), help="directory to write into")
    e.add_argument("--rate", type=float, default=100.0, help="operator samples per second")
    e.add_argument("--format", choices=("jsonl", "csv"), default="jsonl")
    e.add_argument("--station", type=Path, help="production: draw the operator from this station file")
    e.add_argument("--seed", type=int, help="production: the built-in station's seed")
    e.add_argument("--side", choices=sorted(SIDES), help="production: the side of the cell the bench is on")
    e.add_argument("--cell", type=Path, help="production: the cell's layout file (docs/layout.md): the operator at "
                   "its [station] reaching into its first fixture, the task laid out in its box")
    a = p.parse_args(argv)
    if a.action == "list":
        for name, each in sorted(SCENARIOS.items()):
            what = (f"{len(each.goals)} goals ({each.order} order) for {each.duration:.0f} s" if each.goals
                    else f"one move {each.start} -> {each.goal} m")
            print(f"{name}: {what}")  # noqa: T201
        return 0
    sc: Scenario | None = None
    if a.cell is not None:
        if a.name != "production" or a.station is not None or a.side is not None:
            p.error("--cell is for the production scenario, without --station and --side (the layout has its own)")
        try:
            sc = layout_production(load_layout(a.cell), a.seed if a.seed is not None else 1)
        except (LayoutError, ValueError) as exc:
            p.error(f"--cell {exc}")
    elif a.station is not None or a.seed is not None or a.side is not None:
        if a.name != "production":
            p.error("--station, --seed and --side are for the production scenario")
        try:
            station = station_file.load(a.station) if a.station is not None else None
        except station_file.StationFileError as exc:
            p.error(str(exc))
        sc = production(a.seed if a.seed is not None else 1, a.side or "y+", name="production", station=station)
    op, task = export(a.name, a.out, a.rate, a.format, sc)
    print(f"{op}\n{task}")  # noqa: T201
    return 0
