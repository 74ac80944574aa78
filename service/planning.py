"""Adapter between the contract (``schema``) and the pure core (``core.pipeline``)."""

from __future__ import annotations

import json

import numpy as np
from pydantic import ValidationError

from .core.envelope import build_envelope
from .core.grid import DEFAULT_GRID, Grid
from .core.parts import Part, Payload
from .core.pipeline import PlanProblem, PlanResult, PlanStatus, WaypointProposer, plan
from .layout import CellLayout
from .schema import PlanRequest, PlanResponse, Segment, describe_validation_error


def problem_from_request(req: PlanRequest, grid: Grid = DEFAULT_GRID) -> PlanProblem:
    """The core problem of a validated request, in ``grid`` (a layout's; default: the shipped cell's)."""
    human = req.human
    sigma: dict[str, float] | None = dict(human.sigma.items()) if human is not None and human.sigma else None
    envelope = build_envelope(human.keypoints(), sigma) if human is not None else build_envelope(None)
    return PlanProblem(
        start=np.asarray(req.start, dtype=float),
        goal=np.asarray(req.goal, dtype=float),
        envelope=envelope,
        clearance=req.clearance,
        max_speed=req.max_speed,
        max_acceleration=req.max_acceleration,
        parts=tuple(Part(p.id, np.asarray(p.center, float), np.asarray(p.size, float), np.asarray(p.velocity, float),
                         None if p.stops_at is None else np.asarray(p.stops_at, float)) for p in req.parts or ()),
        part_clearance=req.part_clearance,
        payload=None if req.payload is None else Payload(np.asarray(req.payload.size, float),
                                                         np.asarray(req.payload.offset, float)),
        grid=grid,
    )


def response_from_result(result: PlanResult, sample_period: float) -> PlanResponse:
    """The contract's response for a core result, sampled every ``sample_period`` [s]."""
    status = result.status.name.lower()
    if not result.ok or result.trajectory is None:
        return PlanResponse(ok=False, status=status, reason=result.reason, timings=result.timings_us)
    traj = result.trajectory
    t = traj.sample_times(sample_period)
    p, v, a = traj.at_time(t)
    samples = np.column_stack([t, p, v, a])
    ver = result.verification
    min_clearance = None if ver is None or not np.isfinite(ver.min_clearance) else ver.min_clearance
    min_part = None if ver is None or not np.isfinite(ver.part_bound) else ver.part_bound
    return PlanResponse(
        ok=True,
        status=status,
        planner=result.planner,  # type: ignore[arg-type]
        waypoints=result.waypoints.tolist(),
        proposed_waypoints=result.proposed_waypoints.tolist(),
        duration=traj.duration,
        samples=samples.tolist(),
        segments=[Segment(**s) for s in traj.segments_table()],  # type: ignore[arg-type]
        min_clearance=min_clearance,
        min_part_clearance=min_part,
        path_length=result.path_length,
        path_length_unoptimized=result.path_length_unoptimized,
        timings={k: round(v, 1) for k, v in result.timings_us.items()},
    )


def plan_request(req: PlanRequest, proposer: WaypointProposer | None = None,
                 layout: CellLayout | None = None) -> PlanResponse:
    """Plan one validated request (in ``layout``'s grid, when given)."""
    problem = problem_from_request(req, DEFAULT_GRID if layout is None else layout.grid)
    return response_from_result(plan(problem, req.planner, proposer), req.sample_period)


def invalid(error: str) -> PlanResponse:
    """The response to a request that is not valid input."""
    return PlanResponse(
        ok=False, status=PlanStatus.INVALID_INPUT.name.lower(), reason="invalid input", error=error
    )


MAX_REQUEST_BYTES = 1 << 20  # a request longer than this is refused unread [bytes]
MAX_DEPTH = 32  # nesting of arrays and objects a request may have; a valid one has 4 [-]


def _depth(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` outside strings, counted without parsing (no recursion)."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            escaped, in_string = (False, True) if escaped else (ch == "\\", ch != '"')
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def _parse(text: str | bytes) -> tuple[object, str | None]:
    """The JSON value of one request, or the problem with it (naming ``request``)."""
    if len(text) > MAX_REQUEST_BYTES:
        return None, f"request: {len(text)} bytes, over the limit of {MAX_REQUEST_BYTES} bytes"
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            return None, f"request: not valid UTF-8 (byte 0x{exc.object[exc.start]:02x} at position {exc.start})"
    if _depth(text) > MAX_DEPTH:
        return None, f"request: nested more than {MAX_DEPTH} levels deep"
    try:
        return json.loads(text), None
    except json.JSONDecodeError as exc:
        return None, f"request: not valid JSON ({exc.msg} at column {exc.colno})"
    except (ValueError, RecursionError) as exc:  # e.g. an integer of more digits than Python converts
        return None, f"request: not valid JSON ({exc})"


def plan_json_document(text: str | bytes) -> bool:
    """True when ``text`` is one JSON document (the CLI then reads it as one request, not as JSON Lines)."""
    _, problem = _parse(text)
    return problem is None


def plan_json(text: str | bytes, proposer: WaypointProposer | None = None,
              layout: CellLayout | None = None) -> tuple[PlanResponse, bool]:
    """Parse, validate and plan one JSON request; returns the response and whether the input was valid.

    With ``layout``, the request's box is the layout's, and a goal in a cell out of reach is invalid.

    Whatever ``text`` holds, it gets one response: bad UTF-8, deep nesting, a huge line or a
    number out of range is invalid input naming ``request``.
    """
    data, problem = _parse(text)
    if problem is not None:
        return invalid(problem), False
    if not isinstance(data, dict):
        return invalid("request: must be a JSON object"), False
    try:
        req = PlanRequest.model_validate(data, context={"layout": layout})
    except ValidationError as exc:
        return invalid(describe_validation_error(exc)), False
    return plan_request(req, proposer, layout), True
