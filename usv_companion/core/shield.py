"""Collision shield: the last check on the propeller command (docs/planner.md, rule 14).

The planner and its safety filter shape a desired velocity, and the controller follows it as
well as an underactuated boat can. Where a moving obstacle reaches a boat that is slow, spinning
on a saturated heading loop or backing away from something ahead, that is not enough: the seven
collisions left on 2000 campaign scenes were all of that kind. The shield asks a plainer
question of the command itself. Held for `check_s`, does it keep the vessel clear of every
moving obstacle, each carried along at its own velocity and turn rate? If not, the pair from a
small fixed set of propeller commands that stays clearest of every obstacle (moving or not)
over `escape_s` is sent instead, until the planner's own command is predicted clear by
`release_m` again.

The rollout integrates the body dynamics of Eq. 26 and the kinematics of Eq. 25 (with the
estimated current) by semi-implicit Euler steps of `step_s`, the propellers' first-order lag
included (from the wrench acting now) where the vessel has one.
Clearance is taken on the obstacle's ellipse grown by `margin_m` in both semi-axes. That
holds every point within `margin_m` of the obstacle in the directions of its axes, less where
the normal is oblique to a slender ellipse (60 % of it for semi-axes 2 and 0.2 m with a 5 cm
margin, 31 % for 5 and 0.1 m; `group_enclosures.grown_axes` gives an ellipse that holds the
whole Minkowski sum): a buffer, not a guarantee. A point at normalised radius rho of the grown
ellipse (semi-axes a', b') is at least min(a', b') (rho - 1) outside it, so each score is a
lower bound in metres on the distance to the grown ellipse, and negative inside.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

from .model import ModelParams
from .obstacles import ObstacleSet
from .types import EllipseObstacle

#: an escape must beat the planner's command by this much (m) to be sent
_BETTER_M = 1e-3


class CollisionShield:
    """Rollout check of a propeller command against moving obstacles (see the module)."""

    def __init__(self, model: ModelParams, separation_m: float, max_forward_n: float,
                 max_reverse_n: float, margin_m: float, check_s: float = 1.0, escape_s: float = 2.0,
                 step_s: float = 0.1, release_m: float = 0.05, time_constant_s: float = 0.0):
        self.model = model
        self.separation_m = separation_m
        self.margin_m = margin_m
        self.check_s = check_s
        self.escape_s = escape_s
        self.step_s = step_s
        self.release_m = release_m
        # the propellers' first-order lag, per rollout step (0: they take a command at once)
        self._lag = 1.0 - math.exp(-step_s / time_constant_s) if time_constant_s > 0.0 else 1.0
        levels = sorted({-max_reverse_n, 0.0, 0.5 * max_forward_n, max_forward_n})
        self.escapes = tuple((port, starboard) for port in levels for starboard in levels)
        self.active = False
        self.engagements = 0

    def guard(self, state, nominal: tuple[float, float], obstacles: Sequence[EllipseObstacle],
              acting: tuple[float, float] = (0.0, 0.0)) -> Optional[tuple[float, float]]:
        """None to send `nominal` (port, starboard N), or the escape pair to send instead.

        `state`: the estimate (north, east, yaw, vx, vy, omega, current_n, current_e);
        `obstacles`: as the planner gets them (uninflated; a sequence or an ObstacleSet);
        `acting`: the wrench (f, T) the propellers give now, from which a lagging pair starts."""
        moving, near = self._near(state, obstacles)
        threshold = self.release_m if self.active else 0.0
        if not moving or self.clearance(state, nominal, moving, self.check_s, acting) >= threshold:
            self.active = False
            return None
        best, best_clear = None, self.clearance(state, nominal, near, self.escape_s, acting) + _BETTER_M
        for pair in self.escapes:
            clear = self.clearance(state, pair, near, self.escape_s, acting)
            if clear > best_clear:
                best, best_clear = pair, clear
        if best is None:                 # nothing does better than the planner's command
            self.active = False
            return None
        self.engagements += not self.active
        self.active = True
        return best

    def _near(self, state, obstacles) -> tuple[list[EllipseObstacle], list[EllipseObstacle]]:
        """(the moving, all) obstacles within reach over `escape_s`: a boundary nearer than
        twice the horizon at the vessel's speed plus 1 m/s, plus the obstacle's own travel
        (generous for these boats, whose top speed is about 1 m/s; the static ones are found
        only if a moving one is near)."""
        n, e = state[0], state[1]
        reach = 2.0 * self.escape_s * (1.0 + math.hypot(state[3], state[4])) + self.margin_m
        pool = obstacles.moving if isinstance(obstacles, ObstacleSet) else obstacles
        moving, near = [], []
        for ob in pool:
            travel = math.hypot(ob.vn, ob.ve) * self.escape_s
            if math.hypot(ob.north - n, ob.east - e) - max(ob.a, ob.b) - travel < reach:
                near.append(ob)
                if ob.vn or ob.ve or ob.turn_rate:
                    moving.append(ob)
        if moving and isinstance(obstacles, ObstacleSet):
            near += obstacles.static_near(n, e, reach)
        return moving, near

    def clearance(self, state, pair: tuple[float, float], obstacles: Sequence[EllipseObstacle],
                  horizon_s: float, acting: tuple[float, float] = (0.0, 0.0)) -> float:
        """The least clearance lower bound (m) to `obstacles` over `horizon_s` with `pair` held
        (reached from the wrench `acting` through the propellers' lag, if they have one)."""
        p = self.model
        n, e, yaw, vx, vy, w, cn, ce = state
        f_pair = pair[0] + pair[1]
        T_pair = (pair[0] - pair[1]) * self.separation_m / 2.0
        lag = self._lag
        f, T = acting if lag < 1.0 else (f_pair, T_pair)
        dt = self.step_s
        grown = [(ob, ob.a + self.margin_m, ob.b + self.margin_m) for ob in obstacles]
        least = math.inf
        for k in range(1, int(round(horizon_s / dt)) + 1):
            if lag < 1.0:
                f += (f_pair - f) * lag
                T += (T_pair - T) * lag
            dvx = (f + p.m22 * vy * w - p.d1 * math.copysign(abs(vx) ** p.alpha1, vx)) / p.m11
            dvy = (-p.m11 * vx * w - p.d2 * math.copysign(abs(vy) ** p.alpha2, vy)) / p.m22
            dw = (T - (p.m22 - p.m11) * vx * vy - p.d3 * math.copysign(abs(w) ** p.alpha3, w)) / p.m33
            vx += dvx * dt
            vy += dvy * dt
            w += dw * dt
            yaw += w * dt
            c, s = math.cos(yaw), math.sin(yaw)
            n += (vx * c - vy * s + cn) * dt
            e += (vx * s + vy * c + ce) * dt
            t = k * dt
            for ob, a, b in grown:
                x1 = n - (ob.north + ob.vn * t)
                x2 = e - (ob.east + ob.ve * t)
                phi = ob.orientation + ob.turn_rate * t
                co, so = math.cos(phi), math.sin(phi)
                u = (co * x1 + so * x2) / a
                v = (-so * x1 + co * x2) / b
                least = min(least, (math.sqrt(u * u + v * v) - 1.0) * min(a, b))
        return least
