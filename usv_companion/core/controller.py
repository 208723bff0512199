r"""Sliding-mode tracking of the planner's desired velocity (paper Section 3, Eqs. 27-35).

The paper leaves f_x, k_x, f_y, k_y to its ref. [7]; the full derivation used here follows.

Desired body velocities come from the desired global velocity F(p, t) and the measured heading:
    v_xd = F . e_x,  v_yd = F . e_y,  e_x = (cos th, sin th),  e_y = (-sin th, cos th)
and since de_x/dt = w e_y, de_y/dt = -w e_x, along the actual motion:
    v_xd' = w v_yd + F' . e_x
    v_yd' = -w v_xd + F' . e_y
    v_yd'' = -w' v_xd - w v_xd' + F'' . e_y - w F' . e_x
where F', F'' are derivatives of the field along the motion (planner.derivatives).

Surge (Eqs. 28-31), S1 = vx~ + lam1 int vx~; with m11 vx' = f + m22 vy w - d1 g1(vx):
    f  = f_x - k_x sat(S1/phi1)
    f_x = m11 (v_xd' - lam1 vx~) - m22 vy w + d1 g1(vx)
    k_x = delta (|m11 (v_xd' - lam1 vx~)| + |m22 vy w| + d1 |vx|^a1) + (1 + delta) m11 eta1
so that S1 S1' <= -eta1 |S1| under a relative parameter error delta.

Lateral (Eqs. 32-35), the second-order surface (docs/paper-notes.md, 2.2)
    S2 = vy~' + 2 lam2 vy~ + lam2^2 int vy~,   vy~' = vy' - v_yd'
with vy' from the model (it carries no input: the vessel is underactuated). Its derivative
    S2' = vy'' - v_yd'' + 2 lam2 vy~' + lam2^2 vy~
contains T twice: in vy'' through w' (-m11 vx w'/m22) and in v_yd'' through w' (-w' v_xd).
Writing S2' = A + b T,
    b = (v_xd - (m11/m22) vx) / m33
(the trap: the naive coefficient -m11 vx/(m22 m33) has the opposite sign when v_xd ~ vx), and
    A = [-m11 (vx' w + vx w0') - d2 g2'(vy) vy'] / m22 + w0' v_xd + w v_xd' - F''.e_y
        + w F'.e_x + 2 lam2 vy~' + lam2^2 vy~,
    w0' = (-(m22 - m11) vx vy - d3 g3(w)) / m33     (w' without T),
with vx' evaluated from the model at the surge force f just computed. Then
    T = (-A - K sat(S2/phi2)) / b,   K = (1 + delta) (eta2 + delta |A|_model)
where |A|_model sums the magnitudes of A's model terms. b is regularised to |b| >= b_min
(sign kept): it vanishes where v_xd = (m11/m22) vx. Near that set, and beyond it (a vessel
faster than its desired surge speed, braking), T from the law flips sign with small errors; and
with the desired velocity well off the bow the law makes sway by yawing away from it (it
regulates sway, not heading). On random scenes both ran boats into the obstacle they circled.
So T is blended into the heading moment below where the law cannot track (`_law_weight`: by
the margin m = v_xd - (m11/m22) vx over `lateral_band_mps`, and by the angle off the bow
between `heading_blend_start_rad` and `heading_blend_end_rad`).

Practical guards (docs/paper-notes.md, 4): when the desired velocity is more than `guard_enter_rad`
off the bow the sliding surfaces would be met driving astern, so a heading law turns the boat
first (integrators frozen) until it is within `guard_exit_rad`; integrators are also frozen while
the propellers saturate (anti-windup). The guard is scaled to the vessel by its model: a
critically damped second-order heading response of bandwidth w_n,

    T = m33 (w_n^2 e - 2 w_n w) + (m22 - m11) vx vy + d3 g3(w),      e = heading error,

and it keeps moving along the desired velocity as far as the heading allows (a boat stopped to
turn is a target for a moving obstacle): the surge reference is the desired velocity's
component along the bow, F . e_x, no further astern than half the desired speed, and no slower
than the vessel's `min_turn_speed_mps` (a boat that yaws only when moving ahead, like ArduPilot's
motorboat, turns on a circle instead of pivoting),

    f = m11 lambda1 (v_ref - vx) - m22 vy w + d1 g1(vx).

Surge reserve (`surge_reserve`): the allocation gives the yaw moment priority, so a heading
loop that saturates the moment leaves no common part, and a boat asked to move off ahead of
its bow pivots on the spot instead (seen on random scenes: after a switch to the next cycle a
vessel swung its bow 80 degrees at its top yaw rate, overshot and swung back, the propellers in
full differential throughout; it slowed from 0.9 to 0.07 m/s and a crosser closing at 0.54 m/s
hit it, `s1_01705_crossing`). While the boat is that slow to follow a desired velocity ahead
of it, `surge_reserve` of each propeller's limit is kept for the surge force: the turn is
slower, and the boat gets under way along it. At speed, or with the desired velocity abeam or
astern (the guard, a cusp between two obstacles), yaw priority is unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Optional

from .model import ModelParams, body_accelerations, dspow, spow, wrap_angle


@dataclass(frozen=True)
class ControllerConfig:
    lambda1: float = 2.0
    lambda2: float = 2.0
    eta1: float = 1.0
    eta2: float = 1.0
    boundary1: float = 0.1
    boundary2: float = 0.1
    uncertainty: float = 0.1
    b_min: float = 2.0
    guard_enter_rad: float = math.radians(100.0)
    guard_exit_rad: float = math.radians(45.0)
    guard_min_speed_mps: float = 0.05
    guard_bandwidth_rad_s: float = 1.5    # w_n of the guard's (and the fallback's) heading response
    lateral_band_mps: float = 0.1         # fallback band on v_xd - (m11/m22) v_x; 0: the SMC everywhere
    heading_blend_start_rad: float = math.radians(30.0)   # desired velocity this far off the bow:
    heading_blend_end_rad: float = math.radians(60.0)     # ... blend to the heading law (equal: off)
    surge_reserve: float = 0.5            # of each propeller's limit, kept for surge while slow


class ControlOutput(NamedTuple):
    f: float
    T: float
    s1: float
    s2: float
    mode: str                         # "smc" | "guard"


#: The surge reserve applies while the desired velocity is within 60 degrees of the bow (this
#: cosine), asks for at least this fraction of the speed cap, and the boat moves at under this
#: fraction of it along the bow (`surge_reserve`).
RESERVE_CONE_COSINE = 0.5
RESERVE_MIN_SPEED = 0.25
RESERVE_SLOW_FRACTION = 0.5

#: Below this desired speed (m/s) the desired velocity has no direction.
_NO_DIRECTION_MPS = 1e-9

#: The heading as (cos yaw, sin yaw): what a caller that has them passes as `heading`, so that
#: one step's laws take them once; None computes them from yaw (the same values).
Heading = Optional[tuple[float, float]]


def _unit(yaw: float, heading: Heading) -> tuple[float, float]:
    """(cos yaw, sin yaw), from `heading` when the caller has them."""
    return heading if heading is not None else (math.cos(yaw), math.sin(yaw))


def sat(x: float) -> float:
    return x if -1.0 <= x <= 1.0 else math.copysign(1.0, x)


class SlidingModeController:
    def __init__(self, model: ModelParams, config: ControllerConfig, min_turn_speed_mps: float = 0.0,
                 speed_cap_mps: float = math.inf):
        self.p = model
        self.c = config
        self.min_turn_speed = min_turn_speed_mps
        self.speed_cap = speed_cap_mps
        self.int_vx = 0.0
        self.int_vy = 0.0
        self.guard = False
        self.surge_limited = False
        self.law_weight = 1.0

    def surge(self, yaw: float, vx: float, vy: float, w: float, F, dF,
              surge_limit: float = math.inf, heading: Heading = None) -> tuple[float, float]:
        """(f, S1) of Eqs. 28-31; v_xd capped at `surge_limit` (held constant while capped)."""
        p, c = self.p, self.c
        cy, sy = _unit(yaw, heading)
        ex, ey = (cy, sy), (-sy, cy)
        vxd = F[0] * ex[0] + F[1] * ex[1]
        vyd = F[0] * ey[0] + F[1] * ey[1]
        dvxd = w * vyd + dF[0] * ex[0] + dF[1] * ex[1]
        self.surge_limited = vxd > surge_limit
        if self.surge_limited:
            vxd, dvxd = surge_limit, 0.0
        evx = vx - vxd
        s1 = evx + c.lambda1 * self.int_vx
        nominal = p.m11 * (dvxd - c.lambda1 * evx)
        fx = nominal - p.m22 * vy * w + p.d1 * spow(vx, p.alpha1)
        kx = c.uncertainty * (abs(nominal) + abs(p.m22 * vy * w) + p.d1 * abs(vx) ** p.alpha1) \
            + (1.0 + c.uncertainty) * p.m11 * c.eta1
        return fx - kx * sat(s1 / c.boundary1), s1

    def lateral(self, yaw: float, vx: float, vy: float, w: float, f: float, F, dF, ddF,
                heading: Heading = None):
        """(T, S2) of Eqs. 32-35, given the surge force f already chosen."""
        p, c = self.p, self.c
        cy, sy = _unit(yaw, heading)
        ex, ey = (cy, sy), (-sy, cy)
        vxd = F[0] * ex[0] + F[1] * ex[1]
        vyd = F[0] * ey[0] + F[1] * ey[1]
        dF_ex = dF[0] * ex[0] + dF[1] * ex[1]
        dF_ey = dF[0] * ey[0] + dF[1] * ey[1]
        ddF_ey = ddF[0] * ey[0] + ddF[1] * ey[1]
        dvxd = w * vyd + dF_ex
        dvyd = -w * vxd + dF_ey
        dvx, dvy, dw0 = body_accelerations(p, vx, vy, w, f, 0.0)
        evy = vy - vyd
        devy = dvy - dvyd
        s2 = devy + 2.0 * c.lambda2 * evy + c.lambda2 ** 2 * self.int_vy
        g2p = dspow(vy, p.alpha2)
        vy_dd_free = (-p.m11 * (dvx * w + vx * dw0) - p.d2 * g2p * dvy) / p.m22
        vyd_dd_free = -dw0 * vxd - w * dvxd + ddF_ey - w * dF_ex
        A = vy_dd_free - vyd_dd_free + 2.0 * c.lambda2 * devy + c.lambda2 ** 2 * evy
        A_model = (abs(p.m11 * dvx * w) + abs(p.m11 * vx * dw0) + abs(p.d2 * g2p * dvy)) / p.m22 \
            + abs(dw0 * vxd)
        b = (vxd - p.m11 / p.m22 * vx) / p.m33
        if abs(b) < c.b_min:
            b = math.copysign(c.b_min, b) if b != 0.0 else c.b_min
        K = (1.0 + c.uncertainty) * (c.eta2 + c.uncertainty * A_model)
        return (-A - K * sat(s2 / c.boundary2)) / b, s2

    def compute(self, yaw, vx, vy, w, F, dF, ddF_of_f, surge_limit: float = math.inf,
                heading: Heading = None) -> ControlOutput:
        """One control step. `ddF_of_f(f)` returns F'' for the body acceleration f implies;
        `surge_limit` caps the surge reference (the safety filter's speed along the bow)."""
        c = self.c
        heading = _unit(yaw, heading)
        speed = math.hypot(F[0], F[1])
        off = abs(wrap_angle(math.atan2(F[1], F[0]) - yaw)) if speed > 0 else 0.0
        if speed < c.guard_min_speed_mps:
            self.guard = False
        elif self.guard and off < c.guard_exit_rad:
            self.guard = False
        elif not self.guard and off > c.guard_enter_rad:
            self.guard = True
        if self.guard:
            return self._turn(yaw, vx, vy, w, F, speed, surge_limit, heading)
        f, s1 = self.surge(yaw, vx, vy, w, F, dF, surge_limit, heading)
        T, s2 = self.lateral(yaw, vx, vy, w, f, F, dF, ddF_of_f(f), heading)
        weight = self._law_weight(yaw, vx, F, off, heading)
        self.law_weight = weight
        if weight < 1.0:
            T = weight * T + (1.0 - weight) * self._heading_moment(yaw, vx, vy, w, F)
        return ControlOutput(f, T, s1, s2, "smc")

    def _law_weight(self, yaw, vx, F, off, heading: Heading = None) -> float:
        """Weight of the lateral sliding-mode law against the heading law (1: the law alone).

        The law regulates sway, not heading: with the desired velocity well off the bow it makes
        sway by yawing *away* from the desired velocity (m22 vy' = -m11 vx w ...), and near its
        singular set b -> 0 (and beyond, braking) T flips sign with small errors. Seen on random
        scenes both ran boats into what they were circling. So the law is used where it tracks
        (within `heading_blend_start_rad` of the bow, with b's numerator above
        `lateral_band_mps`), the heading law beyond `heading_blend_end_rad` or at b <= 0, and a
        linear blend between."""
        c = self.c
        weight = 1.0
        if c.lateral_band_mps > 0.0:
            cy, sy = _unit(yaw, heading)
            vxd = F[0] * cy + F[1] * sy
            weight = min(max((vxd - self.p.m11 / self.p.m22 * vx) / c.lateral_band_mps, 0.0), 1.0)
        lo, hi = c.heading_blend_start_rad, c.heading_blend_end_rad
        if hi > lo and off > lo:
            weight *= max(0.0, (hi - off) / (hi - lo))
        return weight

    def _heading_moment(self, yaw, vx, vy, w, F) -> float:
        """T of a critically damped heading response of bandwidth w_n toward F (computed torque).
        With no desired velocity (the ramps' first instant) there is no heading to turn to: the
        heading is held (atan2(0, 0) = 0 would turn every boat toward north)."""
        p = self.p
        err = wrap_angle(math.atan2(F[1], F[0]) - yaw) if math.hypot(F[0], F[1]) > _NO_DIRECTION_MPS else 0.0
        wn = self.c.guard_bandwidth_rad_s
        return p.m33 * (wn * wn * err - 2.0 * wn * w) + (p.m22 - p.m11) * vx * vy + p.d3 * spow(w, p.alpha3)

    def _turn(self, yaw, vx, vy, w, F, speed, surge_limit: float = math.inf,
              heading: Heading = None) -> ControlOutput:
        """The guard: turn toward F with the vessel's own inertia, moving along it meanwhile."""
        p, c = self.p, self.c
        T = self._heading_moment(yaw, vx, vy, w, F)
        cy, sy = _unit(yaw, heading)
        v_ref = max(F[0] * cy + F[1] * sy, -0.5 * speed)
        if self.min_turn_speed > 0.0:
            v_ref = max(v_ref, self.min_turn_speed)
        v_ref = min(v_ref, surge_limit)
        f = p.m11 * c.lambda1 * (v_ref - vx) - p.m22 * vy * w + p.d1 * spow(vx, p.alpha1)
        return ControlOutput(f, T, 0.0, 0.0, "guard")

    def surge_reserve(self, yaw: float, vx: float, F, heading: Heading = None) -> float:
        """The share of each propeller's limit the allocation keeps for the surge force
        (`allocation.allocate`): `surge_reserve` while the boat is slow to follow a desired
        velocity ahead of it (within 60 degrees of the bow, RESERVE_CONE_COSINE; at least
        RESERVE_MIN_SPEED of the cap; the surge speed under RESERVE_SLOW_FRACTION of its
        component along the bow), else none (yaw priority alone)."""
        if self.c.surge_reserve <= 0.0:
            return 0.0
        speed = math.hypot(F[0], F[1])
        cy, sy = _unit(yaw, heading)
        vxd = F[0] * cy + F[1] * sy
        slow = vx < RESERVE_SLOW_FRACTION * vxd
        ahead = vxd >= RESERVE_CONE_COSINE * speed
        asked = speed >= RESERVE_MIN_SPEED * self.speed_cap
        return self.c.surge_reserve if slow and ahead and asked else 0.0

    def integrate(self, dt: float, yaw, vx, vy, F, saturated: bool, heading: Heading = None):
        """Advance the surface integrals, frozen while saturated or in the guard (the surge
        integral also while its reference was capped, the sway one in proportion to the
        lateral law's weight)."""
        if saturated or self.guard or dt <= 0.0:
            return
        c, s = _unit(yaw, heading)
        if not self.surge_limited:
            self.int_vx += dt * (vx - (F[0] * c + F[1] * s))
        # the sway integral only as far as the lateral law is in use (no wind-up under the
        # heading law, which would saturate the moment when the law takes over again)
        self.int_vy += self.law_weight * dt * (vy - (-F[0] * s + F[1] * c))
