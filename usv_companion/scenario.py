"""A scenario: the world a mission runs in (vessel start, target motion, obstacles) and the
settings of the offline simulation. Loaded from YAML by `usv_companion.config`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

from .core.pilot import PilotConfig
from .core.types import EllipseObstacle, TargetState


@dataclass(frozen=True)
class TargetMotion:
    """Holds at its start for `hold_s`, then moves at (vn, ve), or along `waypoints` at `speed_mps`."""

    north: float
    east: float
    hold_s: float = 0.0
    vn: float = 0.0
    ve: float = 0.0
    waypoints: tuple[tuple[float, float], ...] = ()
    speed_mps: float = 0.0

    def state(self, t: float) -> TargetState:
        moving = t > self.hold_s
        tm = max(t - self.hold_s, 0.0)
        if self.waypoints:
            return self._along_waypoints(tm, moving)
        return TargetState(self.north + self.vn * tm, self.east + self.ve * tm,
                           self.vn if moving else 0.0, self.ve if moving else 0.0)

    def _along_waypoints(self, tm: float, moving: bool) -> TargetState:
        pts = ((self.north, self.east),) + tuple(self.waypoints)
        remaining = tm * self.speed_mps
        for (n0, e0), (n1, e1) in zip(pts, pts[1:]):
            seg = math.hypot(n1 - n0, e1 - e0)
            if seg == 0.0:
                continue
            if remaining <= seg:
                u = remaining / seg
                k = self.speed_mps / seg if moving else 0.0
                return TargetState(n0 + u * (n1 - n0), e0 + u * (e1 - e0), k * (n1 - n0), k * (e1 - e0))
            remaining -= seg
        n, e = pts[-1]
        return TargetState(n, e, 0.0, 0.0)


def obstacles_at(initial: tuple[EllipseObstacle, ...], t: float,
                 course_rates: tuple[float, ...] = ()) -> list[EllipseObstacle]:
    """Each obstacle advanced from t = 0: constant velocity and turn rate, or, where
    `course_rates[i]` is not zero, along a circular arc whose velocity turns at that rate
    (rad/s, clockwise on a north-up map), a vessel turning at constant speed."""
    if not course_rates:
        return [ob.at(t) for ob in initial]
    return [ob.at(t) if w == 0.0 else _on_arc(ob, w, t) for ob, w in zip(initial, course_rates)]


def _on_arc(ob: EllipseObstacle, rate: float, t: float) -> EllipseObstacle:
    """The obstacle after t seconds on an arc: v(t) = R(rate t) v0, p(t) = p0 + int v."""
    c, s = math.cos(rate * t), math.sin(rate * t)
    vn, ve = ob.vn, ob.ve
    dn = (vn * s + ve * (c - 1.0)) / rate
    de = (vn * (1.0 - c) + ve * s) / rate
    return EllipseObstacle(ob.id, ob.north + dn, ob.east + de, ob.a, ob.b,
                           ob.orientation + ob.turn_rate * t, vn * c - ve * s, vn * s + ve * c,
                           ob.turn_rate)


@dataclass(frozen=True)
class PlantTruth:
    """How the simulated vessel differs from the model the Pilot uses."""

    scale: dict = field(default_factory=dict)        # e.g. {"m11": 1.05, "d2": 0.9}
    thruster_time_constant_s: float = 0.0
    current_n: float = 0.0
    current_e: float = 0.0
    yaw_reference_speed_mps: float = 0.0             # > 0: yaw moment scaled by vx / this (motorboat)


@dataclass(frozen=True)
class SimulationSettings:
    duration_s: float = 90.0
    dt_s: float = 0.01                    # plant integration step
    control_period_s: float = 0.01        # feedback rate of the Pilot
    seed: int = 0
    position_noise_m: float = 0.0
    heading_noise_rad: float = 0.0
    catch_radius_m: float = 0.1
    collision_model: str = "point"        # "point" (the paper's) or "hull" (rectangle of the hull)
    stop_when_caught_s: Optional[float] = None


@dataclass(frozen=True)
class Scenario:
    name: str
    source: str
    pilot: PilotConfig
    start_north: float
    start_east: float
    start_yaw: float
    target: TargetMotion
    obstacles: tuple[EllipseObstacle, ...]
    simulation: SimulationSettings
    truth: PlantTruth
    description: str = ""
    sitl: dict = field(default_factory=dict)   # the raw `sitl:` section, validated by sitl.config
    course_rates: tuple[float, ...] = ()       # per obstacle: rate its velocity turns (rad/s)

    def obstacles_at(self, t: float) -> list[EllipseObstacle]:
        """The scenario's obstacles at time t (see `obstacles_at`)."""
        return obstacles_at(self.obstacles, t, self.course_rates)
