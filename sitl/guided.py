"""A small stand-in for Rover's GUIDED/AUTO controllers: track a velocity (or a point) with
steering from a turn-rate loop and throttle from a speed loop, both in [-1, 1].

Not Rover's AR_AttitudeControl; enough for planner-only companions (SET_POSITION_TARGET_LOCAL_NED
with a velocity and yaw or yaw rate) and for simple waypoint missions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from usv_companion.core.model import wrap_angle

MAX_TURN_RATE = 1.0        # rad/s asked of the turn-rate loop
HEADING_GAIN = 1.5         # rad/s per rad of heading error


@dataclass
class Target:
    vn: Optional[float] = None          # desired ground velocity (NED, m/s)
    ve: Optional[float] = None
    north: Optional[float] = None       # or a point to go to
    east: Optional[float] = None
    yaw: Optional[float] = None         # final heading (rad)
    yaw_rate: Optional[float] = None    # or a turn rate (rad/s)
    t_us: int = 0
    body: bool = False                  # vn, ve are forward/starboard (BODY_NED frames)
    offset: bool = False                # north, east are relative to the position at receipt


def steer_throttle(target: Target, yaw: float, vn: float, ve: float, yaw_rate: float,
                   v_max: float, rate_p: float,
                   speed_p: float) -> tuple[float, float]:
    """(steering, throttle) tracking the target's velocity (and yaw or yaw rate)."""
    dvn, dve = target.vn, target.ve
    speed_d = math.hypot(dvn or 0.0, dve or 0.0)
    if speed_d > 1e-3:
        heading_d = math.atan2(dve, dvn)
    elif target.yaw is not None:
        heading_d = target.yaw
    else:
        heading_d = None
    if target.yaw_rate is not None and speed_d <= 1e-3:
        rate_d = max(-MAX_TURN_RATE, min(MAX_TURN_RATE, target.yaw_rate))
        err = 0.0
    elif heading_d is not None:
        err = wrap_angle(heading_d - yaw)
        rate_d = max(-MAX_TURN_RATE, min(MAX_TURN_RATE, HEADING_GAIN * err))
    else:
        err, rate_d = 0.0, 0.0
    steering = rate_d / MAX_TURN_RATE * 0.5 + rate_p * (rate_d - yaw_rate)
    forward = vn * math.cos(yaw) + ve * math.sin(yaw)
    if abs(err) > math.pi / 2:
        throttle = 0.0                               # turn toward it first
    else:
        want = speed_d * math.cos(err)
        throttle = want / max(v_max, 1e-3) + speed_p * (want - forward)
    return max(-1.0, min(1.0, steering)), max(-1.0, min(1.0, throttle))


def velocity_to_point(north: float, east: float, tn: float, te: float, cruise: float,
                      radius: float) -> tuple[float, float, bool]:
    """Desired velocity toward (tn, te) at cruise speed, slowing inside 3 radii; arrived flag."""
    dn, de = tn - north, te - east
    dist = math.hypot(dn, de)
    if dist <= radius:
        return 0.0, 0.0, True
    speed = cruise * min(1.0, dist / (3.0 * radius))
    return speed * dn / dist, speed * de / dist, False
