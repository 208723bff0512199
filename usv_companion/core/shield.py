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
from .prediction import may_come_within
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
            if may_come_within(ob, n, e, reach, self.escape_s):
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
        m11, m22, m33, d1, d2, d3 = p.m11, p.m22, p.m33, p.d1, p.d2, p.d3
        alpha1, alpha2, alpha3 = p.alpha1, p.alpha2, p.alpha3
        n, e, yaw, vx, vy, w, cn, ce = state
        f_pair = pair[0] + pair[1]
        T_pair = (pair[0] - pair[1]) * self.separation_m / 2.0
        lag = self._lag
        f, T = acting if lag < 1.0 else (f_pair, T_pair)
        dt = self.step_s
        grown = _grown(obstacles, self.margin_m, dt)
        copysign, cos, sin, sqrt = math.copysign, math.cos, math.sin, math.sqrt
        least = math.inf
        for k in range(1, int(round(horizon_s / dt)) + 1):
            if lag < 1.0:
                f += (f_pair - f) * lag
                T += (T_pair - T) * lag
            dvx = (f + m22 * vy * w - d1 * copysign(abs(vx) ** alpha1, vx)) / m11
            dvy = (-m11 * vx * w - d2 * copysign(abs(vy) ** alpha2, vy)) / m22
            dw = (T - (m22 - m11) * vx * vy - d3 * copysign(abs(w) ** alpha3, w)) / m33
            vx += dvx * dt
            vy += dvy * dt
            w += dw * dt
            yaw += w * dt
            c, s = cos(yaw), sin(yaw)
            n += (vx * c - vy * s + cn) * dt
            e += (vx * s + vy * c + ce) * dt
            t = k * dt
            for north, vn, east, ve, orientation, turn_rate, turned, a, b, scale in grown:
                x1 = n - (north + vn * t)
                x2 = e - (east + ve * t)
                if turned is None:
                    phi = orientation + turn_rate * t
                    co, so = cos(phi), sin(phi)
                else:
                    co, so = turned
                u = (co * x1 + so * x2) / a
                v = (-so * x1 + co * x2) / b
                clear = (sqrt(u * u + v * v) - 1.0) * scale
                if clear < least:               # min(least, clear), the same choice
                    least = clear
        return least


def _grown(obstacles: Sequence[EllipseObstacle], margin_m: float, step_s: float) -> list[tuple]:
    """Per obstacle what `CollisionShield.clearance` reads at every rollout step: (north, vn,
    east, ve, orientation, turn_rate, turned, a, b, scale) with the semi-axes grown by
    `margin_m` and scale = min(a, b). `turned` is (cos, sin) of the orientation at every step
    for an obstacle that does not turn (orientation + 0 t is the same float at every t > 0,
    the step's own sum, made once), else None (computed at each step)."""
    out = []
    for ob in obstacles:
        a, b = ob.a + margin_m, ob.b + margin_m
        turned = None
        if ob.turn_rate == 0.0:
            phi = ob.orientation + ob.turn_rate * step_s
            turned = (math.cos(phi), math.sin(phi))
        out.append((ob.north, ob.vn, ob.east, ob.ve, ob.orientation, ob.turn_rate, turned, a, b, min(a, b)))
    return out
