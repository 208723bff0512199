"""Fifth-order transitions of the paper.

- `QuinticRamp`: a gain going from v0 to v1 over [t0, t1] with zero first and second
  derivatives at both ends (Eqs. 5-6 for k_i, Eqs. 12-13 for Omega; v0 = v1/100 there).
- `QuinticBlend`: the continuity term g(t) of Eqs. 20-22, which starts at given value, rate and
  curvature and reaches zero with zero rate and curvature at t1.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property


@dataclass(frozen=True)
class QuinticRamp:
    """v(t) = v0 + (v1 - v0) * (10 s^3 - 15 s^4 + 6 s^5), s = (t - t0)/(t1 - t0), clamped."""

    t0: float
    t1: float
    v0: float
    v1: float

    @staticmethod
    def from_final(t0: float, duration: float, final: float, start_fraction: float = 0.01):
        """The paper's ramp: from 1% to 100% of the final value over `duration` seconds."""
        return QuinticRamp(t0, t0 + duration, final * start_fraction, final)

    def value(self, t: float) -> float:
        if t <= self.t0:
            return self.v0
        if t >= self.t1:
            return self.v1
        s = (t - self.t0) / (self.t1 - self.t0)
        return self.v0 + (self.v1 - self.v0) * s * s * s * (10.0 + s * (-15.0 + 6.0 * s))

    def rate(self, t: float) -> float:
        if t <= self.t0 or t >= self.t1:
            return 0.0
        T = self.t1 - self.t0
        s = (t - self.t0) / T
        return (self.v1 - self.v0) * 30.0 * s * s * (1.0 - s) ** 2 / T

    def accel(self, t: float) -> float:
        if t <= self.t0 or t >= self.t1:
            return 0.0
        T = self.t1 - self.t0
        s = (t - self.t0) / T
        return (self.v1 - self.v0) * 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (T * T)


@dataclass(frozen=True)
class QuinticBlend:
    """g(t) = g0 + g0' dt + g0''/2 dt^2 + c3 dt^3 + c4 dt^4 + c5 dt^5 on [t0, t1], 0 after (Eq. 21).

    Boundary conditions (Eq. 22): g, g', g'' equal (g0, r0, q0) at t0 and vanish at t1.
    """

    t0: float
    t1: float
    g0: float
    r0: float = 0.0
    q0: float = 0.0

    @cached_property
    def _coeffs(self) -> tuple[float, float, float, float, float, float]:
        """(c0 .. c5) of Eq. 21, made once (the blend is read at several points every step)."""
        T = self.t1 - self.t0
        g0, r0, q0 = self.g0, self.r0, self.q0
        c3 = -(20.0 * g0 + 12.0 * r0 * T + 3.0 * q0 * T * T) / (2.0 * T ** 3)
        c4 = (30.0 * g0 + 16.0 * r0 * T + 3.0 * q0 * T * T) / (2.0 * T ** 4)
        c5 = -(12.0 * g0 + 6.0 * r0 * T + q0 * T * T) / (2.0 * T ** 5)
        return g0, r0, q0 / 2.0, c3, c4, c5

    def value(self, t: float) -> float:
        if t >= self.t1:
            return 0.0
        d = max(t - self.t0, 0.0)
        c0, c1, c2, c3, c4, c5 = self._coeffs
        return c0 + d * (c1 + d * (c2 + d * (c3 + d * (c4 + d * c5))))

    def rate(self, t: float) -> float:
        if t >= self.t1:
            return 0.0
        d = max(t - self.t0, 0.0)
        _, c1, c2, c3, c4, c5 = self._coeffs
        return c1 + d * (2 * c2 + d * (3 * c3 + d * (4 * c4 + d * 5 * c5)))

    def accel(self, t: float) -> float:
        if t >= self.t1:
            return 0.0
        d = max(t - self.t0, 0.0)
        _, _, c2, c3, c4, c5 = self._coeffs
        return 2 * c2 + d * (6 * c3 + d * (12 * c4 + d * 20 * c5))
