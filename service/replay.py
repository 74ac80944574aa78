"""`spader replay RUN_DIR`: the live view on a recorded run, with a scrubber.

Serves the same page as `spader serve` (``service/web/index.html`` with ``?replay``) and the run's
recorded frames (``RUN_DIR/view.jsonl``, written by the service with ``SPADER_VIEW_RECORD``; `spader
cell` records it beside the PLC's flight record): the arm's links, the operator's envelope, S_p's
zone and verdict, the trajectory, the goals, the parts and the events, 10 frames a second.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import uvicorn
from fastapi import FastAPI
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse
from starlette.staticfiles import StaticFiles

from .app import PAGE, VENDOR

log = logging.getLogger("spader.replay")
VIEW_FILE = "view.jsonl"  # the recorded frames in a run's directory


def load_frames(run: Path) -> list[dict]:
    """The recorded frames of ``run`` (a run directory or the file itself); a torn last line is dropped."""
    path = run / VIEW_FILE if run.is_dir() else run
    if not path.exists():
        raise FileNotFoundError(f"{path}: no recorded view (the service records it with SPADER_VIEW_RECORD)")
    frames = []
    lines = path.read_text().splitlines()
    for k, line in enumerate(lines):
        try:
            frames.append(json.loads(line))
        except json.JSONDecodeError:
            if k < len(lines) - 1:
                raise ValueError(f"{path}: line {k + 1} is not JSON") from None
    return frames


def create_app(frames: list[dict]) -> FastAPI:
    """The replay's app: the page, the vendored three.js, the frames."""
    app = FastAPI(title="SPADER Cell replay")

    @app.get("/", include_in_schema=False, response_model=None)
    async def index(replay: str | None = None) -> HTMLResponse | RedirectResponse:
        if replay is None:
            return RedirectResponse("/?replay=1")
        return HTMLResponse(PAGE.read_text())

    @app.get("/v1/replay")
    async def replay() -> JSONResponse:
        """Every recorded frame, in order."""
        return JSONResponse(frames)

    app.mount("/static", StaticFiles(directory=VENDOR), name="static")
    return app


def main(argv: list[str] | None = None) -> int:
    """`spader replay RUN_DIR [--port 8001]`: serve the recorded run until interrupted."""
    ap = argparse.ArgumentParser(prog="spader replay", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path, help="a run's directory (out/ of `spader cell`) or its view.jsonl")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8001)
    a = ap.parse_args(argv)
    try:
        frames = load_frames(a.run)
    except (OSError, ValueError) as exc:
        print(f"spader replay: {exc}", file=sys.stderr)  # noqa: T201
        return 1
    print(f"replay of {len(frames)} frames at http://{a.host}:{a.port}/?replay=1", file=sys.stderr)  # noqa: T201
    uvicorn.run(create_app(frames), host=a.host, port=a.port, log_level="warning")
    return 0


if __name__ == "__main__":
    sys.exit(main())
