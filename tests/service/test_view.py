"""The live view in headless Chromium (Debian's package, driven by Playwright) against the running cell."""

import os
import shutil
import signal
import time

import httpx
import pytest
from playwright.sync_api import sync_playwright

from ..helpers import free_port, spader_process

pytestmark = pytest.mark.slow  # real processes and sockets

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
# WebGL in software (SwiftShader through ANGLE): the machine has no GPU, as many a control cabinet's PC
FLAGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
         "--in-process-gpu",  # software GL in the browser's own process, not a GPU process the browser runs at nice 5
         "--disable-gpu-compositing",  # the page composited in software: SwiftShader draws the 3D scene only
         "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync"]



def test_live_view_follows_the_cell_and_its_stop_button_stops_it(tmp_path):
    assert shutil.which("chromium"), "chromium is missing: `make install` installs it with apt-get"
    gw, http, token = free_port(), free_port(), "view-test-token"
    view = tmp_path / "view.jsonl"
    env = {"SPADER_TOKEN": token, "SPADER_VIEW_RECORD": str(view)}
    url = f"http://127.0.0.1:{http}"
    t0 = time.time() + 1.0
    with spader_process("gateway", "--port", str(gw), port=gw), \
            spader_process("plc", "--gateway-port", str(gw), "--scenario", "fig17", "--t0", repr(t0)), \
            spader_process("serve", "--port", str(http), "--gateway-port", str(gw), "--no-model", port=http,
                           env=env) as serve, \
            spader_process("human", "--url", url, "--scenario", "fig17", "--t0", repr(t0), env=env), \
            httpx.Client(base_url=url, timeout=5, headers={"Authorization": f"Bearer {token}"}) as api, \
            sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        page = browser.new_page(viewport={"width": 1100, "height": 760})
        page.goto(url)
        page.fill("#token", token)
        page.dispatch_event("#token", "change")
        page.wait_for_function("document.getElementById('heartbeat').textContent !== '–'", timeout=20000)
        deadline = time.time() + 20
        while api.get("/v1/cell").json()["robot"]["tool"] is None and time.time() < deadline:
            time.sleep(0.05)
        time.sleep(max(0.0, t0 + 0.5 - time.time()))
        page.click("#move")  # the page's own control, through the authenticated API
        page.wait_for_function("document.getElementById('mode').textContent === 'moving'", timeout=10000)
        seen_hb, seen_sep = set(), set()
        for _ in range(10):
            seen_hb.add(page.text_content("#heartbeat"))
            seen_sep.add(page.text_content("#separation"))
            time.sleep(0.1)
        assert len(seen_hb) >= 5 and len(seen_sep) >= 3  # live, while the robot moves
        assert page.text_content("#sp").endswith(" m")  # the protective separation S_p is shown
        page.click("#stop")
        page.wait_for_function("document.getElementById('mode').textContent === 'stopped'", timeout=5000)
        page.wait_for_function("document.getElementById('bit-protective_stop').classList.contains('on')",
                               timeout=5000)
        assert page.text_content("#reason") == "operator stop"
        rates = []
        for _ in range(3):  # frames per second the page drew over three one-second windows (25 Hz, stopped too)
            rates.append(int(page.text_content("#rate")))
            time.sleep(1.0)
        assert max(rates) >= 20, rates
        page.screenshot(path=str(tmp_path / "live-view.png"))
        assert (tmp_path / "live-view.png").stat().st_size > 20_000
        # the 3D view: its own render loop (requestAnimationFrame) at 20 frames/s or more, in software GL, and the
        # arm's links and the operator drawn
        fps = []
        for _ in range(5):  # five one-second windows of the page's own count
            time.sleep(1.0)
            fps.append(int(page.text_content("#fps")))
        assert max(fps) >= 20, fps
        stats = page.evaluate("viewStats()")  # what the scene holds and what the last frame drew
        assert stats["links"] == 8 and stats["zone"] == 7 and stats["human"] >= 3, stats
        assert stats["triangles"] > 3000 and stats["calls"] >= 6, stats
        assert page.text_content("#verdict") in ("clear", "slowed", "stop", "unknown")
        assert stats["zoneColour"] == {"clear": 0x22BB77, "slowed": 0xEE9900, "stop": 0xDD3333,
                                       "unknown": 0x888888}[stats["verdict"]]
        assert page.locator("#events li").count() >= 1  # the timeline: the stop, the plans
        # the connection drops (the service dies) and comes back (a new one on the same port)
        os.killpg(serve.pid, signal.SIGKILL)
        serve.wait()
        page.wait_for_function("document.getElementById('link').textContent === 'reconnecting…'", timeout=10000)
        with spader_process("serve", "--port", str(http), "--gateway-port", str(gw), "--no-model", port=http,
                            env=env):
            page.wait_for_function("document.getElementById('link').textContent === 'live'", timeout=15000)
            before = page.text_content("#heartbeat")
            page.wait_for_function(f"document.getElementById('heartbeat').textContent !== '{before}'",
                                   timeout=5000)
        # the same view on the recorded run: `spader replay` opens it, the scrubber moves through it
        replay = free_port()
        with spader_process("replay", str(view), "--port", str(replay), port=replay):
            page.goto(f"http://127.0.0.1:{replay}/")
            page.wait_for_function("document.getElementById('link').textContent.startsWith('replay of')",
                                   timeout=15000)
            n = int(page.text_content("#link").split()[2])
            assert n >= 20  # 10 frames a second of the run
            scrub = "(e, v) => { e.value = v; e.dispatchEvent(new Event('input')); }"
            page.eval_on_selector("#scrub", scrub, n // 2)
            middle = page.text_content("#replay-time")
            page.eval_on_selector("#scrub", scrub, n - 1)
            assert float(page.text_content("#replay-time").split()[0]) > float(middle.split()[0]) > 0.0
            page.wait_for_function("+document.getElementById('fps').textContent >= 20", timeout=10000)
            stats = page.evaluate("viewStats()")
            assert stats["links"] == 8 and stats["triangles"] > 3000, stats  # the arm drawn at the scrubbed frame
        browser.close()
