"""The multi-process cell end to end on ephemeral ports: the paper's Fig. 17 scenario."""

import json
import os
import subprocess
from pathlib import Path

import pytest

from simulator.cell import run_cell

from ..helpers import SPADER, free_port

pytestmark = pytest.mark.slow  # real processes and sockets


def test_fig17_reaches_the_goal_without_collision(tmp_path):
    report = run_cell("fig17", tmp_path, timeout=40.0)
    assert report["goal_reached"], report["move"]
    assert report["collisions"] == 0
    assert report["replans"] >= 1
    assert report["true_min_separation_m"] >= report["clearance_m"]
    # at the PLC's measured tool, every scan (simulator.record.tool_speed, over 20 ms)
    assert report["peak_tool_speed_mps"] <= 0.25 and report["speed_cap_held"]
    assert json.loads((tmp_path / "report.json").read_text())["scenario"] == "fig17"
    if os.geteuid() == 0:  # the cell asks for SCHED_FIFO (simulator.cell.CELL_SERVICE_DEFAULTS); root is granted it
        assert report["scheduling"] == {"control_loop": "SCHED_FIFO 20", "planner": "SCHED_FIFO 19"}
    for png in ("path3d.png", "pva.png", "separation.png"):
        assert (tmp_path / png).stat().st_size > 10_000


def _spader_cell(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([SPADER, "cell", "--modbus-port", str(free_port()), "--http-port", str(free_port()), *args],
                          capture_output=True, text=True, timeout=240)


def test_a_users_operator_file_and_task_file_drive_the_cell(tmp_path):
    # the operator's right hand rests, then reaches into the cell between the two goals, and goes back
    rest = {"head": [0.22, 0.85, 0.62], "left_wrist": [0.3, 0.8, 0.2], "right_wrist": [0.05, 0.78, 0.12]}
    reach = {**rest, "right_wrist": [0.3, 0.45, 0.2]}
    rows = [{"t": 0.0, **rest}, {"t": 3.0, **rest}, {"t": 3.5, **reach}, {"t": 5.0, **reach}, {"t": 5.5, **rest}]
    operator = tmp_path / "operator.jsonl"
    operator.write_text("".join(json.dumps(r) + "\n" for r in rows))
    task = tmp_path / "task.json"
    task.write_text(json.dumps({"start": [0.1, 0.12, 0.3], "goals": [[0.45, 0.12, 0.45], [0.1, 0.12, 0.3]],
                                "dwell": 0.5, "repeats": 2}))
    done = _spader_cell("--operator", str(operator), "--task", str(task), "--out", str(tmp_path / "out"))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["moves_done"] == 4 and report["collisions"] == 0 and report["peak_tool_speed_mps"] <= 0.25
    assert [m["goal"] for m in report["moves"]] == [[0.45, 0.12, 0.45], [0.1, 0.12, 0.3]] * 2
    assert "move 4: done" in done.stdout  # the console: one line per phase
    assert "HTTP Request" not in done.stdout + done.stderr  # request logs stay out of it
    played = (tmp_path / "out" / "operator.jsonl").read_text().splitlines()
    assert json.loads(played[3])["right_wrist"] == [0.3, 0.45, 0.2]  # the file as given is what was played


CELLS = Path(__file__).resolve().parents[2] / "cells"


def test_the_wide_cell_runs_with_its_commissioned_model_beyond_the_shipped_box(tmp_path):
    wide = CELLS / "wide"
    done = _spader_cell("--cell", str(CELLS / "wide.toml"), "--task", str(wide / "task.json"), "--operator",
                        str(wide / "operator.jsonl"), "--out", str(tmp_path / "out"))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["goal_reached"] and report["collisions"] == 0 and report["speed_cap_held"]
    assert report["replans"] >= 1 and report["true_min_separation_m"] >= report["clearance_m"]
    view = [json.loads(line) for line in (tmp_path / "out" / "view.jsonl").read_text().splitlines()[:50]]
    assert any(v.get("grid", {}).get("shape") == [8, 6, 5] for v in view)  # the live view draws the layout's grid
    log = (tmp_path / "out" / "logs" / "serve.log").read_text()
    assert "falls back to search" not in log, log[-2000:]  # the layout's own model was loaded, not refused


def test_a_malformed_operator_file_is_refused_naming_the_line(tmp_path):
    bad = tmp_path / "operator.jsonl"
    pose = {"head": [0.2, 0.8, 0.6], "left_wrist": [0.3, 0.8, 0.2], "right_wrist": [0, 0.8, 0.1]}
    bad.write_text(json.dumps({"t": 0, **pose}) + "\n"
                   + json.dumps({"t": 0.01, **pose, "left_wrist": [0.3, 0.3, 0.2]}) + "\n")
    done = _spader_cell("--operator", str(bad), "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    assert f"{bad}:2: left_wrist: moves at 50.00 m/s" in done.stderr


def _mbpoll_registers(port: int, first: int, count: int) -> list[int] | None:
    """Holding registers [first, first + count) as mbpoll (the third-party master) reads them, or None."""
    done = subprocess.run(["mbpoll", "-m", "tcp", "-p", str(port), "-0", "-1", "-a", "1", "-t", "4", "-r", str(first),
                           "-c", str(count), "127.0.0.1"], capture_output=True, text=True, timeout=20)
    if done.returncode != 0:
        return None
    return [int(done.stdout.split(f"[{first + k}]:")[1].split()[0]) for k in range(count)]


def test_a_production_runs_from_the_plcs_job_table_and_mbpoll_reads_its_status(tmp_path):
    """`spader cell --move-source plc`: the PLC's program commands the task through the tags, with no HTTP."""
    from gateway.tags import JOB_STATUS_COUNT, JOB_STATUS_HR, JobState, MoveSource

    task = tmp_path / "task.json"
    goals = [[0.45, 0.12, 0.45], [0.1, 0.12, 0.3], [0.3, 0.2, 0.2]]
    task.write_text(json.dumps({"start": [0.1, 0.1, 0.5], "goals": goals, "order": "any", "dwell": 0.2,
                                "repeats": 2, "first_move_at": 0.5}))
    modbus = free_port()
    seen: list[list[int]] = []
    console = tmp_path / "console.txt"
    with console.open("w") as log, subprocess.Popen(
            [SPADER, "cell", "--scenario", "empty", "--task", str(task), "--move-source", "plc", "--modbus-port",
             str(modbus), "--http-port", str(free_port()), "--out", str(tmp_path / "out")],
            stdout=log, stderr=subprocess.STDOUT, text=True) as cell:
        try:
            while cell.poll() is None:
                regs = _mbpoll_registers(modbus, JOB_STATUS_HR, JOB_STATUS_COUNT)
                if regs is not None and regs[6] != 0:
                    seen.append(regs)
        finally:
            if cell.poll() is None:
                cell.kill()
    out = console.read_text()
    assert cell.returncode == 0, out[-3000:]
    assert seen, "mbpoll never read the job-status block"
    assert all(r[6] == MoveSource.PLC for r in seen)  # the cell is in PLC job mode, and the tag says so
    states = {JobState(r[1]) for r in seen}
    assert JobState.MOVING in states and JobState.DONE in states
    assert len({r[0] for r in seen}) >= 4  # the sequence taken advances job by job
    assert all(1 <= r[3] <= 3 for r in seen if r[1] in (JobState.MOVING, JobState.DONE))  # a candidate chosen
    jobs = [json.loads(x) for x in (tmp_path / "out" / "jobs.jsonl").read_text().splitlines()]
    assert jobs[-1] == {"end": True, "jobs": 6}
    moves = jobs[:-1]
    assert [len(j["offered"]) for j in moves[:3]] == [3, 2, 1] and all(j["state"] == "done" for j in moves)
    assert sorted(j["goal_index"] for j in moves[:3]) == [0, 1, 2]  # each cycle visits every goal once
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["moves_done"] == 6 and report["collisions"] == 0 and report["peak_tool_speed_mps"] <= 0.25
    assert "job 6: done" in out and "-r 300 -c 7" in out  # the console shows the jobs and how to read the status


def test_production_parts_picks_parts_off_the_belt_and_places_them_beside_the_operator(tmp_path):
    """`spader cell --scenario production-parts`: the PLC's conveyor and pick-and-place program, the production
    operator reaching into the fixture the parts go to; real processes."""
    modbus = free_port()
    out = tmp_path / "out"
    done = subprocess.run([SPADER, "cell", "--scenario", "production-parts", "--duration", "45", "--modbus-port",
                           str(modbus), "--http-port", str(free_port()), "--out", str(out)],
                          capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    report = json.loads((out / "report.json").read_text())
    assert report["parts_placed"] >= 1 and report["picks_done"] >= report["parts_placed"]
    assert report["part_collisions"] == 0 and report["collisions"] == 0  # nothing meets a part, nor the person
    assert report["speed_cap_held"]
    assert "pick of part" in done.stdout and "place of part" in done.stdout
    rows = [json.loads(x) for x in (out / "plc.jsonl").read_text().splitlines() if x.strip()]
    assert any(r.get("parts") for r in rows)  # the flight record holds the parts
