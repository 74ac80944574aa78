import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from service.cli import main

REQ = {"start": [0.1, 0.1, 0.5], "goal": [0.5, 0.4, 0.3],
       "human": {"head": [0.25, 0.6, 0.62], "left_wrist": [0.3, 0.25, 0.4], "right_wrist": [0.1, 0.45, 0.25]}}


def run(text, argv=("plan",)):
    out = io.StringIO()
    code = main(list(argv), stdin=io.StringIO(text), stdout=out)
    return code, [json.loads(line) for line in out.getvalue().splitlines()]


def test_single_request_contract():
    code, (resp,) = run(json.dumps(REQ, indent=2))  # one pretty-printed request
    assert code == 0
    # the straight path is blocked: the shipped model or the search goes around
    assert resp["ok"] and resp["planner"] in ("mlp", "search") and resp["status"] == "ok"
    S = np.array(resp["samples"])
    assert S.shape[1] == 10
    np.testing.assert_allclose(np.diff(S[:-1, 0]), 0.004, atol=1e-12)
    assert S[-1, 0] == resp["duration"]
    assert resp["min_clearance"] >= 0.05
    assert resp["path_length"] <= resp["path_length_unoptimized"] + 1e-9
    assert {"total", resp["planner"]} <= set(resp["timings"])
    # the segments rebuild the samples
    seg = resp["segments"][1]
    t = (seg["t0"] + seg["t1"]) / 2
    local = t - seg["t0"]
    p = [sum(c * local**i for i, c in enumerate(seg[ax])) for ax in "xyz"]
    row = S[np.argmin(np.abs(S[:, 0] - t))]
    assert np.linalg.norm(np.array(p) - row[1:4]) < 0.25 * 0.004


def test_json_lines_bad_line_fails_alone_and_exit_status_is_2():
    bad = [
        dict(REQ, start=[0.1, 0.1, float("nan")]),
        dict(REQ, goal=[0.9, 0.1, 0.1]),
        dict(REQ, max_speed=0.3),
        dict(REQ, colour="red"),
        {"start": [0.1, 0.1], "goal": [0.5, 0.4, 0.3]},
    ]
    lines = [json.dumps(REQ)] + [json.dumps(b) for b in bad] + ["{not json", json.dumps(dict(REQ, human=None))]
    code, resps = run("\n".join(lines) + "\n")
    assert code == 2
    assert len(resps) == len(lines)
    assert resps[0]["ok"] and resps[-1]["ok"] and resps[-1]["planner"] == "direct"
    errors = [r["error"] for r in resps[1:-1]]
    assert all(not r["ok"] and r["status"] == "invalid_input" for r in resps[1:-1])
    assert errors[0].startswith("start.2:") and "finite" in errors[0]
    assert errors[1].startswith("goal:") and "x = 0.9 m is outside the workspace box" in errors[1]
    assert errors[2].startswith("max_speed:") and "0.25" in errors[2]
    assert errors[3] == "colour: unknown field"
    assert errors[4] == "start: expected [x, y, z], a list of 3 numbers, got 2"
    assert errors[5].startswith("request: not valid JSON")


def test_start_in_envelope_is_not_invalid_input():
    code, (resp,) = run(json.dumps(dict(REQ, start=[0.3, 0.25, 0.4])))
    assert code == 0
    assert not resp["ok"] and resp["status"] == "start_in_envelope" and resp["error"] is None
    assert "clearance" in resp["reason"]


def test_console_script_in_a_real_process(tmp_path: Path):
    f = tmp_path / "reqs.jsonl"
    f.write_text(json.dumps(REQ) + "\n" + json.dumps(dict(REQ, planner="direct")) + "\n")
    exe = Path(sys.executable).parent / "spader"
    p = subprocess.run([str(exe), "plan", "--input", str(f)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    first, second = (json.loads(line) for line in p.stdout.splitlines())
    assert first["ok"] and not second["ok"] and second["reason"] == "direct path is not safe"
