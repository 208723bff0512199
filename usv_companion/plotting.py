"""Figures of a run, like the paper's Figs. 3-9: the path with obstacles drawn at the switch
instants, distance to the target, body velocities, propeller forces and heading.

Axes are labelled in local NED: east to the right, north up (a north-up map). The paper's x
axis is north here, so its figures appear mirrored with identical numbers.
"""

from __future__ import annotations

import math
from typing import Sequence

from .extras import require

matplotlib = require("matplotlib", "plotting (--plot, the demo's figure, usv-companion plot)")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

from .core.types import EllipseObstacle  # noqa: E402


def plot_run(columns: dict, snapshots: Sequence[tuple[float, Sequence[EllipseObstacle]]],
             path: str, title: str = "", inflation_m: float = 0.0):
    """Write a PNG. `columns` maps log column names to equal-length sequences."""
    t = columns["t"]
    fig = plt.figure(figsize=(13, 8.5), constrained_layout=True)
    grid = fig.add_gridspec(3, 3)
    ax_map = fig.add_subplot(grid[:, 0:2])
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (ts, obstacles) in enumerate(snapshots):
        col = colours[k % len(colours)]
        for ob in obstacles:
            ax_map.add_patch(_ellipse(ob, 0.0, col, alpha=0.18, fill=True))
            if inflation_m > 0:
                ax_map.add_patch(_ellipse(ob, inflation_m, col, alpha=0.5, fill=False, ls="--"))
            if k == 0:
                ax_map.annotate(str(ob.id), (ob.east, ob.north), ha="center", va="center", fontsize=9)
        i = min(range(len(t)), key=lambda j: abs(t[j] - ts))
        ax_map.plot(columns["east"][i], columns["north"][i], "o", color=col, ms=6,
                    label=f"t = {ts:.1f} s")
    ax_map.plot(columns["east"], columns["north"], "-", color="k", lw=1.2, label="vessel")
    ax_map.plot(columns["target_east"], columns["target_north"], ":", color="tab:red", lw=1.5,
                label="target")
    ax_map.set_aspect("equal")
    ax_map.set_xlabel("east (m)")
    ax_map.set_ylabel("north (m)")
    ax_map.set_title(title or "path (north up)")
    ax_map.legend(loc="best", fontsize=8)
    ax_map.grid(alpha=0.3)

    ax = fig.add_subplot(grid[0, 2])
    ax.plot(t, columns["distance_m"])
    ax.set_ylabel("distance to target (m)")
    ax.grid(alpha=0.3)

    ax = fig.add_subplot(grid[1, 2])
    ax.plot(t, columns["vx"], label="forward $v_x$")
    ax.plot(t, columns["vy"], label="lateral $v_y$")
    ax.set_ylabel("body velocity (m/s)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)

    ax = fig.add_subplot(grid[2, 2])
    ax.plot(t, columns["port_n"], label="port", lw=0.8)
    ax.plot(t, columns["starboard_n"], label="starboard", lw=0.8)
    ax.set_ylabel("propeller force (N)")
    ax.set_xlabel("time (s)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(t, [math.degrees(y) for y in columns["yaw"]], color="0.5", lw=0.6)
    ax2.set_ylabel("heading (deg)", color="0.4")
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _ellipse(ob: EllipseObstacle, grow: float, colour, alpha: float, fill: bool, ls="-"):
    # matplotlib angles are counter-clockwise from the +x (east) axis; NED orientation is
    # clockwise from north, i.e. 90 deg - orientation measured from east.
    return Ellipse((ob.east, ob.north), 2 * (ob.a + grow), 2 * (ob.b + grow),
                   angle=90.0 - math.degrees(ob.orientation), facecolor=colour if fill else "none",
                   edgecolor=colour, alpha=alpha, lw=1.2, ls=ls)
