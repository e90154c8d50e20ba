"""A self-contained HTML recording of a run (out/sway.html): meshcat's viewer with the run's
scene and an animation of every step, for file:// and no network. Play, pause and the time
scrubber are in the viewer's "Animations" menu; the animation starts paused at t = 0.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import numpy as np
import umsgpack
from meshcat.servers.zmqserver import VIEWER_ROOT

from .files import atomic_write
from .scene import RunScene
from .log import RunResult

TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#caption {{ position: absolute; left: 8px; bottom: 8px; font: 13px sans-serif; color: #333;
  background: rgba(255,255,255,0.8); padding: 4px 8px; }}</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="caption">{caption}</div>
<script>{mainjs}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
window.viewer = viewer;
window.wbc_commands = {commands};
window.wbc_loaded = false;
(function () {{
  for (const b64 of window.wbc_commands) {{
    const bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
  }}
  // an animation loaded with play = false seeks only once it has played: play, pause, rewind
  viewer.animator.play(); viewer.animator.pause(); viewer.animator.seek(0);
  window.wbc_loaded = true;
}})();
</script>
</body>
</html>
"""


MAX_FRAMES = 3000   # frames of the recording's animation: longer runs are sampled evenly


def frames(n: int, limit: int = MAX_FRAMES) -> np.ndarray:
    """Indices of the samples the recording animates: all of n, or `limit` spread evenly
    (first and last included) when there are more."""
    return np.arange(n) if n <= limit else np.unique(np.linspace(0, n - 1, limit).round().astype(int))


def render_html(result: RunResult) -> str:
    """The recording of `result` (module doc). Every text taken from the run (robot, scenario
    and solver names) is HTML-escaped: a name is never markup or script."""
    scene = RunScene(result.robot, result.footholds, result.targets.shape[1])
    commands = scene.setup_commands()
    commands += scene.state_commands(result.q[0], result.targets[0])
    keep = frames(result.t.size)
    step = result.scenario.dt * (result.t.size - 1) / max(keep.size - 1, 1) if keep.size > 1 else result.scenario.dt
    commands.append(scene.animation(result.q[keep], result.targets[keep], step))
    encoded = [base64.b64encode(umsgpack.packb(c)).decode("ascii") for c in commands]
    sampled = "" if keep.size == result.t.size else f", {keep.size} of {result.t.size} steps shown"
    caption = (f"wbc: {result.robot.name}, {result.scenario.name}, {result.solver}, "
               f"{result.t[-1]:.2f} s{sampled} — Animations menu: play / pause / time")
    return TEMPLATE.format(title=html.escape(f"wbc — {result.robot.name}, {result.scenario.name}"),
                           caption=html.escape(caption),
                           mainjs=(Path(VIEWER_ROOT) / "main.min.js").read_text(encoding="utf-8"),
                           commands=json.dumps(encoded))


def write_html(result: RunResult, fh) -> None:
    fh.write(render_html(result).encode("utf-8"))


def export_html(result: RunResult, path: Path) -> Path:
    """Write the recording of `result` to `path` (atomically)."""
    atomic_write(path, lambda fh: write_html(result, fh))
    return path
