#!/usr/bin/env python3
"""A real browser against `pneubench view` during a board run.

Spawns `pneubench board --pace realtime` and `pneubench view`, opens the page with the token
in headless Chromium (the system browser, driven by Playwright for Python), starts a 60 s step
from the page's own button, waits for samples, checks that every point the page plots and the
value it shows equal the host's full-rate log (trace.csv, written when the run stops), presses
the page's stop button and sees the board go idle. Writes a screenshot.

usage: view_browser.py PNEUBENCH_BINARY SCREENSHOT.png
"""

import csv
import json
import os
import subprocess
import sys
import tempfile
import time
import urllib.request

from playwright.sync_api import sync_playwright

BROWSER = os.environ.get("PNEUBENCH_CHROMIUM", "/usr/bin/chromium")
FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]


def spawn(args, lines):
    child = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
    got = [child.stdout.readline().strip() for _ in range(lines)]
    return child, got


def status(base):
    with urllib.request.urlopen(base + "/api/status", timeout=10) as r:
        return json.load(r)


def wait(what, ok, timeout=60.0):
    start = time.time()
    while True:
        value = ok()
        if value:
            return value
        if time.time() - start > timeout:
            raise SystemExit(f"FAIL: timed out waiting for {what}")
        time.sleep(0.05)


def main():
    binary, screenshot = sys.argv[1], sys.argv[2]
    out = tempfile.mkdtemp(prefix="pneubench-view-browser-")
    board, lines = spawn([binary, "board", "--listen", "127.0.0.1:0", "--pace", "realtime"], 1)
    url = lines[0].removeprefix("listening on ")
    view, lines = spawn([binary, "view", "--listen", "127.0.0.1:0", "--connect", url, "--out", out], 2)
    base = lines[0].removeprefix("view on ").rstrip("/")
    token = lines[1].removeprefix("token: ")
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=BROWSER, args=FLAGS,
                                        env={**os.environ, "HOME": out})
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(f"{base}/?token={token}")
            page.wait_for_selector("#controls:not(.hidden)", timeout=10000)
            page.fill("#step_mm", "10")
            page.fill("#dur_s", "60")
            page.click("#b_step")
            wait("the page to draw samples",
                 lambda: page.evaluate("window.pneubench.frames() > 30 && window.pneubench.data().t_s.length > 300"))
            wait("a second of run time", lambda: status(base)["received"] > 1500)
            page.wait_for_timeout(500)
            # Both read in one evaluation: the page rewrites them every 200 ms, and two round
            # trips could straddle an update.
            shown_tick, shown_x = page.evaluate(
                "() => [+document.getElementById('now_t').dataset.tick,"
                " document.getElementById('now_x').textContent]")
            shown_tick = int(shown_tick)
            data = page.evaluate("window.pneubench.data()")
            frames_before = page.evaluate("window.pneubench.frames()")
            page.wait_for_timeout(1000)
            fps = page.evaluate("window.pneubench.frames()") - frames_before
            page.screenshot(path=screenshot, full_page=True)
            page.click("#b_stop")
            wait("the board to stop", lambda: status(base)["board_state"] == "idle")
            page.wait_for_function("document.getElementById('board_state').textContent === 'idle'",
                                   timeout=10000)
            browser.close()
        s = status(base)
        rows = list(csv.DictReader(open(s["trace"])))
        assert len(rows) == s["received"], (len(rows), s["received"])
        by_tick = {round(float(r["t_s"]) * 1000): r for r in rows}
        logged = float(by_tick[shown_tick]["x_m"]) * 1e3
        assert f"{logged:.3f}" == shown_x, (shown_tick, shown_x, logged)
        checked = 0
        for t, x, ref in zip(data["t_s"], data["x_mm"], data["ref_mm"]):
            r = by_tick[round(t * 1000)]
            assert abs(float(r["x_m"]) * 1e3 - x) < 1e-9, (t, x, r["x_m"])
            assert abs(float(r["x_ref_m"]) * 1e3 - ref) < 1e-9, (t, ref, r["x_ref_m"])
            checked += 1
        print(f"ok: {checked} plotted points and the shown position ({shown_x} mm at tick "
              f"{shown_tick}) match trace.csv ({len(rows)} rows, {s['lost']} lost); "
              f"{fps} frames in 1 s; stop pressed, board {s['board_state']}; "
              f"lateness p50 {s['lateness']['p50_us']} us, p99 {s['lateness']['p99_us']} us")
    finally:
        for child in (view, board):
            child.kill()
            child.wait()


if __name__ == "__main__":
    main()
