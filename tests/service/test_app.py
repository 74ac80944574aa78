"""The HTTP API on a real uvicorn server (`spader serve` process); no controller is listening."""

import contextlib
import json
import math
import os
import signal
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from service.control import scheduling
from simulator.human import raw_readings
from simulator.scenarios import FIG12

from ..helpers import children_of, ended, free_port, running, spader_process

pytestmark = pytest.mark.slow  # real processes and sockets

HUMAN = {"head": [0.22, 0.7, 0.62], "left_wrist": [0.3, 0.66, 0.2], "right_wrist": [0.05, 0.62, 0.12]}


@pytest.fixture
def server():
    port = free_port()
    with spader_process("serve", "--port", str(port), "--gateway-port", str(free_port()), "--no-model", port=port):
        yield f"http://127.0.0.1:{port}"


@contextlib.contextmanager
def _client(url):
    with httpx.Client(base_url=url, timeout=10) as c:
        yield c


def test_plan_endpoint_speaks_the_contract(server):
    with _client(server) as c:
        r = c.post("/v1/plan", json={"start": [0.1, 0.1, 0.5], "goal": [0.5, 0.4, 0.3], "human": HUMAN})
        assert r.status_code == 200 and r.json()["ok"] and r.json()["planner"] in ("direct", "search")
        bad = c.post("/v1/plan", content=json.dumps({"start": [0.1, 0.1, math.inf], "goal": [0.5, 0.4, 0.3]}),
                     headers={"content-type": "application/json"})
        assert bad.status_code == 422 and "start.2" in bad.json()["error"]


def test_human_update_keypoints_and_raw_nodes(server):
    with _client(server) as c:
        assert c.put("/v1/human", json={"human": HUMAN}).json()["accepted"]
        cell = c.get("/v1/cell").json()
        assert cell["human"]["keypoints"]["head"] == HUMAN["head"]
        rng = np.random.default_rng(0)
        for k in range(100):  # 100 raw readings as fast as they go (the filters use the real intervals)
            nodes = raw_readings(FIG12, 0.01 * k, rng)  # a still operator: wall-clock intervals are fine
            r = c.put("/v1/human", json={"nodes": nodes, "timestamp": time.time()})
            assert r.status_code == 200, r.text
        fused = c.get("/v1/cell").json()["human"]
        true = FIG12.human_at(0.99)
        for name in ("head", "left_wrist", "right_wrist"):
            assert np.linalg.norm(np.array(fused["keypoints"][name]) - true[name]) < 0.05
            assert 0 < fused["sigma"][name] < 0.05  # the fusion's uncertainty is reported and inflates


def test_bad_human_updates_name_the_field_and_change_nothing(server):
    with _client(server) as c:
        c.put("/v1/human", json={"human": HUMAN})
        for body, field in (
            ({"human": {**HUMAN, "head": [0.1, float("nan"), 0.6]}}, "head"),
            ({"human": {"head": [0.1, 0.2, 0.6], "left_wrist": [0.1, 0.2, 0.3]}}, "right_wrist"),
            ({"human": HUMAN, "nodes": {}}, "exactly one"),
            ({"humans": HUMAN}, "humans"),
        ):
            r = c.put("/v1/human", content=json.dumps(body, allow_nan=True),
                      headers={"content-type": "application/json"})
            assert r.status_code == 422 and field in r.text
        assert c.get("/v1/cell").json()["human"]["keypoints"]["head"] == HUMAN["head"]  # nothing lost


def test_untrustworthy_human_samples_are_refused_naming_the_problem(server):
    with _client(server) as c:
        now = time.time()
        assert c.put("/v1/human", json={"human": HUMAN, "timestamp": now}).status_code == 200
        for body, text in (
            ({"human": HUMAN, "timestamp": now - 1.0}, "old"),
            ({"human": HUMAN, "timestamp": time.time() + 1.0}, "future"),
            ({"human": {**HUMAN, "left_wrist": [0.3, 0.1, 0.2]}, "timestamp": time.time()}, "human.left_wrist"),
        ):
            r = c.put("/v1/human", json=body)
            assert r.status_code == 422 and text in r.text, r.text
        assert c.get("/v1/cell").json()["human"]["keypoints"]["left_wrist"] == HUMAN["left_wrist"]


def test_a_move_without_a_controller_waits_and_says_why(server):
    with _client(server) as c:
        c.put("/v1/human", json={"present": False})
        move = c.post("/v1/moves", json={"goal": [0.5, 0.4, 0.3]}, headers={"Idempotency-Key": "job-17"})
        assert move.status_code == 201 and move.json()["state"] in ("planning", "waiting")
        again = c.post("/v1/moves", json={"goal": [0.5, 0.4, 0.3]}, headers={"Idempotency-Key": "job-17"})
        assert again.json()["id"] == move.json()["id"]  # a retry starts nothing new
        deadline = time.time() + 5
        while time.time() < deadline and (state := c.get(f"/v1/moves/{move.json()['id']}").json())["state"] != \
                "waiting":
            time.sleep(0.05)
        assert state["state"] == "waiting" and state["reason"] == "controller link lost", state
        cell = c.get("/v1/cell").json()
        assert cell["mode"] == "idle" and cell["robot"]["tool"] is None
        assert c.post("/v1/moves", json={"goal": [0.9, 0.4, 0.3]}).status_code == 422
        missing = c.get("/v1/moves/42")
        assert missing.status_code == 404 and missing.json()["error"] == "move_id: no move 42"
        assert c.get("/healthz").json()["ok"]
        assert "spader_ticks" in c.get("/metrics").text


def test_a_move_with_alternatives_is_validated_goal_by_goal_and_reads_as_one_goal(server):
    with _client(server) as c:
        goals = [[0.5, 0.4, 0.3], [0.1, 0.12, 0.3], [0.45, 0.12, 0.45]]
        r = c.post("/v1/moves", json={"goals": goals}, headers={"Idempotency-Key": "alt-1"})
        assert r.status_code == 201, r.text
        move = r.json()
        assert move["goals"] == goals and move["goal"] == goals[move["goal_index"]] and move["switches"] == []
        assert move["source"] == "http"
        assert c.post("/v1/moves", json={"goals": goals}, headers={"Idempotency-Key": "alt-1"}).json()["id"] == \
            move["id"]
        one = c.post("/v1/moves", json={"goal": goals[0]}).json()
        assert one["goals"] == [goals[0]] and one["goal_index"] == 0 and one["goal"] == goals[0]
        assert c.get(f"/v1/moves/{move['id']}").json()["state"] == "failed"  # superseded, as a single goal is
        for body, named in (({"goal": goals[0], "goals": goals}, "goal, goals"), ({}, "goal, goals"),
                            ({"goals": [goals[0]]}, "goals"), ({"goals": [goals[0]] * 17}, "goals"),
                            ({"goals": [goals[0], [0.9, 0.4, 0.3]]}, "goals.1"),
                            ({"goals": [goals[0], [0.1, 0.1]]}, "goals.1")):
            bad = c.post("/v1/moves", json=body)
            assert bad.status_code == 422 and named in bad.json()["error"], (body, bad.text)
        assert c.get("/v1/cell").json()["move_source"] == "http"


def test_a_cell_in_plc_job_mode_refuses_moves_over_http_with_409():
    port = free_port()
    with spader_process("serve", "--port", str(port), "--gateway-port", str(free_port()), "--no-model", port=port,
                        env={"SPADER_MOVE_SOURCE": "plc"}), _client(f"http://127.0.0.1:{port}") as c:
        r = c.post("/v1/moves", json={"goals": [[0.5, 0.4, 0.3], [0.1, 0.12, 0.3]]})
        assert r.status_code == 409 and r.json()["error"].startswith("move_source:"), r.text
        assert c.get("/v1/cell").json()["move_source"] == "plc" and c.get("/v1/cell").json()["move"] is None
        assert c.post("/v1/stop").status_code == 200  # an operator's stop is taken from anywhere


def test_presence_false_contradicting_keypoints_is_422(server):
    with _client(server) as c:
        for body in ({"present": False, "human": HUMAN}, {"present": False, "nodes": {}}):
            r = c.put("/v1/human", json=body)
            assert r.status_code == 422 and "present: false" in r.json()["error"] and "contradicts" in r.json()["error"]
        r = c.put("/v1/human", json={"human": None})
        assert r.status_code == 422 and "present: false" in r.json()["error"]  # says how to report an empty cell
        ok = c.put("/v1/human", json={"present": False})
        assert ok.status_code == 200 and ok.json() == {"accepted": True, "present": False}
        assert c.get("/v1/cell").json()["human"] == {"present": False, "keypoints": None, "sigma": None}


def test_an_unparsable_body_is_400_in_the_error_shape(server):
    with _client(server) as c:
        r = c.put("/v1/human", content=b'{"present": \xff}', headers={"content-type": "application/json"})
        assert r.status_code in (400, 422), r.text
        assert r.json()["error"].startswith("body"), r.text


def test_write_endpoints_need_the_bearer_token_and_it_is_never_logged():
    port, token = free_port(), "s3cret-t0ken-for-the-test"
    with spader_process("serve", "--port", str(port), "--gateway-port", str(free_port()), "--no-model", port=port,
                        env={"SPADER_TOKEN": token}) as proc, _client(f"http://127.0.0.1:{port}") as c:
        body = {"human": HUMAN}
        assert c.put("/v1/human", json=body).status_code == 401
        assert c.put("/v1/human", json=body, headers={"Authorization": "Bearer wrong"}).status_code == 401
        assert c.post("/v1/moves", json={"goal": [0.5, 0.4, 0.3]}).status_code == 401
        ok = c.put("/v1/human", json=body, headers={"Authorization": f"Bearer {token}"})
        assert ok.status_code == 200
        assert c.get("/v1/cell").status_code == 200  # reads stay open
        from ..helpers import output_of

        assert token not in output_of(proc)


def test_oversized_bodies_get_413_and_nothing_else_changes(server):
    big = {"start": [0.1, 0.1, 0.5], "goal": [0.5, 0.4, 0.3], "human": HUMAN, "pad": "x" * 100_000}
    with _client(server) as c:
        r = c.post("/v1/plan", json=big)  # declared by Content-Length
        assert r.status_code == 413 and r.json()["detail"][0]["loc"] == ["body"]

        def chunks():  # undeclared: streamed in chunks until the limit is passed
            for _ in range(100):
                yield b" " * 1024

        r = c.post("/v1/plan", content=chunks(), headers={"content-type": "application/json"})
        assert r.status_code == 413
        ok = c.post("/v1/plan", json={"start": [0.1, 0.1, 0.5], "goal": [0.5, 0.4, 0.3], "human": HUMAN})
        assert ok.status_code == 200 and ok.json()["ok"]


def test_a_service_stopped_by_sigterm_leaves_no_planner_process_behind():
    # uvicorn shuts the app down and then re-raises SIGTERM: the pool never stops its worker itself
    port = free_port()
    with spader_process("serve", "--port", str(port), "--gateway-port", str(free_port()), "--no-model",
                        port=port) as proc:
        started = children_of(proc.pid)  # the planner process (started before the port opens) and its tracker
        assert started, "the service started no planner process"
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)
    assert ended(started), [p for p in started if running(p)]



@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO needs CAP_SYS_NICE; the suite runs as root")
def test_a_service_asked_for_realtime_runs_its_loop_at_it_the_planner_below_and_its_helpers_time_shared():
    port = free_port()
    with spader_process("serve", "--port", str(port), "--gateway-port", str(free_port()), "--no-model", port=port,
                        env={"SPADER_REALTIME_PRIORITY": "20"}) as proc, _client(f"http://127.0.0.1:{port}") as c:
        assert c.get("/v1/cell").json()["scheduling"] == {"control_loop": "SCHED_FIFO 20", "planner": "SCHED_FIFO 19"}
        r = c.post("/v1/plan", json={"start": [0.1, 0.1, 0.5], "goal": [0.5, 0.4, 0.3], "human": HUMAN})
        assert r.status_code == 200  # planned in a helper thread of the loop's default executor
        threads = {int(t.name): str(scheduling.describe(int(t.name))) for t in Path(f"/proc/{proc.pid}/task").iterdir()}
        assert threads.pop(proc.pid) == "SCHED_FIFO 20"  # the main thread runs the event loop
        assert len(threads) >= 1 and set(threads.values()) == {"SCHED_OTHER"}, threads
        (planner,) = [p for p in children_of(proc.pid)
                      if "spawn_main" in Path(f"/proc/{p}/cmdline").read_text()]
        assert str(scheduling.describe(planner)) == "SCHED_FIFO 19"


def test_a_pick_or_a_place_over_http_is_validated_and_refused_with_409_when_not_ready(server):
    with _client(server) as c:
        for body, named in (({"pick": 3, "goal": [0.3, 0.3, 0.3]}, "pick"), ({"pick": 0}, "pick"),
                            ({"pick": 3, "place": True}, "pick"), ({"place": True}, "goal, goals")):
            bad = c.post("/v1/moves", json=body)
            assert bad.status_code == 422 and named in bad.json()["error"], (body, bad.text)
        # a cell without a conveyor knows no part; nothing is held to place: 409 naming why, nothing starts
        r = c.post("/v1/moves", json={"pick": 3})
        assert r.status_code == 409 and "part not ready: part 3 is unknown" in r.json()["error"], r.text
        r = c.post("/v1/moves", json={"place": True, "goal": [0.3, 0.3, 0.3]})
        assert r.status_code == 409 and "holds no part" in r.json()["error"], r.text
        assert c.get("/v1/cell").json()["move"] is None


def test_a_service_of_another_layout_takes_goals_in_its_own_box_and_says_which_layout(tmp_path):
    from tests.service.test_layout import WIDE

    cell = tmp_path / "wide.toml"
    cell.write_text(WIDE)  # its model file does not exist: the planner runs without one, and says so
    port = free_port()
    with spader_process("serve", "--port", str(port), "--gateway-port", str(free_port()), port=port,
                        env={"SPADER_CELL": str(cell)}), _client(f"http://127.0.0.1:{port}") as c:
        layout = c.get("/v1/cell").json()["layout"]
        assert layout["shape"] == [8, 6, 5] and layout["lower"] == [-0.1, -0.1, 0.05] and layout["blocked_cells"] == 34
        assert c.post("/v1/moves", json={"goal": [0.6, 0.0, 0.3]}).status_code == 201  # outside the shipped box
        bad = c.post("/v1/moves", json={"goals": [[0.6, 0.0, 0.3], [0.3, 0.52, 0.3]]})
        assert bad.status_code == 422 and "goals.1: y = 0.52 m is outside the workspace box" in bad.json()["error"]
        assert c.get("/healthz").json()["model"] is False  # the layout's model is missing: none, and it says so
        plan = c.post("/v1/plan", json={"start": [0.6, 0.0, 0.3], "goal": [0.0, 0.3, 0.3]})  # in its own box
        assert plan.status_code == 200 and plan.json()["ok"], plan.text
        far = c.post("/v1/plan", json={"start": [0.75, 0.0, 0.3], "goal": [0.0, 0.3, 0.3]})
        assert far.status_code == 422 and "start.0" not in far.json()["error"] and "x = 0.75 m" in far.json()["error"]
