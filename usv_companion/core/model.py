"""Planar vessel model: body dynamics (paper Eq. 26, Table II). The kinematics (Eq. 25) are
written out where they are integrated (the simulated plant, the estimator).

The drag terms use signed powers g_i(v) = sgn(v)|v|^alpha_i for all three axes (the paper writes
v_x^alpha_1, which is undefined for v_x < 0; docs/paper-notes.md, 2.6). In NED, T > 0 turns the bow to starboard, so
T = (f_port - f_starboard) * B / 2 and f = f_port + f_starboard (docs/paper-notes.md, 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace


@dataclass(frozen=True)
class ModelParams:
    """Rigid-body and damping coefficients of Eq. 26 (SI units)."""

    m11: float
    m22: float
    m33: float
    d1: float
    d2: float
    d3: float
    alpha1: float
    alpha2: float
    alpha3: float

    def scaled(self, **factors: float) -> "ModelParams":
        """A copy with named coefficients multiplied by the given factors."""
        return replace(self, **{k: getattr(self, k) * v for k, v in factors.items()})


#: Table II of the paper.
PAPER_MODEL = ModelParams(m11=1.956, m22=2.405, m33=0.043, d1=2.436, d2=12.992, d3=0.0564,
                          alpha1=1.510, alpha2=1.747, alpha3=1.592)


def spow(v: float, alpha: float) -> float:
    """Signed power sgn(v)|v|^alpha."""
    return math.copysign(abs(v) ** alpha, v) if v != 0.0 else 0.0


def dspow(v: float, alpha: float) -> float:
    """Derivative of the signed power: alpha |v|^(alpha-1) (0 at v = 0 for alpha > 1)."""
    return alpha * abs(v) ** (alpha - 1.0) if v != 0.0 else 0.0


def body_accelerations(p: ModelParams, vx: float, vy: float, w: float,
                       f: float, T: float) -> tuple[float, float, float]:
    """(dvx/dt, dvy/dt, domega/dt) from Eq. 26 for surge force f and yaw moment T."""
    g1 = abs(vx) ** p.alpha1
    g2 = abs(vy) ** p.alpha2
    g3 = abs(w) ** p.alpha3
    if vx < 0.0:
        g1 = -g1
    if vy < 0.0:
        g2 = -g2
    if w < 0.0:
        g3 = -g3
    dvx = (f + p.m22 * vy * w - p.d1 * g1) / p.m11
    dvy = (-p.m11 * vx * w - p.d2 * g2) / p.m22
    dw = (T - (p.m22 - p.m11) * vx * vy - p.d3 * g3) / p.m33
    return dvx, dvy, dw


def forces_to_wrench(port_n: float, starboard_n: float, separation_m: float) -> tuple[float, float]:
    """(surge force f, yaw moment T) of two propellers B apart (NED: port pushes bow to starboard)."""
    return port_n + starboard_n, (port_n - starboard_n) * separation_m / 2.0


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
