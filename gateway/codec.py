"""The PLC tag codec: SI values to registers and back, the one place with mm and degrees.

Registers are encoded with pymodbus's ``convert_to_registers`` / ``convert_from_registers``
(big-endian words), scaled by each tag's ``scale``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from pymodbus.client.mixin import ModbusClientMixin

from .tags import FEEDBACK_TAGS, SETPOINT_TAGS, Tag

_DT = ModbusClientMixin.DATATYPE


def _encode(tag: Tag, value: float) -> list[int]:
    wire = value * tag.scale
    if tag.dtype == "uint16":
        if not math.isfinite(wire):
            raise ValueError(f"{tag.name}: {value} is not finite")
        return [int(round(wire)) & 0xFFFF]
    return ModbusClientMixin.convert_to_registers(float(wire), _DT.FLOAT32, word_order="big")


def _decode(tag: Tag, regs: Sequence[int]) -> float:
    if tag.dtype == "uint16":
        return regs[0] / tag.scale
    raw = ModbusClientMixin.convert_from_registers(list(regs), _DT.FLOAT32, word_order="big")
    return float(raw) / tag.scale  # type: ignore[arg-type]


def encode_block(tags: Sequence[Tag], values: Mapping[str, float]) -> list[int]:
    """Registers of a whole block from SI ``values`` by tag name (every tag of the block required)."""
    regs: list[int] = []
    for t in tags:
        if t.name not in values:
            raise KeyError(f"{t.name}: missing from the block")
        regs += _encode(t, float(values[t.name]))
    return regs


def decode_block(tags: Sequence[Tag], regs: Sequence[int]) -> dict[str, float]:
    """SI values by tag name from the registers of a whole block."""
    out = {}
    for t in tags:
        out[t.name] = _decode(t, regs[t.address : t.address + t.width])
    return out


def encode_setpoints(values: Mapping[str, float]) -> list[int]:
    """The setpoint block (holding registers) from SI values."""
    return encode_block(SETPOINT_TAGS, values)


def decode_setpoints(regs: Sequence[int]) -> dict[str, float]:
    """SI values of the setpoint block."""
    return decode_block(SETPOINT_TAGS, regs)


def encode_feedback(values: Mapping[str, float]) -> list[int]:
    """The feedback block from SI values."""
    return encode_block(FEEDBACK_TAGS, values)


def decode_feedback(regs: Sequence[int]) -> dict[str, float]:
    """SI values of the feedback block."""
    return decode_block(FEEDBACK_TAGS, regs)
