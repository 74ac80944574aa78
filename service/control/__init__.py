"""The cell's control: a deterministic controller (``tick(now, inputs) -> outputs``) and the I/O around it.

Units of one concern each: ``human`` (the operator's estimate), ``moves``, ``follower``
(the trajectory and its clock), ``monitor`` (speed and separation monitoring), ``latency``
(T_r), ``robot`` (the PLC's feedback), ``policy`` (when to replan), ``replanner`` (plans
off the loop), ``plc_link`` (Modbus) and ``loop`` (read, tick, write, wait).
"""

from .clock import Clock, Now, SystemClock
from .controller import Controller, HandlingRefused, Mode, TickInputs, TickOutputs, WrongSource
from .human import HumanSample, Presence, RejectedSample
from .loop import ControlLoop
from .moves import Move, MoveState, Source, Switch
from .plc_link import PlcLink
from .replanner import PlannerProcess, PlanOutcome, Replanner, auto_planner, warm_up

__all__ = [
    "Clock", "ControlLoop", "Controller", "HandlingRefused", "HumanSample", "Mode", "Move", "MoveState", "Now",
    "PlanOutcome",
    "PlannerProcess", "PlcLink", "Presence", "RejectedSample", "Replanner", "SystemClock", "TickInputs", "TickOutputs",
    "Source", "Switch", "WrongSource", "auto_planner", "warm_up",
]
