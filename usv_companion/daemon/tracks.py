"""Obstacle tracks for the daemon: stable ids, rate estimation, expiry and merging.

Every obstacle source (the project dialect's USV_ELLIPSE_OBSTACLE, AIS_VESSEL, chart
obstacles, range-sensor clusters) reports ellipses (paper Eq. 9). `ObstacleTracks` keeps one
track per reported obstacle, estimates the velocity and turn rate the report does not carry,
extrapolates to the query time and encloses touching obstacles in one ellipse (Section 2.3).
Pure: no I/O, no clocks, no logging handlers; time is the caller's (vehicle time, seconds).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Hashable, Iterable, Optional


from usv_companion.core.association import greedy_gated_match, too_round_to_orient
from usv_companion.core.enclosing import TouchingGroups, wrap_half_turn
from usv_companion.core.group_enclosures import GroupEnclosures
from usv_companion.core.types import EllipseObstacle

#: A keyed report agrees with its track (see `reports_agree`) if it lies within
#: JUMP_M + JUMP_FRACTION * (larger semi-axis) + (track speed + SPEED_SLACK_MPS) * dt of the
#: track's prediction, its semi-axes within a factor SIZE_RATIO (plus SIZE_SLACK_M) of the
#: track's, and, where the report carries them, its velocity within VELOCITY_SLACK_MPS +
#: ACCEL_MPS2 * dt and its turn rate within TURN_RATE_SLACK + TURN_ACCEL * dt of the track's.
JUMP_M = 0.25
JUMP_FRACTION = 0.1
SPEED_SLACK_MPS = 2.0
SIZE_RATIO = 1.5
SIZE_SLACK_M = 0.2
VELOCITY_SLACK_MPS = 1.0
ACCEL_MPS2 = 5.0
TURN_RATE_SLACK = 0.5
TURN_ACCEL = 2.0

#: Id ranges for tracks whose source has no usable id: [start, end).
UNKEYED_IDS = (20000, 30000)
AIS_IDS = (30000, 40000)
CONFLICT_IDS = (40000, 50000)


#: the sort key of `ObstacleTracks.extrapolated` (an ellipse's id)
_track_id = operator.attrgetter("id")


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
    held: Optional[tuple[float, EllipseObstacle]] = None   # a report that disagreed, awaiting a second


def reports_agree(prev: EllipseObstacle, dt: float, new: EllipseObstacle, has_velocity: bool,
                  has_turn_rate: bool) -> bool:
    """Can `new` be the obstacle `prev` was, dt seconds on (thresholds above)? One report
    that cannot (a corrupted field that is still in range) is held, not folded in."""
    dt = abs(dt)
    speed = math.hypot(prev.vn, prev.ve)
    reach = JUMP_M + JUMP_FRACTION * max(prev.a, prev.b) + (speed + SPEED_SLACK_MPS) * dt
    if math.hypot(new.north - (prev.north + prev.vn * dt), new.east - (prev.east + prev.ve * dt)) > reach:
        return False
    for old_axis, new_axis in ((prev.a, new.a), (prev.b, new.b)):
        if not old_axis / SIZE_RATIO - SIZE_SLACK_M <= new_axis <= old_axis * SIZE_RATIO + SIZE_SLACK_M:
            return False
    if has_velocity and math.hypot(new.vn - prev.vn, new.ve - prev.ve) > VELOCITY_SLACK_MPS + ACCEL_MPS2 * dt:
        return False
    return not (has_turn_rate and abs(new.turn_rate - prev.turn_rate) > TURN_RATE_SLACK + TURN_ACCEL * dt)



class ObstacleTracks:
    """Tracks of reported obstacle ellipses: ids, rates, expiry and merging (Section 2.3).

    Each track's shape and position are its latest report (what was seen encloses the
    obstacle); the filters only supply the velocity and turn rate a report does not carry.
    `counters` counts created, updated, expired, removed, merged (merged ellipses emitted by
    `active`, cumulative), stale (out-of-order reports dropped), id_conflicts, held (reports
    that disagreed with their track) and jumps (held reports confirmed by the next).
    """

    def __init__(self, expire_after_s: float = 3.0, gate_m: float = 1.0,
                 merge_margin_m: float = 0.0, estimate_rates: bool = True,
                 alpha: float = 0.3, beta: Optional[float] = None,
                 allocated_sources: Iterable[str] = ("ais",), merge_tolerance_m: float = 0.02):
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
                         "stale": 0, "id_conflicts": 0, "held": 0, "jumps": 0}
        # `active`'s memory: its last answer, given again while the extrapolated tracks are
        # exactly equal (static or unchanged tracks); pair outcomes while the ellipses involved
        # are, or while the pair moved less than its clearance, and the groups of the unmoved
        # tracks (`TouchingGroups`); each group's enclosure, carried along or computed anew
        # warm (`GroupEnclosures`)
        self._groups = TouchingGroups(merge_margin_m)
        self._last_obs: Optional[list[EllipseObstacle]] = None
        self._last_out: list[EllipseObstacle] = []
        self._last_merged = 0
        self._enclosures = GroupEnclosures(merge_tolerance_m)

    def __len__(self) -> int:
        return len(self._tracks)

    # --- reports -----------------------------------------------------------------------------
    def update(self, source: str, key: Hashable, ellipse: EllipseObstacle, t: float,
               has_velocity: bool, has_turn_rate: Optional[bool] = None) -> Optional[int]:
        """Fold in a keyed report (dialect id, AIS MMSI, chart id); returns the track id, or
        None for a report held because it disagrees with its track (`reports_agree`).

        Dialect and chart tracks keep the sender's id (a fresh one from 40000 up if another
        live track holds it); sources in `allocated_sources` (AIS) get ids from 30000 up. When
        `has_velocity` (and `has_turn_rate`, default: same) is False, the rate is estimated.
        A held report is dropped if the next one agrees with the track, and taken (the
        obstacle did jump: a re-association, a new fix) if the next one agrees with it; the
        track keeps its last agreed state meanwhile. Counted as `held` and `jumps`.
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
        has_turn_rate = has_velocity if has_turn_rate is None else has_turn_rate
        if t >= tr.t and not reports_agree(tr.last, t - tr.t, ellipse, has_velocity, has_turn_rate):
            held = tr.held
            if held is None or not reports_agree(held[1], t - held[0], ellipse, has_velocity, has_turn_rate):
                tr.held = (t, ellipse)
                self.counters["held"] += 1
                return None
            self.counters["jumps"] += 1
            tr.north.reset(ellipse.north, ellipse.vn)
            tr.east.reset(ellipse.east, ellipse.ve)
            tr.phi.reset(ellipse.orientation, ellipse.turn_rate)
        tr.held = None
        self._fold(tr, ellipse, t, has_velocity, has_turn_rate)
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
        """Live tracks extrapolated to `t` at constant velocity and turn rate, by id.

        A track without velocity and turn rate (a moored boat) is its latest report itself:
        `at` would give an equal ellipse, and the same object lets the callers' comparisons
        with the last step's obstacles (`active`, `TouchingGroups`) stop at identity."""
        limit = self.expire_after_s
        out = [tr.last if (tr.last.vn == 0.0 and tr.last.ve == 0.0 and tr.last.turn_rate == 0.0)
               else tr.last.at(t - tr.t) for tr in self._tracks.values() if t - tr.t <= limit]
        out.sort(key=_track_id)
        return out

    def active(self, t: float) -> list[EllipseObstacle]:
        """The obstacles at time `t`: live tracks extrapolated to `t`, touching ones merged.

        Tracks whose ellipses, grown by `merge_margin_m`, overlap are enclosed transitively
        (connected components) by one ellipse that contains every member (Section 2.3: "When
        two or more obstacles collide or are in close contact to each other, they can be
        approximated as a single obstacle and enclosed by a larger ellipse"). It takes the
        smallest member id (stable while the group lasts), the members' mean velocity and zero
        turn rate. Sorted by id. The enclosure is carried along from the one last computed for
        its group while that grows each semi-axis by at most `merge_tolerance_m` (so it is
        about that much larger than a fresh one at most), else computed anew, warm-started
        from the last (`core.group_enclosures.GroupEnclosures`); either way it holds every
        member entirely.
        """
        obs = self.extrapolated(t)
        if obs == self._last_obs:                   # the same tracks at the same place: same answer
            self.counters["merged"] += self._last_merged
            return list(self._last_out)
        groups = self._groups(obs)
        out = []
        live = set()
        for group in groups:
            if len(group) == 1:
                out.append(obs[group[0]])
            else:
                members = tuple(obs[i] for i in group)
                key = tuple(ob.id for ob in members)
                live.add(key)
                out.append(self._enclosures.enclosure(key, members))
        self._enclosures.keep(live)
        out.sort(key=lambda ob: ob.id)
        self._last_obs, self._last_out, self._last_merged = obs, out, len(live)
        self.counters["merged"] += len(live)
        return list(out)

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
        if too_round_to_orient(ob.a, ob.b):
            tr.phi.reset(ob.orientation, 0.0)
            return 0.0
        if dt == 0.0:
            return tr.phi.v
        tr.phi.update(ob.orientation, dt, self.alpha, self.beta, residual=wrap_half_turn)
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
