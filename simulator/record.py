"""The PLC's flight record (``spader plc --record``): its schema, and reading it back.

One JSON object per scan (JSON Lines), written as the scans go and flushed at least every
``RECORD_FLUSH`` seconds, so a crash loses at most that much. ``RecordRow`` is the schema (the
one source of truth; docs/record.md is generated from it). Read back: the arm's speed, when it
is in motion, the true separation, contacts with the operator.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

Vec3 = tuple[float, float, float]


class RecordRow(BaseModel):
    """One scan of the PLC: SI units, the cell frame."""

    model_config = ConfigDict(extra="forbid")

    t: float = Field(description="wall-clock time of the scan [s since the epoch]")
    sim_t: float = Field(description="the physics clock: one period a scan, up to three for a late one [s]")
    scan: int = Field(description="scan counter, from 1 [-]")
    status: int = Field(description="the PLC's status bits (docs/tags.md, `status`) [-]")
    fault: int = Field(description="the PLC's fault code (docs/tags.md, `fault_code`), 0 without a fault [-]")
    tool: Vec3 = Field(description="the flange's position after the scan, from pybullet [m]")
    joints: tuple[float, float, float, float, float, float, float] = Field(
        description="joint angles q1..q7 after the scan, from pybullet [rad]")
    setpoint: Vec3 = Field(description="the commanded tool position the scan read [m]")
    setpoint_v: Vec3 = Field(description="... its velocity [m/s]")
    setpoint_a: Vec3 = Field(description="... its acceleration [m/s^2]")
    posture: tuple[float, float, float, float, float, float, float] = Field(
        description="the posture the scan's IK held the arm's redundancy to: the service's, rate-limited by the PLC "
                    "(all 0 while the arm holds) [rad]")
    mode: int = Field(description="the commanded mode: 0 hold, 1 run, 2 protective stop [-]")
    override: float = Field(description="the commanded speed override [0, 1]")
    separation: float = Field(description="the service's monitored separation, arm to envelope, as commanded [m]")
    s_p: float = Field(description="the service's protective separation distance S_p, as commanded [m]")
    human_distance: float | None = Field(
        description="the true least distance between the arm's links and the operator's body with hands "
                    "(pybullet; 2.0 when the operator is out of the cell, null when the world has no operator) [m]")
    part_distance: float | None = Field(
        default=None, description="the true least distance of the arm's links and the part it carries to any "
                                  "other part's box (pybullet; 1.0 when none is nearer; absent or null when the PLC "
                                  "drives no conveyor) [m]")
    belt: int | None = Field(default=None, description="the conveyor's state (docs/tags.md, `belt_state`); absent "
                                                       "or null without a conveyor [-]")
    parts: list[tuple[int, int, float, float, float]] | None = Field(
        default=None, description="each part after the scan: id, state (docs/tags.md, `part{k}_state`), centre x, "
                                  "y, z [m]; absent or null without a conveyor")
    lateness: float = Field(description="how late the scan started [s]")
    busy: float = Field(description="how long the scan took [s]")


def _json_type(schema: dict) -> str:
    if "anyOf" in schema:
        return " or ".join(_json_type(s) for s in schema["anyOf"])
    if schema.get("type") == "array":
        if "items" in schema:  # a list of rows
            return f"array of ({_json_type(schema['items'])})"
        return f"array of {len(schema.get('prefixItems', []))} numbers"
    return str(schema.get("type"))


def render_markdown() -> str:
    """docs/record.md: the record's schema as a table."""
    lines = ["# The PLC's flight record", "",
             "`spader plc --record FILE` (and `spader cell`, into `out/plc.jsonl`) writes one JSON object per "
             "scan, as the scans go, flushed at least every second. Generated from `simulator.record.RecordRow`.",
             "", "| field | type | what |", "|---|---|---|"]
    props = RecordRow.model_json_schema()["properties"]
    for name, f in RecordRow.model_fields.items():
        lines.append(f"| `{name}` | {_json_type(props[name])} | {f.description} |")
    return "\n".join(lines) + "\n"

RECORD_FLUSH = 1.0  # the PLC flushes its record to the file at least this often: a crash loses at most this [s]
ARM_AT_REST = 0.005  # a tool slower than this at every one of the last scans is at rest [m/s]
REST_SCANS = 10  # ... over this many scans [-]
SPEED_WINDOW = 0.02  # the tool's speed is measured over this much simulation time (the servo's ripple averages out) [s]
TIME_TOLERANCE = 1e-9  # two times on the physics clock this close are the same [s]


def load(path: Path) -> list[dict]:
    """The record's rows (one JSON object per scan); empty if there is no record.

    A record still being written may end in a partial line: it is left out.
    """
    if not path.exists():
        return []
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    rows = []
    for k, line in enumerate(lines):
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            if k < len(lines) - 1:
                raise
    return rows


def true_separation(rows: list[dict]) -> np.ndarray:
    """The true least distance [m] between the arm and the operator's body at each scan (inf: no operator)."""
    return np.array([np.inf if r["human_distance"] is None else r["human_distance"] for r in rows], dtype=float)


def window_anchors(sim_t: np.ndarray) -> np.ndarray:
    """For each scan, the index of the latest scan at least ``SPEED_WINDOW`` of simulation time before it (-1: none).

    The PLC's speed governor bounds the tool against the same anchor, so the measurement and the
    limit it checks speak of the same window; a fixed count of scans would span less time when
    late scans step the physics further.
    """
    return np.searchsorted(sim_t, sim_t - SPEED_WINDOW + TIME_TOLERANCE, side="right") - 1


def windowed_speed(points: np.ndarray, sim_t: np.ndarray) -> np.ndarray:
    """The fastest of ``points`` (n scans, m points, 3) [m] over each scan's window [m/s] (0 before the first)."""
    anchor = window_anchors(sim_t)
    speed = np.zeros(len(sim_t))
    ok = anchor >= 0
    if ok.any():
        i, a = np.nonzero(ok)[0], anchor[ok]
        travel = np.linalg.norm(points[i] - points[a], axis=2).max(axis=1)
        speed[i] = travel / np.maximum(sim_t[i] - sim_t[a], 1e-6)
    return speed


def tool_speed(rows: list[dict]) -> np.ndarray:
    """Speed [m/s] of the simulated tool at each scan, over the last ``SPEED_WINDOW`` of simulation time."""
    if not rows:
        return np.zeros(0)
    tool = np.array([r["tool"] for r in rows], dtype=float).reshape(-1, 1, 3)
    return windowed_speed(tool, np.array([r["sim_t"] for r in rows], dtype=float))


def arm_speed(rows: list[dict]) -> np.ndarray:
    """Speed [m/s] of the arm's fastest point (its links' capsule ends) at each scan, like ``tool_speed``.

    From the recorded joints; the tool's speed for a record without them. An elbow that swings
    while the tool stands still is an arm in motion.
    """
    if not rows or "joints" not in rows[0]:
        return tool_speed(rows)
    from service.core.kinematics import link_capsules

    a, b, _ = link_capsules(np.array([r["joints"] for r in rows], dtype=float))
    points = np.concatenate([a, b], axis=1)  # (n, 2 links, 3)
    speed = windowed_speed(points, np.array([r["sim_t"] for r in rows], dtype=float))
    return np.maximum(speed, tool_speed(rows))


def in_motion(rows: list[dict]) -> np.ndarray:
    """At each scan: did any point of the arm move faster than ``ARM_AT_REST`` at any of the last ``REST_SCANS``."""
    speed = arm_speed(rows)
    if not len(speed):
        return np.zeros(0, bool)
    padded = np.concatenate([np.zeros(REST_SCANS), speed])
    window = np.lib.stride_tricks.sliding_window_view(padded, REST_SCANS + 1)
    return np.asarray(window.max(axis=1) > ARM_AT_REST)


def contacts(rows: list[dict]) -> tuple[int, int]:
    """Scans with contact between the arm and the operator (pybullet's truth): (arm in motion, arm at rest).

    A contact with a moving arm is a collision; the operator's hand reaching into an arm that
    had already stopped is counted apart.
    """
    if not rows:
        return 0, 0
    touch = true_separation(rows) <= 0.0
    moving = in_motion(rows)
    return int(np.sum(touch & moving)), int(np.sum(touch & ~moving))
