"""docker/compose.yaml: the same commands as the multi-process cell, configured by names that exist; and it runs.

The run test brings the cell up in containers with `make compose` (a Docker engine from
../shared/tools/docker-up.sh when none answers) and checks that Fig. 17's move reached its goal
inside them with no collision. It skips, saying why, only where no engine answers and none can
be started (not root, or no docker-up.sh beside this clone).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from gateway.server import GatewaySettings
from service.cli import PROCESSES
from service.settings import Settings
from simulator.cell import run_cell
from simulator.plc import PlcSettings

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = {"gateway": GatewaySettings, "plc": PlcSettings, "serve": Settings}  # per process
DOCKER_UP = ROOT / ".." / "shared" / "tools" / "docker-up.sh"
# read from the environment by the process itself (never a flag, never a setting of another process)
TOKEN_READERS = {"human", "task"}
COMMON = {"SPADER_LOG_LEVEL"}  # read by the `spader` command itself, for every process


def _compose() -> dict:
    return yaml.safe_load((ROOT / "docker" / "compose.yaml").read_text())


def _cell_commands() -> set[str]:
    """Subcommands the multi-process cell (spader cell, tests/simulator/test_cell.py) starts."""
    import inspect

    src = inspect.getsource(run_cell)
    return {name for name in PROCESSES if f'"{name}": ["{name}"' in src}


def test_compose_services_match_the_cell_and_the_settings():
    import inspect

    import service.cli

    assert all(f'"{env}"' in inspect.getsource(service.cli) for env in COMMON)
    compose = _compose()
    cell = _cell_commands()
    assert cell == {"gateway", "plc", "serve", "human"}
    assert set(compose["services"]) == cell | {"task"}
    assert compose["services"]["task"]["command"][:2] == ["cell", "--attach"]
    for name, svc in compose["services"].items():
        assert svc["command"][0] in PROCESSES
        assert svc["network_mode"] == "host" and svc["build"]["network"] == "host"  # all traffic on 127.0.0.1
        for env in svc.get("environment", {}):
            if env in COMMON:
                continue
            if name in TOKEN_READERS:
                assert env == "SPADER_TOKEN"
                continue
            settings = SETTINGS[name]
            prefix = settings.model_config["env_prefix"]
            assert env.startswith(prefix), f"{name}: {env} does not have the prefix {prefix}"
            assert env.removeprefix(prefix).lower() in settings.model_fields, f"{name}: {env} is not a setting"


def _docker_answers() -> bool:
    if shutil.which("docker") is None:
        return False
    return subprocess.run(["docker", "info"], capture_output=True, timeout=20).returncode == 0


def _engine() -> str | None:
    """None when a Docker engine answers (started here if need be), else why not."""
    if _docker_answers():
        return None
    if not DOCKER_UP.exists():
        return f"no Docker engine answers and there is no {DOCKER_UP} to start one"
    if os.geteuid() != 0:
        return f"no Docker engine answers and {DOCKER_UP} needs root"
    done = subprocess.run(["bash", str(DOCKER_UP)], capture_output=True, text=True, timeout=900)
    if done.returncode != 0 or not _docker_answers():
        return f"{DOCKER_UP} could not start a Docker engine: {done.stdout[-500:]} {done.stderr[-500:]}"
    return None


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_make_compose_runs_fig17_in_containers_to_its_goal(tmp_path):
    why = _engine()
    if why is not None:
        pytest.skip(why)
    out = tmp_path / "compose"
    done = subprocess.run(["make", "compose", f"SPADER_OUT={out}"], cwd=ROOT, capture_output=True, text=True,
                          timeout=1700, env={**os.environ, "SPADER_OUT": str(out)})
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    report = json.loads((out / "report.json").read_text())
    assert report["goal_reached"], report["move"]
    assert report["collisions"] == 0 and report["peak_tool_speed_mps"] <= 0.25  # the cap at the measured tool
    assert report["scans"] > 1000  # the PLC in its container scanned all along
    # time-shared, as docker/compose.yaml says: not asked for SCHED_FIFO, so no refusal either
    assert report["scheduling"] == {"control_loop": "SCHED_OTHER", "planner": "SCHED_OTHER"}
    image = subprocess.run(["docker", "image", "inspect", "spader-cell:0.1", "--format", "{{.Size}}"],
                           capture_output=True, text=True, check=True)
    assert int(image.stdout) < 1.5e9  # the runtime only
