"""A run to look at again: load a run.npz (written by `wbc sway` or by wbc.lab.log.saved) and draw
its figures, or read its arrays directly.

    python examples/plot_run.py [OUT] [RUN.npz]    # default: figures into out/ of a fresh 2 s run
"""

import sys
from pathlib import Path

import numpy as np

import wbc
from wbc.lab.log import load_run, saved
from wbc.app.plots import figures_of

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)
if len(sys.argv) > 2:
    run = load_run(sys.argv[2])
else:                                           # make one: a short run, saved as wbc sway saves it
    result = wbc.run(wbc.load_robot("titan8"), wbc.load_scenario().with_duration(2.0), "hqp")
    saved(result).save(out / "run.npz")
    run = load_run(out / "run.npz")

print(run)
print(f"largest stance error {1e3 * np.abs(run.l - run.l_d).max():.4f} mm over {run.t.size} steps")
for name, draw in figures_of(run).items():       # every figure this run has something to draw in
    with open(out / name, "wb") as fh:
        draw(run, fh)
    print(f"wrote {out / name}")
