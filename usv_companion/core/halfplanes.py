"""The point of an intersection of half-planes nearest a given point: the safety filter's
quadratic programme in two dimensions, solved exactly.

The filter (`safety.BarrierFilter`) asks the desired velocity F to satisfy one linear constraint
g_i . v >= c_i per watched obstacle (and per look-ahead point). Correcting F for each in turn
keeps only the last one: two obstacles on either side of the vessel, or the same obstacle now
and at the look-ahead point, undo each other's correction, and the output violates a constraint
that some other velocity would have met. The correction wanted is the least one,

    v* = argmin |v - F|^2  subject to  g_i . v >= c_i  for every i,

a strictly convex programme whose optimum, in the plane, has at most two active constraints: it
is F itself, F projected onto one constraint's line, or the meeting point of two lines. The
candidates are tried in that order (projections by the violation they repair, pairs by their
distance from F) and the first that satisfies every constraint is the optimum, because each
candidate is the optimum over a superset of the feasible set. With m constraints this is at
most m projections and m (m - 1) / 2 pairs, each checked in O(m); the filter has a few.

An empty intersection (the constraints cannot all be met: the vessel is pinned) returns None;
the caller decides what to give up.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

#: A constraint g . v >= c holds if g . v - c >= -SLACK * |g| (m/s): rounding, not physics.
SLACK = 1e-9

Constraint = tuple[float, ...]          # (g_n, g_e, c, ...): g . v >= c; the rest is the caller's


def nearest_feasible(vn: float, ve: float, rows: Sequence[Constraint]) -> Optional[tuple[float, float]]:
    """The velocity nearest (vn, ve) that satisfies every row (g_n, g_e, c, ...: what follows
    the first three is the caller's), or None if none does. Rows with g = 0 are ignored."""
    live = [r for r in rows if r[0] * r[0] + r[1] * r[1] > 1e-24]
    violated = [(r[2] - r[0] * vn - r[1] * ve) / math.hypot(r[0], r[1]) for r in live]
    if all(d <= SLACK for d in violated):
        return vn, ve
    order = sorted(range(len(live)), key=lambda i: -violated[i])
    for i in order:
        if violated[i] <= SLACK:
            break
        gn, ge, c = live[i][:3]
        k = (c - gn * vn - ge * ve) / (gn * gn + ge * ge)
        cand = (vn + k * gn, ve + k * ge)
        if _satisfies(cand, live):
            return cand
    best, best_d2 = None, math.inf
    for i in range(len(live)):
        for j in range(i + 1, len(live)):
            corner = _meeting(live[i], live[j])
            if corner is None:
                continue
            d2 = (corner[0] - vn) ** 2 + (corner[1] - ve) ** 2
            if d2 < best_d2 and _satisfies(corner, live):
                best, best_d2 = corner, d2
    return best


def _satisfies(v: tuple[float, float], rows: Sequence[Constraint]) -> bool:
    return all(r[0] * v[0] + r[1] * v[1] - r[2] >= -SLACK * math.hypot(r[0], r[1]) for r in rows)


def _meeting(p: Constraint, q: Constraint) -> Optional[tuple[float, float]]:
    """Where the lines g_p . v = c_p and g_q . v = c_q meet (None if they are parallel)."""
    det = p[0] * q[1] - p[1] * q[0]
    if abs(det) <= 1e-12 * math.hypot(p[0], p[1]) * math.hypot(q[0], q[1]):
        return None
    return (p[2] * q[1] - p[1] * q[2]) / det, (p[0] * q[2] - p[2] * q[0]) / det
