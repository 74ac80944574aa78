"""What the HTTP API shows of the controller: ``GET /v1/cell``, a move's status and the live view's frames.

Read-only views, built from the controller's parts; SI units.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gateway.tags import Status

from .control import Controller, ControlLoop, Mode, Move
from .core.kinematics import link_capsules
from .layout import CellLayout
from .schema import MoveStatus, Switch

PREVIEW_POINTS = 60  # points of the active trajectory in a live-view frame [-]
EVENTS_SHOWN = 20  # the latest events in a live-view frame (the timeline) [-]


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def move_status(move: Move) -> MoveStatus:
    """The API's view of a move."""
    return MoveStatus(id=move.id, state=move.state.value, goal=move.goal.tolist(), goals=move.goals.tolist(),
                      goal_index=move.goal_index, switches=[Switch(**vars(s)) for s in move.switches],
                      source=move.source.value,
                      handling=None if move.handling is None else f"{move.handling.kind.value} "
                                                                  f"{move.handling.phase.value}",
                      planner=move.planner, replans=move.replans, reason=move.reason,
                      created=move.created, finished=move.finished)


def _status_bits(status: int) -> dict[str, bool]:
    return {s.name.lower(): bool(status & s) for s in Status}  # type: ignore[union-attr]


def cell_view(loop: ControlLoop, lateness_window: float | None = None) -> dict[str, Any]:
    """Robot, human, active trajectory, waypoints, separation, mode, T_r and the event history.

    ``lateness_window`` [s]: the tick lateness over the last that many seconds only.
    """
    c = loop.controller
    now = loop.clock.now()
    fb = c.robot.feedback
    est = c.tracker.estimate
    traj = c.follower.traj
    v = c.verdict
    human_age = est.age(now.mono)
    return {
        "mode": c.mode.value,
        "move_source": c.settings.move_source,
        "last_stop_reason": c.last_stop_reason,
        "connected": loop.link.connected,
        "link": c.link.value,
        "heartbeat": loop.link.heartbeat,
        "command_seq": loop.link.command_seq,
        "separation": _finite(v.separation.distance) if v is not None else None,
        "robot": {
            "tool": fb.tool.tolist() if fb else None,
            "joints": fb.joints.tolist() if fb else None,
            "scan_counter": fb.scan_counter if fb else None,
            "status": _status_bits(int(fb.status) if fb else 0),
            "fault_code": fb.fault_code if fb else None,
            "applied_seq": fb.applied_seq if fb else None,
        },
        "commanded": c.commanded[0].tolist() if c.commanded is not None else None,
        "human": est.as_dict(),
        "human_state": {"presence": est.presence.value, "age": _finite(human_age),
                        "problem": c.tracker.problem(now.mono)},
        "trajectory": None if traj is None else {
            "duration": traj.duration, "elapsed": c.follower.tau, "segments": traj.segments_table(),
        },
        "move": None if c.moves.active is None else move_status(c.moves.active).model_dump(),
        "events": [e.__dict__ for e in c.log.events],
        "stop_counts": dict(c.log.stop_counts),
        "ssm": None if v is None else {**v.s_p.as_dict(), "s_p_rest": v.s_p_rest,
                                       "separation": _finite(v.separation.distance),
                                       "closest": {"link": v.separation.link, "part": v.separation.part},
                                       "override": c.follower.override},
        "reaction_time": {**c.latency.terms(human_age), **c.latency.measured()},
        "tick_lateness_ms": c.latency.lateness_stats(
            int(lateness_window / loop.period) if lateness_window else None),
        "reaction_path_us": c.latency.stages(),
        "plan_ms": c.plan_times.stats(),
        # the controller's contract: the largest a link strayed from the IK's configuration while moving [m]
        "posture_deviation_m": c.posture_watch.worst,
        "scheduling": loop.scheduling,
        "parts": _parts_view(c, now.mono),
        "layout": {**layout_view(c.settings.layout), "file": None if c.settings.cell is None else str(c.settings.cell),
                   "fingerprint": c.settings.layout.fingerprint, "blocked_cells": len(c.settings.grid.blocked)},
    }


def layout_view(layout: CellLayout) -> dict[str, Any]:
    """The cell's box and grid as the view draws them: corners and cell [m], cells per axis."""
    w = layout.workspace
    return {"lower": list(w.lower), "upper": list(w.upper), "cell": w.cell, "shape": list(w.shape)}


def _parts_view(c: Controller, now: float) -> dict[str, Any] | None:
    """The conveyor's parts as the service knows them, the gripper and the part carried (None: no conveyor)."""
    if c.parts is None:
        return None
    block = c.parts.block
    return {
        "problem": c.parts.problem(now),
        "age": _finite(now - c.parts.changed),
        "torn_reads": c.parts.torn,
        "belt": None if block is None else {"state": block.belt_state.name.lower(), "position": block.belt_position,
                                             "speed": block.belt_speed},
        "parts": [] if block is None else [
            {"id": r.id, "state": r.state.name.lower(), "center": np.asarray(r.center).tolist(),
             "size": np.asarray(r.size).tolist(), "velocity": np.asarray(r.velocity).tolist(),
             "stop": None if r.stop is None else np.asarray(r.stop).tolist()} for r in block.parts],
        "gripper": c.gripper.name.lower(),
        "carried": None if c.payload is None else {"part": c.payload_part, "size": c.payload.size.tolist(),
                                                   "offset": c.payload.offset.tolist()},
    }


class FrameBuilder:
    """Live-view frames; the trajectory preview is sampled once per trajectory."""

    def __init__(self) -> None:
        self._preview: tuple[int, list[list[float]]] = (-1, [])

    def _path(self, loop: ControlLoop) -> list[list[float]]:
        f = loop.controller.follower
        if f.traj is None:
            return []
        if self._preview[0] != f.traj_id:
            p, _, _ = f.traj.at_time(np.linspace(0.0, f.traj.duration, PREVIEW_POINTS))
            self._preview = (f.traj_id, np.round(p, 4).tolist())
        return self._preview[1]

    def frame(self, loop: ControlLoop) -> dict[str, Any]:
        """One live-view frame: everything the page draws, small enough for 25 Hz."""
        c = loop.controller
        fb = c.robot.feedback
        env = c.tracker.estimate.measured
        move = c.moves.active
        last_plan = c.log.last_plan()
        v = c.verdict
        now = loop.clock.now()
        problem = c.tracker.problem(now.mono)  # the human data's: none, stale, not yet
        return {
            "mode": c.mode.value,
            "last_stop_reason": c.last_stop_reason,
            "heartbeat": loop.link.heartbeat,
            "scan_counter": fb.scan_counter if fb else None,
            "status": _status_bits(int(fb.status) if fb else 0),
            "tool": fb.tool.tolist() if fb else None,
            "separation": _finite(v.separation.distance) if v is not None else None,
            "s_p": v.s_p.total if v is not None else None,
            "override": c.follower.override if c.mode.value == "moving" else 0.0,
            "reaction_time": {**c.latency.terms(c.tracker.estimate.age(now.mono)),
                              **c.latency.measured()},
            "human": [{"name": n, "a": a.tolist(), "b": b.tolist(), "r": float(r)}
                      for n, a, b, r in zip(env.names, env.a, env.b, env.radius, strict=True)],
            "blocked": None if env.is_empty else c.settings.grid.obstacle_mask(env, c.settings.clearance).tolist(),
            "grid": layout_view(c.settings.layout),
            "path": self._path(loop),
            "waypoints": last_plan.waypoints if last_plan is not None and c.follower.active else [],
            "planner": move.planner if move is not None else None,
            "goal": move.goal.tolist() if move is not None else None,
            # the 3D view: the links as the monitor's capsules, S_p's zone and its colour, the alternatives, the parts
            "t": now.wall,
            "links": [] if fb is None else _links(fb.joints),
            "verdict": _verdict(c, problem),
            "human_state": {"presence": c.tracker.estimate.presence.value, "problem": problem},
            "goals": [] if move is None else move.goals.tolist(),
            "goal_index": None if move is None else move.goal_index,
            "parts": [] if c.parts is None or c.parts.block is None else [
                {"id": r.id, "state": r.state.name.lower(), "center": np.round(r.center, 4).tolist(),
                 "size": np.round(r.size, 4).tolist()} for r in c.parts.block.parts],
            "events": [{"t": e.t, "kind": e.kind, "reason": e.reason} for e in list(c.log.events)[-EVENTS_SHOWN:]],
        }


def _links(joints: np.ndarray) -> list[list[Any]]:
    """The arm's link capsules at ``joints`` [rad]: [a (3,), b (3,), radius] [m] each, as the monitor has them."""
    a, b, r = link_capsules(np.asarray(joints, float))
    return [[np.round(a[k], 4).tolist(), np.round(b[k], 4).tolist(), float(r[k])] for k in range(len(r))]


def _verdict(c: Controller, human_problem: str | None) -> str:
    """What the S_p zone's colour says: unknown (no or stale human data), stop, slowed or clear."""
    v = c.verdict
    if v is None or human_problem is not None:
        return "unknown"
    if v.too_close or c.mode is Mode.STOPPED:
        return "stop"
    if c.mode is Mode.MOVING and c.follower.override < 0.99:
        return "slowed"
    return "clear"
