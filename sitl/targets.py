"""GUIDED targets from SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT, as Rover reads them
(GCS_MAVLink_Rover.cpp, handle_set_position_target_*).

type_mask: a position is used only when none of the x/y/z ignore bits is set, a velocity only
when none of vx/vy/vz is, and a message whose acceleration is not ignored (any of ax/ay/az set)
is refused with Rover's "Ignoring ...; set ACC_IGNORE in mask".

- GLOBAL_INT (frames GLOBAL, GLOBAL_INT, GLOBAL_RELATIVE_ALT(_INT), GLOBAL_TERRAIN_ALT(_INT)):
  a position -> go there (WP_RADIUS, then loiter); else a velocity -> heading atan2(vy, vx) and
  speed |v| limited to WP_SPEED/CRUISE_SPEED; a yaw replaces that heading and a yaw rate turns at
  that rate; with a velocity *and* a yaw or yaw rate, a negative vx means astern (Rover's
  speed_dir rule); yaw alone turns on the spot, yaw rate alone spins.
- LOCAL_NED (frames LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED): a position as Rover
  (LOCAL_NED from the origin; the others offset from the boat, BODY ones rotated by its heading);
  a velocity, yaw or yaw rate is tracked by the SITL's vector tracker (`guided.steer_throttle`),
  which does NOT apply Rover's speed_dir rule or speed limit (see docs/sitl.md).

Each parser returns an action (a callable taking the Navigator) or raises ValueError for
implausible input (non-finite, over 50 m/s); None for a message Rover would ignore.
"""

from __future__ import annotations

import math
from typing import Callable, Optional

from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm

from . import guided

POS_IGNORE = 0b111
VEL_IGNORE = 0b111 << 3
ACC_IGNORE = 0b111 << 6
MAX_SPEED = 50.0
GLOBAL_FRAMES = (d.MAV_FRAME_GLOBAL, d.MAV_FRAME_GLOBAL_INT, d.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                 d.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, d.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                 d.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)
LOCAL_FRAMES = (d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_LOCAL_OFFSET_NED, d.MAV_FRAME_BODY_NED,
                d.MAV_FRAME_BODY_OFFSET_NED)

Action = Callable[[object], None]


def _finite(*vals: float):
    for v in vals:
        if not math.isfinite(v):
            raise ValueError("non-finite field")


def valid_latlon(lat_e7: int, lon_e7: int) -> bool:
    return abs(lat_e7) <= 900_000_000 and abs(lon_e7) <= 1_800_000_000


def acc_refused(mask: int) -> bool:
    return not mask & ACC_IGNORE


def from_global_int(msg, now_us: int, origin: tuple[float, float], speed_default: float) -> Optional[Action]:
    """An action for the Navigator from SET_POSITION_TARGET_GLOBAL_INT (None: ignored)."""
    if msg.coordinate_frame not in GLOBAL_FRAMES:
        raise ValueError(f"unsupported frame {msg.coordinate_frame}")
    m = msg.type_mask
    use_pos, use_vel = not m & POS_IGNORE, not m & VEL_IGNORE
    use_yaw = not m & d.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    use_rate = not m & d.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    if use_pos and not valid_latlon(msg.lat_int, msg.lon_int):
        raise ValueError(f"latitude/longitude out of range ({msg.lat_int}, {msg.lon_int})")
    heading, speed = 0.0, 0.0
    if use_vel:
        _finite(msg.vx, msg.vy)
        if math.hypot(msg.vx, msg.vy) > MAX_SPEED:
            raise ValueError("velocity beyond 50 m/s")
        speed = min(math.hypot(msg.vx, msg.vy), speed_default)
        heading = math.atan2(msg.vy, msg.vx)
    if use_yaw:
        _finite(msg.yaw)
        heading = msg.yaw
    rate = 0.0
    if use_rate:
        _finite(msg.yaw_rate)
        rate = msg.yaw_rate
    if use_vel and (use_yaw or use_rate) and msg.vx < 0:
        speed = -speed                                   # Rover: negative vx with a yaw = astern
    if acc_refused(m):
        return None
    if use_pos:
        n, e = mm.global_to_local(origin[0], origin[1], msg.lat_int / 1e7, msg.lon_int / 1e7)
        return lambda nav: nav.guided_location(n, e)
    if use_vel and not use_rate:
        return lambda nav: nav.guided_heading_speed(heading, speed, now_us)
    if use_vel and use_rate:
        return lambda nav: nav.guided_rate_speed(rate, speed, now_us)
    if use_yaw and not use_rate:
        return lambda nav: nav.guided_heading_speed(heading, 0.0, now_us)
    if use_rate and not use_yaw:
        return lambda nav: nav.guided_rate_speed(rate, 0.0, now_us)
    return None


def from_local_ned(msg, now_us: int, state: tuple) -> Optional[Action]:
    """An action for the Navigator from SET_POSITION_TARGET_LOCAL_NED (None: ignored).

    `state` is the boat's (north, east, yaw, ...) at receipt, for the offset and body frames."""
    frame = msg.coordinate_frame
    if frame not in LOCAL_FRAMES:
        raise ValueError(f"unsupported frame {frame}")
    m = msg.type_mask
    use_pos, use_vel = not m & POS_IGNORE, not m & VEL_IGNORE
    body = frame in (d.MAV_FRAME_BODY_NED, d.MAV_FRAME_BODY_OFFSET_NED)
    t = guided.Target(t_us=now_us)
    if use_vel:
        _finite(msg.vx, msg.vy)
        if math.hypot(msg.vx, msg.vy) > MAX_SPEED:
            raise ValueError("velocity beyond 50 m/s")
        t.vn, t.ve, t.body = msg.vx, msg.vy, body
    elif use_pos:
        _finite(msg.x, msg.y)
        n, e, yaw = state[0], state[1], state[2]
        if frame == d.MAV_FRAME_LOCAL_NED:
            tn, te = msg.x, msg.y
        elif body:
            c, s = math.cos(yaw), math.sin(yaw)
            tn, te = n + msg.x * c - msg.y * s, e + msg.x * s + msg.y * c
        else:
            tn, te = n + msg.x, e + msg.y
        if acc_refused(m):
            return None
        return lambda nav: nav.guided_location(tn, te)
    else:
        t.vn, t.ve = 0.0, 0.0
    if not m & d.POSITION_TARGET_TYPEMASK_YAW_IGNORE:
        _finite(msg.yaw)
        t.yaw = msg.yaw
    elif not m & d.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE:
        _finite(msg.yaw_rate)
        t.yaw_rate = msg.yaw_rate
    return lambda nav: nav.guided_velocity(t)
