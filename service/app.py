"""`spader serve`: the FastAPI service of the cell, served by uvicorn.

The ONNX session loads in the lifespan, the control task starts there as a named asyncio
task and is cancelled on shutdown. Planning runs off the event loop.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import gc
import json
import logging
import secrets
import sys
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Depends, FastAPI, Header, HTTPException, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response, StreamingResponse
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest
from pydantic import ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.staticfiles import StaticFiles

from .control import (
    Controller,
    ControlLoop,
    HandlingRefused,
    HumanSample,
    PlannerProcess,
    PlcLink,
    Presence,
    RejectedSample,
    Replanner,
    SystemClock,
    WrongSource,
    auto_planner,
    scheduling,
    warm_up,
)
from .layout import serve as serve_layout
from .layout import served
from .limits import BodySizeLimit
from .metrics import METRICS
from .mlp import load_or_warn
from .planning import plan_request
from .schema import HumanUpdate, MoveRequest, MoveStatus, PlanRequest, PlanResponse
from .settings import Settings, get_settings
from .views import FrameBuilder, cell_view, move_status

log = logging.getLogger("spader.service")

PAGE = Path(__file__).with_name("web") / "index.html"
STREAM_PERIOD = 0.04  # live view frame period [s] (25 Hz)
VIEW_RECORD_PERIOD = 0.1  # the recorded view's frame period (SPADER_VIEW_RECORD) [s]
VENDOR = PAGE.parent / "vendor"  # three.js, vendored from npm: the page loads nothing from elsewhere
GC_THRESHOLD = 20000  # allocations between two young-generation collections (700 by default) [-]
GIL_SWITCH_INTERVAL = 0.001  # [s]


async def get_loop(request: Request) -> ControlLoop:
    """The control loop of this app (created in the lifespan).

    Async, as every dependency here: FastAPI runs a sync one in a worker thread, two thread
    hops on every request.
    """
    return request.app.state.loop  # type: ignore[no-any-return]


LoopDep = Annotated[ControlLoop, Depends(get_loop)]


async def require_token(request: Request) -> None:
    """Write endpoints need ``Authorization: Bearer <token>`` when a token is configured (401 otherwise)."""
    token = request.app.state.loop.controller.settings.token
    if token is None:
        return
    scheme, _, given = request.headers.get("authorization", "").partition(" ")
    if scheme.lower() != "bearer" or not secrets.compare_digest(given.encode(), token.get_secret_value().encode()):
        raise HTTPException(401, "authorization: a valid bearer token is required to move the robot",
                            headers={"WWW-Authenticate": "Bearer"})


Writer = [Depends(require_token)]


@contextlib.asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    """Load the model, start the control task; cancel it on shutdown."""
    settings: Settings = app.dependency_overrides.get(get_settings, get_settings)()
    model_file = settings.model_file
    model, _ = load_or_warn(model_file, settings.layout) if model_file is not None else (None, "")
    controller = Controller(settings)
    link = PlcLink(settings.gateway_host, settings.gateway_port, settings.source_address)
    log.info("planner warmed up in %.2f s", warm_up(model))
    process = PlannerProcess(model_file, settings.planner_niceness, max(settings.realtime_priority - 1, 0),
                             cell=settings.cell) if settings.planner_process else None
    if process is not None:
        log.info("planner process started and warmed up in %.2f s", await process.start())
    replanner = Replanner(auto_planner(model), process=process, record=settings.plan_record)
    loop = ControlLoop(controller, link, replanner, SystemClock())
    replanner.on_done = loop.react
    app.state.loop, app.state.model = loop, model
    # What exists at start (modules, the model, numba's kernels) is kept out of the collector's scans, and young
    # objects are collected in larger batches: fewer, shorter pauses of the loop (measured: docs/benchmarks.md).
    gc.collect()
    gc.freeze()
    gc.set_threshold(GC_THRESHOLD, 20, 20)
    # A plan in its worker thread holds the GIL between numba's kernels; the loop waiting for it gets it back
    # after the switch interval (5 ms by default): 1 ms bounds what planning adds to a tick and to T_r.
    switch_interval = sys.getswitchinterval()
    sys.setswitchinterval(GIL_SWITCH_INTERVAL)
    was = scheduling.describe()
    loop.scheduling = await _schedule(settings.realtime_priority, process)
    log.info("control loop %s, planner %s", loop.scheduling["control_loop"], loop.scheduling["planner"])
    task = loop.start()
    recorder = asyncio.create_task(record_view(loop, settings.view_record)) if settings.view_record else None
    try:
        yield
    finally:
        if recorder is not None:
            recorder.cancel()
            with contextlib.suppress(asyncio.CancelledError, OSError):
                await recorder
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):  # a dead task was logged when it died
            await task
        await replanner.close()
        sys.setswitchinterval(switch_interval)
        scheduling.restore(was)


async def record_view(loop: ControlLoop, path: Path) -> None:
    """Write a live-view frame every ``VIEW_RECORD_PERIOD`` to ``path`` (JSON Lines), flushed every second."""
    frames = FrameBuilder()
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as f:
        flushed = time.monotonic()
        while True:
            try:
                f.write(json.dumps(frames.frame(loop)) + "\n")
            except (OSError, ValueError, TypeError):  # the recording ends, the control task does not
                log.exception("the view's record %s ends", path)
                return
            if time.monotonic() - flushed >= 1.0:
                f.flush()
                flushed = time.monotonic()
            await asyncio.sleep(VIEW_RECORD_PERIOD)


async def _schedule(priority: int, process: PlannerProcess | None) -> dict[str, str]:
    """The loop's thread at ``SCHED_FIFO`` ``priority`` (0: as it is), and what holds.

    The planner process set its own priority as it started (one below). The threads the loop's starts from
    now on (``asyncio.to_thread``: ``POST /v1/plan``, the plan record's files) start time-shared.
    """
    refused = scheduling.realtime(priority, "the control loop") if priority > 0 else None
    planner = await process.scheduling_policy() if process is not None else None
    out = {"control_loop": str(scheduling.describe()),
           "planner": str(planner) if planner is not None else "a thread of the service's, time-shared"}
    if refused is not None:
        out["refused"] = refused
    return out


planning = APIRouter(prefix="/v1", tags=["planning"])
cell = APIRouter(prefix="/v1", tags=["cell"])
ops = APIRouter(tags=["operations"])


@planning.post("/plan", response_model=PlanResponse)
async def post_plan(req: PlanRequest, request: Request) -> PlanResponse:
    """The `spader plan` contract over HTTP."""
    return await asyncio.to_thread(plan_request, req, request.app.state.model, served())


def _rejected(problem: str) -> RequestValidationError:
    """A 422 in the same shape as every other validation error: ``field.path: message``."""
    field, _, msg = problem.partition(": ")
    return RequestValidationError([{"loc": ("body", *field.split(".")), "msg": msg, "type": "value_error"}])


def _sample(update: HumanUpdate, wall: float) -> HumanSample:
    stamp = update.timestamp if update.timestamp is not None else wall
    if not update.present:
        return HumanSample(stamp, present=False)
    if update.human is not None:
        keypoints = {k: (float(v[0]), float(v[1]), float(v[2])) for k, v in update.human.keypoints().items()}
        sigma: dict[str, float] | None = dict(update.human.sigma.items()) if update.human.sigma else None
        return HumanSample(stamp, keypoints, sigma)
    return HumanSample(stamp, nodes={k: v.model_dump() for k, v in (update.nodes or {}).items()})


@cell.put("/human", dependencies=Writer)
async def put_human(update: HumanUpdate, loop: LoopDep, request: Request) -> dict[str, Any]:
    """A human sample (keypoints, raw node readings, or ``present: false``); the controller reacts at once."""
    now = loop.clock.now()
    t0 = time.perf_counter()
    received = getattr(request.state, "received", None)
    if received is not None:  # from the app receiving the request to this handler: the framework's share
        loop.controller.latency.record_stage("framework", t0 - received)
    try:
        est = loop.controller.report_human(_sample(update, now.wall), now)
    except RejectedSample as exc:
        log.warning("rejected human sample: %s", exc.problem)
        loop.react()  # a sensing-fault stop goes out now
        await asyncio.sleep(0)
        raise _rejected(exc.problem) from exc
    METRICS.human_updates.inc()
    loop.controller.latency.record_stage("route", time.perf_counter() - t0)
    loop.react()
    await asyncio.sleep(0)  # the writer sends the block before this answer is written
    return {"accepted": True, "present": est.presence is Presence.PRESENT}


@cell.post("/moves", response_model=MoveStatus, status_code=201, dependencies=Writer)
async def post_move(
    req: MoveRequest, loop: LoopDep,
    idempotency_key: Annotated[str | None, Header(max_length=128)] = None,
) -> MoveStatus:
    """Start a move to the goal, or to one of the alternatives; returns it at once (poll GET /v1/moves/{id}).

    The move is accepted whatever the cell's state; it waits, with the reason in ``reason``,
    until the arm may move (robot state known, controller link up, fresh human data). With
    ``goals`` the service chooses among them (``goal`` and ``goal_index`` say which, and may
    change: ``switches``). A retried request with the same ``Idempotency-Key`` header returns
    the move it started and starts nothing new. 409 when the cell takes its moves from the
    PLC's job table (``SPADER_MOVE_SOURCE=plc``): a running job is never superseded from here.
    """
    c, now = loop.controller, loop.clock.now()
    try:
        if req.pick is not None:
            move = c.pick(req.pick, idempotency_key, now)
        elif req.place:
            move = c.place(np.array(req.targets()), idempotency_key, now)
        else:
            move = c.request_move(np.array(req.targets()), idempotency_key, now)
    except (WrongSource, HandlingRefused) as exc:
        raise HTTPException(409, str(exc)) from exc
    loop.react()
    return move_status(move)


@cell.get("/moves/{move_id}", response_model=MoveStatus)
async def get_move(move_id: int, loop: LoopDep) -> MoveStatus:
    """State of a move."""
    move = loop.controller.moves.get(move_id)
    if move is None:
        raise HTTPException(404, f"move_id: no move {move_id}")
    return move_status(move)


@cell.get("/cell")
async def get_cell(loop: LoopDep, lateness_window: Annotated[float | None, Query(gt=0.0, le=3600.0)] = None
                   ) -> dict[str, Any]:
    """Robot, human, active trajectory, waypoints, separation, mode, T_r and the event history.

    ``lateness_window`` [s]: report the control tick's lateness over the last that many seconds only.
    """
    return cell_view(loop, lateness_window)


@cell.post("/stop", dependencies=Writer)
async def post_stop(loop: LoopDep) -> dict[str, Any]:
    """Operator protective stop: the arm holds until POST /v1/resume (it does not resume by itself)."""
    loop.controller.operator_stop(loop.clock.now())
    loop.react()
    return {"mode": loop.controller.mode.value}


@cell.post("/resume", dependencies=Writer)
async def post_resume(loop: LoopDep) -> dict[str, Any]:
    """Release an operator stop; a stopped move resumes from where the arm is once that is safe."""
    loop.controller.operator_resume()
    loop.react()
    return {"mode": loop.controller.mode.value}


@cell.get("/stream")
async def stream(request: Request, loop: LoopDep) -> StreamingResponse:
    """Server-sent events: a live-view frame every 40 ms (25 Hz) until the client goes away."""
    frames = FrameBuilder()

    async def events() -> AsyncIterator[str]:
        while not await request.is_disconnected():
            yield f"data: {json.dumps(frames.frame(loop))}\n\n"
            await asyncio.sleep(STREAM_PERIOD)

    return StreamingResponse(events(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"})


@ops.get("/", include_in_schema=False)
async def index() -> HTMLResponse:
    """The live view of the cell (every asset is in this one page)."""
    return HTMLResponse(PAGE.read_text())


@ops.get("/healthz")
async def healthz(request: Request, loop: LoopDep) -> JSONResponse:
    """Liveness of the control task (503 when it is dead or has stopped ticking) and whether the link is up."""
    problem = loop.health()
    body = {"ok": problem is None, "error": problem, "connected": loop.link.connected,
            "model": request.app.state.model is not None}
    return JSONResponse(body, status_code=200 if problem is None else 503)


@ops.get("/metrics")
async def metrics() -> Response:
    """Prometheus metrics."""
    return Response(generate_latest(METRICS.registry), media_type=CONTENT_TYPE_LATEST)


async def _invalid(_request: Request, exc: RequestValidationError) -> JSONResponse:
    """422 naming each field and its problem; offending values are quoted, never echoed raw (NaN is not JSON)."""
    errors = [{"loc": [str(x) for x in e["loc"][1:]], "msg": e["msg"], "type": e["type"]} for e in exc.errors()]
    text = "; ".join(f"{'.'.join(e['loc']) or 'body'}: {e['msg'].removeprefix('Value error, ')}" for e in errors)
    log.info("rejected request: %s", text)
    return JSONResponse(status_code=422, content={"error": text, "detail": errors})


async def _http_error(_request: Request, exc: StarletteHTTPException) -> JSONResponse:
    """Every other error (400 unparsable body, 401, 404, 405...) in the same shape: ``error`` names the problem."""
    text = exc.detail if isinstance(exc.detail, str) else json.dumps(exc.detail)
    if exc.status_code == 400:
        text = f"body: {text} (not a JSON document in UTF-8)"
    return JSONResponse(status_code=exc.status_code, content={"error": text, "detail": exc.detail},
                        headers=getattr(exc, "headers", None))


def create_app(settings: Settings | None = None) -> FastAPI:
    """The FastAPI app; ``settings`` overrides the environment (tests)."""
    app = FastAPI(title="SPADER Cell", version="0.1.0", lifespan=lifespan,
                  description="Safe robot motion in a cell shared with a person. SI units, cell frame, z up.")
    if settings is not None:
        app.dependency_overrides[get_settings] = lambda: settings
    serve_layout((settings or get_settings()).layout)  # the bodies' goals and ends are checked in the cell's box
    app.add_exception_handler(RequestValidationError, _invalid)  # type: ignore[arg-type]
    app.add_exception_handler(StarletteHTTPException, _http_error)  # type: ignore[arg-type]
    app.add_middleware(BodySizeLimit, max_bytes=(settings or get_settings()).max_body_bytes)
    for router in (planning, cell, ops):
        app.include_router(router)
    app.mount("/static", StaticFiles(directory=VENDOR), name="static")  # the view's vendored three.js
    return app


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``spader serve``."""
    import uvicorn

    p = argparse.ArgumentParser(prog="spader serve", description=__doc__)
    p.add_argument("--port", type=int)
    p.add_argument("--gateway-port", type=int)
    p.add_argument("--no-model", action="store_true")
    p.add_argument("--cell", type=Path, help="the cell's layout file (TOML, docs/layout.md; SPADER_CELL): its box, "
                   "grid and model (default: the shipped cell)")
    a = p.parse_args(argv)
    over: dict[str, Any] = {}
    if a.cell is not None:
        over["cell"] = a.cell
    if a.port is not None:
        over["port"] = a.port
    if a.gateway_port is not None:
        over["gateway_port"] = a.gateway_port
    if a.no_model:
        over["model"] = None
    try:
        settings = Settings(**over)
    except ValidationError as exc:
        errors = [(".".join(map(str, e["loc"])) + ": " if e["loc"] else "") + e["msg"].removeprefix("Value error, ")
                  for e in exc.errors(include_url=False)]
        print("spader serve: " + "; ".join(errors), file=sys.stderr)  # noqa: T201
        return 2
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="warning",
                loop=settings.event_loop, http="httptools",
                limit_concurrency=settings.max_http_connections)
    return 0
