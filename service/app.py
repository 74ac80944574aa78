"""`spader serve`: the FastAPI service of the cell, served by uvicorn.

The ONNX session loads in the lifespan, the control task starts there as a named asyncio
task and is cancelled on shutdown. Planning runs off the event loop.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import secrets
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Depends, FastAPI, Header, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response, StreamingResponse
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from gateway.tags import Status

from .control import Controller
from .core.grid import DEFAULT_GRID
from .limits import BodySizeLimit
from .metrics import METRICS
from .mlp import load_or_warn
from .planning import plan_request
from .schema import HumanUpdate, MoveRequest, MoveStatus, PlanRequest, PlanResponse, RobotState
from .settings import Settings, get_settings

log = logging.getLogger("spader.service")

PAGE = Path(__file__).with_name("web") / "index.html"
STREAM_PERIOD = 0.04  # live view frame period [s] (25 Hz)


def get_controller(request: Request) -> Controller:
    """The controller of this app (created in the lifespan)."""
    return request.app.state.controller  # type: ignore[no-any-return]


ControllerDep = Annotated[Controller, Depends(get_controller)]


def require_token(request: Request) -> None:
    """Write endpoints need ``Authorization: Bearer <token>`` when a token is configured (401 otherwise)."""
    token = request.app.state.controller.settings.token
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
    model, _ = load_or_warn(settings.model) if settings.model is not None else (None, "")
    controller = Controller(settings, model)
    app.state.controller = controller
    task = asyncio.create_task(controller.run(), name="control-loop")
    try:
        yield
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


planning = APIRouter(prefix="/v1", tags=["planning"])
cell = APIRouter(prefix="/v1", tags=["cell"])
ops = APIRouter(tags=["operations"])


@planning.post("/plan", response_model=PlanResponse)
async def post_plan(req: PlanRequest, controller: ControllerDep) -> PlanResponse:
    """The `spader plan` contract over HTTP."""
    return await asyncio.to_thread(plan_request, req, controller.model)


def _rejected(problem: str) -> RequestValidationError:
    """A 422 in the same shape as every other validation error: ``field.path: message``."""
    field, _, msg = problem.partition(": ")
    return RequestValidationError([{"loc": ("body", *field.split(".")), "msg": msg, "type": "value_error"}])


@cell.put("/human", dependencies=Writer)
async def put_human(update: HumanUpdate, controller: ControllerDep) -> dict[str, Any]:
    """A human sample; replans when clearance would be lost."""
    now = time.time()
    stamp = update.timestamp if update.timestamp is not None else now
    if update.human is not None:
        keypoints = update.human.keypoints()
        problem = controller.check_human(keypoints, stamp, now)
        if problem is not None:
            log.warning("rejected human sample: %s", problem)
            if problem.startswith("human.") and controller.mode == "moving":
                controller.protective_stop(f"human sensing fault: {problem}")
            raise _rejected(problem)
        controller.set_human(keypoints, update.human.sigma, stamp)
    else:
        problem = controller.check_human({}, stamp, now)
        if problem is not None:
            log.warning("rejected node readings: %s", problem)
            raise _rejected(problem)
        try:
            controller.set_nodes({k: v.model_dump() for k, v in (update.nodes or {}).items()}, stamp)
        except ValueError as exc:
            raise _rejected(str(exc)) from exc
    METRICS.human_updates.inc()
    controller.wake.set()
    now = time.monotonic()
    replanning = controller.needs_replan(now)
    if replanning:
        asyncio.get_running_loop().create_task(controller.replan("human update"), name="replan")
    elif controller.may_shorten(now):
        asyncio.get_running_loop().create_task(controller.replan("shortcut", only_if_sooner=True), name="shortcut")
    return {"accepted": True, "replanning": replanning}


def _move_status(move: Any) -> MoveStatus:
    return MoveStatus(id=move.id, state=move.state, goal=move.goal.tolist(), planner=move.planner,
                      replans=move.replans, reason=move.reason, created=move.created, finished=move.finished)


@cell.put("/robot", dependencies=Writer)
async def put_robot(state: RobotState, controller: ControllerDep) -> dict[str, Any]:
    """Robot state over HTTP (without a PLC); feedback from the controller's tags replaces it when it comes."""
    fb = {"tool_x": state.tool[0], "tool_y": state.tool[1], "tool_z": state.tool[2], "status": 0.0}
    fb.update({f"q{j + 1}": q for j, q in enumerate(state.joints)})
    controller.feedback = {**(controller.feedback or {}), **fb}
    return {"accepted": True}


@cell.post("/moves", response_model=MoveStatus, status_code=201, dependencies=Writer)
async def post_move(
    req: MoveRequest, controller: ControllerDep,
    idempotency_key: Annotated[str | None, Header(max_length=128)] = None,
) -> MoveStatus:
    """Start a move to the goal; returns its id at once (poll GET /v1/moves/{id}).

    A retried request with the same ``Idempotency-Key`` header returns the move it started
    and starts nothing new.
    """
    if idempotency_key is not None and idempotency_key in controller.move_keys:
        return _move_status(controller.moves[controller.move_keys[idempotency_key]])
    if controller.feedback is None:
        raise HTTPException(503, "robot state unknown: no feedback from the controller yet")
    move = controller.start_move(np.array(req.goal))
    if idempotency_key is not None:
        controller.move_keys[idempotency_key] = move.id
    await controller.replan("new move")
    return _move_status(move)


@cell.get("/moves/{move_id}", response_model=MoveStatus)
async def get_move(move_id: int, controller: ControllerDep) -> MoveStatus:
    """State of a move."""
    move = controller.moves.get(move_id)
    if move is None:
        raise HTTPException(404, f"move_id: no move {move_id}")
    return _move_status(move)


@cell.get("/cell")
async def get_cell(controller: ControllerDep) -> dict[str, Any]:
    """Robot, human, active trajectory, waypoints, separation, mode and the event history."""
    fb = controller.feedback or {}
    status = int(fb.get("status", 0))
    traj = controller.traj
    now = time.monotonic()
    return {
        "mode": controller.mode,
        "last_stop_reason": controller.last_stop_reason,
        "connected": controller.connected,
        "heartbeat": controller.heartbeat,
        "command_seq": controller.seq,
        "separation": controller.separation if np.isfinite(controller.separation) else None,
        "robot": {
            "tool": [fb.get("tool_x"), fb.get("tool_y"), fb.get("tool_z")] if fb else None,
            "joints": [fb.get(f"q{j}") for j in range(1, 8)] if fb else None,
            "scan_counter": fb.get("scan_counter"),
            "status": {s.name.lower(): bool(status & s) for s in Status},  # type: ignore[union-attr]
            "fault_code": fb.get("fault_code"),
            "applied_seq": fb.get("applied_seq"),
        },
        "commanded": controller.commanded[0].tolist() if controller.commanded is not None else None,
        "human": controller.human,
        "trajectory": None if traj is None else {
            "duration": traj.duration, "elapsed": now - controller.traj_t0, "segments": traj.segments_table(),
        },
        "move": None if controller.move is None else _move_status(controller.move).model_dump(),
        "events": [e.__dict__ for e in controller.events],
        "stop_counts": dict(controller.stop_counts),
        "ssm": None if controller.ssm is None else {**controller.ssm.as_dict(), "s_p_rest": controller.ssm_rest,
                                                    "separation": controller.separation,
                                                    "override": controller.override},
        "tick_lateness_ms": controller.lateness_stats(),
    }


@cell.post("/stop", dependencies=Writer)
async def post_stop(controller: ControllerDep) -> dict[str, Any]:
    """Operator protective stop: the arm holds until POST /v1/resume (it does not resume by itself)."""
    controller.operator_hold = False
    controller.protective_stop("operator stop")
    controller.operator_hold = True  # from now on no replan, resume or other reason overrides it
    controller.wake.set()
    return {"mode": controller.mode}


@cell.post("/resume", dependencies=Writer)
async def post_resume(controller: ControllerDep) -> dict[str, Any]:
    """Release an operator stop; a stopped move is replanned from where the arm is."""
    controller.operator_hold = False
    if controller.move is not None and controller.move.state == "stopped":
        await controller.replan("operator resume")
    return {"mode": controller.mode}


def _frame(controller: Controller) -> dict[str, Any]:
    """One live-view frame: everything the page draws, small enough for 25 Hz."""
    fb = controller.feedback or {}
    status = int(fb.get("status", 0))
    env = controller.envelope_now
    move = controller.move
    last_plan = next((e for e in reversed(controller.events) if e.kind in ("plan", "replan")), None)
    return {
        "mode": controller.mode,
        "last_stop_reason": controller.last_stop_reason,
        "heartbeat": controller.heartbeat,
        "scan_counter": fb.get("scan_counter"),
        "status": {s.name.lower(): bool(status & s) for s in Status},  # type: ignore[union-attr]
        "tool": [fb["tool_x"], fb["tool_y"], fb["tool_z"]] if fb else None,
        "separation": controller.separation if np.isfinite(controller.separation) else None,
        "s_p": controller.ssm.total if controller.ssm is not None else None,
        "override": controller.override if controller.mode == "moving" else 0.0,
        "human": [{"name": n, "a": a.tolist(), "b": b.tolist(), "r": float(r)}
                  for n, a, b, r in zip(env.names, env.a, env.b, env.radius, strict=True)],
        "blocked": None if env.is_empty else DEFAULT_GRID.obstacle_mask(env, controller.settings.clearance).tolist(),
        "path": controller.path_preview(),
        "waypoints": last_plan.waypoints if last_plan is not None and controller.traj is not None else [],
        "planner": move.planner if move is not None else None,
        "goal": move.goal.tolist() if move is not None else None,
    }


@cell.get("/stream")
async def stream(request: Request, controller: ControllerDep) -> StreamingResponse:
    """Server-sent events: a live-view frame every 40 ms (25 Hz) until the client goes away."""

    async def frames() -> AsyncIterator[str]:
        while not await request.is_disconnected():
            yield f"data: {json.dumps(_frame(controller))}\n\n"
            await asyncio.sleep(STREAM_PERIOD)

    return StreamingResponse(frames(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"})


@ops.get("/", include_in_schema=False)
async def index() -> HTMLResponse:
    """The live view of the cell (every asset is in this one page)."""
    return HTMLResponse(PAGE.read_text())


@ops.get("/healthz")
async def healthz(controller: ControllerDep) -> dict[str, Any]:
    """Liveness and whether the controller link is up."""
    return {"ok": True, "connected": controller.connected, "model": controller.model is not None}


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


def create_app(settings: Settings | None = None) -> FastAPI:
    """The FastAPI app; ``settings`` overrides the environment (tests)."""
    app = FastAPI(title="SPADER Cell", version="0.1.0", lifespan=lifespan,
                  description="Safe robot motion in a cell shared with a person. SI units, cell frame, z up.")
    if settings is not None:
        app.dependency_overrides[get_settings] = lambda: settings
    app.add_exception_handler(RequestValidationError, _invalid)  # type: ignore[arg-type]
    app.add_middleware(BodySizeLimit, max_bytes=(settings or get_settings()).max_body_bytes)
    for router in (planning, cell, ops):
        app.include_router(router)
    return app


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``spader serve``."""
    import uvicorn

    p = argparse.ArgumentParser(prog="spader serve", description=__doc__)
    p.add_argument("--port", type=int)
    p.add_argument("--gateway-port", type=int)
    p.add_argument("--no-model", action="store_true")
    a = p.parse_args(argv)
    over: dict[str, Any] = {}
    if a.port is not None:
        over["port"] = a.port
    if a.gateway_port is not None:
        over["gateway_port"] = a.gateway_port
    if a.no_model:
        over["model"] = None
    settings = Settings(**over)
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="warning",
                limit_concurrency=settings.max_http_connections)
    return 0
