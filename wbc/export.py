"""A self-contained HTML recording of a run (out/sway.html): meshcat's viewer with the run's
scene and an animation of every step, for file:// and no network. Play, pause and the time
scrubber are in the viewer's "Animations" menu; the animation starts paused at t = 0.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import umsgpack
from meshcat.servers.zmqserver import VIEWER_ROOT

from .log import atomic_write
from .scene import RunScene
from .sim import RunResult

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


def export_html(result: RunResult, path: Path) -> Path:
    """Write the recording of `result` to `path` (atomically)."""
    scene = RunScene(result.robot, result.footholds, result.targets.shape[1])
    commands = scene.setup_commands()
    commands += scene.state_commands(result.q[0], result.targets[0])
    commands.append(scene.animation(result.q, result.targets, result.scenario.dt))
    encoded = [base64.b64encode(umsgpack.packb(c)).decode("ascii") for c in commands]
    caption = (f"wbc: {result.robot.name}, {result.scenario.name}, {result.solver}, "
               f"{result.t[-1]:.2f} s — Animations menu: play / pause / time")
    html = TEMPLATE.format(title=f"wbc — {result.robot.name}, {result.scenario.name}", caption=caption,
                           mainjs=(Path(VIEWER_ROOT) / "main.min.js").read_text(encoding="utf-8"),
                           commands=json.dumps(encoded))
    atomic_write(path, lambda fh: fh.write(html.encode("utf-8")))
    return path
