"""The ``spader`` command line: one subcommand per process or tool of the cell."""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO, TextIO

from .mlp import SHIPPED_MODEL
from .planning import plan_json, plan_json_document

#: Long-lived processes of the cell: subcommand -> (module whose main(argv) runs it, help).
PROCESSES = {
    "gateway": ("gateway.server", "run the Modbus/TCP gateway emulating the APAX controller"),
    "plc": ("simulator.plc", "run the PLC emulator driving the pybullet arm"),
    "serve": ("service.app", "run the HTTP service and its control task (uvicorn)"),
    "human": ("simulator.human", "play a scripted operator to the service"),
    "cell": ("simulator.cell", "run the whole cell on loopback, play a scenario, write the report"),
    "replay": ("service.replay", "open the live view on a recorded run (its view.jsonl), with a scrubber"),
}
#: Commands of the simulator that are not processes: subcommand -> (module whose main(argv) runs it, help).
SIMULATOR_TOOLS = {
    "scenario": ("simulator.export", "list the built-in scenarios, or export one as an operator file and a task file"),
}
#: The training tools (the ``models`` package, the train extra): subcommand -> (module, help).
TOOLS = {
    "dataset": ("models.dataset", "generate the labelled waypoint data set (.npz and its card)"),
    "train": ("models.train", "train the MLPs (and --sets, the set network), report, export ONNX (train extra)"),
    "label": ("models.labelling", "label a layout's data set on Ray: deterministic, resumable (train extra)"),
    "commission": ("models.commission", "commission a cell's model: label, train, validate, card (train extra)"),
}
EXIT_OK = 0
EXIT_INVALID_INPUT = 2


def _read_bytes(stream: TextIO | BinaryIO) -> bytes:
    """Everything on ``stream`` as bytes: a text stream's buffer when it has one, so bad UTF-8 reaches the parser."""
    buffer = getattr(stream, "buffer", None)
    data = (buffer if buffer is not None else stream).read()
    return data.encode() if isinstance(data, str) else data


def _requests(data: bytes) -> Iterator[bytes]:
    """One JSON document (possibly spread over lines), else JSON Lines: one request per non-blank line."""
    text = data.strip()
    if not text:
        return
    if plan_json_document(text):
        yield text
    else:
        yield from (line for line in text.splitlines() if line.strip())


def run_plan(args: argparse.Namespace, stdin: TextIO, stdout: TextIO) -> int:
    """``spader plan``: read requests on stdin, write one JSON response per request on stdout."""
    layout = None
    if args.cell:
        from .layout import LayoutError, load

        try:
            layout = load(args.cell)
        except LayoutError as exc:
            sys.stderr.write(f"spader plan: --cell {exc}\n")
            return EXIT_INVALID_INPUT
    model = None
    if not args.no_model:
        from .mlp import load_or_warn

        path = args.model or (layout.model_path(Path(args.cell)) if layout is not None else None) or SHIPPED_MODEL
        model, _ = load_or_warn(path, layout)
    status = EXIT_OK
    if args.input:
        with open(args.input, "rb") as f:
            data = f.read()
    else:
        data = _read_bytes(stdin)
    for text in _requests(data):
        response, valid = plan_json(text, model, layout)
        if not valid:
            status = EXIT_INVALID_INPUT
        stdout.write(response.model_dump_json(exclude_none=False) + "\n")
        stdout.flush()
    return status


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``spader`` and its subcommands."""
    parser = argparse.ArgumentParser(prog="spader", description="SPADER cell: safe robot motion next to a person")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser(
        "plan",
        help="plan trajectories: JSON request(s) on stdin, one JSON response per request on stdout",
        description="Reads one JSON request or JSON Lines on stdin and writes one response line per request. "
        "Exit status 2 if any request was invalid input, else 0.",
    )
    p.add_argument("--input", help="read requests from this file instead of stdin")
    p.add_argument("--model", help="waypoint model (.onnx) of the mlp planner (default: the layout's, or the "
                   "shipped one)")
    p.add_argument("--no-model", action="store_true", help="plan without the learned model (auto = direct, search)")
    p.add_argument("--cell", help="the cell's layout file (TOML, see docs/layout.md; default: the shipped cell)")
    p.set_defaults(func=run_plan)

    for name, (_module, text) in {**PROCESSES, **SIMULATOR_TOOLS, **TOOLS}.items():
        sub.add_parser(name, help=f"{text} (see spader {name} --help)", add_help=False)
    tg = sub.add_parser("tags", help="print the tag map as Markdown (docs/tags.md)")
    tg.set_defaults(func=_print_tags)
    return parser


def _print_tags(_args: argparse.Namespace, _stdin: TextIO, stdout: TextIO) -> int:
    from gateway.tags import render_markdown

    stdout.write(render_markdown())
    return 0


def _tool(name: str, argv: list[str]) -> int:
    """Run a training tool (``models``, imported only here): its ``add_arguments`` and ``run``."""
    import importlib

    module = TOOLS[name][0]
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:
        print(f"spader {name}: {exc}; the training tools need the project's train extra "  # noqa: T201
              "(pip install -e '.[train]')", file=sys.stderr)
        return 1
    p = argparse.ArgumentParser(prog=f"spader {name}", description=TOOLS[name][1])
    mod.add_arguments(p)
    return int(mod.run(p.parse_args(argv)))


def main(argv: list[str] | None = None, stdin: TextIO | None = None, stdout: TextIO | None = None) -> int:
    """Entry point of the ``spader`` console script."""
    # SPADER_LOG_LEVEL: the level of every process's log (INFO by default; the compose file quietens the
    # operator's stream, which logs each of its 100 requests a second, with WARNING)
    level = os.environ.get("SPADER_LOG_LEVEL", "INFO").upper()
    logging.basicConfig(level=level if level in logging.getLevelNamesMapping() else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    argv = sys.argv[1:] if argv is None else argv
    if argv and (argv[0] in PROCESSES or argv[0] in SIMULATOR_TOOLS):
        import importlib

        module = {**PROCESSES, **SIMULATOR_TOOLS}[argv[0]][0]
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:  # a real cell's runtime: the simulator is the sim extra
            print(f"spader {argv[0]}: {exc}; the simulated cell needs the project's sim extra "  # noqa: T201
                  "(pip install '.[sim]')", file=sys.stderr)
            return 1
        return int(mod.main(argv[1:]))
    if argv and argv[0] in TOOLS:
        return _tool(argv[0], argv[1:])
    args = build_parser().parse_args(argv)
    return int(args.func(args, stdin or sys.stdin, stdout or sys.stdout))


if __name__ == "__main__":
    sys.exit(main())
