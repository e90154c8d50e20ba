"""Regenerate the README's screenshot of the live view:

    .venv/bin/python viz/screenshot.py viz/live-view.png

Serves the default run on 127.0.0.1 in this process, opens it in Debian's chromium through
Playwright, waits until half the run has been streamed, and saves a 1400 x 800 screenshot.
"""

import sys
import threading
from pathlib import Path

from playwright.sync_api import sync_playwright

import wbc
from wbc.lab.scenario import load_scenario
from wbc.app.server import ViewServer
from wbc.lab.sim import run
from wbc.app.view import LiveView


def main(out: str) -> None:
    robot, scenario = wbc.load_robot("titan8"), load_scenario()
    result = run(robot, scenario)
    with ViewServer("127.0.0.1", 7100) as server:
        view = LiveView(server, robot, scenario, "analytic", speed=2.0)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium",
                                        args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"])
            page = browser.new_page(viewport={"width": 1400, "height": 800})
            page.goto(server.url)
            replay = threading.Thread(target=view.replay, args=(result,))
            replay.start()
            page.wait_for_function(f"() => document.documentElement.dataset.wbcReady === '1' && "
                                   f"window.wbc.steps.length > {result.t.size // 2}", timeout=60000)
            page.wait_for_timeout(500)
            page.screenshot(path=out)
            browser.close()
            replay.join()
    print(f"wrote {Path(out)}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "viz/live-view.png")
