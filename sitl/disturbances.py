"""Seeded environmental disturbances: water current, wind force and irregular wave drift.

- Current: a mean (north, east) plus a slowly varying part, one first-order Gauss-Markov process
  per axis with the configured std and time constant.
- Wind: a mean force from a direction plus gusts (Gauss-Markov along the mean direction); an
  optional yaw moment from a centre of pressure `yaw_arm_m` ahead of the centre.
- Waves: a mean second-order drift force along the wave direction plus an irregular part, a sum
  of sinusoids with seeded periods in [period_min_s, period_max_s] and random phases.

All processes advance with `step(dt)`; the same seed gives the same sequence.
"""

from __future__ import annotations

import math

import numpy as np

from .config import Current, Waves, Wind


class BufferedNormals:
    """`rng.standard_normal()` drawn in blocks: the same sequence (a Generator fills an array
    with the draws it would make one at a time), without a numpy call per draw. Only for a
    generator nothing else draws from afterwards."""

    def __init__(self, rng: np.random.Generator, block: int = 1024):
        self.rng, self.block = rng, block
        self._buf: list[float] = []
        self._i = 0

    def standard_normal(self) -> float:
        i = self._i
        if i >= len(self._buf):
            self._buf = self.rng.standard_normal(self.block).tolist()
            i = 0
        self._i = i + 1
        return self._buf[i]


class GaussMarkov:
    """Exact discretisation of dx = -x/tau dt + sigma*sqrt(2/tau) dW (stationary std sigma)."""

    def __init__(self, rng: np.random.Generator, sigma: float, tau: float):
        self.rng, self.sigma, self.tau = rng, sigma, tau
        self.x = rng.standard_normal() * sigma if sigma > 0 else 0.0
        self._dt = None
        self._a = self._b = 0.0

    def step(self, dt: float) -> float:
        if self.sigma <= 0.0:
            self.x = 0.0
            self.rng.standard_normal()         # keep the stream aligned whatever the setting
            return 0.0
        if dt != self._dt:
            self._dt = dt
            self._a = math.exp(-dt / self.tau)
            self._b = math.sqrt(1.0 - self._a * self._a)
        self.x = self._a * self.x + self._b * self.sigma * self.rng.standard_normal()
        return self.x


class Disturbances:
    """Current (NED, m/s) and body-frame force (surge N, sway N, yaw N m) at the present time."""

    def __init__(self, current: Current, wind: Wind, waves: Waves, rng: np.random.Generator):
        self.t = 0.0
        self.current_n, self.current_e = current.north_mps, current.east_mps
        self._cur = (GaussMarkov(rng, current.variation_mps, current.time_constant_s),
                     GaussMarkov(rng, current.variation_mps, current.time_constant_s))
        self.wind_force, self.wind_from, self.yaw_arm = wind.force_n, wind.from_rad, wind.yaw_arm_m
        self._gust = GaussMarkov(rng, wind.gust_n, wind.gust_time_constant_s)
        self.wave_force, self.wave_toward, self.wave_var = waves.drift_force_n, waves.toward_rad, waves.variation_n
        k = waves.components
        periods = rng.uniform(waves.period_min_s, waves.period_max_s, k)
        self._w = [2.0 * math.pi / p for p in periods]
        self._phase = list(rng.uniform(0.0, 2.0 * math.pi, k))
        self._amp = 1.0 / math.sqrt(k / 2.0)      # unit std of the sum
        self.gust = 0.0
        self._wind_ned = (0.0, 0.0)
        self._ned = (0.0, 0.0)
        # from here on only the processes draw from rng (three normals a step, in order)
        normals = BufferedNormals(rng)
        for gm in (*self._cur, self._gust):
            gm.rng = normals

    def set_current_variation(self, sigma: float):
        for gm in self._cur:
            gm.sigma = sigma

    def set_gust(self, sigma: float):
        self._gust.sigma = sigma

    def step(self, dt: float):
        """Advance the random processes by dt and evaluate the forces for the new time."""
        self.t += dt
        self._cur[0].step(dt)
        self._cur[1].step(dt)
        self.gust = self._gust.step(dt)
        fw = self.wind_force + self.gust
        toward = self.wind_from + math.pi
        self._wind_ned = (fw * math.cos(toward), fw * math.sin(toward))
        fn, fe = self._wind_ned
        if self.wave_force or self.wave_var:
            t, cos = self.t, math.cos
            irregular = 0.0
            for w, p in zip(self._w, self._phase):
                irregular += cos(w * t + p)
            fv = self.wave_force + self.wave_var * self._amp * irregular
            fn += fv * math.cos(self.wave_toward)
            fe += fv * math.sin(self.wave_toward)
        self._ned = (fn, fe)

    def current(self) -> tuple[float, float]:
        return self.current_n + self._cur[0].x, self.current_e + self._cur[1].x

    def body_force(self, yaw: float) -> tuple[float, float, float]:
        """(surge N, sway N, yaw N m) on a hull heading `yaw`."""
        fn, fe = self._ned
        if fn == 0.0 and fe == 0.0:
            return 0.0, 0.0, 0.0
        c, s = math.cos(yaw), math.sin(yaw)
        fx, fy = fn * c + fe * s, -fn * s + fe * c
        if not self.yaw_arm:
            return fx, fy, 0.0
        wn, we = self._wind_ned
        return fx, fy, self.yaw_arm * (-wn * s + we * c)
