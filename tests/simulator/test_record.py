"""The PLC's flight record: every row holds to the schema and the joints, and a crash loses at most a second."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from service.core.kinematics import tool_position
from simulator import record
from simulator.operator import sample, write_jsonl
from simulator.scenarios import FIG17

from ..helpers import free_port, spader_process

pytestmark = pytest.mark.slow  # real processes and sockets

ROOT = Path(__file__).resolve().parents[2]


def test_the_schema_document_is_generated_from_the_model() -> None:
    assert (ROOT / "docs" / "record.md").read_text() == record.render_markdown()


def test_the_record_is_flushed_as_it_goes_and_a_killed_plc_loses_at_most_a_second(tmp_path) -> None:
    gw = free_port()
    path, ops = tmp_path / "plc.jsonl", tmp_path / "operator.jsonl"
    write_jsonl(sample(FIG17, 10.0), ops)
    with spader_process("gateway", "--port", str(gw), port=gw), \
            spader_process("plc", "--gateway-port", str(gw), "--operator", str(ops), "--t0", repr(time.time()),
                           "--record", str(path)) as plc:
        time.sleep(4.0)
        rows_alive = record.load(path)  # read while the PLC writes: flushed rows only
        assert rows_alive, "nothing flushed after 4 s"
        os.killpg(plc.pid, signal.SIGKILL)  # no chance to close the file
        killed = time.time()
        plc.wait()
    rows = record.load(path)
    assert killed - rows[-1]["t"] <= record.RECORD_FLUSH + 0.2, "more than a second of scans lost"
    for row in rows[:: max(len(rows) // 200, 1)]:
        r = record.RecordRow.model_validate(row)  # extra fields are refused: the schema is complete
        np.testing.assert_allclose(tool_position(np.array(r.joints)).reshape(3), r.tool, atol=1e-4)
        assert r.human_distance is not None and r.human_distance > 0.0  # an operator in the world, not touching
    lines = path.read_text().splitlines()
    assert all(json.loads(line) for line in lines[:-1])  # only the last line can be cut by the kill

