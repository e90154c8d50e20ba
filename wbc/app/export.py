"""The recording of a run (out/sway.html): the live view's own page (viz/index.html, wbc.js,
wbc.css) with meshcat's viewer, the run's scene and its steps inlined, for file:// and no
network. It shows what the live view shows — robot, target, frusta, image planes, error
curve — with the same player: play / pause, a time slider, the speed; it opens paused at
t = 0 and sets data-wbc-ready on <html> once its first frame is drawn.

Its size is bounded: the meshes by wbc.app.scene.MAX_MESH_BYTES (heavier mesh files are drawn as
their bounding boxes), the steps by MAX_STEP_BYTES (longer runs are sampled evenly, first and
last steps kept, and at most MAX_FRAMES steps); with main.min.js (~1 MB), a recording stays
under MAX_RECORDING_BYTES.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import numpy as np
import umsgpack
from meshcat.servers.zmqserver import VIEWER_ROOT

from ..base.files import atomic_write
from ..lab.log import RunResult
from ..base.resources import shipped_dir
from .scene import MAX_MESH_BYTES, RunScene, forces_of, png_data_url, task_scene

MAX_FRAMES = 3000              # steps of a recording: longer runs are sampled evenly
MAX_STEP_BYTES = 8 << 20       # the steps' messages together
MAX_RECORDING_BYTES = MAX_MESH_BYTES * 4 // 3 + MAX_STEP_BYTES + (4 << 20)   # meshes in base64, steps, the page


def frames(n: int, limit: int = MAX_FRAMES) -> np.ndarray:
    """Indices of the samples the recording shows: all of n, or `limit` spread evenly (first
    and last included) when there are more."""
    return np.arange(n) if n <= limit else np.unique(np.linspace(0, n - 1, limit).round().astype(int))


def _script_json(value) -> str:
    """JSON safe inside a <script> element: no '</script>' can end it early."""
    return json.dumps(value, allow_nan=False).replace("<", "\\u003c")


def render_html(result: RunResult) -> str:
    """The recording of `result` (module doc). Every text taken from the run (robot, scenario
    and solver names) is escaped: a name is never markup or script."""
    n_points = result.targets.shape[1]
    scene = RunScene(result.robot, result.footholds, n_points)
    setup = scene.setup_commands() + scene.state_commands(result.q[0], result.targets[0])

    kept = dict(zip(result.frame_steps.tolist(), result.frames))

    def step(k: int) -> dict:   # the still robot's image as the run logged it
        return scene.step_message(k, result.t[k], result.q[k], result.x_image[k], result.targets[k], result.x_d,
                                  result.x_still[k], forces_of(result, k))

    n = result.t.size
    per_step = len(_script_json(step(0))) if n else 1
    keep = frames(n, max(2, min(MAX_FRAMES, MAX_STEP_BYTES // per_step)))
    keep = np.union1d(keep, result.frame_steps)   # the steps that carry rendered images are shown
    messages = [scene.meta_message(result.scenario, result.solver, result.x_d)] + [step(int(k)) for k in keep]
    for msg in messages[1:]:
        if msg["k"] in kept:
            msg["frames"] = [png_data_url(im) for im in kept[msg["k"]]]
    return _page(scene, setup, messages, result.robot.name, result.scenario.name, result.solver,
                 result.t[-1] if n else 0.0, keep.size, n)


def render_task_html(run) -> str:
    """The recording of a task scenario's run (wbc.lab.taskrun.TaskRun): the robot among its
    obstacles, a marker at each frame task's target position, and two curves: the first servo
    task's error (mm, or its own unit) and the closest watched pair's distance (mm)."""
    scene = task_scene(run.robot, run.scenario)
    n = run.t.size
    setup = scene.setup_commands() + (scene.state_commands(run.q[0], np.zeros((0, 3))) if n else [])
    first = run.servo_names[0] if run.servo_names else None

    def step(k: int) -> dict:
        e = run.errors[k, 0] * 1e3 if first else float("nan")
        return scene.task_step_message(k, run.t[k], run.q[k], e, run.closest[k] * 1e3)

    per_step = len(_script_json(step(0))) if n else 1
    keep = frames(n, max(2, min(MAX_FRAMES, MAX_STEP_BYTES // per_step)))
    messages = [scene.task_meta_message(run.scenario, run.solver, first)] + [step(int(k)) for k in keep]
    return _page(scene, setup, messages, run.robot.name, run.scenario.name, run.solver,
                 run.t[-1] if n else 0.0, keep.size, n)


def write_task_html(run, fh) -> None:
    fh.write(render_task_html(run).encode("utf-8"))


def _page(scene, setup, messages, robot: str, scenario: str, solver: str, t_end: float, shown: int, n: int) -> str:
    """viz/index.html with meshcat's viewer, the scene's commands and the run's messages inlined."""
    sampled = "" if shown == n else f", {shown} of {n} steps shown"
    boxed = f"; drawn as boxes: {', '.join(scene.replaced)}" if scene.replaced else ""
    caption = f"recorded by wbc: {robot}, {scenario}, {solver}, {t_end:.2f} s{sampled}{boxed}"
    recording = {"scene": [base64.b64encode(umsgpack.packb(c)).decode("ascii") for c in setup], "messages": messages}
    viz = shipped_dir("viz")
    page = (viz / "index.html").read_text(encoding="utf-8")
    title = html.escape(f"wbc — {robot}, {scenario}")
    inline = {
        '<title>wbc — live view</title>': f"<title>{title}</title>",
        '<link rel="stylesheet" href="/viz/wbc.css">': f"<style>{(viz / 'wbc.css').read_text(encoding='utf-8')}</style>",
        '<script src="/static/main.min.js"></script>':
            f"<script>{(Path(VIEWER_ROOT) / 'main.min.js').read_text(encoding='utf-8')}</script>",
        '<script src="/viz/wbc.js"></script>':
            f"<script>window.wbc_recording = {_script_json(recording)};</script>\n"
            f"<script>{(viz / 'wbc.js').read_text(encoding='utf-8')}</script>",
        '<p id="caption"></p>': f'<p id="caption">{html.escape(caption)}</p>',
    }
    for old, new in inline.items():
        if old not in page:
            raise AssertionError(f"viz/index.html lacks {old!r}, which the recording replaces")
        page = page.replace(old, new)
    return page


def write_html(result: RunResult, fh) -> None:
    fh.write(render_html(result).encode("utf-8"))


def export_html(result: RunResult, path: Path) -> Path:
    """Write the recording of `result` to `path` (atomically)."""
    atomic_write(path, lambda fh: write_html(result, fh))
    return path
