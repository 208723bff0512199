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

from ..core.model import ModelParams, body_accelerations, forces_to_wrench, wrap_angle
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
    moment is T + T_per_speed * vx (the speed-dependent yaw; 0: a constant T)."""
    def d(yaw, vx, vy, w):
        c, s = math.cos(yaw), math.sin(yaw)
        ax, ay, aw = body_accelerations(m, vx, vy, w, f, T + T_per_speed * vx if T_per_speed else T)
        return vx * c - vy * s + cn, vx * s + vy * c + ce, w, ax, ay + sway_force / m.m22, aw
    n, e, yaw, vx, vy, w = x
    h = 0.5 * dt
    k1 = d(yaw, vx, vy, w)
    k2 = d(yaw + h * k1[2], vx + h * k1[3], vy + h * k1[4], w + h * k1[5])
    k3 = d(yaw + h * k2[2], vx + h * k2[3], vy + h * k2[4], w + h * k2[5])
    k4 = d(yaw + dt * k3[2], vx + dt * k3[3], vy + dt * k3[4], w + dt * k3[5])
    r = dt / 6.0
    return tuple(xi + r * (a + 2.0 * b + 2.0 * c + q) for xi, a, b, c, q in zip(x, k1, k2, k3, k4))


def plant_for(scenario: Scenario) -> Plant:
    """The plant of a scenario: its vessel with the truth's model scaling, lag and current."""
    v = scenario.pilot.vessel
    truth = scenario.truth
    tau = truth.thruster_time_constant_s or v.thruster_time_constant_s
    params = PlantParams(v.model.scaled(**truth.scale), v.separation_m, v.max_forward_n,
                         v.max_reverse_n, tau, truth.current_n, truth.current_e,
                         truth.yaw_reference_speed_mps)
    return Plant(params, scenario.start_north, scenario.start_east, scenario.start_yaw)
