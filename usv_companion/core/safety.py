"""The safety filter on the desired velocity (not in the paper): a control barrier function per
obstacle.

Each limit-cycle field sees one ellipse, so the way to the next cycle can cut through another,
and any field can be pushed into one by tracking error or a moving obstacle. For each obstacle
E (the real ellipse inflated by the hull margin plus `margin_m`) let rho be the normalised radius
of the vessel's position in E's frame (rho = 1 on the boundary) and h = rho - 1, about the
distance to the boundary over the semi-axis it is measured along. The desired velocity F is
corrected least, so that for every watched obstacle

    dh/dt = grad rho . (F - v_o - phi_dot x r) >= -gamma h,

the motion relative to the moving, rotating ellipse. Each is one linear constraint on F, and
they are met together: F is replaced by the nearest velocity that meets them all
(`halfplanes.nearest_feasible`); corrected for one obstacle after another, the last correction
undoes the others (a vessel between two obstacles is pushed into one). Near the boundary that
caps the approach speed at gamma times the distance, so the vessel closes on an obstacle no
faster than it can stop: gamma is at most the vessel's braking deceleration over its speed cap
(a_brake / V, `braking_rate`), and at most its top yaw rate over pi/2 (the planner), so that a
vessel running straight at the boundary has time for the quarter turn onto it, whose sway would
otherwise carry it in. From inside (h < 0) the same constraint drives the vessel out at gamma |h|.

The desired velocity is tracked with a lag (the vessel cannot shed its speed at once), so the
same constraint is also enforced at a look-ahead point p + v tau against the obstacles as they
will be tau seconds later, with tau the time to stop from the cap at a_brake: the filter starts
braking that much earlier when the vessel runs at an obstacle or one closes in, and does nothing
when it runs past one (on a tangent the look-ahead point lies further out).

Every obstacle whose distance could close within the time the filter needs is watched: the
distance bound (rho - 1) b (the ellipse grown by d lies inside the one scaled by 1 + d/b) is
compared with (V + |v_o|) / gamma plus the look-ahead lead and the margin.
"""

from __future__ import annotations

import math
from typing import Iterable

from .halfplanes import nearest_feasible
from .types import EllipseObstacle


#: The bow speed limit: obstacles whose gradient makes an angle of more than 90 + asin(0.2),
#: about 102 degrees, with the bow; astern at most a quarter of the cap.
BOW_COSINE = 0.2
BACK_OFF_FRACTION = 0.25


class BarrierFilter:
    def __init__(self, rate: float, margin_m: float, speed_cap: float, lookahead_s: float = 0.0):
        self.rate = rate
        self.margin_m = margin_m
        self.speed_cap = speed_cap
        self.lookahead_s = lookahead_s
        self._watched: list[EllipseObstacle] = []
        self._t = 0.0
        self._lead = (0.0, 0.0)
        self._vessel: tuple = (None, None, None)   # the point and time of the last watch
        self._vessel_rows: list | None = None      # `_constraints` there (`_rows_at`)

    @property
    def active(self) -> bool:
        return self.rate > 0.0

    def watch(self, t: float, north: float, east: float, obstacles: Iterable[EllipseObstacle],
              velocity: tuple[float, float] = (0.0, 0.0)):
        """Choose, at time t, the obstacles (already hull-inflated) the filter must act on, for
        a vessel moving at `velocity` (the lead of its look-ahead point)."""
        self._t = t
        self._watched = []
        self._vessel, self._vessel_rows = (north, east, t), None
        self._lead = (velocity[0] * self.lookahead_s, velocity[1] * self.lookahead_s)
        if self.rate <= 0.0:
            return
        lead = math.hypot(*self._lead)
        for ob in obstacles:
            e = ob.inflated(self.margin_m)
            lower = distance_lower_bound(north - e.north, east - e.east, math.cos(e.orientation),
                                         math.sin(e.orientation), e.a, e.b)
            if lower < self.reach(e) + self.margin_m + lead:
                self._watched.append(e)

    def reach(self, e: EllipseObstacle) -> float:
        """How far (m) from the watched ellipse e the vessel is watched, without the lead and
        the margin: the closing speed over the rate, and over the look-ahead time."""
        closing = self.speed_cap + math.hypot(e.vn, e.ve)
        return closing / self.rate + closing * self.lookahead_s

    @property
    def watched(self) -> list[EllipseObstacle]:
        return self._watched

    def apply(self, north: float, east: float, t: float, vn: float, ve: float) -> tuple[float, float]:
        """F corrected least (`halfplanes.nearest_feasible`) so that no watched obstacle's h
        falls faster than gamma h (see above), at the vessel and at its look-ahead point
        together. Where no velocity meets them all (the vessel is pinned), the look-ahead
        constraints are given up first; where even those at the vessel conflict, each is
        imposed in turn (`_imposed`), the nearest obstacle last."""
        now = self._rows_at(north, east, t)
        if not now:
            return vn, ve
        rows = now
        if self.lookahead_s > 0.0:
            rows = now + self._constraints(north + self._lead[0], east + self._lead[1], t + self.lookahead_s)
        best = nearest_feasible(vn, ve, rows)
        if best is None and rows is not now:
            best = nearest_feasible(vn, ve, now)
        return best if best is not None else _imposed(vn, ve, now)

    def _rows_at(self, north: float, east: float, t: float) -> list[tuple[float, float, float, float]]:
        """`_constraints`, kept for the point and time of the last `watch` (the vessel's): the
        filter, for the desired velocity there, and the bow speed limit both ask for them each
        step, with the same float objects (the Pilot passes its own). Callers read the list."""
        v = self._vessel
        if north is v[0] and east is v[1] and t is v[2]:
            if self._vessel_rows is None:
                self._vessel_rows = self._constraints(north, east, t)
            return self._vessel_rows
        return self._constraints(north, east, t)

    def _constraints(self, north: float, east: float, t: float) -> list[tuple[float, float, float, float]]:
        """(g_n, g_e, c, h) per watched obstacle at (north, east) and time t: the barrier's
        constraint g . v >= c with g = grad rho and c = -gamma h + grad rho . (v_o + phi_dot x r),
        h = rho - 1."""
        gamma = self.rate
        dt = t - self._t
        rows = []
        for ob in self._watched:
            x1 = north - (ob.north + ob.vn * dt)
            x2 = east - (ob.east + ob.ve * dt)
            phi = ob.orientation + ob.turn_rate * dt
            c, s = math.cos(phi), math.sin(phi)
            u = (c * x1 + s * x2) / ob.a
            v = (-s * x1 + c * x2) / ob.b
            rho = math.sqrt(u * u + v * v)
            if rho < 1e-9:
                continue
            gu, gv = u / (ob.a * rho), v / (ob.b * rho)        # grad rho in the ellipse frame
            gn, ge = c * gu - s * gv, s * gu + c * gv
            # the motion relative to the moving, rotating ellipse: v - v_o + phi_dot (x2, -x1)
            need = -gamma * (rho - 1.0) + gn * (ob.vn - ob.turn_rate * x2) + ge * (ob.ve + ob.turn_rate * x1)
            rows.append((gn, ge, need, rho - 1.0))
        return rows


    def speed_limit_along(self, north: float, east: float, t: float, dn: float, de: float) -> float:
        """The largest speed u (m/s, negative: must back away) at which motion along the unit
        direction (dn, de) keeps every watched obstacle's constraint: u grad rho . d >=
        -gamma h + grad rho . (v_o + phi_dot x r). The controller caps its surge reference by
        it along the bow: a boat turning away from an obstacle must not drive into it meanwhile
        (the desired velocity can be safe while the arc that reaches it is not). Only obstacles
        the direction points into (by more than asin(BOW_COSINE)) limit it, and it asks for no
        more than BACK_OFF_FRACTION of the cap astern: a bow nearly tangent to an obstacle that
        closes in must turn, not reverse."""
        limit = math.inf
        for gn, ge, need, _ in self._rows_at(north, east, t):
            g = gn * dn + ge * de
            if g >= -BOW_COSINE * math.hypot(gn, ge):
                continue             # along d the distance opens, or barely closes: not the bow's job
            limit = min(limit, max(need / g, -BACK_OFF_FRACTION * self.speed_cap))
        return limit


def _imposed(vn: float, ve: float, rows) -> tuple[float, float]:
    """Each constraint imposed in turn by the least correction along its gradient, the one
    with the smallest h last: when they conflict, the nearest obstacle wins."""
    for gn, ge, need, _ in sorted(rows, key=lambda r: -r[3]):
        deficit = need - (gn * vn + ge * ve)
        g2 = gn * gn + ge * ge
        if deficit > 0.0 and g2 > 1e-12:
            vn += deficit * gn / g2
            ve += deficit * ge / g2
    return vn, ve


def distance_lower_bound(x1: float, x2: float, c: float, s: float, a: float, b: float) -> float:
    """(rho - 1)+ b: a lower bound of the distance from the offset (x1, x2) to the boundary of
    the ellipse with semi-axes a, b and orientation cos c, sin s (the ellipse grown by d lies
    inside the one scaled by 1 + d / b)."""
    u, v = (c * x1 + s * x2) / a, (-s * x1 + c * x2) / b
    return b * max(math.sqrt(u * u + v * v) - 1.0, 0.0)


def braking_rate(max_reverse_n: float, m11: float, d1: float, alpha1: float, speed_cap: float) -> float:
    """a_brake / V: a barrier rate at which the approach speed gamma d can always be shed.

    a_brake is what both propellers in full reverse and the hull's drag at half the cap give
    (m11 v_x' = -2 R - d1 (V/2)^alpha1): a forward-only boat still brakes by its drag."""
    if speed_cap <= 0.0:
        return math.inf
    return (2.0 * max_reverse_n + d1 * (0.5 * speed_cap) ** alpha1) / m11 / speed_cap
