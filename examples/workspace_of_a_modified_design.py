"""The workspace of a modified design, in Python: a 16 cm platform instead of the paper's 14.5 cm.

    python examples/workspace_of_a_modified_design.py

Sweeps the position, orientation and dexterous workspaces at the coarse ``QUICK`` settings (5 mm, 3°), with the
declared joint limits, and prints the figures a designer sizes a machine with: the volume in litres, the ranges
through home in mm and degrees, and the ball around home.
"""

import dataclasses
import math

from rss6_pin import Design
from rss6_pin.analysis.sweeps.workspace import QUICK, workspace

for design in (Design.paper(), dataclasses.replace(Design.paper(), r_p=0.16)):
    found = workspace(design, QUICK)
    position = found.summary["position_workspace"]
    ranges = position["ranges_through_home"]
    print(f"r_p = {design.r_p * 1e3:.0f} mm: workspace {position['volume_m3'] * 1e3:.3f} L "
          f"(every Γ_i >= 0: {position['reachable_volume_m3'] * 1e3:.3f} L), "
          f"ball around home {position['ball_around_home']['radius_m'] * 1e3:.2f} mm")
    print("  through home: " + ", ".join(f"{axis[0]} {lo * 1e3:+.1f}…{hi * 1e3:+.1f} mm"
                                        for axis, (lo, hi) in ranges.items() if axis.endswith("_m"))
          + ", " + ", ".join(f"{axis.split('_')[0]} {math.degrees(lo):+.1f}…{math.degrees(hi):+.1f}°"
                             for axis, (lo, hi) in ranges.items() if axis.endswith("_rad")))
    points = found.points()
    print(f"  {int(points['in_workspace'].sum())} of {len(points)} grid poses in the workspace")
