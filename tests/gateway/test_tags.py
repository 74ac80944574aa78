from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from gateway import codec, tags

ROOT = Path(__file__).resolve().parents[2]


def test_docs_tags_md_is_current():
    assert (ROOT / "docs" / "tags.md").read_text() == tags.render_markdown()


def test_the_minimum_map_of_the_issue_never_moves():
    hr = {t.name: t.address for t in tags.SETPOINT_TAGS}
    ir = {t.name: t.address for t in tags.FEEDBACK_TAGS}
    assert (hr["heartbeat"], hr["command_seq"], hr["command_mode"], hr["speed_override"]) == (0, 1, 2, 3)
    assert (hr["setpoint_x"], hr["setpoint_v_x"], hr["setpoint_a_x"], hr["min_separation"]) == (4, 10, 16, 22)
    assert (ir["scan_counter"], ir["status"], ir["applied_seq"], ir["fault_code"], ir["tool_x"]) == (0, 1, 2, 3, 4)
    assert (ir["q1"], ir["q7"]) == (10, 22)


def test_blocks_are_contiguous_without_overlap():
    spans = []
    for block in (tags.SETPOINT_TAGS, tags.FEEDBACK_TAGS, tags.JOB_TAGS, tags.JOB_STATUS_TAGS, tags.PARTS_TAGS):
        addr = 0
        for t in block:
            assert t.address == addr, t.name
            addr += t.width
        base = tags.BLOCK_BASE[block[0].block]
        spans.append((base, base + addr))
    spans.sort()
    assert all(a[1] <= b[0] for a, b in zip(spans, spans[1:], strict=False)), spans  # the holding blocks apart


finite = st.floats(-1e3, 1e3, allow_nan=False)


@given(st.lists(finite, min_size=len(tags.SETPOINT_TAGS), max_size=len(tags.SETPOINT_TAGS)),
       st.integers(0, 65535))
def test_setpoint_codec_round_trip_in_si(values, count):
    si = {t.name: (float(count) if t.dtype == "uint16" and t.scale == 1 else v / t.scale if t.dtype == "uint16"
          else v) for t, v in zip(tags.SETPOINT_TAGS, values, strict=True)}
    si["speed_override"] = 0.37
    regs = codec.encode_setpoints(si)
    assert len(regs) == tags.SETPOINT_COUNT and all(0 <= r <= 0xFFFF for r in regs)
    back = codec.decode_setpoints(regs)
    for t in tags.SETPOINT_TAGS:
        if t.dtype == "float32":
            assert np.isclose(back[t.name], si[t.name], rtol=1e-6, atol=1e-9)
    assert back["speed_override"] == 0.37
    assert back["heartbeat"] == si["heartbeat"]


def test_units_on_the_wire_are_millimetres_and_degrees():
    fb = {t.name: 0.0 for t in tags.FEEDBACK_TAGS}
    fb.update(tool_x=0.25, q2=np.pi / 2)
    regs = codec.encode_feedback(fb)
    from pymodbus.client.mixin import ModbusClientMixin as M

    assert M.convert_from_registers(regs[4:6], M.DATATYPE.FLOAT32) == 250.0
    assert np.isclose(M.convert_from_registers(regs[12:14], M.DATATYPE.FLOAT32), 90.0)
