"""A moving target of one's own: the plate bobs up and down and drifts sideways, written as a
Python function of time; the HQP keeps it in view while the stance holds the feet.

    python examples/moving_target.py [OUT]    # prints the errors, writes OUT/fig4.png
"""

import sys
from pathlib import Path

import numpy as np

import wbc
from wbc.lab.log import saved
from wbc.lab.motion import CallableMotion
from wbc.app.plots import write_fig4


def bob_and_drift(t, rest):
    """The target points (p, 3) at t (s): 2 cm up and down at 0.5 Hz, drifting 3 cm to the left."""
    lift = 0.02 * np.sin(np.pi * t) ** 2
    drift = 0.03 * (1.0 - np.cos(np.pi * t / 6.0)) / 2.0
    return rest + [0.0, drift, lift]


robot = wbc.load_robot("titan8")
scenario = wbc.load_scenario().with_motion(CallableMotion(bob_and_drift, duration=6.0))
result = wbc.run(robot, scenario, "hqp")
s = wbc.summarize(result)
print(f"point 1, left image: peak error {s['error_peak_px']:.2f} px controlled, "
      f"{s['still_error_peak_px']:.2f} px with the robot still (ratio {s['peak_ratio']:.3f})")

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)
with open(out / "fig4.png", "wb") as fh:
    write_fig4(saved(result), fh)
print(f"wrote {out / 'fig4.png'}")
