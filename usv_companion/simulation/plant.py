"""The simulated vessel's truth: Eq. 26 integrated by fixed-step RK4, propellers with a
first-order lag and saturation, and a water current. Its parameters are the plant's own, so a
controller tested against it meets model error rather than a copy of itself.

Speed-dependent yaw (`yaw_reference_speed_mps` > 0, the scenario's `plant.speed_dependent_yaw`):
the propellers' yaw moment is scaled by vx / v_ref, so it is Eq. 26's at the forward speed v_ref,
zero at rest (the boat cannot pivot) and reversed astern. This is how ArduPilot's motorboat SITL
model (libraries/SITL/SIM_Sailboat.cpp) turns: its yaw rate is that of a circle driven at the
current forward speed, proportional to it and to the sign of it. Disturbance moments are not
scaled."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..core.model import ModelParams, forces_to_wrench, wrap_angle
from ..scenario import Scenario


@dataclass(frozen=True)
class PlantParams:
    model: ModelParams
    separation_m: float
    max_forward_n: float
    max_reverse_n: float
    thruster_time_constant_s: float = 0.0
    current_n: float = 0.0
    current_e: float = 0.0
    yaw_reference_speed_mps: float = 0.0     # > 0: speed-dependent yaw (see the module docstring)


class Plant:
    """Vessel state (north, east, yaw, vx, vy, omega) and propeller forces, advanced by `step`."""

    def __init__(self, params: PlantParams, north: float = 0.0, east: float = 0.0, yaw: float = 0.0):
        self.params = params
        self.state = (north, east, yaw, 0.0, 0.0, 0.0)
        self.port_n = 0.0
        self.starboard_n = 0.0
        self.port_failed = False
        self.starboard_failed = False
        self.current = (params.current_n, params.current_e)   # current of the last step

    def _clip(self, f: float) -> float:
        p = self.params
        return min(max(f, -p.max_reverse_n), p.max_forward_n)

    def step(self, dt: float, port_cmd_n: float, starboard_cmd_n: float,
             extra_force: tuple[float, float, float] = (0.0, 0.0, 0.0),
             current: tuple[float, float] | None = None):
        """Advance dt seconds with the given propeller force demands (N).

        `extra_force` is a disturbance (surge N, sway N, yaw N m) in the body frame; `current`
        (north, east m/s) replaces the constant current of the parameters for this step.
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
        cn, ce = (p.current_n, p.current_e) if current is None else current
        self.current = (cn, ce)
        if p.yaw_reference_speed_mps > 0.0:
            self.state = _rk4(self.state, dt, m, f + fx, mz, fy, cn, ce, T / p.yaw_reference_speed_mps)
        else:
            self.state = _rk4(self.state, dt, m, f + fx, T + mz, fy, cn, ce)

    @property
    def pose(self) -> tuple[float, float, float]:
        n, e, yaw = self.state[:3]
        return n, e, wrap_angle(yaw)

    def ground_velocity(self) -> tuple[float, float]:
        _, _, yaw, vx, vy, _ = self.state
        c, s = math.cos(yaw), math.sin(yaw)
        cn, ce = self.current
        return vx * c - vy * s + cn, vx * s + vy * c + ce


def _rk4(x, dt, m, f, T, sway_force, cn, ce, T_per_speed=0.0):
    """One classical Runge-Kutta step of Eqs. 25-26 plus current and a sway disturbance; the yaw
    moment is T + T_per_speed * vx (the speed-dependent yaw; 0: a constant T).

    `core.model.body_accelerations` written out four times with the same arithmetic (so the
    same rounding): the plant is the SITL's inner loop and calls cost more than the algebra."""
    cos, sin = math.cos, math.sin
    m11, m22, m33, d1, d2, d3 = m.m11, m.m22, m.m33, m.d1, m.d2, m.d3
    a1, a2, a3 = m.alpha1, m.alpha2, m.alpha3
    nm11, dm = -m11, m22 - m11
    sway = sway_force / m22
    n, e, yaw, vx, vy, w = x
    h = 0.5 * dt

    # k1 at (yaw, vx, vy, w)
    c, s = cos(yaw), sin(yaw)
    Tk = T + T_per_speed * vx if T_per_speed else T
    g1, g2, g3 = abs(vx) ** a1, abs(vy) ** a2, abs(w) ** a3
    if vx < 0.0:
        g1 = -g1
    if vy < 0.0:
        g2 = -g2
    if w < 0.0:
        g3 = -g3
    k1n, k1e, k1y = vx * c - vy * s + cn, vx * s + vy * c + ce, w
    k1u = (f + m22 * vy * w - d1 * g1) / m11
    k1v = (nm11 * vx * w - d2 * g2) / m22 + sway
    k1w = (Tk - dm * vx * vy - d3 * g3) / m33

    # k2
    y2, u2, v2, w2 = yaw + h * k1y, vx + h * k1u, vy + h * k1v, w + h * k1w
    c, s = cos(y2), sin(y2)
    Tk = T + T_per_speed * u2 if T_per_speed else T
    g1, g2, g3 = abs(u2) ** a1, abs(v2) ** a2, abs(w2) ** a3
    if u2 < 0.0:
        g1 = -g1
    if v2 < 0.0:
        g2 = -g2
    if w2 < 0.0:
        g3 = -g3
    k2n, k2e, k2y = u2 * c - v2 * s + cn, u2 * s + v2 * c + ce, w2
    k2u = (f + m22 * v2 * w2 - d1 * g1) / m11
    k2v = (nm11 * u2 * w2 - d2 * g2) / m22 + sway
    k2w = (Tk - dm * u2 * v2 - d3 * g3) / m33

    # k3
    y3, u3, v3, w3 = yaw + h * k2y, vx + h * k2u, vy + h * k2v, w + h * k2w
    c, s = cos(y3), sin(y3)
    Tk = T + T_per_speed * u3 if T_per_speed else T
    g1, g2, g3 = abs(u3) ** a1, abs(v3) ** a2, abs(w3) ** a3
    if u3 < 0.0:
        g1 = -g1
    if v3 < 0.0:
        g2 = -g2
    if w3 < 0.0:
        g3 = -g3
    k3n, k3e, k3y = u3 * c - v3 * s + cn, u3 * s + v3 * c + ce, w3
    k3u = (f + m22 * v3 * w3 - d1 * g1) / m11
    k3v = (nm11 * u3 * w3 - d2 * g2) / m22 + sway
    k3w = (Tk - dm * u3 * v3 - d3 * g3) / m33

    # k4
    y4, u4, v4, w4 = yaw + dt * k3y, vx + dt * k3u, vy + dt * k3v, w + dt * k3w
    c, s = cos(y4), sin(y4)
    Tk = T + T_per_speed * u4 if T_per_speed else T
    g1, g2, g3 = abs(u4) ** a1, abs(v4) ** a2, abs(w4) ** a3
    if u4 < 0.0:
        g1 = -g1
    if v4 < 0.0:
        g2 = -g2
    if w4 < 0.0:
        g3 = -g3
    k4n, k4e, k4y = u4 * c - v4 * s + cn, u4 * s + v4 * c + ce, w4
    k4u = (f + m22 * v4 * w4 - d1 * g1) / m11
    k4v = (nm11 * u4 * w4 - d2 * g2) / m22 + sway
    k4w = (Tk - dm * u4 * v4 - d3 * g3) / m33

    r = dt / 6.0
    return (n + r * (k1n + 2.0 * k2n + 2.0 * k3n + k4n),
            e + r * (k1e + 2.0 * k2e + 2.0 * k3e + k4e),
            yaw + r * (k1y + 2.0 * k2y + 2.0 * k3y + k4y),
            vx + r * (k1u + 2.0 * k2u + 2.0 * k3u + k4u),
            vy + r * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
            w + r * (k1w + 2.0 * k2w + 2.0 * k3w + k4w))


def plant_for(scenario: Scenario) -> Plant:
    """The plant of a scenario: its vessel with the truth's model scaling, lag and current."""
    v = scenario.pilot.vessel
    truth = scenario.truth
    tau = truth.thruster_time_constant_s or v.thruster_time_constant_s
    params = PlantParams(v.model.scaled(**truth.scale), v.separation_m, v.max_forward_n,
                         v.max_reverse_n, tau, truth.current_n, truth.current_e,
                         truth.yaw_reference_speed_mps)
    return Plant(params, scenario.start_north, scenario.start_east, scenario.start_yaw)
