"""The README's screenshot of the 3D live view during the Fig. 17 scenario (docs/img/live-view-fig17.png).

Runs `spader cell` (Fig. 17) on free ports and, in headless Chromium with software rendering, takes
the page when the operator's hand has come nearest the arm while it moves (the monitor slowing or
stopping it). Run by hand: ``python -m bench.screenshot [--out docs/img/live-view-fig17.png]``.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

FLAGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
         "--in-process-gpu", "--disable-gpu-compositing"]


def main(argv: list[str] | None = None) -> int:
    """Take the screenshot; 0 when it was written."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("docs/img/live-view-fig17.png"))
    ap.add_argument("--at", type=float, default=0.95, help="seconds after the arm sets off [s]")
    a = ap.parse_args(argv)
    spader = str(Path(sys.executable).parent / "spader")
    with tempfile.TemporaryDirectory() as tmp:
        cell = subprocess.Popen([spader, "cell", "--modbus-port", "15020", "--http-port", "18000", "--out", tmp],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=shutil.which("chromium") or "/usr/bin/chromium",
                                             headless=True, args=FLAGS)
                page = browser.new_page(viewport={"width": 1000, "height": 660})
                deadline = time.time() + 120
                while time.time() < deadline:
                    try:
                        page.goto("http://127.0.0.1:18000/?resolution=1")
                        break
                    except Exception:  # noqa: BLE001 - the cell is starting
                        time.sleep(0.5)
                page.wait_for_function("document.getElementById('mode').textContent === 'moving'", timeout=120000)
                time.sleep(a.at)
                a.out.parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(a.out))
                browser.close()
        finally:
            cell.wait(timeout=180)
    print(f"wrote {a.out}")  # noqa: T201
    return 0


if __name__ == "__main__":
    sys.exit(main())
