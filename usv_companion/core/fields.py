"""The two ODE vector fields of the paper, as desired global velocities (m/s, NED).

- `TargetField` (Eq. 4 with Eq. 2): p_dot = v_t - k(t) (p - p_t(t)). The target's own velocity
  v_t is added: Eq. 4 is written for the relative position, and without it a moving target is
  trailed at a steady lag of about |v_t|/k and never caught.
- `LimitCycleField` (Eqs. 7-9, 14-17): x_dot = h(x, t) - k(t) x ell(x, t) relative to the
  ellipse centre, plus the centre's velocity (x_o_dot, y_o_dot). h is the motion of a particle
  on the moving, rotating ellipse (Eq. 16). The paper's phase factor (Omega + Omega_dot t) grows
  with absolute time t; the phase rate used here is Omega(t) itself (docs/paper-notes.md, 2.1), which is
  bounded by Omega_bar and keeps the ellipse invariant exactly.

In NED, Omega > 0 (the paper's "CCW", from x toward y) turns clockwise on a north-up map.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .ramps import QuinticRamp
from .types import EllipseObstacle, TargetState


class TargetField(NamedTuple):
    """Eq. 4 around a target measured at time `t_ref`, extrapolated at its velocity. (Named
    tuples, as the per-step inputs: the planner makes a field every step to follow the newest
    measurement.)"""

    target: TargetState
    t_ref: float
    gain: QuinticRamp

    def velocity(self, north: float, east: float, t: float) -> tuple[float, float]:
        k = self.gain.value(t)
        dt = t - self.t_ref
        tg = self.target
        return (tg.vn - k * (north - (tg.north + tg.vn * dt)),
                tg.ve - k * (east - (tg.east + tg.ve * dt)))


class LimitCycleField(NamedTuple):
    """Eq. 17 for one (already inflated) ellipse measured at `t_ref`.

    `direction` is +1 for Omega > 0 (clockwise on a north-up map) and -1 for Omega < 0.
    """

    obstacle: EllipseObstacle
    t_ref: float
    gain: QuinticRamp
    rate: QuinticRamp          # |Omega|(t), positive
    direction: int

    def velocity(self, north: float, east: float, t: float) -> tuple[float, float]:
        ob = self.obstacle
        dt = t - self.t_ref
        x1 = north - (ob.north + ob.vn * dt)
        x2 = east - (ob.east + ob.ve * dt)
        phi = ob.orientation + ob.turn_rate * dt
        h1, h2, ell = cycle_terms(x1, x2, ob.a, ob.b, phi, ob.turn_rate,
                                  self.direction * self.rate.value(t))
        k = self.gain.value(t)
        return ob.vn + h1 - k * x1 * ell, ob.ve + h2 - k * x2 * ell


def cycle_terms(x1: float, x2: float, a: float, b: float, phi: float, phi_dot: float,
                omega: float) -> tuple[float, float, float]:
    """(h1, h2, ell) of Eqs. 15, 16 and 9 at the relative position (x1, x2)."""
    c, s = math.cos(phi), math.sin(phi)
    he11 = (a * a - b * b) * s * c
    he12 = a * a * c * c + b * b * s * s
    he21 = b * b * c * c + a * a * s * s
    w = omega / (a * b)
    h1 = -x2 * phi_dot + w * (he11 * x1 - he12 * x2)
    h2 = x1 * phi_dot + w * (he21 * x1 - he11 * x2)
    u = (c * x1 + s * x2) / a
    v = (-s * x1 + c * x2) / b
    return h1, h2, u * u + v * v - 1.0
