"""The simulated vessel's truth: Eq. 26 integrated by fixed-step RK4, propellers with a
first-order lag and saturation, and a water current. Its parameters are the plant's own, so a
controller tested against it meets model error rather than a copy of itself."""

from __future__ import annotations

import math
from dataclasses import dataclass

from usv_companion.core.model import ModelParams, forces_to_wrench, state_derivative, wrap_angle


@dataclass(frozen=True)
class PlantParams:
    model: ModelParams
    separation_m: float
    max_forward_n: float
    max_reverse_n: float
    thruster_time_constant_s: float = 0.0
    current_n: float = 0.0
    current_e: float = 0.0


class Plant:
    """Vessel state (north, east, yaw, vx, vy, omega) and propeller forces, advanced by `step`."""

    def __init__(self, params: PlantParams, north: float = 0.0, east: float = 0.0, yaw: float = 0.0):
        self.params = params
        self.state = (north, east, yaw, 0.0, 0.0, 0.0)
        self.port_n = 0.0
        self.starboard_n = 0.0
        self.port_failed = False
        self.starboard_failed = False

    def _clip(self, f: float) -> float:
        p = self.params
        return min(max(f, -p.max_reverse_n), p.max_forward_n)

    def step(self, dt: float, port_cmd_n: float, starboard_cmd_n: float,
             extra_force: tuple[float, float, float] = (0.0, 0.0, 0.0)):
        """Advance dt seconds with the given propeller force demands (N).

        `extra_force` is a disturbance (surge N, sway N, yaw N m) in the body frame.
        """
        p = self.params
        port = 0.0 if self.port_failed else self._clip(port_cmd_n)
        stbd = 0.0 if self.starboard_failed else self._clip(starboard_cmd_n)
        tau = p.thruster_time_constant_s
        if tau > 0.0:
            a = 1.0 - math.exp(-dt / tau)
            self.port_n += a * (port - self.port_n)
            self.starboard_n += a * (stbd - self.starboard_n)
        else:
            self.port_n, self.starboard_n = port, stbd
        f, T = forces_to_wrench(self.port_n, self.starboard_n, p.separation_m)
        fx, fy, mz = extra_force
        m = p.model
        self.state = _rk4(self.state, dt, m, f + fx, T + mz, fy, p.current_n, p.current_e)

    @property
    def pose(self) -> tuple[float, float, float]:
        n, e, yaw = self.state[:3]
        return n, e, wrap_angle(yaw)

    def ground_velocity(self) -> tuple[float, float]:
        _, _, yaw, vx, vy, _ = self.state
        c, s = math.cos(yaw), math.sin(yaw)
        return vx * c - vy * s + self.params.current_n, vx * s + vy * c + self.params.current_e


def _rk4(x, dt, m, f, T, sway_force, cn, ce):
    def d(state):
        out = state_derivative(m, state, f, T, cn, ce)
        if sway_force:
            out = out[:4] + (out[4] + sway_force / m.m22,) + out[5:]
        return out
    k1 = d(x)
    k2 = d(tuple(xi + 0.5 * dt * ki for xi, ki in zip(x, k1)))
    k3 = d(tuple(xi + 0.5 * dt * ki for xi, ki in zip(x, k2)))
    k4 = d(tuple(xi + dt * ki for xi, ki in zip(x, k3)))
    return tuple(xi + dt / 6.0 * (a + 2 * b + 2 * c + e) for xi, a, b, c, e in zip(x, k1, k2, k3, k4))
