"""docker/compose.yaml runs the same commands as the multi-process cell, configured by names that exist."""

from pathlib import Path

import yaml

from gateway.server import GatewaySettings
from service.cli import PROCESSES
from service.settings import Settings
from simulator.cell import run_cell
from simulator.plc import PlcSettings

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = {"gateway": GatewaySettings, "plc": PlcSettings, "serve": Settings}  # per process


def _cell_commands() -> set[str]:
    """Subcommands the multi-process cell (spader cell, tests/simulator/test_cell.py) starts."""
    import inspect

    src = inspect.getsource(run_cell)
    return {name for name in PROCESSES if f'"{name}": ["{name}"' in src}


def test_compose_services_match_the_cell_and_the_settings():
    compose = yaml.safe_load((ROOT / "docker" / "compose.yaml").read_text())
    cell = _cell_commands()
    assert cell == {"gateway", "plc", "serve", "human"}
    assert set(compose["services"]) == cell
    for name, svc in compose["services"].items():
        assert svc["command"][0] == name and name in PROCESSES
        for env in svc.get("environment", {}):
            settings = SETTINGS[name]
            prefix = settings.model_config["env_prefix"]
            assert env.startswith(prefix), f"{name}: {env} does not have the prefix {prefix}"
            assert env.removeprefix(prefix).lower() in settings.model_fields, f"{name}: {env} is not a setting"
