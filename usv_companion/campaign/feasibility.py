"""What every generated scene satisfies before it is written (docs/campaign.md):

- every obstacle is slower than half the vessel's speed cap (the paper's Remark 7);
- the start is outside every inflated ellipse for the first seconds (so the vessel is not hit
  before it can move), by a margin;
- the target is outside every inflated ellipse at every instant of the run, by a margin;
- a safe path exists: on a grid, the start's cell reaches the target's cell through cells
  outside every ellipse inflated by the planner's inflation plus a corridor half-width, at the
  start and at a few later instants (so clutter never walls the target in).
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..core.geometry import level
from ..scenario import Scenario

START_WINDOW_S = 3.0
TARGET_STEP_S = 0.25


def problems(scenario: Scenario, inflation: float, scale: float, start_margin: Optional[float] = None,
             target_margin: Optional[float] = None) -> list[str]:
    """Why the scene is not feasible (empty when it is)."""
    out = []
    cap = scenario.pilot.planner.speed_cap_mps
    for ob in scenario.obstacles:
        if math.hypot(ob.vn, ob.ve) > 0.5 * cap + 1e-9:
            out.append(f"obstacle {ob.id} at {math.hypot(ob.vn, ob.ve):.3f} m/s is not slower than half the cap")
    sm = 0.1 * scale if start_margin is None else start_margin
    tm = 0.1 * scale if target_margin is None else target_margin
    sn, se = scenario.start_north, scenario.start_east
    for t in np.arange(0.0, START_WINDOW_S + 1e-9, 0.1):
        for ob in scenario.obstacles_at(float(t)):
            if level(ob.inflated(inflation + sm), sn, se) <= 0.0:
                out.append(f"start inside obstacle {ob.id} (inflated) at t={t:.1f} s")
                return out
    duration = scenario.simulation.duration_s
    for t in np.arange(0.0, duration + 1e-9, TARGET_STEP_S):
        tg = scenario.target.state(float(t))
        for ob in scenario.obstacles_at(float(t)):
            if level(ob.inflated(inflation + tm), tg.north, tg.east) <= 0.0:
                out.append(f"target inside obstacle {ob.id} (inflated) at t={t:.2f} s")
                return out
    corridor = inflation + 0.25 * scale
    for t in (0.0, duration / 4.0, duration / 2.0):
        tg = scenario.target.state(t)
        if not connected(scenario.obstacles_at(t), (sn, se), (tg.north, tg.east), corridor, 0.1 * scale):
            out.append(f"no path {corridor:.2f} m clear of the obstacles from start to target at t={t:.1f} s")
            break
    return out


def connected(obstacles, start, goal, clearance: float, cell: float) -> bool:
    """True if a 4-connected grid path joins start to goal outside every ellipse inflated by
    `clearance` (the grid extends 3 cells beyond everything, where all is free). The discs of
    radius `clearance` around start and goal count as free: the endpoints themselves are
    checked against the ellipses by their own margins."""
    pts = [start, goal] + [(o.north, o.east) for o in obstacles]
    reach = max([o.a for o in obstacles], default=0.0) + clearance + 3.0 * cell
    n0, e0 = min(p[0] for p in pts) - reach, min(p[1] for p in pts) - reach
    n1, e1 = max(p[0] for p in pts) + reach, max(p[1] for p in pts) + reach
    nn, ne = int(math.ceil((n1 - n0) / cell)) + 1, int(math.ceil((e1 - e0) / cell)) + 1
    gn, ge = np.meshgrid(n0 + cell * np.arange(nn), e0 + cell * np.arange(ne), indexing="ij")
    free = np.ones((nn, ne), dtype=bool)
    for o in obstacles:
        c, s = math.cos(o.orientation), math.sin(o.orientation)
        x1, x2 = gn - o.north, ge - o.east
        u = (c * x1 + s * x2) / (o.a + clearance)
        v = (-s * x1 + c * x2) / (o.b + clearance)
        free &= u * u + v * v > 1.0
    for p in (start, goal):                          # the endpoints may sit near an obstacle
        free |= (gn - p[0]) ** 2 + (ge - p[1]) ** 2 <= (clearance + cell) ** 2

    def cell_of(p):
        return int(round((p[0] - n0) / cell)), int(round((p[1] - e0) / cell))
    si, gi = cell_of(start), cell_of(goal)
    seen = np.zeros_like(free)
    seen[si] = True
    while True:
        grown = seen.copy()
        grown[1:, :] |= seen[:-1, :]
        grown[:-1, :] |= seen[1:, :]
        grown[:, 1:] |= seen[:, :-1]
        grown[:, :-1] |= seen[:, 1:]
        grown &= free
        if grown[gi]:
            return True
        if (grown == seen).all():
            return False
        seen = grown
