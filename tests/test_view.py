"""The browser view: scene contents, the static export, the server, and a real browser.

Browser tests drive Debian's chromium through Playwright (never a downloaded browser). They
skip, saying why, on a machine without /usr/bin/chromium, and fail instead when CI is set.
"""

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from conftest import robot
from wbc.app.export import export_html
from wbc.lab.scenario import load_scenario
from wbc.app.scene import RunScene
from wbc.app.server import PORT_ATTEMPTS, ViewServer
from wbc.lab.sim import run

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--disable-quic"]


def needs_chromium():
    if not Path(CHROMIUM).exists():
        if os.environ.get("CI"):
            pytest.fail(f"CI must run the browser tests, but {CHROMIUM} is missing (.ci/run installs it)")
        pytest.skip(f"no {CHROMIUM} on this machine (apt-get install chromium); browser test skipped")


@pytest.fixture(scope="module")
def short_run():
    sc = load_scenario().with_duration(2.0)
    return run(robot("titan8"), sc)


@pytest.fixture(scope="module")
def browser():
    needs_chromium()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


def test_scene_has_every_object(short_run):
    scene = RunScene(short_run.robot, short_run.footholds, 3)
    paths = {c["path"] for c in scene.setup_commands() if c["type"] == "set_object"}
    for want in ["/meshcat/robot/visuals/base_link_0", "/meshcat/target/plate", "/meshcat/target/p2",
                 "/meshcat/cameras/left", "/meshcat/cameras/right", "/meshcat/rays/left_0", "/meshcat/rays/right_2",
                 "/meshcat/footholds/3", "/meshcat/support_polygon", "/meshcat/com"]:
        assert want in paths
    moving = {c["path"] for c in scene.state_commands(short_run.q[0], short_run.targets[0])}
    assert {"/meshcat/robot/visuals/LF_foot_0", "/meshcat/rays/left_0", "/meshcat/com", "/meshcat/target/p0"} <= moving


def test_rays_join_each_camera_to_each_point(short_run):
    scene = RunScene(short_run.robot, short_run.footholds, 3)
    mats = dict(scene.state_matrices(short_run.q[5], short_run.targets[5]))
    cam = mats["cameras/right"]
    ray = mats["rays/right_1"]
    np.testing.assert_allclose(ray[:3, 3], cam[:3, 3], atol=1e-12)                          # starts at the camera
    np.testing.assert_allclose(ray[:3, :3] @ [1, 0, 0] + ray[:3, 3], short_run.targets[5][1], atol=1e-12)  # ends at point 1


def test_each_step_message_places_every_moving_object(short_run):
    """The messages the live view and the recording share: the header lists the moving objects,
    each step carries their matrices, in that order, as the scene computes them."""
    scene = RunScene(short_run.robot, short_run.footholds, 3)
    meta = scene.meta_message(short_run.scenario, "analytic", short_run.x_d)
    k = 7
    step = scene.step_message(k, short_run.t[k], short_run.q[k], short_run.x_image[k], short_run.targets[k],
                              short_run.x_d, short_run.x_image[0])
    mats = dict(scene.state_matrices(short_run.q[k], short_run.targets[k]))
    assert len(step["m"]) == 16 * len(meta["moving"]) and meta["camera_label"] == "left"
    i = meta["moving"].index("/meshcat/robot/visuals/LF_foot_0")
    np.testing.assert_allclose(np.reshape(step["m"][16 * i:16 * i + 16], (4, 4)).T, mats["robot/visuals/LF_foot_0"],
                               atol=1e-5)
    assert step["e"] == pytest.approx(float(np.linalg.norm(short_run.x_image[k][:2] - short_run.x_d[:2])))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_server_binds_localhost_and_moves_to_the_next_free_port():
    port = free_port()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", port))
        taken.listen()
        with ViewServer("127.0.0.1", port) as server:
            # the next free one (port + 1 unless another process holds it: any machine, any load)
            moved = server.port
            assert port < moved < port + PORT_ATTEMPTS and server.url == f"http://127.0.0.1:{moved}/"
            page = urllib.request.urlopen(server.url, timeout=10).read().decode()
            assert "/static/main.min.js" in page and "/viz/wbc.js" in page
            assert urllib.request.urlopen(server.url + "static/main.min.js", timeout=10).status == 200
            assert urllib.request.urlopen(server.url + "viz/wbc.js", timeout=10).status == 200
    with pytest.raises(OSError):   # stopped: nothing listens any more
        urllib.request.urlopen(f"http://127.0.0.1:{moved}/", timeout=2)


def _start_serve(*args):
    proc = subprocess.Popen([sys.executable, "-m", "wbc.app.cli", "serve", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline:
        line = proc.stdout.readline()
        m = re.match(r"view: (http://\S+)", line)
        if m:
            return proc, m.group(1)
        if proc.poll() is not None:
            break
    proc.kill()
    raise AssertionError(f"wbc serve printed no URL: {proc.stderr.read()}")


def _stop(proc):
    proc.send_signal(signal.SIGTERM)
    try:
        rc = proc.wait(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    return rc


def listeners(pid: int) -> list[str]:
    """Local addresses of the TCP sockets `pid` listens on, from `ss -ltnp`."""
    out = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True, check=True).stdout
    return [line.split()[3] for line in out.splitlines() if f"pid={pid}," in line]


@pytest.mark.skipif(shutil.which("ss") is None and not os.environ.get("CI"), reason="no `ss` (iproute2) here")
def test_wbc_serve_listens_on_localhost_only_and_stops_on_sigterm():
    proc, url = _start_serve("--port", str(free_port()))
    try:
        addrs = listeners(proc.pid)
        assert addrs, "wbc serve listens on nothing"
        assert all(a.startswith("127.0.0.1:") for a in addrs), addrs
        port = int(url.rsplit(":", 1)[1].strip("/"))
        assert f"127.0.0.1:{port}" in addrs
    finally:
        rc = _stop(proc)
    assert rc == 143
    assert listeners(proc.pid) == []


def nonblank(png_a: bytes, png_b: bytes) -> int:
    """Pixels that differ between two screenshots of the same size."""
    import matplotlib.image as mpimg
    import io

    a = mpimg.imread(io.BytesIO(png_a), format="png")
    b = mpimg.imread(io.BytesIO(png_b), format="png")
    return int(np.count_nonzero(np.abs(a - b).sum(axis=2) > 0.05))


WALK = """() => {
  const names = [];
  const walk = (node, path) => { for (const [k, child] of Object.entries(node.children)) {
      names.push(path + '/' + k); walk(child, path + '/' + k); } };
  walk(window.viewer.scene_tree, '');
  return names;
}"""


def _scene_names(page):
    return page.evaluate(WALK)


READY = "() => document.documentElement.dataset.wbcReady === '1'"


def test_live_page_in_a_real_browser_with_its_player(browser, tmp_path):
    proc, url = _start_serve("--port", str(free_port()), "--speed", "4")
    try:
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url)
        page.wait_for_function(READY, timeout=180000)          # the scene in, a frame drawn
        assert page.title().endswith("ready")
        page.wait_for_function("() => window.wbc && window.wbc.steps.length > 20", timeout=180000)
        names = _scene_names(page)
        for want in ["/meshcat/robot/visuals/base_link_0", "/meshcat/target/plate", "/meshcat/cameras/left",
                     "/meshcat/cameras/right", "/meshcat/rays/left_0", "/meshcat/support_polygon"]:
            assert want in names
        planes = page.query_selector_all("#images canvas")
        assert [p.get_attribute("data-camera") for p in planes] == ["left", "right"]
        assert page.evaluate("document.querySelector('#images canvas').width") == 256
        # the player: paused, the shown step stays while steps come; the slider seeks; speeds.
        # `wbc serve` replays in a loop from before the page connects, so a new loop (a new run
        # header: the page starts over) may begin within the second watched: then watch again
        for attempt in range(3):
            page.evaluate("window.watched = wbc.meta")
            page.click("#play")
            held = page.evaluate("wbc.shown")
            # steps keep coming (an event, whatever the load) while the paused view holds
            page.wait_for_function(f"() => wbc.steps.length > {held} + 2 || wbc.meta !== window.watched",
                                   timeout=180000)
            if page.evaluate("wbc.meta === window.watched"):
                break
            page.click("#play")
        assert page.evaluate("wbc.shown") == held and page.evaluate("wbc.steps.length") > held + 1
        for attempt in range(3):   # the seek, watched the same way (a new loop empties the steps)
            page.wait_for_function("() => wbc.steps.length > 3", timeout=180000)
            page.evaluate("window.watched = wbc.meta")
            page.fill("#seek", "3")
            page.dispatch_event("#seek", "input")
            shown, clock, same = page.evaluate(
                "[wbc.shown, document.getElementById('clock').textContent, wbc.meta === window.watched]")
            if same:
                break
        assert shown == 3 and clock.startswith("0.10 /")
        assert page.evaluate("[...document.querySelectorAll('#speed option')].map(o => o.value)") == \
            ["0.1", "0.25", "0.5", "1", "2", "4", "10"]
        page.click("#play")                                    # playing again, it catches up with the run
        page.wait_for_function("() => wbc.follow && wbc.shown === wbc.steps.length - 1", timeout=180000)
        # meshcat's controls sit over the 3-D view, not over the panel's title
        gui = page.evaluate("document.querySelector('.dg.main').getBoundingClientRect().right")
        panel = page.evaluate("document.getElementById('panel').getBoundingClientRect().left")
        assert gui <= panel + 1
        shot = page.screenshot()
        empty = browser.new_page(viewport={"width": 1280, "height": 720})
        empty.goto(url + "static/index.html")     # meshcat's own page: no scene sent to it
        empty.wait_for_load_state("load", timeout=180000)
        empty.evaluate(FRAMES)
        base = empty.screenshot()
        assert nonblank(shot, base) > 20000 and errors == []
        (tmp_path / "live.png").write_bytes(shot)
    finally:
        assert _stop(proc) == 143


def test_the_recording_opens_offline_and_seeking_moves_a_foot(browser, short_run, tmp_path):
    path = export_html(short_run, tmp_path / "sway.html")
    page = browser.new_page(viewport={"width": 1000, "height": 700})
    page.route("http*://**", lambda route: route.abort())   # offline: any network request fails
    page.goto(path.as_uri())
    page.wait_for_function(READY, timeout=180000)
    names = _scene_names(page)
    assert "/meshcat/robot/visuals/LF_foot_0" in names and "/meshcat/target/p0" in names
    assert page.evaluate("wbc.steps.length") == short_run.t.size and not page.evaluate("wbc.playing")
    assert len(page.query_selector_all("#images canvas")) == 2           # the image planes, as live
    where = """([t, name]) => { wbc.seek(t);
        const n = viewer.scene_tree.children.meshcat.children.robot.children.visuals.children[name];
        n.object.updateMatrixWorld(true); return n.object.matrixWorld.elements; }"""
    pose = lambda t, name: np.array(page.evaluate(where, [t, name])).reshape(4, 4).T
    end = float(short_run.t[-1])
    foot0, foot1 = pose(0.0, "LF_foot_0"), pose(end, "LF_foot_0")
    body0, body1 = pose(0.0, "base_link_0"), pose(end, "base_link_0")
    # seeking moves the robot: the body sways by centimetres, each foot turns with its shank
    # (its orientation changes) while staying on its foothold (position within 1 mm)
    assert np.linalg.norm(body1[:3, 3] - body0[:3, 3]) > 0.02
    assert np.abs(foot1[:3, :3] - foot0[:3, :3]).max() > 1e-2
    assert np.linalg.norm(foot1[:3, 3] - foot0[:3, 3]) < 1e-3
    page.click("#play")                                     # plays to the end, then stops there
    page.wait_for_function("() => !wbc.playing && wbc.shown === wbc.steps.length - 1", timeout=180000)
    assert page.evaluate("document.title").startswith("wbc")


# two animation frames drawn: what the page shows has reached the screen (an event, not a delay)
FRAMES = "() => new Promise(done => requestAnimationFrame(() => requestAnimationFrame(done)))"


def robot_pixels(page) -> int:
    """Pixels the robot covers: a screenshot with it against one with it hidden."""
    shown = page.screenshot()
    page.evaluate("() => { viewer.set_property(['meshcat', 'robot'], 'visible', false); viewer.render(); }")
    page.evaluate(FRAMES)
    hidden = page.screenshot()
    page.evaluate("() => { viewer.set_property(['meshcat', 'robot'], 'visible', true); viewer.render(); }")
    return nonblank(shown, hidden)


VIEWED = ["titan8", "solo12", "go1", "anymal", "hexapod", "b1z1", "b1z1_wrist"]   # with cameras (talos: test_task_scenarios)


@pytest.fixture(scope="module")
def every_robot_run():
    return {name: run(robot(name), load_scenario().with_duration(0.5)) for name in VIEWED}


@pytest.mark.parametrize("name", VIEWED)
def test_every_shipped_robot_is_drawn_live_and_in_its_recording(browser, every_robot_run, tmp_path, name):
    from wbc.app.export import MAX_RECORDING_BYTES
    from wbc.app.view import LiveView

    res = every_robot_run[name]
    path = export_html(res, tmp_path / "sway.html")
    assert path.stat().st_size <= MAX_RECORDING_BYTES
    with ViewServer("127.0.0.1", free_port()) as server:
        view = LiveView(server, res.robot, res.scenario, "analytic", speed=1000.0)
        view.replay(res)
        for url in (path.as_uri(), server.url):
            page = browser.new_page(viewport={"width": 1280, "height": 720})
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.goto(url)
            page.wait_for_function(READY, timeout=180000)
            page.evaluate(FRAMES)
            assert robot_pixels(page) > 500 and errors == [], (url, errors)   # solo12, the smallest: ~1 500
            page.close()


INJECTED = "</script><script>alert(1)</script><b onmouseover=alert(2)>"


def test_names_in_the_export_are_text_not_markup(browser, short_run, tmp_path):
    """A scenario name carrying script: escaped in the HTML, no dialog fires in Chromium."""
    from dataclasses import replace

    res = replace(short_run, scenario=replace(short_run.scenario, name=INJECTED),
                  robot=replace(short_run.robot, name=INJECTED))
    path = export_html(res, tmp_path / "sway.html")
    assert INJECTED not in path.read_text()
    page = browser.new_page()
    dialogs = []
    page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    page.route("http*://**", lambda route: route.abort())
    page.goto(path.as_uri())
    page.wait_for_function(READY, timeout=180000)
    assert dialogs == []
    assert INJECTED in page.evaluate("document.getElementById('caption').textContent")
    assert INJECTED in page.evaluate("document.title")


def test_a_browser_opening_mid_run_gets_every_message_once(monkeypatch):
    """Its history holds what was flushed before it opened; what was published since comes with
    the next flush, to every browser: were it in the history too, the late one would get it twice
    (a curve with repeated steps, a step count that never matches)."""
    with ViewServer("127.0.0.1", free_port()) as server:
        monkeypatch.setattr(server, "_schedule", lambda: None)   # the loop flushes when the test says
        server.publish_data({"type": "meta"}, reset=True)
        server.publish_data({"type": "step", "k": 0})
        server._flush()
        server.publish_data({"type": "step", "k": 1})
        server.publish_data({"type": "step", "k": 2})
        (batch,) = [json.loads(m) for m in server._data_snapshot()]
        assert [m.get("k") for m in batch["messages"]] == [None, 0]
        assert [json.loads(m)["k"] for m in server._outbox] == [1, 2]   # the next flush's, to it too
        server.publish_data({"type": "meta", "run": 2}, reset=True)    # a new run: the old one's unsent dropped
        assert server._data_snapshot() == [] and [json.loads(m) for m in server._outbox] == [{"type": "meta", "run": 2}]


def test_compare_view_streams_the_lockstep_run(short_run):
    """wbc compare --view feeds the page through the same observer; here without a browser."""
    from wbc.app.compare import compare
    from wbc.app.view import LiveView

    with ViewServer("127.0.0.1", free_port()) as server:
        view = LiveView(server, short_run.robot, short_run.scenario, "analytic", speed=1000.0)
        result = compare(short_run.robot, short_run.scenario, observe=view.observe).summary
        server._flush()   # (what the server's loop does within a frame)
        (batch,) = [json.loads(m) for m in server._data_snapshot()]   # a late browser's history, one batch
    steps = batch["messages"]
    assert batch["type"] == "batch" and result["lockstep_u_diff_max_rad_s"] <= 1e-7
    assert steps[0]["type"] == "meta" and sum(m["type"] == "step" for m in steps) == short_run.t.size


def test_a_flood_of_idle_connections_neither_loses_the_run_nor_floods_stderr(tmp_path):
    """1 200 idle TCP connections to a `wbc run --view` whose process may open 1 024 files: the
    server keeps at most MAX_CONNECTIONS of them (the rest closed as they come), the run ends
    with its files written, and stderr stays under 100 lines."""
    import resource
    import subprocess
    import sys

    from wbc.app.server import MAX_CONNECTIONS

    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, 4096), hard))   # this test's own 1 000 sockets
    wbc = Path(sys.executable).parent / "wbc"
    proc = subprocess.Popen([str(wbc), "run", "arm_obstacle", "--view", "--wait", "0", "--speed", "0.05",
                             "--duration", "0.5", "--port", str(free_port()), "--out", str(tmp_path / "o")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_NOFILE, (1024, hard)))
    sockets = []
    try:
        for line in proc.stdout:   # the event: the view's address printed
            if "http://127.0.0.1:" in line:
                port = int(line.split("http://127.0.0.1:", 1)[1].split("/", 1)[0])
                break
        for _ in range(1200):
            s = socket.socket()
            s.connect(("127.0.0.1", port))
            sockets.append(s)
        out, err = proc.communicate(timeout=600)
    finally:
        for s in sockets:
            s.close()
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err[-2000:]
    assert {"run.npz", "summary.json", "run.html"} <= {p.name for p in (tmp_path / "o").iterdir()}
    lines = err.splitlines()
    assert len(lines) < 100 and any(f"{MAX_CONNECTIONS} connections open: refusing more" in x for x in lines), lines[:20]
