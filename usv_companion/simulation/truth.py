"""Ground truth of a SITL run: trajectory, collisions, clearances, catch time, counters.

Collisions are hull-versus-ellipse: the hull rectangle (length x beam from the vessel file)
against the uninflated ellipse, tested exactly (in the ellipse's normalised frame the ellipse is
the unit disc and the rectangle a parallelogram; they meet iff the parallelogram comes within 1
of the origin). Clearance is the signed distance from the vessel centre to the ellipse boundary.
Nothing here reads a clock other than simulated time, so two lockstep runs write equal files.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Optional

from ..core.geometry import signed_distance
from ..core.types import EllipseObstacle

COLUMNS = ("t", "north", "east", "yaw", "vx", "vy", "omega", "port_n", "starboard_n")


def _seg_dist2(px, py, qx, qy) -> float:
    """Squared distance from the origin to the segment p-q."""
    dx, dy = qx - px, qy - py
    L = dx * dx + dy * dy
    s = 0.0 if L == 0.0 else max(0.0, min(1.0, -(px * dx + py * dy) / L))
    x, y = px + s * dx, py + s * dy
    return x * x + y * y


def hull_hits_ellipse(ob: EllipseObstacle, north: float, east: float, yaw: float,
                      length: float, beam: float) -> bool:
    """True if the hull rectangle centred at (north, east) with heading yaw meets the ellipse."""
    c, s = math.cos(yaw), math.sin(yaw)
    co, so = math.cos(ob.orientation), math.sin(ob.orientation)
    hl, hb = length / 2.0, beam / 2.0
    pts = []
    for bx, by in ((hl, hb), (-hl, hb), (-hl, -hb), (hl, -hb)):
        x1 = north + bx * c - by * s - ob.north
        x2 = east + bx * s + by * c - ob.east
        pts.append(((co * x1 + so * x2) / ob.a, (-so * x1 + co * x2) / ob.b))
    inside = True
    sign = 0.0
    for i in range(4):
        (px, py), (qx, qy) = pts[i], pts[(i + 1) % 4]
        cross = px * qy - py * qx              # origin side of edge i
        if cross != 0.0:
            if sign == 0.0:
                sign = math.copysign(1.0, cross)
            elif math.copysign(1.0, cross) != sign:
                inside = False
    if inside:
        return True
    return min(_seg_dist2(*pts[i], *pts[(i + 1) % 4]) for i in range(4)) <= 1.0


def hull_corners(north: float, east: float, yaw: float, length: float, beam: float):
    """The hull rectangle's corners (bow starboard, bow port, stern port, stern starboard)."""
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hb = length / 2.0, beam / 2.0
    return [(north + bx * c - by * s, east + bx * s + by * c)
            for bx, by in ((hl, hb), (hl, -hb), (-hl, -hb), (-hl, hb))]


_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def hull_clearance(ob: EllipseObstacle, north: float, east: float, yaw: float,
                   length: float, beam: float, iterations: int = 24,
                   skip_above: float = math.inf) -> float:
    """Distance (m) from the hull rectangle's outline to the ellipse boundary (negative where
    an outline point is inside). Outside a convex set the distance is convex along a segment,
    so a golden-section search per edge finds its minimum.

    `skip_above`: a caller that only needs min(skip_above, clearance) may pass its current
    minimum; an edge whose distance provably cannot come below it (nor below the edges searched
    before it) is then not searched (`_edge_lower_bound`). The value returned is the same
    whenever it is below `skip_above`; otherwise it is only known to be at least that."""
    pts = hull_corners(north, east, yaw, length, beam)
    best = math.inf
    for (n0, e0), (n1, e1) in zip(pts, pts[1:] + pts[:1]):
        if skip_above != math.inf and _edge_lower_bound(ob, n0, e0, n1, e1) >= min(best, skip_above):
            continue
        best = min(best, _edge_clearance(ob, n0, e0, n1, e1, iterations))
    return best


def _edge_clearance(ob: EllipseObstacle, n0: float, e0: float, n1: float, e1: float,
                    iterations: int) -> float:
    """Golden-section minimum of the signed distance along the edge p0-p1 (and at p0)."""
    def d(u):
        return signed_distance(ob, n0 + u * (n1 - n0), e0 + u * (e1 - e0))
    lo, hi = 0.0, 1.0
    x1, x2 = hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo)
    f1, f2 = d(x1), d(x2)
    for _ in range(iterations):
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - _GOLDEN * (hi - lo)
            f1 = d(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + _GOLDEN * (hi - lo)
            f2 = d(x2)
    return min(f1, f2, d(0.0))


#: pieces of an edge for its lower bound: at most this many ...
_BOUND_PIECES = 4
#: ... and the bound's slack (m, per metre of semi-axis): far above the signed distance's
#: rounding (and its 1e-9 b snap to the major axis), so a skipped edge's searched minimum
#: could not have been below the bound
_BOUND_SLACK = 1e-6


def _edge_lower_bound(ob: EllipseObstacle, n0: float, e0: float, n1: float, e1: float) -> float:
    """A value no greater than any signed distance `_edge_clearance` can find on the edge.

    The signed distance is 1-Lipschitz, so on a piece of the edge it is at least its value at
    the piece's midpoint less half the piece's length; the edge is cut into pieces about as
    long as a quarter of it, and the bound less a slack for rounding."""
    dn, de = n1 - n0, e1 - e0
    half = math.hypot(dn, de) / (2.0 * _BOUND_PIECES)
    bound = min(signed_distance(ob, n0 + (k + 0.5) / _BOUND_PIECES * dn, e0 + (k + 0.5) / _BOUND_PIECES * de)
                for k in range(_BOUND_PIECES))
    return bound - half - _BOUND_SLACK * (1.0 + ob.a + ob.b)


class TruthRecorder:
    """Accumulates ground truth as the world advances; `write(path)` dumps JSON atomically."""

    def __init__(self, scenario_name: str, seed: int, obstacles: tuple[EllipseObstacle, ...],
                 length_m: float, beam_m: float, catch_radius_m: float, decimation_s: float):
        self.meta = {"scenario": scenario_name, "seed": seed, "columns": list(COLUMNS)}
        self.length, self.beam = length_m, beam_m
        self.half_diag = math.hypot(length_m, beam_m) / 2.0
        self.catch_radius = catch_radius_m
        self.decim_us = int(round(decimation_s * 1e6))
        self.next_row_us = 0
        self.rows: list[list[float]] = []
        self.min_clear = {ob.id: (math.inf, None) for ob in obstacles}
        self._hull_contact: dict[int, Optional[dict]] = {ob.id: None for ob in obstacles}
        self._centre_inside: dict[int, bool] = {ob.id: False for ob in obstacles}
        self.collisions: list[dict] = []
        self.catch_time: Optional[float] = None
        self.peak_force = 0.0
        self.path_length = 0.0
        self._last_pos: Optional[tuple[float, float]] = None
        self.events: list[dict] = []
        self.counters: dict[str, int] = {}
        self.t = 0.0

    def observe(self, t_us: int, state: tuple, port_n: float, stbd_n: float,
                obstacles: tuple[EllipseObstacle, ...], target: tuple[float, float],
                clearance: bool = True):
        """Record one plant step. `obstacles` are the ellipses at time t; the exact clearance
        is evaluated only when `clearance` (once per control period)."""
        t = t_us * 1e-6
        self.t = t
        n, e, yaw = state[0], state[1], state[2]
        if self._last_pos is not None:
            self.path_length += math.hypot(n - self._last_pos[0], e - self._last_pos[1])
        self._last_pos = (n, e)
        self.peak_force = max(self.peak_force, abs(port_n), abs(stbd_n))
        for ob in obstacles:
            rough = math.hypot(n - ob.north, e - ob.east) - ob.a
            best, _ = self.min_clear[ob.id]
            near_hull = rough < self.half_diag
            if not near_hull and not (clearance and rough < best):
                if self._hull_contact[ob.id] is not None:
                    self._hull_contact[ob.id]["end_s"] = t
                    self._hull_contact[ob.id] = None
                continue
            if clearance and rough < best:
                d = signed_distance(ob, n, e)
                if d < best:
                    self.min_clear[ob.id] = (d, t)
                inside = d < 0.0
                if inside != self._centre_inside[ob.id]:
                    self._centre_inside[ob.id] = inside
                    if inside:
                        self.events.append({"t_s": t, "event": "centre_inside", "obstacle_id": ob.id})
            hit = near_hull and hull_hits_ellipse(ob, n, e, yaw, self.length, self.beam)
            contact = self._hull_contact[ob.id]
            if hit and contact is None:
                contact = {"obstacle_id": ob.id, "model": "hull", "start_s": t, "end_s": None}
                self._hull_contact[ob.id] = contact
                self.collisions.append(contact)
            elif not hit and contact is not None:
                contact["end_s"] = t
                self._hull_contact[ob.id] = None
        if self.catch_time is None and math.hypot(target[0] - n, target[1] - e) < self.catch_radius:
            self.catch_time = t
        if t_us >= self.next_row_us:
            self.next_row_us += self.decim_us
            self.rows.append([t, n, e, yaw, state[3], state[4], state[5], port_n, stbd_n])

    def event(self, t_us: int, kind: str, **info):
        self.events.append({"t_s": t_us * 1e-6, "event": kind, **info})

    def summary(self) -> dict:
        return {
            **self.meta,
            "sim_time_s": self.t,
            "collided": bool(self.collisions),
            "collided_with": sorted({c["obstacle_id"] for c in self.collisions}),
            "collisions": self.collisions,
            "min_clearance_m": {str(k): (None if math.isinf(v) else v) for k, (v, _) in self.min_clear.items()},
            "min_clearance_t_s": {str(k): t for k, (_, t) in self.min_clear.items()},
            "caught": self.catch_time is not None,
            "catch_time_s": self.catch_time,
            "peak_force_n": self.peak_force,
            "path_length_m": self.path_length,
            "counters": dict(sorted(self.counters.items())),
            "events": self.events,
        }

    def write(self, path: str | os.PathLike):
        """Write summary and trajectory as one JSON document (temp file + rename)."""
        doc = self.summary()
        doc["trajectory"] = self.rows
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(doc, separators=(",", ":")))
        os.replace(tmp, path)
