"""Obstacle tracks for the daemon: stable ids, rate estimation, expiry and merging.

Every obstacle source (the project dialect's USV_ELLIPSE_OBSTACLE, AIS_VESSEL, chart
obstacles, range-sensor clusters) reports ellipses (paper Eq. 9). `ObstacleTracks` keeps one
track per reported obstacle, estimates the velocity and turn rate the report does not carry,
extrapolates to the query time and encloses touching obstacles in one ellipse (Section 2.3).
Pure: no I/O, no clocks, no logging handlers; time is the caller's (vehicle time, seconds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Hashable, Iterable, Optional

import numpy as np

from usv_companion.core.association import ROUND_AXIS_RATIO, greedy_gated_match, too_round_to_orient
from usv_companion.core.geometry import signed_distance
from usv_companion.core.model import wrap_angle
from usv_companion.core.types import EllipseObstacle

#: Id ranges for tracks whose source has no usable id: [start, end).
UNKEYED_IDS = (20000, 30000)
AIS_IDS = (30000, 40000)
CONFLICT_IDS = (40000, 50000)


# --- minimum-volume enclosing ellipse ------------------------------------------------------
def enclosing_ellipse(points: np.ndarray, tol: float = 1e-3,
                      max_iter: int = 5000) -> tuple[float, float, float, float, float]:
    """(north, east, a, b, orientation) of an ellipse enclosing every point, a >= b >= 0.

    Khachiyan's minimum-volume enclosing ellipse with Todd-Yildirim away steps, run to a
    relative tolerance `tol` (area within about (1 + tol) of the optimum), then scaled about its
    centre so that every point satisfies level <= 0 exactly (the iteration alone only
    guarantees level <= tol). One point gives a = b = 0; collinear points a segment (b = 0).
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) == 0:
        raise ValueError("no points")
    if not np.all(np.isfinite(p)):
        raise ValueError("non-finite point")
    mean = p.mean(axis=0)
    q = p - mean
    scale = float(np.max(np.abs(q)))
    if scale == 0.0:
        return float(mean[0]), float(mean[1]), 0.0, 0.0, 0.0
    q = q / scale                                          # conditioning: unit-size cloud
    _, sv, vt = np.linalg.svd(q, full_matrices=False)
    if sv[1] <= 1e-9 * sv[0]:
        return _segment(mean, q, vt[0], scale)
    c, shape = _khachiyan(q, tol, max_iter)
    d = q - c
    worst = float(np.max(np.einsum("ij,jk,ik->i", d, shape, d)))
    if worst > 1.0:
        shape = shape / worst                              # guaranteed enclosure
    evals, evecs = np.linalg.eigh(shape)                   # ascending: major axis first
    a = scale / math.sqrt(evals[0])
    b = scale / math.sqrt(evals[1])
    major = evecs[:, 0]
    centre = mean + scale * c
    return float(centre[0]), float(centre[1]), float(a), float(b), _axis_angle(major[0], major[1])


def _segment(mean: np.ndarray, q: np.ndarray, direction: np.ndarray,
             scale: float) -> tuple[float, float, float, float, float]:
    """Degenerate MVEE of collinear points: the segment between the extreme projections."""
    s = q @ direction
    lo, hi = float(s.min()), float(s.max())
    centre = mean + scale * direction * 0.5 * (lo + hi)
    return (float(centre[0]), float(centre[1]), 0.5 * (hi - lo) * scale, 0.0,
            _axis_angle(direction[0], direction[1]))


def _khachiyan(q: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, np.ndarray]:
    """Centre c and shape matrix E, (x - c)^T E (x - c) <= 1 + O(tol), of the MVEE of q (n x 2)."""
    n, dim = q.shape
    lifted = np.hstack([q, np.ones((n, 1))])               # points lifted to (x, 1)
    u = _initial_weights(q)
    m = dim + 1.0
    for _ in range(max_iter):
        v = (lifted * u[:, None]).T @ lifted
        g = np.einsum("ij,jk,ik->i", lifted, np.linalg.inv(v), lifted)
        j = int(np.argmax(g))
        held = np.flatnonzero(u > 0.0)
        k = int(held[np.argmin(g[held])])
        up, down = g[j] / m - 1.0, 1.0 - g[k] / m
        if max(up, down) <= tol:
            break
        if up >= down:                                     # Khachiyan step toward point j
            step = (g[j] - m) / (m * (g[j] - 1.0))
            u *= 1.0 - step
            u[j] += step
        else:                                              # away step: shed weight from k
            cap = u[k] / (1.0 - u[k]) if u[k] < 1.0 else math.inf
            step = (m - g[k]) / (m * (g[k] - 1.0)) if g[k] > 1.0 else math.inf
            step = min(step, cap)
            u *= 1.0 + step
            u[k] -= step
            u[k] = max(u[k], 0.0)
    c = u @ q
    cov = (q * u[:, None]).T @ q - np.outer(c, c)
    return c, np.linalg.inv(cov) / dim


def _initial_weights(q: np.ndarray) -> np.ndarray:
    """Weights on the extreme points along four directions (a Kumar-Yildirim style start).

    Starting from a few extreme points instead of uniform weights saves most of the
    iterations; uniform weights remain the fallback when those points are collinear.
    """
    n = len(q)
    idx = set()
    for direction in ((1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, -1.0)):
        s = q @ np.array(direction)
        idx.update((int(np.argmax(s)), int(np.argmin(s))))
    chosen = q[sorted(idx)]
    spread = np.linalg.svd(chosen - chosen.mean(axis=0), compute_uv=False)
    if len(chosen) < 3 or spread[1] <= 1e-6 * spread[0]:
        return np.full(n, 1.0 / n)
    u = np.zeros(n)
    u[sorted(idx)] = 1.0 / len(idx)
    return u


def _axis_angle(n: float, e: float) -> float:
    """Angle of an axis direction from north toward east, in (-pi/2, pi/2]."""
    return _wrap_half(math.atan2(e, n))


def _wrap_half(x: float) -> float:
    """Angle modulo pi into (-pi/2, pi/2] (an ellipse is symmetric under a half turn)."""
    return -0.5 * wrap_angle(-2.0 * x)


# --- ellipse-ellipse relations ---------------------------------------------------------------
def _frame(ob: EllipseObstacle) -> tuple[np.ndarray, np.ndarray]:
    """Centre and matrix L of the ellipse {centre + L w : |w| <= 1}."""
    c, s = math.cos(ob.orientation), math.sin(ob.orientation)
    return np.array([ob.north, ob.east]), np.array([[c * ob.a, -s * ob.b], [s * ob.a, c * ob.b]])


def _in_unit_frame(ob: EllipseObstacle, ref: EllipseObstacle) -> tuple[np.ndarray, np.ndarray]:
    """`ob` as {c + M w : |w| <= 1} in coordinates where `ref` is the unit disk."""
    c_ob, l_ob = _frame(ob)
    c_ref, l_ref = _frame(ref)
    inv = np.linalg.inv(l_ref)
    return inv @ (c_ob - c_ref), inv @ l_ob


def overlaps(e1: EllipseObstacle, e2: EllipseObstacle, margin: float = 0.0) -> bool:
    """True when the two ellipses, each grown by `margin`, intersect or touch (exact).

    An affine map takes `e2` to the unit disk and `e1` to another ellipse; they meet iff that
    ellipse comes within distance 1 of the origin (or contains it), which the exact
    point-to-ellipse distance of `core.geometry.signed_distance` decides.
    """
    e1, e2 = e1.inflated(margin), e2.inflated(margin)
    c, m = _in_unit_frame(e1, e2)
    u, s, _ = np.linalg.svd(m)
    image = EllipseObstacle(0, float(c[0]), float(c[1]), float(s[0]), max(float(s[1]), 1e-12),
                            math.atan2(u[1, 0], u[0, 0]))
    return signed_distance(image, 0.0, 0.0) <= 1.0 + 1e-9


def _reach(ob: EllipseObstacle, ref: EllipseObstacle, samples: int = 360) -> float:
    """Upper bound on max level-radius of `ob` in `ref`'s unit frame (<= 1: ob inside ref).

    The boundary point c + M w(theta) moves at most |M|_2 per radian, so the true maximum
    exceeds the sampled one by at most |M|_2 * pi / samples.
    """
    c, m = _in_unit_frame(ob, ref)
    th = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    pts = c[:, None] + m @ np.vstack([np.cos(th), np.sin(th)])
    return float(np.max(np.hypot(pts[0], pts[1]))) + float(np.linalg.norm(m, 2)) * math.pi / samples


def boundary_points(ob: EllipseObstacle, samples: int = 48) -> np.ndarray:
    """`samples` points (n x 2, north/east) evenly spaced in parameter on the boundary."""
    c, m = _frame(ob)
    th = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    return (c[:, None] + m @ np.vstack([np.cos(th), np.sin(th)])).T


def enclose_ellipses(members: list[EllipseObstacle], samples: int = 48) -> EllipseObstacle:
    """One ellipse containing every member entirely (Section 2.3), id = smallest member id.

    MVEE of densely sampled member boundaries, then scaled about its centre until a bound on
    each member's farthest point (`_reach`) is inside: enclosure is guaranteed, not sampled.
    Velocity is the members' mean; the turn rate is zero (a merged shape does not rotate
    rigidly).
    """
    if len(members) == 1:
        return members[0]
    pts = np.vstack([boundary_points(ob, samples) for ob in members])
    n, e, a, b, phi = enclosing_ellipse(pts)
    merged = EllipseObstacle(0, n, e, a, max(b, 1e-9 * a), phi)
    grow = max(1.0, max(_reach(ob, merged) for ob in members))
    return EllipseObstacle(min(ob.id for ob in members), n, e, a * grow, merged.b * grow, phi,
                           float(np.mean([ob.vn for ob in members])),
                           float(np.mean([ob.ve for ob in members])), 0.0)


def touching_groups(obs: list[EllipseObstacle], margin: float = 0.0) -> list[list[int]]:
    """Indices of `obs` grouped into connected components of the `overlaps` relation."""
    parent = list(range(len(obs)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(obs)):
        for j in range(i + 1, len(obs)):
            if root(i) != root(j) and overlaps(obs[i], obs[j], margin):
                parent[root(j)] = root(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(obs)):
        groups.setdefault(root(i), []).append(i)
    return list(groups.values())


# --- rate estimation -------------------------------------------------------------------------
@dataclass
class _AlphaBeta:
    """Alpha-beta filter on one coordinate, started with expanding-memory gains.

    The k-th update uses the larger of the least-squares line-fit gains
    alpha_k = 2(2k-1)/(k(k+1)), beta_k = 6/(k(k+1)) and the steady-state (alpha, beta), so the
    second report already gives the finite-difference rate and noise averages out while the
    track is young.
    """

    x: float
    v: float = 0.0
    k: int = 1

    def update(self, z: float, dt: float, alpha: float, beta: float, residual=None) -> None:
        self.x += self.v * dt
        r = z - self.x if residual is None else residual(z - self.x)
        self.k += 1
        k = self.k
        ga = max(alpha, 2.0 * (2 * k - 1) / (k * (k + 1)))
        gb = max(beta, 6.0 / (k * (k + 1)))
        self.x += ga * r
        self.v += gb * r / dt

    def reset(self, x: float, v: float) -> None:
        self.x, self.v, self.k = x, v, 1


@dataclass
class _Track:
    id: int
    source: str
    key: Hashable
    last: EllipseObstacle           # latest report, with the track id and current rates
    t: float
    north: _AlphaBeta
    east: _AlphaBeta
    phi: _AlphaBeta                 # orientation, unwrapped modulo pi


#: Below this axis ratio b/a an ellipse's orientation is trusted for turn-rate estimation.
ROUND_RATIO = ROUND_AXIS_RATIO


class ObstacleTracks:
    """Tracks of reported obstacle ellipses: ids, rates, expiry and merging (Section 2.3).

    Each track's shape and position are its latest report (what was seen encloses the
    obstacle); the filters only supply the velocity and turn rate a report does not carry.
    `counters` counts created, updated, expired, removed, merged (merged ellipses emitted by
    `active`, cumulative), stale (out-of-order reports dropped) and id_conflicts.
    """

    def __init__(self, expire_after_s: float = 3.0, gate_m: float = 1.0,
                 merge_margin_m: float = 0.0, estimate_rates: bool = True,
                 alpha: float = 0.3, beta: Optional[float] = None,
                 allocated_sources: Iterable[str] = ("ais",)):
        if not (expire_after_s > 0.0 and gate_m >= 0.0 and merge_margin_m >= 0.0):
            raise ValueError("expire_after_s must be > 0, gate_m and merge_margin_m >= 0")
        if not 0.0 < alpha <= 1.0:
            raise ValueError("alpha must be in (0, 1]")
        self.expire_after_s, self.gate_m = expire_after_s, gate_m
        self.merge_margin_m, self.estimate_rates = merge_margin_m, estimate_rates
        self.alpha = alpha
        self.beta = alpha * alpha / (2.0 - alpha) if beta is None else beta   # critically damped
        self.allocated_sources = frozenset(allocated_sources)
        self._tracks: dict[tuple[str, Hashable], _Track] = {}
        self._next = {UNKEYED_IDS: UNKEYED_IDS[0], AIS_IDS: AIS_IDS[0], CONFLICT_IDS: CONFLICT_IDS[0]}
        self.counters = {"created": 0, "updated": 0, "expired": 0, "removed": 0, "merged": 0,
                         "stale": 0, "id_conflicts": 0}

    def __len__(self) -> int:
        return len(self._tracks)

    # --- reports -----------------------------------------------------------------------------
    def update(self, source: str, key: Hashable, ellipse: EllipseObstacle, t: float,
               has_velocity: bool, has_turn_rate: Optional[bool] = None) -> int:
        """Fold in a keyed report (dialect id, AIS MMSI, chart id); returns the track id.

        Dialect and chart tracks keep the sender's id (a fresh one from 40000 up if another
        live track holds it); sources in `allocated_sources` (AIS) get ids from 30000 up. When
        `has_velocity` (and `has_turn_rate`, default: same) is False, the rate is estimated.
        """
        self.expire(t)
        tr = self._tracks.get((source, key))
        if tr is None:
            if source in self.allocated_sources:
                tid = self._allocate(AIS_IDS)
            elif self._id_in_use(int(ellipse.id)):
                self.counters["id_conflicts"] += 1
                tid = self._allocate(CONFLICT_IDS)
            else:
                tid = int(ellipse.id)
            self._create(tid, source, key, ellipse, t)
            return tid
        self._fold(tr, ellipse, t, has_velocity, has_velocity if has_turn_rate is None else has_turn_rate)
        return tr.id

    def update_unkeyed(self, source: str, ellipses: list[EllipseObstacle], t: float) -> list[int]:
        """Fold in reports without ids (range-sensor clusters); returns their track ids.

        Greedy nearest-centre association within `gate_m` to this source's tracks, each
        predicted to `t`; unmatched reports start tracks with ids from 20000 up.
        """
        self.expire(t)
        tracks = [tr for tr in self._tracks.values() if tr.source == source]
        predicted = [(p.north, p.east) for p in (tr.last.at(t - tr.t) for tr in tracks)]
        matched = greedy_gated_match(predicted, [(ob.north, ob.east) for ob in ellipses], self.gate_m)
        ids: list[Optional[int]] = [None] * len(ellipses)
        for i, j in sorted(matched.items()):
            ids[i] = tracks[j].id
            self._fold(tracks[j], ellipses[i], t, False, False)
        for i, ob in enumerate(ellipses):
            if ids[i] is None:
                tid = self._allocate(UNKEYED_IDS)
                self._create(tid, source, tid, ob, t)
                ids[i] = tid
        return ids  # type: ignore[return-value]

    def remove(self, source: str, key: Hashable) -> bool:
        """Drop a track on the sender's word (e.g. USV_ELLIPSE_FLAGS_REMOVED)."""
        if self._tracks.pop((source, key), None) is None:
            return False
        self.counters["removed"] += 1
        return True

    def expire(self, t: float) -> int:
        """Drop tracks last reported more than `expire_after_s` before `t`; returns how many."""
        old = [k for k, tr in self._tracks.items() if t - tr.t > self.expire_after_s]
        for k in old:
            del self._tracks[k]
        self.counters["expired"] += len(old)
        return len(old)

    # --- output ------------------------------------------------------------------------------
    def extrapolated(self, t: float) -> list[EllipseObstacle]:
        """Live tracks extrapolated to `t` at constant velocity and turn rate, by id."""
        out = [tr.last.at(t - tr.t) for tr in self._tracks.values()
               if t - tr.t <= self.expire_after_s]
        return sorted(out, key=lambda ob: ob.id)

    def active(self, t: float) -> list[EllipseObstacle]:
        """The obstacles at time `t`: live tracks extrapolated to `t`, touching ones merged.

        Tracks whose ellipses, grown by `merge_margin_m`, overlap are enclosed transitively
        (connected components) by one ellipse that contains every member (Section 2.3: "When
        two or more obstacles collide or are in close contact to each other, they can be
        approximated as a single obstacle and enclosed by a larger ellipse"). It takes the
        smallest member id (stable while the group lasts), the members' mean velocity and zero
        turn rate. Sorted by id.
        """
        obs = self.extrapolated(t)
        out = []
        for group in touching_groups(obs, self.merge_margin_m):
            if len(group) == 1:
                out.append(obs[group[0]])
            else:
                out.append(enclose_ellipses([obs[i] for i in group]))
                self.counters["merged"] += 1
        return sorted(out, key=lambda ob: ob.id)

    # --- internals ---------------------------------------------------------------------------
    def _create(self, tid: int, source: str, key: Hashable, ob: EllipseObstacle, t: float) -> None:
        ob = ob._replace(id=tid)
        self._tracks[(source, key)] = _Track(
            tid, source, key, ob, t, _AlphaBeta(ob.north, ob.vn), _AlphaBeta(ob.east, ob.ve),
            _AlphaBeta(ob.orientation, ob.turn_rate))
        self.counters["created"] += 1

    def _fold(self, tr: _Track, ob: EllipseObstacle, t: float, has_velocity: bool,
              has_turn_rate: bool) -> None:
        dt = t - tr.t
        if dt < 0.0:
            self.counters["stale"] += 1
            return
        vn, ve, w = ob.vn, ob.ve, ob.turn_rate
        if self.estimate_rates and not has_velocity:
            vn, ve = self._filter_position(tr, ob, dt)
        else:
            tr.north.reset(ob.north, vn)
            tr.east.reset(ob.east, ve)
        if self.estimate_rates and not has_turn_rate:
            w = self._filter_orientation(tr, ob, dt)
        else:
            tr.phi.reset(ob.orientation, w)
        tr.last = EllipseObstacle(tr.id, ob.north, ob.east, ob.a, ob.b, ob.orientation, vn, ve, w)
        tr.t = t
        self.counters["updated"] += 1

    def _filter_position(self, tr: _Track, ob: EllipseObstacle, dt: float) -> tuple[float, float]:
        if dt == 0.0:                                   # same instant: nothing to learn a rate from
            return tr.north.v, tr.east.v
        tr.north.update(ob.north, dt, self.alpha, self.beta)
        tr.east.update(ob.east, dt, self.alpha, self.beta)
        return tr.north.v, tr.east.v

    def _filter_orientation(self, tr: _Track, ob: EllipseObstacle, dt: float) -> float:
        """Turn rate from the orientation, unwrapped modulo pi; zero for near-round shapes."""
        if too_round_to_orient(ob.a, ob.b, ROUND_RATIO):
            tr.phi.reset(ob.orientation, 0.0)
            return 0.0
        if dt == 0.0:
            return tr.phi.v
        tr.phi.update(ob.orientation, dt, self.alpha, self.beta, residual=_wrap_half)
        return tr.phi.v

    def _id_in_use(self, tid: int) -> bool:
        return any(tr.id == tid for tr in self._tracks.values())

    def _allocate(self, span: tuple[int, int]) -> int:
        """Next free id in [start, end), wrapping around and skipping live ids."""
        start, end = span
        for _ in range(end - start):
            tid = self._next[span]
            self._next[span] = tid + 1 if tid + 1 < end else start
            if not self._id_in_use(tid):
                return tid
        raise RuntimeError(f"no free track id in [{start}, {end})")
