"""Obstacle selection and trajectory switching (paper Section 2.4, Steps 1-5, Remark 2).

At every step the way to the target is tested against the (inflated) ellipses. The nearest
blocking ellipse gets a limit-cycle field (Eq. 17); with none, the target field (Eq. 4) is
used. Each new field starts its gain and rate ramps (Eqs. 5-6, 12-13) and a quintic blend g(t)
(Eqs. 20-22) that carries the previous desired velocity and its rate continuously into the new
field.

Two modes. `paper_mode: true` is the method as the paper states it, with only what it cannot do
without (below: hysteresis; the phase-rate and velocity corrections of docs/paper-notes.md, 2.1 and 2.3) and
the first safety filter (`barrier_rate: 0` turns that off too: the paper literally). The default
safe mode keeps the paper's equations as the core and adds, each against a failure measured on
random scenes (docs/planner.md, with the campaign figures):

1. clearance: the ellipses are inflated beyond the hull margin by `clearance_hull_lengths`
   times the hull length, what the controller cannot promise, and a moving one further by the
   distance it covers while the vessel stops from its cap; the limit cycle lies there, not on
   the obstacle;
2. merging (Section 2.3): inflated ellipses that touch, or leave a gap of less than a hull
   length, are planned around as one enclosing ellipse, so a gap narrower than the vessel is
   closed (`merging.Merger`);
3. prediction: an obstacle blocks if the vessel's straight run to the target, relative to the
   obstacle's motion, enters it within `horizon_s` (`prediction.blocking_entry`), and the
   rotation sense is chosen in the obstacle's own frame;
4. circulation: the limit cycle's rate is set from a tangential speed (`cycle_speed_fraction`
   of the cap, Omega_bar = v / sqrt((a^2 + b^2)/2)) rather than one rate for every size, its
   convergence gain k_bar scaled with it (the paper's k_bar/Omega_bar), and raised by the
   obstacle's own spin where that spin opposes it, so the vessel never sits on a cycle that
   turns as fast against it; a spinning ellipse is planned around as the shape it sweeps while
   the vessel passes (`_swept`), and around a cluster the rotation sense is kept from one
   obstacle to the next;
5. safety filter on every obstacle in reach, real ellipses plus the hull margin, at a rate the
   vessel can brake for (`safety.BarrierFilter`);
6. the speed cap applied to the final desired velocity (after blend and filter);
7. urgency: an obstacle predicted within the braking distance plus a hull length overrides the
   dwell time (but never to go straight back to the obstacle just left);
8. the bow speed limit (`bow_speed_limit`): the controller never drives along its bow faster
   than the safety filter allows, so a boat turning away from an obstacle does not run into it;
12. stall reversal (`_stalled`): a limit cycle on which the filter has held the vessel still for
   `stall_s` is circled the other way round;
15. the way round a moving obstacle (`sense.clearer_sense`): the shorter way is rolled out and
   given up where it runs into another obstacle and the other way is clearer (docs/planner.md
   numbers the rules; 9-11 are the controller's, 13 the allocation's and 14, the collision
   shield on the propeller command, the Pilot's: `shield.py`).

Hysteresis, so that pose noise does not make the plan flicker (docs/paper-notes.md, 4):
- an obstacle the vessel is inside blocks only if the LOS points further inward;
- the current obstacle is released as soon as the LOS misses it;
- the obstacle just released re-engages only on an ellipse shrunk by `reengage_shrink`;
- switches are at least `dwell_s` apart, unless a blocking entry is nearer than
  `urgent_distance_m` (or the braking distance, above); in safe mode the dwell between the
  same two limit cycles doubles with each switch between them (`dwell_doublings`, reset when
  the way to the target is clear), and so does the dwell before releasing an obstacle already
  released in the same encounter;
- a new obstacle replaces the current one only if its entry is nearer by `switch_margin_m`;
- the rotation sign is fixed at the switch: sigma = sign(u0 x du), the cross product of the
  vessel's offset from the centre and the LOS direction in the ellipse's normalised frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from .fields import LimitCycleField, TargetField
from .geometry import level, normalised, segment_entries, unit_disc_entry
from .merging import Merger
from .obstacles import ObstacleSet
from .prediction import blocking_entry, is_moving, rotation_sense
from .ramps import QuinticBlend, QuinticRamp
from .safety import BarrierFilter, braking_rate
from .scan_cache import BlockingIndex, InflationCache, WatchIndex
from .sense import clearer_sense, others_in_reach
from .types import EllipseObstacle, TargetState
from .vessel import Vessel

_VECTORISE_ABOVE = 16
_DIFF_STEP_S = 1e-3


#: the paper mode's safety-filter margin beyond the (inflated) ellipses (the first version's)
PAPER_MARGIN_M = 0.02

#: a limit cycle is stalled when the filter leaves less than this fraction of the speed cap
STALL_FRACTION = 0.05


@dataclass(frozen=True)
class PlannerConfig:
    target_gain: float = 0.25          # k_bar on the transitional target trajectory
    cycle_gain: float = 0.04           # k_bar on limit cycles
    cycle_rate: float = 0.05           # Omega_bar (rad/s), magnitude (paper mode, or fraction 0)
    transition_s: float = 0.2          # ramp and blend period (paper Section 4)
    speed_cap_mps: float = 1.2         # desired-speed cap, direction kept (docs/paper-notes.md, 2.4)
    inflation_m: float = 0.0           # added to both semi-axes (hull half-length + margin)
    dwell_s: float = 1.0
    dwell_doublings: int = 3           # safe mode: the dwell between two limit cycles, and
                                       # before a repeated release, doubles this often at most
    reengage_shrink: float = 0.95
    switch_margin_m: float = 0.25
    urgent_distance_m: float = 0.0
    barrier_rate: float = 2.0          # 1/s; 0 disables the safety filter (paper mode)
    barrier_margin_m: Optional[float] = None   # the filter keeps this far outside the inflated
                                               # ellipses (None: safe_filter_margin, paper mode 0.02)
    barrier_range_m: float = 0.5       # paper mode: obstacles nearer than this are filtered
    paper_mode: bool = False           # the paper's method (see the module docstring)
    clearance_hull_lengths: float = 0.25   # safe mode: limit cycles this far beyond the inflation
    cycle_speed_fraction: float = 0.6  # safe mode: tangential speed on cycles / cap (0: cycle_rate)
    cycle_turn_fraction: float = 0.5   # safe mode: cycles ask at most this of the vessel's yaw rate
    horizon_s: float = 8.0             # safe mode: how far ahead moving obstacles are predicted
    merge_touching: bool = True        # safe mode: touching inflated ellipses planned as one
    stall_s: float = 5.0               # safe mode: a cycle the filter has stalled this long is
                                       # reversed (0: never)
    sense_check: bool = True           # safe mode: the way round a moving obstacle is rolled out
                                       # and reversed where it runs into another (rule 15)
    shield: bool = True                # safe mode: the collision shield checks each command
    shield_check_s: float = 1.0        # ... held this long, against the moving obstacles
    shield_escape_s: float = 2.0       # ... and scores its escapes over this horizon
    shield_margin_m: float = 0.05      # ... on the (inflated) ellipses grown by this


@dataclass(frozen=True)
class Plan:
    """The active trajectory: what the Status and the metrics report."""

    kind: str                         # "target" | "limit_cycle"
    obstacle_id: Optional[int]
    direction: Optional[str]          # "cw" | "ccw" on a north-up map
    t_start: float


class Planner:
    """Stateful trajectory selector; `desired` is the velocity field currently in force."""

    def __init__(self, config: PlannerConfig, vessel: Optional[Vessel] = None):
        self.config = config
        vessel = vessel if vessel is not None else Vessel()
        self.plan: Optional[Plan] = None
        self._field: Any = None          # TargetField or LimitCycleField from the first update on
        self._blend: tuple[QuinticBlend, QuinticBlend] | None = None
        self._last_switch_t = -math.inf
        self._released_id: Optional[int] = None
        self._pair_switches: dict[frozenset, int] = {}   # safe mode: switches between two cycles
        self._releases: dict[int, int] = {}   # safe mode: releases of each obstacle to the target
        self._guarded: list[tuple[EllipseObstacle, bool]] = []     # paper mode's filter
        self._guard_t = 0.0
        cap = config.speed_cap_mps
        m = vessel.model
        self.safe = not config.paper_mode
        self.clearance_m = config.clearance_hull_lengths * vessel.length_m if self.safe else 0.0
        self._merger = Merger(vessel.length_m) if self.safe and config.merge_touching else None
        brake = braking_rate(vessel.max_reverse_n, m.m11, m.d1, m.alpha1, cap)
        # safe mode: no faster than the vessel can shed the approach speed (braking) or turn
        # a quarter turn onto the boundary (its top yaw rate over pi/2; docs/planner.md, rule 6)
        gamma = min(config.barrier_rate, brake, max_yaw_rate(vessel) / (0.5 * math.pi) if self.safe else math.inf)
        self._lead_s = 1.0 / brake              # the time to stop from the cap
        margin = config.barrier_margin_m
        if margin is None:
            margin = safe_filter_margin(vessel, cap) if self.safe else PAPER_MARGIN_M
        self.barrier = BarrierFilter(gamma if config.barrier_rate > 0.0 else 0.0, margin, cap,
                                     lookahead_s=self._lead_s)
        a_brake = gamma * cap if gamma > 0.0 else math.inf
        self.urgent_m = max(config.urgent_distance_m,
                            cap * cap / (2.0 * a_brake) + vessel.length_m if self.safe else 0.0)
        self.members: dict[int, tuple[int, ...]] = {}              # planning id -> obstacle ids
        self.keep_sense_gap_m = 2.0 * vessel.length_m + 2.0 * self.clearance_m
        self.cycle_yaw_rate = config.cycle_turn_fraction * max_yaw_rate(vessel)
        self._inflation = InflationCache(
            config.inflation_m, lambda ob: self.clearance_m + self._lead_s * math.hypot(ob.vn, ob.ve),
            _clearance_for, self._swept)
        self._blocking: Optional[BlockingIndex] = None
        self._watching: Optional[WatchIndex] = None
        self._stalled_since: Optional[float] = None
        self._reversed = False           # a stalled cycle was reversed since the last target plan
        self._hull: list[EllipseObstacle] = []   # safe mode: this step's hull-inflated obstacles
        self._at_vessel: Optional[tuple] = None  # `_stalled`'s desired velocity (`_desired_at`)

    @property
    def barrier_margin_m(self) -> float:
        """The filter's margin in force (the configured one, or the mode's default)."""
        return self.barrier.margin_m

    # --- the field in force ---------------------------------------------------------------
    def desired(self, north: float, east: float, t: float) -> tuple[float, float]:
        """Capped field velocity plus the continuity blend (Eq. 20), filtered (and capped)."""
        vn, ve = self._field.velocity(north, east, t)
        cap = self.config.speed_cap_mps
        vn, ve = _capped(vn, ve, cap)
        if self._blend is not None:
            bn, be = self._blend
            vn += bn.value(t)
            ve += be.value(t)
        if not self.safe:
            if self._guarded:
                vn, ve = self._paper_barrier(north, east, t, vn, ve)
            return vn, ve
        if self.barrier.watched:
            vn, ve = self.barrier.apply(north, east, t, vn, ve)
        return _capped(vn, ve, cap)

    def _paper_barrier(self, north, east, t, vn, ve):
        """The first wave's filter: d ell/dt >= -gamma ell for each nearby other ellipse."""
        gamma = self.config.barrier_rate
        dt = t - self._guard_t
        for ob, inside_only in self._guarded:
            x1 = north - (ob.north + ob.vn * dt)
            x2 = east - (ob.east + ob.ve * dt)
            phi = ob.orientation + ob.turn_rate * dt
            c, s = math.cos(phi), math.sin(phi)
            u = (c * x1 + s * x2) / ob.a
            v = (-s * x1 + c * x2) / ob.b
            ell = u * u + v * v - 1.0
            if inside_only and ell >= 0.0:
                continue
            gu, gv = 2.0 * u / ob.a, 2.0 * v / ob.b           # gradient in the ellipse frame
            gn, ge = c * gu - s * gv, s * gu + c * gv
            rn = vn - ob.vn + ob.turn_rate * x2                 # velocity relative to the
            re = ve - ob.ve - ob.turn_rate * x1                 # moving, rotating ellipse
            rate = gn * rn + ge * re
            deficit = -gamma * ell - rate
            g2 = gn * gn + ge * ge
            if deficit > 0.0 and g2 > 1e-12:
                vn += deficit * gn / g2
                ve += deficit * ge / g2
        return vn, ve

    def bow_speed_limit(self, north: float, east: float, yaw: float, t: float) -> float:
        """Safe mode: the fastest the vessel may move along its bow (`safety.BarrierFilter.
        speed_limit_along`); unlimited in paper mode. A limit that asks the vessel to back away
        from what lies ahead is held to the reversing speed the obstacles astern allow (zero
        where one forbids any), so that it never reverses into one in a pocket."""
        if not self.safe or not self.barrier.watched:
            return math.inf
        dn, de = math.cos(yaw), math.sin(yaw)
        ahead = self.barrier.speed_limit_along(north, east, t, dn, de)
        if ahead >= 0.0:
            return ahead
        astern = self.barrier.speed_limit_along(north, east, t, -dn, -de)
        return max(ahead, -max(astern, 0.0))

    def derivatives(self, north: float, east: float, t: float, vel: tuple[float, float]):
        """(F, dF/dt, d2F/dt2 at zero acceleration) of the desired velocity along the motion.

        Central differences of the field along p(t +- h) = p +- v h: the directional derivative
        J v + dF/dt and its second-order analogue, never a difference of measured signals.
        The full second derivative adds J a for the vessel's acceleration a (`along`).
        """
        h = _DIFF_STEP_S
        f0 = self._desired_at(north, east, t)
        fp = self.desired(north + vel[0] * h, east + vel[1] * h, t + h)
        fm = self.desired(north - vel[0] * h, east - vel[1] * h, t - h)
        d1 = ((fp[0] - fm[0]) / (2 * h), (fp[1] - fm[1]) / (2 * h))
        d2 = ((fp[0] - 2 * f0[0] + fm[0]) / (h * h), (fp[1] - 2 * f0[1] + fm[1]) / (h * h))
        return f0, d1, d2

    def _desired_at(self, north: float, east: float, t: float) -> tuple[float, float]:
        """`desired(north, east, t)`, or the value `_stalled` took of it this step: the same
        float objects (the Pilot passes its own) under the same field, blend and watched set."""
        memo = self._at_vessel
        if memo is not None and memo[0] is north and memo[1] is east and memo[2] is t \
                and memo[3] is self._field and memo[4] is self._blend and memo[5] is self.barrier.watched:
            return memo[6]
        return self.desired(north, east, t)

    def along(self, north: float, east: float, t: float, f0: tuple[float, float],
              direction: tuple[float, float]) -> tuple[float, float]:
        """J d: the field's spatial derivative along `direction` (one-sided difference)."""
        scale = math.hypot(direction[0], direction[1])
        if scale == 0.0:
            return 0.0, 0.0
        eps = 1e-6 / scale                              # a step of 1 um along d
        f1 = self.desired(north + direction[0] * eps, east + direction[1] * eps, t)
        return (f1[0] - f0[0]) / eps, (f1[1] - f0[1]) / eps

    # --- selection ------------------------------------------------------------------------
    def update(self, t: float, north: float, east: float, vel: tuple[float, float],
               target: TargetState, obstacles) -> bool:
        """Steps 2-5 at time t; returns True when the active trajectory changed.

        `obstacles`: a sequence of EllipseObstacle or an ObstacleSet (uninflated).
        """
        if self.safe:
            hits, cur_ob, near = self._scan_safe(t, north, east, target, obstacles)
        elif len(obstacles) > _VECTORISE_ABOVE:
            hits, cur_ob, near = self._scan_vectorised(north, east, target, ObstacleSet.of(obstacles))
        else:
            hits, cur_ob, near = self._scan(north, east, target, obstacles)
        changed = self._select(t, north, east, vel, target, hits, cur_ob, near)
        if changed:
            self._stalled_since = None
        elif self.safe and self.config.stall_s > 0.0 and not self._reversed and self._stalled(t, north, east):
            self._reverse(t, north, east, vel, target, cur_ob)        # the watched set stands
            changed = True
        return changed

    def _stalled(self, t: float, north: float, east: float) -> bool:
        """True once the safety filter has held the vessel on its limit cycle for `stall_s`:
        the field asks for speed (over STALL_FRACTION of the cap, three times over) and the
        filter leaves less than STALL_FRACTION of the cap. That is the cusp deadlock of two
        touching ellipses the vessel is already between (docs/planner.md, rule 12): the cycle
        of one leads into the other, where the filter stops it."""
        if self.plan is None or self.plan.kind != "limit_cycle" or not self.barrier.watched:
            self._stalled_since = None
            return False
        cap = self.config.speed_cap_mps
        fn, fe = self.desired(north, east, t)
        self._at_vessel = (north, east, t, self._field, self._blend, self.barrier.watched, (fn, fe))
        wn, we = self._field.velocity(north, east, t)
        wanted = min(math.hypot(wn, we), cap)
        if math.hypot(fn, fe) >= STALL_FRACTION * cap or wanted <= 3.0 * STALL_FRACTION * cap:
            self._stalled_since = None
            return False
        if self._stalled_since is None:
            self._stalled_since = t
        return t - self._stalled_since >= self.config.stall_s

    def _reverse(self, t, north, east, vel, target, ob: EllipseObstacle):
        """Circle the same obstacle the other way round: back out of the cusp the way the
        vessel came (a new field, ramps and blend as at any switch). Once only until the way
        to the target is clear again: a vessel that stalls both ways round is in a trap, and
        going back and forth between its two cusps would only wear it out (it holds still)."""
        self._switch(t, north, east, vel, target, ob, sigma=-self._field.direction)
        self._stalled_since = None
        self._reversed = True

    def _select(self, t, north, east, vel, target, hits, cur_ob, near) -> bool:
        cfg = self.config
        self._vel = vel
        current = self.plan.obstacle_id if self.plan is not None else None
        cur_entry = None
        best_entry, best_ob, best_dir = math.inf, None, None
        for ob, d, rel in hits:
            if ob.id == current:
                cur_entry = d
            elif d < best_entry:
                best_entry, best_ob, best_dir = d, ob, rel

        if self.plan is None:
            self._switch(t, north, east, vel, target, best_ob, best_dir)
            self._watch(t, north, east, near, best_ob)
            return True

        want = None   # an obstacle, "target", or None to keep the current plan
        if self.plan.kind == "target":
            if best_ob is not None:
                want = best_ob
        elif cur_entry is None:
            want = best_ob if best_ob is not None else "target"
        elif best_ob is not None and best_entry < cur_entry - cfg.switch_margin_m:
            want = best_ob
        if want is not None:
            urgent = (want is best_ob and best_entry < (self.urgent_m if self.safe else cfg.urgent_distance_m)
                      and not (self.safe and best_ob.id == self._released_id))
            if t - self._last_switch_t >= self._dwell(want) or urgent:
                obstacle = None if want == "target" else want
                self._switch(t, north, east, vel, target, obstacle, best_dir if obstacle is not None else None)
                self._watch(t, north, east, near + ([cur_ob] if cur_ob is not None and not self.safe else []),
                            obstacle)
                return True
        # keep the current plan, following the newest measurement of its obstacle or target
        if cur_ob is not None:
            self._refresh(t, cur_ob)
        elif self.plan.kind == "target":
            self._refresh_target(t, target)
        self._watch(t, north, east, near, cur_ob)
        return False

    def _dwell(self, want) -> float:
        """The time a switch to `want` waits since the last switch: `dwell_s`, doubled for each
        switch already made between the same two limit cycles since the last target plan, or,
        for a release to the target, for each release of the same obstacle in this encounter,
        at most `dwell_doublings` times (safe mode; 1, 2, 4, 8 s by default). So two obstacles
        that block the way in turn are not taken up again at every dwell, nor one that the
        vessel's turn to the target brings back into the way (docs/planner.md, rule 5). The
        first such switch waits `dwell_s`, and so does every switch from the target plan to an
        obstacle. An encounter ends once the target plan has held for the longest dwell."""
        dwell = self.config.dwell_s
        if not self.safe or self.plan is None or self.plan.obstacle_id is None:
            return dwell
        if want == "target":
            done = self._releases.get(self.plan.obstacle_id, 0)
        else:
            done = self._pair_switches.get(frozenset((self.plan.obstacle_id, want.id)), 0)
        return dwell * 2.0 ** min(done, self.config.dwell_doublings)

    def _scan_safe(self, t, north, east, target, obstacles):
        """(blocking (planning ellipse, entry m, relative direction) triples, the current
        planning ellipse, the hull-inflated obstacles for the safety filter)."""
        cfg = self.config
        # hull = [ob.inflated(inflation_m)], inflated = [swept(hull + clearance_for(...))],
        # kept per obstacle while it is unchanged (scan_cache)
        hull, inflated = self._inflation.prepare(obstacles, target)
        if self._merger is not None:
            planning = self._merger.plan(inflated, north, east, target.north, target.east)
        else:
            from .merging import PlanningEllipse
            planning = [PlanningEllipse(ob, (ob.id,)) for ob in inflated]
        index = self._blocking
        if index is None or index.planning is not planning:
            index = self._blocking = BlockingIndex(planning, cfg.reengage_shrink)
            self.members = {p.ellipse.id: p.members for p in planning}
        current = self.plan.obstacle_id if self.plan is not None else None
        i = index.ids.get(current)
        cur_ob = planning[i].ellipse if i is not None else None
        self._hull = hull
        hits = []
        tn, te = target.north, target.east
        speed, horizon, released = cfg.speed_cap_mps, cfg.horizon_s, self._released_id
        for i in index.candidates(north, east, tn, te, speed <= 0.0 or horizon <= 0.0):
            ob = planning[i].ellipse
            shrink = cfg.reengage_shrink if ob.id == released else 1.0
            hit = blocking_entry(ob, north, east, tn, te, speed, horizon, shrink, index.cs[i], index.moving_of[i])
            if hit is not None:
                hits.append((ob, hit[0], (hit[1], hit[2])))
        return hits, cur_ob, hull

    def _scan(self, north, east, target, obstacles):
        """Paper mode: (blocking (inflated obstacle, entry m, LOS) triples, current inflated
        obstacle, nearby ones).

        One pass per ellipse, sharing its rotation between the line-of-sight quadratic
        (geometry.unit_disc_entry), the target-inside and inside-pointing-out rules (`_blocks`)
        and the safety filter's distance bound."""
        cfg = self.config
        infl = cfg.inflation_m
        reach = self._reach()
        current = self.plan.obstacle_id if self.plan is not None else None
        hits, cur_ob, near = [], None, []
        tn, te = target.north, target.east
        los = math.hypot(tn - north, te - east)
        rel = (tn - north, te - east)
        for raw in obstacles:
            ob = raw.inflated(infl)
            c, s_ = math.cos(ob.orientation), math.sin(ob.orientation)
            x1, x2, y1, y2 = north - ob.north, east - ob.east, tn - ob.north, te - ob.east
            a, b = ob.a, ob.b
            if ob.id == current:
                cur_ob = ob
            else:
                u, v = (c * x1 + s_ * x2) / a, (-s_ * x1 + c * x2) / b
                if b * max(math.sqrt(u * u + v * v) - 1.0, 0.0) < reach:
                    near.append(ob)
            if ob.id == self._released_id:
                a, b = a * cfg.reengage_shrink, b * cfg.reengage_shrink
            u0, v0 = (c * x1 + s_ * x2) / a, (-s_ * x1 + c * x2) / b
            u1, v1 = (c * y1 + s_ * y2) / a, (-s_ * y1 + c * y2) / b
            entry = unit_disc_entry(u0, v0, u1, v1)
            if entry is not None and _blocking(u0, v0, u1, v1, entry):
                hits.append((ob, entry * los, rel))
        return hits, cur_ob, near

    def _scan_vectorised(self, north, east, target, obs: ObstacleSet):
        cfg = self.config
        infl = cfg.inflation_m
        current = self.plan.obstacle_id if self.plan is not None else None
        a, b = obs.a + infl, obs.b + infl
        rel = self._released_id
        if rel is not None and rel in obs.index:
            i = obs.index[rel]
            a[i] *= cfg.reengage_shrink
            b[i] *= cfg.reengage_shrink
        s = segment_entries(north, east, target.north, target.east, obs.north, obs.east,
                            obs.cos, obs.sin, a, b)
        los = math.hypot(target.north - north, target.east - east)
        direction = (target.north - north, target.east - east)
        hits = []
        for i in np.flatnonzero(~np.isnan(s)).tolist():
            ob = obs[i].inflated(infl)
            test = ob if ob.id != rel else _shrunk(ob, cfg.reengage_shrink)
            if self._blocks(test, north, east, target, float(s[i])) is not None:
                hits.append((ob, float(s[i]) * los, direction))
        cur_ob = obs[obs.index[current]].inflated(infl) if current in obs.index else None
        reach = self._reach()
        x1, x2 = north - obs.north, east - obs.east
        u = (obs.cos * x1 + obs.sin * x2) / (obs.a + infl)
        v = (-obs.sin * x1 + obs.cos * x2) / (obs.b + infl)
        rho = np.sqrt(u * u + v * v)
        close = (obs.b + infl) * np.maximum(rho - 1.0, 0.0) < reach
        near = [obs[i].inflated(infl) for i in np.flatnonzero(close).tolist() if obs[i].id != current]
        return hits, cur_ob, near

    def _reach(self) -> float:
        """Paper mode: how far (m) from an ellipse the safety filter must watch it."""
        cfg = self.config
        if cfg.barrier_rate <= 0.0:
            return -1.0
        return max(cfg.barrier_range_m, 1.5 * cfg.speed_cap_mps / cfg.barrier_rate) + self.barrier_margin_m

    @staticmethod
    def _blocks(ob: EllipseObstacle, north, east, target, s: float) -> Optional[float]:
        """Apply the inside-the-ellipse and target-inside rules to a raw LOS entry."""
        u0, v0 = normalised(ob, north, east)
        u1, v1 = normalised(ob, target.north, target.east)
        return s if _blocking(u0, v0, u1, v1, s) else None

    def _watch(self, t: float, north: float, east: float, near: list[EllipseObstacle],
               active: Optional[EllipseObstacle]):
        """Hand the safety filter what it must act on. Safe mode: every hull-inflated obstacle
        in reach, the active one's members included. Paper mode: the other ellipses near the
        vessel (inflated by its margin), and the active one, which it acts on only from inside
        (to steer out faster than the limit-cycle field's own outward drift, Remark 4)."""
        if self.safe:
            b = self.barrier
            w = self._watching
            if w is None or (w.hull is not near and w.hull != near):
                w = self._watching = WatchIndex(near, b)
            lead = math.hypot(self._vel[0] * b.lookahead_s, self._vel[1] * b.lookahead_s)
            b.watch(t, north, east, w.candidates(north, east, lead), self._vel)
            return
        cfg = self.config
        self._guard_t = t
        if cfg.barrier_rate <= 0.0:
            self._guarded = []
            return
        active_id = self.plan.obstacle_id if self.plan is not None else None
        self._guarded = [(ob.inflated(self.barrier_margin_m), False) for ob in near if ob.id != active_id]
        if active is not None and active.id == active_id:
            self._guarded.append((active, True))

    # --- switching ------------------------------------------------------------------------
    def _switch(self, t, north, east, vel, target, ob: Optional[EllipseObstacle], direction=None,
                sigma: Optional[int] = None):
        cfg = self.config
        prev_field = self._field is not None
        if prev_field:
            d_prev, r_prev, q_prev = self.derivatives(north, east, t, vel)
        else:
            d_prev, r_prev, q_prev = vel, (0.0, 0.0), (0.0, 0.0)
        left = self.plan.obstacle_id if self.plan is not None else None    # the cycle left, if any
        if left is not None:
            self._released_id = left
        if ob is None:
            self._pair_switches.clear()      # the way to the target was clear: a new encounter
            if left is not None:
                self._releases[left] = self._releases.get(left, 0) + 1
        elif self.plan is not None and self.plan.kind == "target" and \
                t - self.plan.t_start >= cfg.dwell_s * 2.0 ** cfg.dwell_doublings:
            self._releases.clear()           # clear for the longest dwell: a new encounter
        elif left is not None and left != ob.id:
            pair = frozenset((left, ob.id))
            self._pair_switches[pair] = self._pair_switches.get(pair, 0) + 1
        if ob is None:
            self._field = TargetField(target, t, QuinticRamp.from_final(t, cfg.transition_s, cfg.target_gain))
            self.plan = Plan("target", None, None, t)
            self._reversed = False
        else:
            if sigma is None:
                if direction is None:
                    direction = (target.north - north, target.east - east)
                sigma = rotation_sense(ob, north, east, *direction)
                if self.safe and self._field is not None and isinstance(self._field, LimitCycleField) \
                        and _near(self._field.obstacle, ob, self.keep_sense_gap_m):
                    sigma = self._field.direction      # follow a cluster's boundary one way round
                elif self.safe and cfg.sense_check and is_moving(ob):
                    sigma = self._clearer_sense(north, east, target, ob, sigma)
            rate = self._cycle_rate(ob, sigma)
            gain = cfg.cycle_gain * rate / cfg.cycle_rate if self.safe else cfg.cycle_gain
            self._field = LimitCycleField(ob, t, QuinticRamp.from_final(t, cfg.transition_s, gain),
                                          QuinticRamp.from_final(t, cfg.transition_s, rate), sigma)
            self.plan = Plan("limit_cycle", ob.id, "cw" if sigma > 0 else "ccw", t)
            if ob.id == self._released_id:
                self._released_id = None
        self._blend = None
        # the new field's rate is taken along the motion under the same filter as the old one
        d_new, r_new, q_new = self.derivatives(north, east, t, vel)
        t1 = t + cfg.transition_s
        if self.safe:        # Eq. 22 in full: value, rate and curvature carried over
            self._blend = (QuinticBlend(t, t1, d_prev[0] - d_new[0], r_prev[0] - r_new[0], q_prev[0] - q_new[0]),
                           QuinticBlend(t, t1, d_prev[1] - d_new[1], r_prev[1] - r_new[1], q_prev[1] - q_new[1]))
        else:
            self._blend = (QuinticBlend(t, t1, d_prev[0] - d_new[0], r_prev[0] - r_new[0]),
                           QuinticBlend(t, t1, d_prev[1] - d_new[1], r_prev[1] - r_new[1]))
        self._last_switch_t = t

    def _clearer_sense(self, north: float, east: float, target: TargetState, ob: EllipseObstacle,
                       sigma: int) -> int:
        """Rule 15 (`sense.clearer_sense`): the sense `sigma` round the moving planning ellipse
        `ob`, or the other one where the way round in `sigma` comes nearer than the clearance
        to another hull-inflated obstacle and the other way keeps that much more. Each way is
        run at the cycle's own tangential speed (`cycle_speed_fraction` of the cap) and at
        half of it, and judged by the nearer of the two runs."""
        cfg = self.config
        cap = cfg.speed_cap_mps
        others = others_in_reach(ob, self._hull, self.members.get(ob.id, (ob.id,)), north, east,
                                 cap, cfg.horizon_s)
        rates = (self._cycle_rate(ob, sigma), self._cycle_rate(ob, -sigma))
        speed = (cfg.cycle_speed_fraction or 1.0) * cap
        return clearer_sense(ob, sigma, rates, cfg.cycle_gain / cfg.cycle_rate, north, east, target,
                             others, cap, (speed, 0.5 * speed), cfg.horizon_s, self.clearance_m)

    def _swept(self, ob: EllipseObstacle) -> EllipseObstacle:
        """A spinning ellipse as the vessel meets it: while the vessel goes half round it (time
        pi r / v at the cycle speed) it turns by |phi_dot| pi r / v, so its minor axis is
        widened toward the major one by that fraction w (a fast-spinning stick is a disc), and
        what remains of its spin is (1 - w) phi_dot. The safety filter keeps the true shape."""
        if ob.turn_rate == 0.0 or ob.a == ob.b:
            return ob
        r = math.sqrt(0.5 * (ob.a ** 2 + ob.b ** 2))
        speed = max(self.config.cycle_speed_fraction, 0.1) * self.config.speed_cap_mps
        w = min(1.0, abs(ob.turn_rate) * math.pi * r / speed)
        return EllipseObstacle(ob.id, ob.north, ob.east, ob.a, ob.b + (ob.a - ob.b) * w, ob.orientation,
                               ob.vn, ob.ve, ob.turn_rate * (1.0 - w))

    def _cycle_rate(self, ob: EllipseObstacle, sigma: int) -> float:
        """|Omega_bar| for a new limit cycle: the configured rate (paper mode), or a tangential
        speed over the ellipse's mean radius, raised by any spin that opposes the sense.

        The speed is limited by the turn the vessel can make: on the cycle the point moves at
        Omega (a sin, b cos) in the ellipse's frame, so at the ends of the major axis, where the
        radius of curvature is b^2 / a, the path turns at Omega a / b; that is kept within
        `cycle_turn_fraction` of the vessel's top yaw rate (`max_yaw_rate`). Small and slender
        ellipses are circled slowly rather than with a tracking error the clearance cannot hold."""
        cfg = self.config
        if not self.safe:
            return cfg.cycle_rate
        if cfg.cycle_speed_fraction > 0.0:
            rate = cfg.cycle_speed_fraction * cfg.speed_cap_mps / math.sqrt(0.5 * (ob.a ** 2 + ob.b ** 2))
        else:
            rate = cfg.cycle_rate
        if self.cycle_yaw_rate > 0.0:
            rate = min(rate, self.cycle_yaw_rate * min(ob.a, ob.b) / max(ob.a, ob.b))
        return rate + max(0.0, -sigma * ob.turn_rate)

    def _refresh(self, t: float, ob: EllipseObstacle):
        """Follow the current obstacle's newest measurement without restarting the ramps."""
        f = self._field
        self._field = LimitCycleField(ob, t, f.gain, f.rate, f.direction)

    def _refresh_target(self, t: float, target: TargetState):
        self._field = TargetField(target, t, self._field.gain)


def safe_filter_margin(vessel: Vessel, speed_cap: float) -> float:
    """The safe mode's filter margin (m) beyond the hull-inflated ellipses: how far a sway of
    half the cap drifts while the hull's sway damping stops it, 0.5 V m22 / d2 (Eq. 26 taken
    linear; 0.11 m for the paper's vessel at 1.2 m/s). The filter shapes the desired velocity,
    which the underactuated boat follows only through its heading: a boat squeezed between two
    obstacles at a crawl, pivoting, is carried sideways by what sway it has."""
    m = vessel.model
    return 0.5 * speed_cap * m.m22 / m.d2 if m.d2 > 0.0 else 0.0


def max_yaw_rate(vessel: Vessel) -> float:
    """The steady yaw rate (rad/s) of the full differential moment against the yaw damping of
    Eq. 26, d3 |r|^alpha3 = N_max, with N_max = (f_forward + f_reverse) B / 2 (or the vessel's
    yaw-moment limit)."""
    m = vessel.model
    moment = min(0.5 * (vessel.max_forward_n + vessel.max_reverse_n) * vessel.separation_m,
                 vessel.max_yaw_moment_nm)
    if moment <= 0.0 or m.d3 <= 0.0:
        return 0.0
    return (moment / m.d3) ** (1.0 / m.alpha3)


def _clearance_for(ob: EllipseObstacle, clearance: float, target: TargetState) -> float:
    """The clearance for one (hull-inflated) ellipse: the full one, or less where the target
    lies within it, so that the target stays just outside the planning ellipse and the vessel
    still goes around the obstacle to it (a target inside would make the ellipse unavoidable,
    so ignored, and the target field would pull the vessel into it). A target inside the
    hull-inflated ellipse itself cannot be reached: that ellipse is left to the safety filter."""
    if clearance <= 0.0 or level(ob.inflated(clearance), target.north, target.east) > 0.0:
        return clearance
    if level(ob, target.north, target.east) <= 0.0:
        return 0.0
    lo, hi = 0.0, clearance                     # level(ob + lo) > 0 >= level(ob + hi)
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        if level(ob.inflated(mid), target.north, target.east) > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.9 * lo


def _near(a: EllipseObstacle, b: EllipseObstacle, gap_m: float) -> bool:
    """True when the boundaries of a and b may be closer than gap_m (centre distance minus the
    semi-major axes is a lower bound on their distance)."""
    return math.hypot(a.north - b.north, a.east - b.east) - a.a - b.a < gap_m


def _capped(vn: float, ve: float, cap: float) -> tuple[float, float]:
    speed = math.hypot(vn, ve)
    if speed > cap:
        return vn * cap / speed, ve * cap / speed
    return vn, ve


def _blocking(u0: float, v0: float, u1: float, v1: float, s: float) -> bool:
    """An entry blocks unless the target is inside (the ellipse cannot be avoided) or the
    vessel is inside with the line of sight pointing out. The distance bound used for the
    safety filter, (rho - 1) b at normalised radius rho, holds because the ellipse grown by
    d lies inside the ellipse scaled by 1 + d/b."""
    if u1 * u1 + v1 * v1 <= 1.0:
        return False
    if s == 0.0 and u0 * (u1 - u0) + v0 * (v1 - v0) >= 0.0:
        return False
    return True


def _shrunk(ob: EllipseObstacle, factor: float) -> EllipseObstacle:
    return EllipseObstacle(ob.id, ob.north, ob.east, ob.a * factor, ob.b * factor,
                           ob.orientation, ob.vn, ob.ve, ob.turn_rate)
