"""A real cell's runtime: `pip install .` into a fresh venv has no simulator, and its service and gateway run.

The service and the gateway beside a real PLC need neither pybullet nor matplotlib (the sim extra):
installed without them, the gateway listens, the service plans (`POST /v1/plan`) and answers
`/healthz`, and `spader plc` says that it needs the sim extra. The venv's size is printed: the
runtime's goal is 450 MB at most (issue 36).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from typing import TextIO

import pytest

from .helpers import free_port, wait_port

pytestmark = pytest.mark.slow  # a venv, a pip install and real processes

ROOT = Path(__file__).resolve().parents[1]
RUNTIME_GOAL_MB = 450  # [MB]


def _venv_size_mb(venv: Path) -> int:
    return int(subprocess.run(["du", "-sm", str(venv)], capture_output=True, text=True, check=True).stdout.split()[0])


@pytest.fixture(scope="module")
def runtime_venv(tmp_path_factory) -> Path:
    """A fresh venv with the project installed from its source, no extra."""
    venv = tmp_path_factory.mktemp("runtime") / "venv"
    subprocess.run([getattr(sys, "_base_executable", sys.executable), "-m", "venv", str(venv)], check=True)
    done = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet",
                           "--disable-pip-version-check", str(ROOT)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    return venv


def _env(tmp: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("SPADER_", "PYTHONPATH"))}
    return {**env, "SPADER_LOG_LEVEL": "WARNING", "HOME": str(tmp)}


def test_the_runtime_has_no_simulator_and_fits_its_size(runtime_venv: Path) -> None:
    py = str(runtime_venv / "bin" / "python")
    for absent in ("pybullet", "matplotlib", "scipy", "torch", "ray"):
        r = subprocess.run([py, "-c", f"import {absent}"], capture_output=True, text=True, cwd="/")
        assert r.returncode != 0, f"{absent} is installed with the runtime"
    size = _venv_size_mb(runtime_venv)
    print(f"runtime venv: {size} MB (goal {RUNTIME_GOAL_MB} MB)")  # noqa: T201
    assert size <= RUNTIME_GOAL_MB
    r = subprocess.run([str(runtime_venv / "bin" / "spader"), "plc"], capture_output=True, text=True, cwd="/",
                       env=_env(runtime_venv.parent), timeout=120)
    assert r.returncode == 1 and "sim extra" in r.stderr, r.stderr[-1000:]


def test_the_service_and_the_gateway_run_without_the_simulator(runtime_venv: Path) -> None:
    spader = str(runtime_venv / "bin" / "spader")
    modbus, http = free_port(), free_port()
    env = _env(runtime_venv.parent)
    logs = runtime_venv.parent / "logs"
    logs.mkdir(exist_ok=True)
    with (logs / "gateway.log").open("w") as gw_log, (logs / "serve.log").open("w") as serve_log:
        _run_both(spader, modbus, http, env, gw_log, serve_log)


def _run_both(spader: str, modbus: int, http: int, env: dict[str, str], gw_log: TextIO, serve_log: TextIO) -> None:
    """The gateway and the service from the runtime venv: the service answers /healthz and plans."""
    procs = [subprocess.Popen([spader, "gateway", "--port", str(modbus)], cwd="/", env=env,
                              stdout=gw_log, stderr=subprocess.STDOUT)]
    try:
        wait_port(modbus)
        procs.append(subprocess.Popen([spader, "serve", "--port", str(http), "--gateway-port", str(modbus)], cwd="/",
                                      env=env, stdout=serve_log, stderr=subprocess.STDOUT))
        wait_port(http, timeout=120.0)
        url = f"http://127.0.0.1:{http}"
        deadline = time.monotonic() + 30.0
        while True:  # the control task is up once its first tick has run
            try:
                with urllib.request.urlopen(f"{url}/healthz", timeout=5) as resp:
                    assert resp.status == 200
                    break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        body = json.dumps({"start": [0.1, 0.1, 0.5], "goal": [0.5, 0.4, 0.3], "human": {
            "head": [0.25, 0.6, 0.62], "left_wrist": [0.3, 0.25, 0.4], "right_wrist": [0.1, 0.45, 0.25]}}).encode()
        req = urllib.request.Request(f"{url}/v1/plan", body, {"content-type": "application/json"})
        with urllib.request.urlopen(req, timeout=30) as resp:
            answer = json.loads(resp.read())
        assert answer["ok"] and answer["planner"] in ("direct", "search", "mlp"), answer
        for p in procs:
            assert p.poll() is None, f"{p.args[1]} exited with {p.returncode}"
    finally:
        for p in procs:
            p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
