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
  a velocity, yaw or yaw rate by the same rules as GLOBAL_INT (headings rotated by the boat's
  heading in the BODY frames). So velocity only goes forward along the vector in every
  direction, and velocity plus yaw with vx < 0 drives astern (issue 10).

Each parser returns an action (a callable taking the Navigator) or raises ValueError for
implausible input (non-finite, over `MAX_SPEED`); None for a message Rover would ignore.
"""

from __future__ import annotations

import math
from typing import Callable, Optional

from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm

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


def _heading_speed(m: int, vx: float, vy: float, yaw: float, yaw_rate: float, now_us: int,
                   speed_default: float, yaw_offset: float = 0.0) -> Optional[Action]:
    """Rover's velocity/yaw/yaw-rate targets (both messages): the velocity's direction and
    length (at most the mode's default speed) become a heading and a forward speed; a yaw
    replaces the heading; with a velocity and a yaw or yaw rate a negative vx means astern,
    whatever the frame (Rover's speed_dir). `yaw_offset` rotates body-frame headings."""
    use_vel = not m & VEL_IGNORE
    use_yaw = not m & d.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    use_rate = not m & d.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    heading, speed = 0.0, 0.0
    if use_vel:
        _finite(vx, vy)
        if math.hypot(vx, vy) > MAX_SPEED:
            raise ValueError(f"velocity beyond {MAX_SPEED:g} m/s")
        speed = min(math.hypot(vx, vy), speed_default)
        heading = math.atan2(vy, vx) + yaw_offset
    if use_yaw:
        _finite(yaw)
        heading = yaw + yaw_offset
    rate = 0.0
    if use_rate:
        _finite(yaw_rate)
        rate = yaw_rate
    if use_vel and (use_yaw or use_rate) and vx < 0:
        speed = -speed                                   # Rover: negative vx with a yaw = astern
    if acc_refused(m):
        return None
    if use_vel and not use_rate:
        return lambda nav: nav.guided_heading_speed(heading, speed, now_us)
    if use_vel and use_rate:
        return lambda nav: nav.guided_rate_speed(rate, speed, now_us)
    if use_yaw and not use_rate:
        return lambda nav: nav.guided_heading_speed(heading, 0.0, now_us)
    if use_rate and not use_yaw:
        return lambda nav: nav.guided_rate_speed(rate, 0.0, now_us)
    return None


def from_global_int(msg, now_us: int, origin: tuple[float, float], speed_default: float) -> Optional[Action]:
    """An action for the Navigator from SET_POSITION_TARGET_GLOBAL_INT (None: ignored)."""
    if msg.coordinate_frame not in GLOBAL_FRAMES:
        raise ValueError(f"unsupported frame {msg.coordinate_frame}")
    m = msg.type_mask
    if not m & POS_IGNORE:
        if not valid_latlon(msg.lat_int, msg.lon_int):
            raise ValueError(f"latitude/longitude out of range ({msg.lat_int}, {msg.lon_int})")
        if acc_refused(m):
            return None
        n, e = mm.global_to_local(origin[0], origin[1], msg.lat_int / 1e7, msg.lon_int / 1e7)
        return lambda nav: nav.guided_location(n, e)
    return _heading_speed(m, msg.vx, msg.vy, msg.yaw, msg.yaw_rate, now_us, speed_default)


def from_local_ned(msg, now_us: int, state: tuple, speed_default: float) -> Optional[Action]:
    """An action for the Navigator from SET_POSITION_TARGET_LOCAL_NED (None: ignored).

    `state` is the boat's (north, east, yaw, ...) at receipt, for the offset and body frames."""
    frame = msg.coordinate_frame
    if frame not in LOCAL_FRAMES:
        raise ValueError(f"unsupported frame {frame}")
    m = msg.type_mask
    body = frame in (d.MAV_FRAME_BODY_NED, d.MAV_FRAME_BODY_OFFSET_NED)
    n, e, yaw = state[0], state[1], state[2]
    if not m & POS_IGNORE:
        _finite(msg.x, msg.y)
        if frame == d.MAV_FRAME_LOCAL_NED:
            tn, te = msg.x, msg.y                        # from the EKF origin
        elif body:
            c, s = math.cos(yaw), math.sin(yaw)
            tn, te = n + msg.x * c - msg.y * s, e + msg.x * s + msg.y * c
        else:
            tn, te = n + msg.x, e + msg.y
        if acc_refused(m):
            return None
        return lambda nav: nav.guided_location(tn, te)
    return _heading_speed(m, msg.vx, msg.vy, msg.yaw, msg.yaw_rate, now_us, speed_default,
                          yaw if body else 0.0)
