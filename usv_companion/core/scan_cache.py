"""Speed for the safe planner's scan (`planner.Planner._scan_safe`): what it computes per
obstacle, kept while the obstacle is unchanged, and conservative vectorised prefilters that
leave to the exact scalar tests only the obstacles that may pass them. Every answer is the
one the plain per-obstacle loop gives: a prefilter only drops what provably fails (bounds
with a relative slack far above rounding), and what it keeps is tested as before, in order.
"""

from __future__ import annotations

import math

import numpy as np

from .obstacles import ObstacleSet
from .prediction import is_moving
from .safety import BarrierFilter, distance_lower_bound

#: Below this many items the per-item scalar loop is cheaper than numpy's call overhead.
VECTORISE_ABOVE = 16
_SLACK = 1e-7


def _items(obstacles) -> tuple:
    if isinstance(obstacles, ObstacleSet):
        return obstacles.items
    return obstacles if isinstance(obstacles, tuple) else tuple(obstacles)


class InflationCache:
    """hull (inflation), clearance and the full planning ellipse `swept(hull + clearance)` per
    obstacle, kept by value; the target-dependent clearance (`clearance_for`) is re-decided
    when the target moves, exactly only where the target may lie within the full ellipse."""

    def __init__(self, inflation_m: float, clearance_of, clearance_for, swept):
        self.inflation_m = inflation_m
        self.clearance_of, self.clearance_for, self.swept = clearance_of, clearance_for, swept
        self._items: tuple | None = None
        self._by_value: dict = {}
        self._target: tuple[float, float] | None = None
        self.hull: list = []
        self.inflated: list = []

    def prepare(self, obstacles, target) -> tuple[list, list]:
        """(hull-inflated obstacles, planning-inflated obstacles), as the planner's loops made
        them. Unchanged inputs give the same list objects back (callers must not change them)."""
        items = _items(obstacles)
        tkey = (target.north, target.east)
        if self._items is not None and (items is self._items or items == self._items):
            if tkey == self._target:
                return self.hull, self.inflated
        else:
            self._build(items)
        self._target = tkey
        self.inflated = self._inflate(target)
        return self.hull, self.inflated

    def _build(self, items: tuple):
        old, entries = self._by_value, []
        for ob in items:
            en = old.get(ob)
            if en is None:
                h = ob.inflated(self.inflation_m)
                cl = self.clearance_of(h)
                en = (h, cl, self.swept(h.inflated(cl)))
            entries.append(en)
        self._by_value = dict(zip(items, entries))
        self._items = items
        self.entries = entries
        self.hull = [en[0] for en in entries]
        self.full = [en[2] for en in entries]
        if len(entries) > VECTORISE_ABOVE:
            self._n = np.array([en[0].north for en in entries])
            self._e = np.array([en[0].east for en in entries])
            # level(h + cl) > 0 wherever the centre distance exceeds max(a, b) + cl
            r = np.array([max(en[0].a, en[0].b) + en[1] for en in entries])
            self._r2 = (r * (1.0 + _SLACK) + _SLACK) ** 2
            self._cl_pos = np.array([en[1] > 0.0 for en in entries], dtype=bool)

    def _inflate(self, target) -> list:
        tn, te = target.north, target.east
        entries, cf, swept = self.entries, self.clearance_for, self.swept
        if len(entries) <= VECTORISE_ABOVE:
            out = []
            for h, cl, full in entries:
                c = cf(h, cl, target)
                out.append(full if c == cl else swept(h.inflated(c)))
            return out
        out = list(self.full)
        near = ((tn - self._n) ** 2 + (te - self._e) ** 2 <= self._r2) & self._cl_pos
        for i in np.flatnonzero(near).tolist():
            h, cl, full = entries[i]
            c = cf(h, cl, target)
            if c != cl:
                out[i] = swept(h.inflated(c))
        return out


class BlockingIndex:
    """Which planning ellipses may block the straight run from the vessel to the target: the
    moving ones (their relative run has its own direction) and the static ones whose bounding
    circle (radius max(a, b) times the largest shrink) the segment meets. In numpy for many
    ellipses, in floats for a few (the same test)."""

    def __init__(self, planning: list, shrink_max: float):
        self.planning = planning
        obs = [p.ellipse for p in planning]
        self.ids = {ob.id: i for i, ob in enumerate(obs)}
        self.cs = [(math.cos(o.orientation), math.sin(o.orientation)) for o in obs]
        self.moving_of = [is_moving(o) for o in obs]
        self.vector = len(obs) > VECTORISE_ABOVE
        grow = max(shrink_max, 1.0)
        if self.vector:
            self.n = np.array([o.north for o in obs])
            self.e = np.array([o.east for o in obs])
            r = np.array([max(o.a, o.b) for o in obs]) * grow
            self.r2 = (r * (1.0 + _SLACK) + _SLACK) ** 2
            self.moving = np.array(self.moving_of, dtype=bool)
        else:
            # (north, east, r2) of each bounding circle; None for a moving ellipse, whose
            # circle is needed only where every obstacle is judged as static (`all_static`)
            self._grow = grow
            self._circles = [None if moving else _circle(o, grow) for o, moving in zip(obs, self.moving_of)]

    def candidates(self, north: float, east: float, tn: float, te: float, all_static: bool):
        """Indices (ascending) that may block (a superset of those that do)."""
        if not self.vector:
            return self._near_segment(north, east, tn, te, all_static)
        dn, de = tn - north, te - east
        wn, we = self.n - north, self.e - east
        d2 = dn * dn + de * de
        if d2 > 0.0:
            s = np.clip((wn * dn + we * de) / d2, 0.0, 1.0)
            wn, we = wn - s * dn, we - s * de
        hit = wn * wn + we * we <= self.r2
        if not all_static:
            hit |= self.moving
        return np.flatnonzero(hit).tolist()

    def _near_segment(self, north: float, east: float, tn: float, te: float, all_static: bool) -> list[int]:
        """`candidates` for a few ellipses: the vector test in floats, ellipse by ellipse."""
        dn, de = tn - north, te - east
        d2 = dn * dn + de * de
        out = []
        for i, circle in enumerate(self._circles):
            if circle is None:
                if not all_static:
                    out.append(i)
                    continue
                circle = _circle(self.planning[i].ellipse, self._grow)
            cn, ce, r2 = circle
            wn, we = cn - north, ce - east
            if d2 > 0.0:
                s = min(max((wn * dn + we * de) / d2, 0.0), 1.0)
                wn, we = wn - s * dn, we - s * de
            if wn * wn + we * we <= r2:
                out.append(i)
        return out


def _circle(ob, grow: float) -> tuple[float, float, float]:
    """(north, east, r2) of the circle that bounds `ob` grown by `grow`, with the slack."""
    r = max(ob.a, ob.b) * grow
    return ob.north, ob.east, (r * (1.0 + _SLACK) + _SLACK) ** 2


class WatchIndex:
    """The hull obstacles that may pass the safety filter's watch test (`BarrierFilter.watch`)
    near an anchor position: lower = b (rho - 1) >= b (d / max(a, b) - 1) with d the centre
    distance, so an obstacle with d >= max(a, b) (1 + (base + L) / b) never passes for a lead
    of at most L, base being its threshold without the lead; kept while the vessel is within
    `radius_m` of the anchor and the lead within the bound."""

    def __init__(self, hull: list, barrier: BarrierFilter, radius_m: float = 2.0):
        self.hull = hull
        self.radius_m = radius_m
        rate, margin_m = barrier.rate, barrier.margin_m
        self.vector = len(hull) > VECTORISE_ABOVE and rate > 0.0
        self._anchor: tuple[float, float, float, list] | None = None
        self.rate = rate
        if not self.vector and rate > 0.0:
            # watch's own test, with what does not change kept
            self._terms = []
            for ob in hull:
                e = ob.inflated(margin_m)
                self._terms.append((ob, e.north, e.east, math.cos(e.orientation), math.sin(e.orientation),
                                    e.a, e.b, barrier.reach(e) + margin_m))
        if self.vector:
            es = [ob.inflated(margin_m) for ob in hull]
            base = np.array([barrier.reach(e) for e in es]) + margin_m
            amax = np.array([max(e.a, e.b) for e in es])
            b = np.array([e.b for e in es])
            with np.errstate(all="ignore"):
                self._k = amax * (1.0 + base / b)
                self._l = amax / b
            self._bad = ~np.isfinite(self._k) | ~np.isfinite(self._l) | (b <= 0.0)
            self._n = np.array([e.north for e in es])
            self._e = np.array([e.east for e in es])

    def candidates(self, north: float, east: float, lead: float) -> list:
        if not self.vector:
            return self._passing(north, east, lead)
        a = self._anchor
        if a is None or math.hypot(north - a[0], east - a[1]) > self.radius_m or lead > a[2]:
            bound = max(2.0 * lead, lead + 1.0)
            d = np.sqrt((self._n - north) ** 2 + (self._e - east) ** 2)
            with np.errstate(all="ignore"):
                keep = (d - self.radius_m) * (1.0 - _SLACK) - _SLACK < self._k + self._l * bound
            keep |= self._bad
            hull = self.hull
            self._anchor = (north, east, bound, [hull[i] for i in np.flatnonzero(keep).tolist()])
            a = self._anchor
        return a[3]

    def _passing(self, north: float, east: float, lead: float) -> list:
        """The hull obstacles that pass `BarrierFilter.watch`'s test (the same arithmetic)."""
        if self.rate <= 0.0:
            return self.hull
        out = []
        for ob, n, e, c, s, a, b, reach in self._terms:
            if distance_lower_bound(north - n, east - e, c, s, a, b) < reach + lead:
                out.append(ob)
        return out
