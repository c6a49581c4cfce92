"""Screenshot of a recording in the real Rerun web viewer, headless (no display needed).

    python reports/screenshot.py [FILE.rrd] [--out reports/recording_screenshot.png] [--click X,Y]

Without FILE it makes a small study (Table 4 row 3, 8 runs at 10 Hz, 24 h) and records it.
``--click X,Y`` clicks the viewer at that point of the 1600 x 1000 page before the shot (a
tab: the viewer draws on a canvas, so a tab is found by where it is, not by its text).
Serves the file with ``rerun FILE --web-viewer --bind 127.0.0.1`` and opens it in
Debian's chromium driven by Playwright (software rendering: swiftshader).  Map tiles
cannot load offline, so the map panel shows the tracks on a blank background.
"""

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_recording(d):
    from insbench import scenario
    from insbench.studies import study
    sc = scenario.load(ROOT / "scenarios/table4/row3_turn90_every_2h.yaml")
    sc = sc.model_copy(update={"imu": sc.imu.model_copy(update={"rate_hz": 10.0}),
                               "analysis": sc.analysis.model_copy(update={"runs": 8})})
    s = study.run_scenario(sc, Path(d) / "out", workers=2, progress=False)
    return s["outputs"]["recording"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file", nargs="?")
    ap.add_argument("--out", default=str(ROOT / "reports" / "recording_screenshot.png"))
    ap.add_argument("--wait-s", type=float, default=25.0)
    ap.add_argument("--click", default=None, help="X,Y [px] to click before the shot")
    args = ap.parse_args()
    rrd = args.file or make_recording(tempfile.mkdtemp(prefix="insbench-shot-"))
    web, grpc = _port(), _port()
    rerun = str(Path(sys.executable).with_name("rerun"))
    server = subprocess.Popen([rerun, rrd, "--web-viewer", "--bind", "127.0.0.1",
                               "--web-viewer-port", str(web), "--port", str(grpc)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)  # the wrapper starts the viewer binary
    try:
        from playwright.sync_api import sync_playwright
        time.sleep(3.0)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=[
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"])
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            page.goto(f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy")
            time.sleep(args.wait_s)
            if args.click:
                x, y = (float(v) for v in args.click.split(","))
                page.mouse.click(x, y)
                time.sleep(3.0)
            page.screenshot(path=args.out)
            browser.close()
    finally:
        os.killpg(server.pid, signal.SIGTERM)  # the whole group: wrapper and viewer
        server.wait()
    print(f"screenshot of {rrd} written to {args.out}")


if __name__ == "__main__":
    main()
