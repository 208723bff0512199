"""Plain value types shared by the core, the adapters and the simulators (SI units, NED).

The per-step inputs (Pose, TargetState, EllipseObstacle) are named tuples: immutable, and
cheap enough to build thousands of times a second on a Raspberry Pi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Optional


class Pose(NamedTuple):
    """Measured vessel pose: north, east (m) and yaw (rad, clockwise from north)."""

    north: float
    east: float
    yaw: float


class TargetState(NamedTuple):
    """Target position (m) and velocity (m/s) in local NED."""

    north: float
    east: float
    vn: float = 0.0
    ve: float = 0.0


class EllipseObstacle(NamedTuple):
    """An obstacle enclosed by an ellipse (paper Eq. 9, Table I).

    `orientation` is the angle of the semi-major axis from north toward east (rad);
    `turn_rate` its time derivative (rad/s); `vn`, `ve` the centre's velocity (m/s).
    """

    id: int
    north: float
    east: float
    a: float
    b: float
    orientation: float = 0.0
    vn: float = 0.0
    ve: float = 0.0
    turn_rate: float = 0.0

    def at(self, dt: float) -> "EllipseObstacle":
        """This obstacle extrapolated `dt` seconds ahead at constant velocity and turn rate."""
        return EllipseObstacle(self.id, self.north + self.vn * dt, self.east + self.ve * dt,
                               self.a, self.b, self.orientation + self.turn_rate * dt,
                               self.vn, self.ve, self.turn_rate)

    def inflated(self, margin: float) -> "EllipseObstacle":
        """The same ellipse with both semi-axes grown by `margin` metres."""
        if margin == 0.0:
            return self
        return EllipseObstacle(self.id, self.north, self.east, self.a + margin, self.b + margin,
                               self.orientation, self.vn, self.ve, self.turn_rate)


@dataclass(frozen=True)
class ThrustCommand:
    """Propeller forces (N, + pushes the boat forward) and normalised commands in [-1, 1]."""

    port_n: float
    starboard_n: float
    port_cmd: float
    starboard_cmd: float

    @staticmethod
    def zero() -> "ThrustCommand":
        return ThrustCommand(0.0, 0.0, 0.0, 0.0)

    def is_finite(self) -> bool:
        return all(math.isfinite(v) for v in (self.port_n, self.starboard_n,
                                              self.port_cmd, self.starboard_cmd))


@dataclass(slots=True)
class Status:
    """What the Pilot decided on one step, for logs, telemetry and tests."""

    t: float
    mode: str                      # "target" | "limit_cycle" | "guard" | "shield" | "idle"
    obstacle_id: Optional[int]     # active limit cycle, or None
    direction: Optional[str]       # "cw" | "ccw" on a north-up map, or None
    desired_vn: float
    desired_ve: float
    surge_force_n: float
    yaw_moment_nm: float
    s1: float
    s2: float
    saturated: bool
    distance_to_target_m: float
    switched: bool = False
    estimate: tuple = field(default=(0.0,) * 6)   # (north, east, yaw, vx, vy, omega)
