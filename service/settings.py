"""Settings of the service process (environment prefix ``SPADER_``), validated at start-up."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, PrivateAttr, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from gateway.client import EventLoop, Port

from .core.envelope import DEFAULT_CLEARANCE, hand_sphere_radius
from .core.grid import Grid
from .core.ssm import DEFAULT_INTRUSION, SsmParameters
from .layout import DEFAULT_LAYOUT, CellLayout, LayoutError
from .layout import load as load_layout
from .mlp import SHIPPED_MODEL

FLANGE_RADIUS = 0.05  # radius of the arm's last link around the tool point [m]


class Settings(BaseSettings):
    """Everything the service is configured with; SI units."""

    model_config = SettingsConfigDict(env_prefix="SPADER_")

    host: str = "127.0.0.1"
    port: Port = 8000
    gateway_host: str = "127.0.0.1"
    gateway_port: Port = 5020
    source_address: str = "127.0.0.2"  # the service's identity towards the gateway
    tick_period: float = Field(default=0.01, gt=0.0, le=0.1)  # control task period [s]
    # The tool point keeps this from the envelope: the contract's 0.05 m plus the iiwa flange radius.
    clearance: float = Field(default=DEFAULT_CLEARANCE + FLANGE_RADIUS, ge=0.0, le=0.5)  # [m]
    # Every tick: a commanded tool point closer than this to the measured envelope stops the arm.
    stop_distance: float = Field(default=DEFAULT_CLEARANCE + FLANGE_RADIUS / 2, ge=0.0, le=0.5)  # [m]
    plc_scan_period: float = Field(default=0.004, gt=0.0, le=1.0)  # the PLC's scan, until measured from its counter [s]
    plc_timeout: float = Field(default=0.1, gt=0.0, le=5.0)  # a scan counter frozen this long is a stalled PLC [s]
    human_max_age: float = Field(default=0.2, gt=0.0, le=5.0)  # human data older than this is not trusted [s]
    future_tolerance: float = Field(default=0.05, ge=0.0, le=1.0)  # a sample this far in the future is accepted [s]
    max_human_speed: float = Field(default=3.0, gt=0.0, le=20.0)  # faster keypoints are a sensing fault [m/s]
    prediction_horizon: float = Field(default=0.3, ge=0.0, le=2.0)  # human motion predicted this far [s]
    # Speed and separation monitoring (ISO/TS 15066), see service/core/ssm.py.
    # The ISO 13855 approach speed once S_p exceeds 0.5 m [m/s], or "measured": the tracked speed of the person's
    # fastest keypoint and the acceleration bound below replace the ISO speeds (ISO/TS 15066 5.5.4.2.3).
    ssm_human_speed: Annotated[float, Field(gt=0.0, le=5.0)] | Literal["measured"] = 1.6
    ssm_human_acceleration: float = Field(default=10.0, gt=0.0, le=100.0)  # a_h with a measured speed [m/s^2]
    # The motion policy: "spader" (whole-arm planning ranked by the time the monitor will allow, replanning, speed
    # and separation monitoring); for comparison "ssm-direct" (the straight path, speed scaling, no replanning)
    # and "stop-only" (the straight path, a protective stop under S_p at full speed); with a conveyor,
    # "stop-for-parts": "ssm-direct" that also waits while a part (not the one it picks) is within the part
    # clearance of the straight path as the parts stand now (the cobot program's way with parts, issue 35).
    motion_policy: Literal["spader", "ssm-direct", "stop-only", "stop-for-parts"] = "spader"
    # Where moves come from, one source at a time: "http" (POST /v1/moves) or "plc" (the PLC's job table, read from
    # the tags every tick); a move from the other is refused (409 over HTTP, a reason code over the tags).
    move_source: Literal["http", "plc"] = "http"
    # The choice among a move's goals learns where and when the operator reaches (service/core/reach.py) and adds
    # the expected wait for him at each goal to its predicted time; ``choice_stay``: how long an arm is taken to
    # stay within his reach at a goal it goes to, the task's dwell and its getting away again, in that expectation
    # (measured in the production cell: the dwell 0.5 s, out of the hand's way about 2 s later) [s].
    reach_model: bool = True
    # A cell with a conveyor (issue 35): the service reads the PLC's parts block every tick and plans and verifies
    # against its parts in space and time, for every timing up to part_stretch tau + part_lag (the monitor may slow
    # the arm that much before the controller stops it: ``control.parts.LatenessGuard``); until the block is read,
    # and when it is older than parts_max_age, no move starts and a moving arm stops.
    parts: bool = False
    part_clearance: float = Field(default=0.02, ge=0.0, le=0.5)  # the tool's least distance to a part's box [m]
    part_stretch: float = Field(default=2.0, ge=1.0, le=10.0)  # [-]
    part_lag: float = Field(default=0.3, ge=0.0, le=5.0)  # [s]
    parts_max_age: float = Field(default=0.1, gt=0.0, le=5.0)  # [s]
    choice_stay: float = Field(default=2.5, ge=0.0, le=60.0)
    ssm_human_speed_near: float = Field(default=2.0, gt=0.0, le=5.0)  # approach speed while S_p is within 0.5 m [m/s]
    ssm_stop_deceleration: float = Field(default=2.0, gt=0.0, le=20.0)  # monitored stop deceleration [m/s^2]
    ssm_intrusion: float = Field(default=DEFAULT_INTRUSION, ge=0.0, le=1.0)  # C [m]
    ssm_robot_uncertainty: float = Field(default=0.005, ge=0.0, le=0.1)  # Z_r [m]
    # Z_d when the keypoints come without a standard deviation: the keypoint source's accuracy [m].
    sensing_uncertainty: float = Field(default=0.02, ge=0.0, le=0.5)
    ssm_resume_margin: float = Field(default=0.05, ge=0.0, le=0.5)  # a stopped arm resumes above S_p(0) + this [m]
    # the cell's layout file (TOML, service/layout.py: its box, grid, base, PLC guard and model); None: the shipped cell
    cell: Path | None = None
    model: Path | None = SHIPPED_MODEL  # waypoint model (with a cell: the layout's [model] unless set); None: none
    # plan in a process of its own at a lower priority (else a thread of the service's; see control.replanner)
    planner_process: bool = True
    # ... and its niceness above the service's (0: the same priority; docs/benchmarks.md compares +5 in the cell)
    planner_niceness: int = Field(default=0, ge=0, le=19)
    # SCHED_FIFO priority of the control loop's thread, the planner process one below it (service/control/scheduling.py;
    # under 50 leaves a PREEMPT_RT kernel's interrupt threads above them); 0: time-shared, the operating system's
    # default. The simulated cell, which shares its cores with the emulated plant, asks for 20 (simulator/cell.py).
    realtime_priority: int = Field(default=0, ge=0, le=98)
    # the whole-arm plan's time budget: a detour is planned only while the time spent and the longest candidate so far
    # fit in it (the first candidate always is; service/core/arm_plan.py), counted from when the control task sent the
    # job, the way to the planner process included. 8 ms: issue 9's 10 ms at the p99, less room for the winner's
    # certification after the candidates and the way back [s]
    plan_budget: float = Field(default=0.008, gt=0.0, le=1.0)
    # a directory: every plan job is written there as it finishes, with its times, for replay offline
    # (`python -m bench.replay_plans DIR`); pickles of this version's classes, read only by this code
    plan_record: Path | None = None
    # The live view's frames, 10 a second, as JSON Lines in this file: what `spader replay RUN_DIR` plays back
    # (the arm, the operator's envelope, S_p, the trajectory, the events). `spader cell` writes it beside its record.
    view_record: Path | None = None
    max_body_bytes: int = Field(default=65536, ge=1024, le=16 * 2**20)  # larger request bodies get 413 [bytes]
    max_http_connections: int = Field(default=64, ge=4, le=4096)  # beyond this uvicorn answers 503 [-]
    token: SecretStr | None = None  # bearer token the write endpoints require; None leaves them open
    event_loop: EventLoop = "uvloop"  # the service's event loop, and uvicorn's

    @field_validator("realtime_priority")
    @classmethod
    def _room_below(cls, v: int) -> int:
        if v == 1:
            raise ValueError("1 leaves no real-time priority below it for the planner process: 0 (time-shared) "
                             "or 2 to 98")
        return v

    _layout: CellLayout = PrivateAttr(default=DEFAULT_LAYOUT)

    @model_validator(mode="after")
    def _load_layout(self) -> Settings:
        if self.cell is not None:
            try:
                self._layout = load_layout(self.cell)
            except LayoutError as exc:
                raise ValueError(f"cell: {exc}") from None
        return self

    @model_validator(mode="after")
    def _approach_speeds(self) -> Settings:
        if self.ssm_human_speed != "measured" and self.ssm_human_speed > self.ssm_human_speed_near:
            raise ValueError(f"ssm_human_speed ({self.ssm_human_speed} m/s) must not exceed ssm_human_speed_near "
                             f"({self.ssm_human_speed_near} m/s): ISO 13855 lowers the speed for the larger distances")
        return self

    @property
    def ssm(self) -> SsmParameters:
        """The separation-monitoring parameters (with a measured speed, the ISO speeds are kept for reference)."""
        iso = 1.6 if self.ssm_human_speed == "measured" else self.ssm_human_speed
        return SsmParameters(iso, self.ssm_human_speed_near, 0.5, self.ssm_stop_deceleration, self.ssm_intrusion,
                             self.ssm_robot_uncertainty, self.ssm_human_acceleration)

    @property
    def measured_human_speed(self) -> bool:
        """True when the monitor takes the person's tracked speed instead of the ISO 13855 constants."""
        return self.ssm_human_speed == "measured"

    @property
    def hand_radius(self) -> float:
        """Radius [m] of the hand sphere at each wrist of the monitored envelope: with C it covers the hand."""
        return hand_sphere_radius(self.ssm_intrusion)

    @property
    def layout(self) -> CellLayout:
        """The cell's layout (``cell``; the shipped cell's without one)."""
        return self._layout

    @property
    def grid(self) -> Grid:
        """The layout's grid: the planning box, its cells, those out of reach blocked (the shipped cell: none)."""
        return self._layout.grid

    @property
    def box_lo(self) -> np.ndarray:
        """Lower corner of the workspace box [m]."""
        return self._layout.box_lo

    @property
    def box_hi(self) -> np.ndarray:
        """Upper corner of the workspace box [m]."""
        return self._layout.box_hi

    @property
    def model_file(self) -> Path | None:
        """The waypoint model to load: ``model``, or with a ``cell`` left at the shipped model, the layout's own."""
        if self.model is None or self.cell is None or self.model != SHIPPED_MODEL:
            return self.model
        return self._layout.model_path(self.cell) or self.model


@lru_cache
def get_settings() -> Settings:
    """The process's settings (a cached dependency that tests override)."""
    return Settings()
