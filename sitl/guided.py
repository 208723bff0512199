"""Small stand-ins for Rover's steering and speed controllers, in [-1, 1] steering and throttle.

- `heading_speed`: Rover's "heading and speed" (calc_steering_to_heading + calc_throttle): the
  bow toward a heading, the forward speed toward a value (negative: astern);
- `rate_speed`: a turn rate and a forward speed (ACRO, STEERING, GUIDED turn-rate targets);
- `to_point`: the bearing and speed that bring the boat to a point (AR_WPNav in outline).

Not Rover's AR_AttitudeControl (no PID integrators, no acceleration shaping); enough for
GUIDED targets, missions and the autopilot modes of `sitl/navigation.py`.
"""

from __future__ import annotations

import math

from usv_companion.core.model import wrap_angle

MAX_TURN_RATE = 1.0        # rad/s asked of the turn-rate loop by heading control
HEADING_GAIN = 1.5         # rad/s per rad of heading error


def _clip(v: float) -> float:
    return max(-1.0, min(1.0, v))


def forward_speed(yaw: float, vn: float, ve: float) -> float:
    return vn * math.cos(yaw) + ve * math.sin(yaw)


def rate_steering(rate_d: float, yaw_rate: float, rate_p: float) -> float:
    """Steering for a turn rate: feed-forward (half scale at MAX_TURN_RATE) plus a P term."""
    return _clip(rate_d / MAX_TURN_RATE * 0.5 + rate_p * (rate_d - yaw_rate))


def speed_throttle(want: float, forward: float, v_max: float, speed_p: float, alpha: float = 1.0) -> float:
    """Throttle for a forward speed: the feed-forward of a hull whose drag grows as speed**alpha
    (top speed v_max at full throttle) plus a P term."""
    ff = math.copysign((abs(want) / max(v_max, 1e-3)) ** alpha, want) if want else 0.0
    return _clip(ff + speed_p * (want - forward))


def heading_speed(heading: float, speed: float, yaw: float, vn: float, ve: float, yaw_rate: float,
                  v_max: float, rate_p: float, speed_p: float,
                  turn_first: bool = True, alpha: float = 1.0) -> tuple[float, float]:
    """(steering, throttle): bow toward `heading`, forward speed toward `speed` (m/s, < 0 astern).

    With `turn_first` the speed is scaled by the cosine of the heading error (none beyond 90°),
    so the boat turns before it drives."""
    err = wrap_angle(heading - yaw)
    rate_d = max(-MAX_TURN_RATE, min(MAX_TURN_RATE, HEADING_GAIN * err))
    want = speed * max(math.cos(err), 0.0) if turn_first else speed
    return (rate_steering(rate_d, yaw_rate, rate_p),
            speed_throttle(want, forward_speed(yaw, vn, ve), v_max, speed_p, alpha))


def rate_speed(rate: float, speed: float, yaw: float, vn: float, ve: float, yaw_rate: float,
               v_max: float, rate_p: float, speed_p: float, alpha: float = 1.0) -> tuple[float, float]:
    """(steering, throttle) for a turn rate (rad/s, clockwise positive) and a forward speed."""
    return (rate_steering(rate, yaw_rate, rate_p),
            speed_throttle(speed, forward_speed(yaw, vn, ve), v_max, speed_p, alpha))


def to_point(north: float, east: float, tn: float, te: float, speed_max: float,
             radius: float) -> tuple[float, float, float]:
    """(bearing, speed, distance) toward (tn, te): full speed, slowing inside 3 radii."""
    dn, de = tn - north, te - east
    dist = math.hypot(dn, de)
    speed = speed_max * min(1.0, dist / max(3.0 * radius, 1e-3))
    return math.atan2(de, dn), speed, dist
