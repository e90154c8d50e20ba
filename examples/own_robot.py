"""Your own robot: a bare URDF (HyQ's, from example-robot-data) made into a rig by wbc.app.rig,
then the paper's sway on it and its verdict.

    python examples/own_robot.py [OUT]     # prints the proposal and the verdict, writes OUT/hyq.toml

The same from the shell: `wbc rig URDF` then `wbc sway --robot hyq.toml --check`.
"""

import sys
from pathlib import Path

from example_robot_data.robots_loader import getModelPath

import wbc
from wbc.app.rig import propose

urdf = Path(getModelPath("hyq_description/robots/hyq_no_sensors.urdf")) / "hyq_description/robots/hyq_no_sensors.urdf"
proposal = propose(urdf, name="hyq")      # feet, cameras, package_dirs, the SRDF's standing pose
print("joint order:", ", ".join(j.name for j in proposal.joints))
print("feet:", ", ".join(proposal.feet), "| neutral pose:", proposal.reference)

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)
rig = out / "hyq.toml"
rig.write_text(proposal.toml(rig))        # a rig file to read and edit
robot = wbc.load_robot(str(rig))
print(robot)

result = wbc.run(robot, wbc.load_scenario(), "analytic")
summary = wbc.summarize(result)
print(f"peak ratio {summary['peak_ratio']:.4f}, stance error {summary['stance_error_max_m'] * 1e3:.4f} mm: "
      f"verdict {'passed' if summary['verdict']['passed'] else 'FAILED'}")
print(f"wrote {rig}")
