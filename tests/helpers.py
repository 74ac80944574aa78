"""Shared helpers of the process-level tests: ephemeral ports and real `spader` processes."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

SPADER = str(Path(sys.executable).parent / "spader")


def free_port() -> int:
    """An ephemeral TCP port that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_port(port: int, host: str = "127.0.0.1", timeout: float = 20.0) -> None:
    """Block until something accepts on host:port."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with contextlib.suppress(OSError), socket.create_connection((host, port), timeout=0.2):
            return
        time.sleep(0.05)
    raise TimeoutError(f"nothing listens on {host}:{port} after {timeout} s")


@contextlib.contextmanager
def spader_process(*args: str, port: int | None = None, env: dict | None = None) -> Iterator[subprocess.Popen]:
    """A real ``spader`` subprocess, waited for on ``port``, terminated at the end."""
    log = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 - closed below; a pipe could fill and block
    proc = subprocess.Popen([SPADER, *args], stdout=log, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, **(env or {})}, start_new_session=True)
    proc.log = log  # type: ignore[attr-defined]
    try:
        if port is not None:
            wait_port(port)
        yield proc
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        log.close()


def output_of(proc: subprocess.Popen) -> str:
    """What a process started by ``spader_process`` has printed so far."""
    log = proc.log  # type: ignore[attr-defined]
    log.flush()
    log.seek(0)
    return str(log.read())
