"""Simulated sensors: the noisy pose the vehicle reports and a 360° range sensor.

Noise is seeded white Gaussian noise, drawn once per measurement time so every pose message of
one instant agrees. The range sensor casts rays from the vessel centre against the ellipses
(exact ray-ellipse intersection) and reports centimetres per sector, as OBSTACLE_DISTANCE wants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usv_companion.core.model import wrap_angle
from usv_companion.core.types import EllipseObstacle


@dataclass(frozen=True)
class Measurement:
    t_us: int
    north: float
    east: float
    yaw: float
    vn: float
    ve: float
    yaw_rate: float


class PoseSensor:
    """Noisy pose from the true state; stds are live-settable attributes."""

    def __init__(self, rng: np.random.Generator, position_m=0.0, heading_rad=0.0,
                 velocity_mps=0.0, yaw_rate_rad_s=0.0):
        self.rng = rng
        self.position_m, self.heading_rad = position_m, heading_rad
        self.velocity_mps, self.yaw_rate_rad_s = velocity_mps, yaw_rate_rad_s

    def measure(self, t_us: int, north: float, east: float, yaw: float, vn: float, ve: float,
                yaw_rate: float, offset: tuple[float, float] = (0.0, 0.0)) -> Measurement:
        z = self.rng.standard_normal(6)          # always six draws: streams stay aligned
        return Measurement(t_us,
                           north + offset[0] + self.position_m * z[0],
                           east + offset[1] + self.position_m * z[1],
                           wrap_angle(yaw + self.heading_rad * z[2]),
                           vn + self.velocity_mps * z[3], ve + self.velocity_mps * z[4],
                           yaw_rate + self.yaw_rate_rad_s * z[5])


def ray_ranges(north: float, east: float, bearings: np.ndarray,
               obstacles: list[EllipseObstacle]) -> np.ndarray:
    """Distance along each bearing (rad, NED) to the nearest ellipse; inf where none; 0 inside."""
    out = np.full(bearings.shape, np.inf)
    if not obstacles:
        return out
    dn, de = np.cos(bearings), np.sin(bearings)
    for ob in obstacles:
        c, s = math.cos(ob.orientation), math.sin(ob.orientation)
        x1, x2 = north - ob.north, east - ob.east
        u0 = (c * x1 + s * x2) / ob.a
        v0 = (-s * x1 + c * x2) / ob.b
        C = u0 * u0 + v0 * v0 - 1.0
        if C <= 0.0:
            return np.zeros(bearings.shape)
        du = (c * dn + s * de) / ob.a
        dv = (-s * dn + c * de) / ob.b
        A = du * du + dv * dv
        B = u0 * du + v0 * dv
        disc = B * B - A * C
        with np.errstate(invalid="ignore"):
            hit = (-B - np.sqrt(disc)) / A
        hit = np.where((disc >= 0.0) & (hit >= 0.0), hit, np.inf)
        np.minimum(out, hit, out=out)
    return out


class RangeSensor:
    """72-sector (by default) body-frame range sensor, index 0 at the bow, clockwise."""

    def __init__(self, rng: np.random.Generator, sectors: int = 72, min_range_m: float = 0.2,
                 max_range_m: float = 20.0, noise_m: float = 0.0):
        self.rng, self.sectors = rng, sectors
        self.min_range_m, self.max_range_m, self.noise_m = min_range_m, max_range_m, noise_m
        self.increment_deg = 360.0 / sectors
        self._rel = np.radians(np.arange(sectors) * self.increment_deg)

    def scan_cm(self, north: float, east: float, yaw: float,
                obstacles: list[EllipseObstacle]) -> list[int]:
        r = ray_ranges(north, east, self._rel + yaw, obstacles)
        z = self.rng.standard_normal(self.sectors)
        if self.noise_m > 0.0:
            r = np.where(np.isfinite(r) & (r > 0.0), r + self.noise_m * z, r)
        max_cm = int(round(self.max_range_m * 100.0))
        min_cm = int(round(self.min_range_m * 100.0))
        out = []
        for v in r:
            if not math.isfinite(v) or v > self.max_range_m:
                out.append(max_cm + 1)                 # nothing within range
            elif v <= 0.0:
                out.append(0)                          # touching / inside
            else:
                out.append(max(min_cm, int(round(v * 100.0))))
        return out
