"""The paper's experiment: titan8 sways its body to keep a moving target still in its cameras.

    python examples/sway.py [OUT]      # prints the figures, writes OUT/fig4.png (default: out/)
"""

import sys
from pathlib import Path

import wbc
from wbc.lab.log import saved
from wbc.app.plots import write_fig4

robot = wbc.load_robot("titan8")             # 4 legs x 3 joints, a stereo pair on the body
scenario = wbc.load_scenario()               # sway_horizontal: the target moves 7 cm left and right
print(robot, scenario, sep="\n")

result = wbc.run(robot, scenario, "analytic")    # eq. 14: stance first, vision in its null space
summary = wbc.summarize(result)
print(f"peak ratio controlled / not moving: {summary['peak_ratio']:.4f}")
print(f"stance error {summary['stance_error_max_m'] * 1e3:.3f} mm, foot slip {summary['foot_slip_max_m'] * 1e3:.3f} mm")
print(f"median control step: {summary['step_us_median']:.1f} us")

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)
with open(out / "fig4.png", "wb") as fh:
    write_fig4(saved(result), fh)
print(f"wrote {out / 'fig4.png'}")
