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
cached and reused while the group moves nearly rigidly (`EnclosureCache`, which the daemon's
obstacle tracks use too): translated by the members' mean displacement and grown by the
largest member deviation from that translation (centre offset, plus a * |rotation| and any
growth of the axes), which keeps the enclosure guaranteed. A group whose deviation exceeds
`tolerance_m` is enclosed anew.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Container, Hashable, NamedTuple

import numpy as np

from .components import DisjointSets
from .enclosing import enclose_ellipses, touching_groups
from .geometry import normalised
from .types import EllipseObstacle


class PlanningEllipse(NamedTuple):
    """An ellipse the planner circles: one inflated obstacle, or a merged group of them (a
    named tuple: the planner gets a list of them every step the obstacles move)."""

    ellipse: EllipseObstacle
    members: tuple[int, ...]          # ids of the obstacles it stands for


@dataclass
class _Cached:
    members: tuple[EllipseObstacle, ...]
    enclosure: EllipseObstacle
    # the last carried answer and the members it was carried to (`_moved` of them, kept)
    carried_to: tuple[EllipseObstacle, ...] | None = None
    carried: EllipseObstacle | None = None


class EnclosureCache:
    """Enclosing ellipses of groups of ellipses, by a caller's key, carried along while a
    group moves nearly rigidly.

    `enclosure(key, members)` holds every member entirely (`enclose_ellipses`' guarantee; the
    carrying keeps it: the cached enclosure is translated by the members' mean displacement
    since it was computed and each semi-axis grown by the largest member deviation from that
    translation, `_moved`). It may thus be up to `tolerance_m` larger, per semi-axis, than the
    enclosure it was carried from; past that deviation the group is enclosed anew
    (`enclose_ellipses(members, samples, tol)`, counted in `computed`). The velocity is the
    members' mean, the turn rate zero, the id the cached enclosure's.
    """

    def __init__(self, tolerance_m: float = 0.02, samples: int = 48, tol: float = 1e-3):
        self.tolerance_m = tolerance_m
        self.samples, self.tol = samples, tol
        self._cache: dict[Hashable, _Cached] = {}
        self.computed = 0

    def enclosure(self, key: Hashable, members: tuple[EllipseObstacle, ...]) -> EllipseObstacle:
        """An ellipse holding every one of `members` (the same members, in the same order,
        as the last call with this key, or the key is enclosed anew when they moved too far)."""
        c = self._cache.get(key)
        if c is not None and len(c.members) == len(members):
            if c.carried is not None and c.carried_to == members:
                return c.carried                    # what `_moved` gives again
            grown, grow = _moved(c, members)
            if grow <= self.tolerance_m:
                c.carried_to, c.carried = members, grown
                return grown
        enc = enclose_ellipses(list(members), self.samples, self.tol)
        self._cache[key] = _Cached(members, enc)
        self.computed += 1
        return enc

    def keep(self, live: Container) -> None:
        """Forget every key not in `live`."""
        for key in [k for k in self._cache if k not in live]:
            del self._cache[key]


class Merger:
    def __init__(self, gap_m: float = 0.0, tolerance_m: float = 0.02, samples: int = 24, tol: float = 1e-2):
        self.gap_m = gap_m
        self._enclosures = EnclosureCache(tolerance_m, samples, tol)
        # speed only (the answers are those of a full computation): the groups of the last
        # inflated list with touching_groups' pair cache and clearances, each split group's
        # touching pairs, and the last answer with the vessel-inside tests it depended on (`_Trace`)
        self._groups_of: list[EllipseObstacle] | None = None
        self._groups: list[list[int]] = []
        self._pairs: dict = {}
        self._clearances: dict = {}
        self._touching: dict = {}
        self._touching_used: dict = {}
        self._trace: list | None = None
        self._last: tuple | None = None

    def plan(self, inflated: list[EllipseObstacle], north: float, east: float,
             target_north: float, target_east: float) -> list[PlanningEllipse]:
        """Planning ellipses for `inflated` (already inflated), in a deterministic order. A
        group is not merged while its enclosing ellipse holds the vessel or the target (but
        none of its members does the target: the way to it lies between them). The list is
        the caller's to read, not to change (the same list comes back while nothing changed)."""
        last = self._last
        if last is not None and last[1] == target_north and last[2] == target_east \
                and (last[0] is inflated or last[0] == inflated) and last[3].holds(north, east):
            return last[4]
        if self._groups_of is None or not (self._groups_of is inflated or self._groups_of == inflated):
            self._groups = touching_groups(inflated, 0.5 * self.gap_m, self._pairs, self._clearances)
            self._groups_of = inflated
        computed, self._trace = self.enclosures_computed, []
        self._touching_used = {}
        out = self._plan(self._groups, inflated, north, east, target_north, target_east)
        self._touching = self._touching_used
        # the same inputs with every vessel-inside test answered alike give this answer again,
        # unless an enclosure was computed anew (the next call carries it along: `_moved`)
        self._last = (inflated, target_north, target_east, _Trace(self._trace), out) \
            if self.enclosures_computed == computed else None
        self._trace = None
        return out

    def _plan(self, groups, inflated, north, east, target_north, target_east) -> list[PlanningEllipse]:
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
            if not self._holds(enc, members, north, east, target_north, target_east):
                out.append(PlanningEllipse(enc, key))
                continue
            for part in self._split(members, north, east, target_north, target_east, live):
                if len(part) == 1:
                    out.append(PlanningEllipse(part[0], (part[0].id,)))
                    continue
                pkey = tuple(o.id for o in part)
                live.add(pkey)
                penc = self._enclosure(pkey, part)
                if self._holds(penc, part, north, east, target_north, target_east):
                    out.extend(PlanningEllipse(o, (o.id,)) for o in part)
                else:
                    out.append(PlanningEllipse(penc, pkey))
        self._enclosures.keep(live)
        return out

    def _split(self, members: tuple[EllipseObstacle, ...], north: float, east: float,
               target_north: float, target_east: float, live: set) -> list[tuple[EllipseObstacle, ...]]:
        """Parts of a group that may be merged: components of the touching pairs whose pair
        enclosure holds neither the vessel nor the target, in id order."""
        n = len(members)
        sets = DisjointSets(n)
        pairs = self._touching.get(members)
        if pairs is None:
            pairs = [(i, j) for i in range(n) for j in range(i + 1, n)
                     if len(touching_groups([members[i], members[j]], 0.5 * self.gap_m)) == 1]
        self._touching_used[members] = pairs
        for i, j in pairs:
            pair = (members[i], members[j])
            key = (pair[0].id, pair[1].id)
            live.add(key)
            if not self._holds(self._enclosure(key, pair), pair, north, east, target_north, target_east):
                sets.union(i, j)
        parts = [tuple(members[i] for i in group) for group in sets.groups()]
        return sorted(parts, key=lambda p: p[0].id)

    def _holds(self, enc: EllipseObstacle, members, north: float, east: float, tn: float, te: float) -> bool:
        """`_holds`, noting the vessel-inside test for `_Trace`."""
        inside = _inside(enc, north, east)
        assert self._trace is not None                 # set by `plan` around `_plan`
        self._trace.append((enc, inside))
        return inside or (_inside(enc, tn, te) and not any(_inside(o, tn, te) for o in members))

    @property
    def enclosures_computed(self) -> int:
        return self._enclosures.computed

    def _enclosure(self, key: tuple[int, ...], members: tuple[EllipseObstacle, ...]) -> EllipseObstacle:
        return self._enclosures.enclosure(key, members)


class _Trace:
    """The vessel-inside tests one `Merger.plan` made, (enclosure, answer) in order: `holds`
    is True when a vessel at (north, east) gets every answer alike (the same arithmetic as
    `_inside`, elementwise; numpy for many)."""

    def __init__(self, tests: list):
        self.tests = tests
        if len(tests) > 8:
            obs = [t[0] for t in tests]
            self.north = np.array([o.north for o in obs])
            self.east = np.array([o.east for o in obs])
            self.cos = np.array([math.cos(o.orientation) for o in obs])
            self.sin = np.array([math.sin(o.orientation) for o in obs])
            self.msin = -self.sin
            self.a = np.array([o.a for o in obs])
            self.b = np.array([o.b for o in obs])
            self.expected = np.array([t[1] for t in tests], dtype=bool)

    def holds(self, north: float, east: float) -> bool:
        if len(self.tests) <= 8:
            return all(_inside(enc, north, east) == inside for enc, inside in self.tests)
        x1, x2 = north - self.north, east - self.east
        u = (self.cos * x1 + self.sin * x2) / self.a
        v = (self.msin * x1 + self.cos * x2) / self.b
        with np.errstate(all="ignore"):
            return bool(np.array_equal(u * u + v * v <= 1.0, self.expected))


def _moved(c: _Cached, now: tuple[EllipseObstacle, ...]) -> tuple[EllipseObstacle, float]:
    """(cached enclosure carried along with the members, the growth that took)."""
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
