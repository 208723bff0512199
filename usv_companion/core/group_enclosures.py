"""Enclosing ellipses of touching groups that move, kept current cheaply (paper Section 2.3).

"When two or more obstacles collide or are in close contact to each other, they can be
approximated as a single obstacle and enclosed by a larger ellipse." The daemon's obstacle
tracks enclose every touching group at every control step; the enclosure of a group whose
members move (a vessel under way alongside a moored row) must follow them, and a fresh
minimum-volume enclosure (`enclosing.enclose_ellipses`) costs milliseconds.

`GroupEnclosures` keeps, per group, the last enclosure it computed (the anchor) and answers
each step with one of, cheapest first:

* the anchor carried along: translated by the middle of the displacements since the anchor of
  the members that determine it (those on which the minimum-volume enclosure puts weight: they
  touch it) and grown so that it holds every point within the largest member deviation from
  that translation beyond the member's clearance inside the anchor (`carried_along`,
  `grown_axes`), while that growth is at most `tolerance_m` per semi-axis. A member well inside
  (a vessel passing between moored rows) moves freely until it would reach the boundary; the
  members that determine the enclosure must move together, so that the carried enclosure stays
  about as tight as a fresh one;
* else a new anchor, warm-started from the old one's Khachiyan weights
  (`enclosing.enclose_ellipses_warm`: a few iterations instead of some hundreds).

Either way the answer holds every member entirely: the computed enclosure by construction
(scaled until a bound on each member's farthest point is inside), the carried one because each
member lies within its deviation of the anchor's member moved by the translation, that member
grown by its clearance lay inside the anchor, and the grown axes hold the anchor grown by the
largest excess of deviation over clearance (Minkowski sum with a disk).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Container, Hashable, Optional, Sequence

import numpy as np

from .enclosing import WarmEnclosure, enclose_ellipses_warm
from .types import EllipseObstacle


@dataclass
class _Anchor:
    """A group's last computed enclosure, the members it was computed for and its weights;
    the last carried answer and the members it was carried to."""

    members: tuple[EllipseObstacle, ...]
    enclosure: EllipseObstacle
    weights: Optional[np.ndarray]
    clearances: tuple[float, ...]      # each member's, inside `enclosure`; 0 for those that determine it
    carried_to: Optional[tuple[EllipseObstacle, ...]] = None
    carried: Optional[EllipseObstacle] = None


class GroupEnclosures:
    """Enclosing ellipses of groups of ellipses, by a caller's key, carried along while each
    semi-axis grows by at most `tolerance_m` and computed anew (warm) past that.

    `enclosure(key, members)` holds every one of `members` entirely. A carried answer is at
    most `tolerance_m` larger per semi-axis than the anchor it was carried from; the anchor is
    a minimum-volume enclosure of the members' `samples` boundary samples to a relative
    tolerance `tol`, grown to a guarantee. Velocity: the members' mean; turn rate zero; id: the smallest member id.
    `computed` counts the enclosures computed, `warm` those of them started from an earlier
    one's weights.
    """

    def __init__(self, tolerance_m: float = 0.02, samples: int = 48, tol: float = 1e-3):
        if not tolerance_m >= 0.0:
            raise ValueError("tolerance_m must be >= 0")
        self.tolerance_m, self.samples, self.tol = tolerance_m, samples, tol
        self._anchors: dict[Hashable, _Anchor] = {}
        self.computed = 0
        self.warm = 0

    def enclosure(self, key: Hashable, members: tuple[EllipseObstacle, ...]) -> EllipseObstacle:
        """An ellipse holding every one of `members`: carried along from this key's anchor
        if that grows it by at most `tolerance_m`, else computed anew."""
        anchor = self._anchors.get(key)
        if anchor is None or len(anchor.members) != len(members):
            return self._compute(key, members, None)
        if anchor.carried_to == members:
            assert anchor.carried is not None
            return anchor.carried
        carried, growth = carried_along(anchor.members, anchor.enclosure, members, anchor.clearances)
        if growth <= self.tolerance_m:
            anchor.carried_to, anchor.carried = members, carried
            return carried
        self.warm += anchor.weights is not None
        return self._compute(key, members, anchor.weights)

    def keep(self, live: Container) -> None:
        """Forget every key not in `live`."""
        for key in [k for k in self._anchors if k not in live]:
            del self._anchors[key]

    def _compute(self, key: Hashable, members: tuple[EllipseObstacle, ...],
                 start: Optional[np.ndarray]) -> EllipseObstacle:
        """A new anchor for `key` (warm from `start` if given), and its enclosure."""
        fit = enclose_ellipses_warm(members, self.samples, self.tol, start)
        clearances = member_clearances(fit, len(members))
        self._anchors[key] = _Anchor(members, fit.ellipse, fit.weights, clearances, members, fit.ellipse)
        self.computed += 1
        return fit.ellipse


def member_clearances(fit: WarmEnclosure, count: int) -> tuple[float, ...]:
    """How far (m) each of the `count` members lies inside `fit.ellipse` at least; 0 for the
    members with Khachiyan weight (they touch it and determine it), and for every member when
    the fit has no weights.

    A member whose farthest level-radius is at most r in the enclosure lies in the enclosure
    shrunk by r about its centre, whose boundary is at least (1 - r) b from the enclosure's."""
    if fit.weights is None or fit.reaches is None:
        return (0.0,) * count
    weighted = fit.weights.reshape(count, -1).sum(axis=1) > 0.0
    b = min(fit.ellipse.a, fit.ellipse.b)
    return tuple(0.0 if w else max(0.0, (1.0 - float(r)) * b) for w, r in zip(weighted, fit.reaches))


def carried_along(old: tuple[EllipseObstacle, ...], enclosure: EllipseObstacle,
                  now: tuple[EllipseObstacle, ...],
                  clearances: tuple[float, ...]) -> tuple[EllipseObstacle, float]:
    """(`enclosure` of the members `old` carried to the same members `now`, the largest
    growth of a semi-axis that took); `clearances`: how far each old member lay inside it.

    Translated by the middle of the displacements of the members without clearance (those
    that determine the enclosure; `middle_displacement`), grown to hold the Minkowski sum of
    the translated enclosure with a disk of the largest excess of a member's deviation from
    that translation (`deviation`) over its clearance (`grown_axes`): every member now lies
    within its deviation of its old self translated, and that old self grown by its clearance
    lay inside the enclosure. The velocity is the members' mean, the turn rate zero, the id
    the enclosure's.
    """
    tight = [i for i, c in enumerate(clearances) if c == 0.0] or list(range(len(now)))
    shift_n, shift_e = middle_displacement([old[i] for i in tight], [now[i] for i in tight])
    reach = max(deviation(o, n, shift_n, shift_e) - c for o, n, c in zip(old, now, clearances))
    a, b = grown_axes(enclosure.a, enclosure.b, reach)
    count = len(now)
    carried = EllipseObstacle(enclosure.id, enclosure.north + shift_n, enclosure.east + shift_e, a, b,
                              enclosure.orientation, sum(o.vn for o in now) / count,
                              sum(o.ve for o in now) / count, 0.0)
    return carried, max(a - enclosure.a, b - enclosure.b)


def middle_displacement(old: Sequence[EllipseObstacle], now: Sequence[EllipseObstacle]) -> tuple[float, float]:
    """Centre of the bounding box of the members' centre displacements (north, east): the
    translation that about halves the largest deviation of a group one member of which moves
    (the mean would leave it nearly whole)."""
    dn = [n.north - o.north for o, n in zip(old, now)]
    de = [n.east - o.east for o, n in zip(old, now)]
    return 0.5 * (min(dn) + max(dn)), 0.5 * (min(de) + max(de))


def deviation(old: EllipseObstacle, now: EllipseObstacle, shift_n: float, shift_e: float) -> float:
    """Bound on how far any point of `now` lies from `old` translated by (shift_n, shift_e).

    A point c' + R(phi') S' w of `now` is within max(a' - a, b' - b, 0) of c' + R(phi') S w0
    for some w0 in the unit disk (the grown axes' ellipse lies in the old one grown by that
    much), which is within |phi' - phi| max(a, b) (modulo a half turn: an ellipse is
    symmetric) of c' + R(phi) S w0, which is |c' - c - shift| from a point of the old
    ellipse translated.
    """
    offset = math.hypot(now.north - old.north - shift_n, now.east - old.east - shift_e)
    turn = abs(math.remainder(now.orientation - old.orientation, math.pi))
    growth = max(now.a - old.a, now.b - old.b, 0.0)
    return offset + turn * max(old.a, old.b) + growth


def grown_axes(a: float, b: float, reach: float) -> tuple[float, float]:
    """Semi-axes (A, B) of an ellipse, same centre and orientation as the ellipse (a, b),
    that holds every point within `reach` of that ellipse (its Minkowski sum with a disk).

    Not (a + reach, b + reach): where the normal is oblique to a slender ellipse that one
    misses the sum by much of `reach` (40 % of it for semi-axes 2 and 0.2 with a reach of 0.05). By support functions, h(theta) =
    sqrt(a^2 cos^2 + b^2 sin^2) for (a, b) and h + reach for the sum; Young's inequality
    (h + r)^2 <= (1 + e) h^2 + (1 + 1/e) r^2 for any e > 0 gives A^2 = (1 + e) a^2 + (1 + 1/e) r^2
    and B^2 likewise, with e = r / sqrt(a b) (each axis grows by about
    r (sqrt(a/b) + sqrt(b/a)) / 2; e = r / max(a, b, r) for an ellipse without area).
    """
    if not reach > 0.0:
        return a, b
    e = reach / (math.sqrt(a * b) if a * b > 0.0 else max(a, b, reach))
    extra = (1.0 + 1.0 / e) * reach * reach
    return math.sqrt((1.0 + e) * a * a + extra), math.sqrt((1.0 + e) * b * b + extra)
