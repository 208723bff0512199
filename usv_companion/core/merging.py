"""Planning ellipses: touching inflated obstacles merged into one (paper Section 2.3).

"Touching" is within `gap_m` (the planner uses one hull length): a gap the vessel could only
thread between two cycles' barriers, bow-on and crawling, is planned as closed.

The planner inflates every ellipse by the hull margin and the clearance. Where two inflated
ellipses touch, the vessel cannot pass between them, yet each limit-cycle field sees only one
ellipse: the vessel is steered into the cusp between them. So each group of touching inflated
ellipses is planned around as one enclosing ellipse (the gap is closed), unless the vessel is
inside that enclosing ellipse already (then merging would push it through the members), or the
target is (it lies between the members). Such a group is split: touching pairs whose own
enclosing ellipse holds neither the vessel nor the target are joined (union-find), and each part
is merged if its enclosure is clear of both, else planned around member by member (the safety
filter keeps the vessel off each). A vessel that starts inside a ring of touching obstacles
thus still sees the pairs around it closed.

Enclosing ellipses are costly (`enclosing.enclose_ellipses`, a few ms), so each group's is
cached and reused while the group moves nearly rigidly: translated by the members' mean
displacement and grown by the largest member deviation from that translation (centre offset,
plus a * |rotation| and any growth of the axes), which keeps the enclosure guaranteed. A group
whose deviation exceeds `tolerance_m` is enclosed anew.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .enclosing import enclose_ellipses, touching_groups
from .geometry import normalised
from .types import EllipseObstacle


@dataclass(frozen=True)
class PlanningEllipse:
    """An ellipse the planner circles: one inflated obstacle, or a merged group of them."""

    ellipse: EllipseObstacle
    members: tuple[int, ...]          # ids of the obstacles it stands for


@dataclass
class _Cached:
    members: tuple[EllipseObstacle, ...]
    enclosure: EllipseObstacle


class Merger:
    def __init__(self, gap_m: float = 0.0, tolerance_m: float = 0.02, samples: int = 24, tol: float = 1e-2):
        self.gap_m = gap_m
        self.tolerance_m = tolerance_m
        self.samples, self.tol = samples, tol
        self._cache: dict[tuple[int, ...], _Cached] = {}
        self.enclosures_computed = 0

    def plan(self, inflated: list[EllipseObstacle], north: float, east: float,
             target_north: float, target_east: float) -> list[PlanningEllipse]:
        """Planning ellipses for `inflated` (already inflated), in a deterministic order. A
        group is not merged while its enclosing ellipse holds the vessel or the target (but
        none of its members does the target: the way to it lies between them)."""
        groups = touching_groups(inflated, 0.5 * self.gap_m)
        out: list[PlanningEllipse] = []
        live = set()
        for g in groups:
            if len(g) == 1:
                ob = inflated[g[0]]
                out.append(PlanningEllipse(ob, (ob.id,)))
                continue
            members = tuple(sorted((inflated[i] for i in g), key=lambda o: o.id))
            key = tuple(o.id for o in members)
            live.add(key)
            enc = self._enclosure(key, members)
            if not _holds(enc, members, north, east, target_north, target_east):
                out.append(PlanningEllipse(enc, key))
                continue
            for part in self._split(members, north, east, target_north, target_east, live):
                if len(part) == 1:
                    out.append(PlanningEllipse(part[0], (part[0].id,)))
                    continue
                pkey = tuple(o.id for o in part)
                live.add(pkey)
                penc = self._enclosure(pkey, part)
                if _holds(penc, part, north, east, target_north, target_east):
                    out.extend(PlanningEllipse(o, (o.id,)) for o in part)
                else:
                    out.append(PlanningEllipse(penc, pkey))
        for key in [k for k in self._cache if k not in live]:
            del self._cache[key]
        return out

    def _split(self, members: tuple[EllipseObstacle, ...], north: float, east: float,
               target_north: float, target_east: float, live: set) -> list[tuple[EllipseObstacle, ...]]:
        """Parts of a group that may be merged: components of the touching pairs whose pair
        enclosure holds neither the vessel nor the target, in id order."""
        n = len(members)
        parent = list(range(n))

        def root(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        for i in range(n):
            for j in range(i + 1, n):
                pair = (members[i], members[j])
                if len(touching_groups(list(pair), 0.5 * self.gap_m)) != 1:
                    continue
                key = (pair[0].id, pair[1].id)
                live.add(key)
                if not _holds(self._enclosure(key, pair), pair, north, east, target_north, target_east):
                    parent[root(j)] = root(i)
        parts: dict[int, list[EllipseObstacle]] = {}
        for i in range(n):
            parts.setdefault(root(i), []).append(members[i])
        return [tuple(p) for p in sorted(parts.values(), key=lambda p: p[0].id)]

    def _enclosure(self, key: tuple[int, ...], members: tuple[EllipseObstacle, ...]) -> EllipseObstacle:
        c = self._cache.get(key)
        if c is not None:
            grown = _moved(c, members)
            if grown is not None and grown[1] <= self.tolerance_m:
                return grown[0]
        enc = enclose_ellipses(list(members), self.samples, self.tol)
        self._cache[key] = _Cached(members, enc)
        self.enclosures_computed += 1
        return enc


def _moved(c: _Cached, now: tuple[EllipseObstacle, ...]):
    """(cached enclosure carried along with the members, the growth that took) or None."""
    n = len(now)
    dn = sum(b.north - a.north for a, b in zip(c.members, now)) / n
    de = sum(b.east - a.east for a, b in zip(c.members, now)) / n
    grow = 0.0
    for a, b in zip(c.members, now):
        turn = abs(math.remainder(b.orientation - a.orientation, math.pi))
        dev = (math.hypot(b.north - a.north - dn, b.east - a.east - de) + max(b.a, a.a) * turn
               + max(b.a - a.a, 0.0) + max(b.b - a.b, 0.0))
        grow = max(grow, dev)
    e = c.enclosure
    vn = sum(o.vn for o in now) / n
    ve = sum(o.ve for o in now) / n
    return EllipseObstacle(e.id, e.north + dn, e.east + de, e.a + grow, e.b + grow, e.orientation,
                           vn, ve, 0.0), grow


def _holds(enc: EllipseObstacle, members, north: float, east: float, tn: float, te: float) -> bool:
    """True when the enclosure may not stand for its members: it holds the vessel, or the
    target while no member does (a target inside a member cannot be reached anyway)."""
    return _inside(enc, north, east) or (_inside(enc, tn, te) and not any(_inside(o, tn, te) for o in members))


def _inside(ob: EllipseObstacle, north: float, east: float) -> bool:
    u, v = normalised(ob, north, east)
    return u * u + v * v <= 1.0
