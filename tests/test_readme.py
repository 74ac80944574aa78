"""The README's mbpoll commands, run as written against a running `make cell`, answer with the cell's tags."""

from __future__ import annotations

import contextlib
import os
import re
import shlex
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from gateway.tags import JOB_STATUS_COUNT, JOB_STATUS_HR, SETPOINT_COUNT, MoveSource

pytestmark = pytest.mark.slow  # `make cell`: real processes on the documented ports

ROOT = Path(__file__).resolve().parents[1]
COMMAND = re.compile(r"`(mbpoll -m tcp -p 5020 [^`]*127\.0\.0\.1)`")


def _readme_commands() -> list[str]:
    return COMMAND.findall((ROOT / "README.md").read_text())


def _values(text: str) -> dict[int, float]:
    return {int(m.group(1)): float(m.group(2)) for m in re.finditer(r"^\[(\d+)\]:\s+(-?[\d.]+)", text, re.M)}


def _listening(port: int) -> bool:
    with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), timeout=0.2):
        return True
    return False


def test_the_readme_mbpoll_commands_answer_while_make_cell_runs(tmp_path) -> None:
    commands = _readme_commands()
    assert len(commands) >= 3, "the README shows how to read the setpoint block, the tool and the job status"
    assert not _listening(5020) and not _listening(8000), "the documented ports are taken"
    cell = subprocess.Popen(["make", "cell", f"OUT={tmp_path}"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        deadline = time.time() + 120
        lines = []
        while cell.stdout is not None and time.time() < deadline:
            line = cell.stdout.readline()
            lines.append(line)
            if line.startswith("cell up") or not line:
                lines.append(cell.stdout.readline())  # how to read the tags follows
                break
        assert any(line.startswith("cell up") for line in lines), "".join(lines)
        assert any("mbpoll -m tcp -p 5020" in line for line in lines)  # the console says how to read the tags
        answers = [subprocess.run(shlex.split(c), capture_output=True, text=True, timeout=10) for c in commands]
    finally:
        os.killpg(cell.pid, signal.SIGINT)
        with contextlib.suppress(subprocess.TimeoutExpired):
            cell.wait(timeout=30)
        if cell.poll() is None:
            os.killpg(cell.pid, signal.SIGKILL)
            cell.wait()
        if cell.stdout is not None:
            cell.stdout.close()
    for command, done in zip(commands, answers, strict=True):
        assert done.returncode == 0, f"{command}: {done.stdout[-400:]} {done.stderr[-400:]}"
        values = _values(done.stdout)
        if "-t 4 -r 0" in command:  # the setpoint block
            assert sorted(values) == list(range(SETPOINT_COUNT)), command
            assert values[2] in (0, 1, 2)  # command mode
        elif f"-t 4 -r {JOB_STATUS_HR}" in command:  # the job-status block: `make cell` takes its moves over HTTP
            assert sorted(values) == list(range(JOB_STATUS_HR, JOB_STATUS_HR + JOB_STATUS_COUNT)), command
            assert values[JOB_STATUS_HR + 6] == MoveSource.HTTP
        elif "-t 3:float" in command:  # the tool position [mm], in the workspace box
            assert len(values) == 3, done.stdout
            assert all(40.0 <= v <= 560.0 for v in values.values()), values
