"""Builders and readers for the messages the SITL and the companion daemon exchange.

Builders return dialect message objects (send them with ``link.send(msg)``); readers turn
received messages into core types and raise `BadMessage` (a ValueError) on non-finite or
out-of-range fields.
Local NED <-> lat/lon uses ArduPilot's flat-earth scaling, so round trips match Rover's own.
"""

from __future__ import annotations

import math

from usv_companion.core.types import EllipseObstacle

from . import dialect as d

class BadMessage(ValueError):
    """A received message whose fields cannot be used (non-finite, out of range, unsupported).

    The one kind of error a message reader may raise for its input: receivers drop and count
    such messages; any other exception is a bug and propagates.
    """


#: the messages each pose source is assembled from (position first; ATTITUDE gives the heading
#: of the position messages and the vehicle clock that stamps camera poses): what the daemon
#: asks the autopilot to stream, and what the SITL streams at its pose rate
POSE_MESSAGES: dict[str, tuple[str, ...]] = {
    "odometry": ("ODOMETRY",),
    "local_position": ("LOCAL_POSITION_NED", "ATTITUDE"),
    "global_position": ("GLOBAL_POSITION_INT", "ATTITUDE"),
    "camera": ("ATTITUDE",),
}


def pose_message_ids(*sources: str) -> tuple[int, ...]:
    """MAVLink ids of the messages of `POSE_MESSAGES[source]` for each source (each id once)."""
    names = dict.fromkeys(n for s in sources for n in POSE_MESSAGES.get(s, ()))
    return tuple(getattr(d, f"MAVLINK_MSG_ID_{name}") for name in names)


#: metres per degree of latitude (ArduPilot LOCATION_SCALING_FACTOR, Earth radius 6378100 m).
METRES_PER_DEG = 0.011131884502145034 * 1e7

def local_to_global(home_lat: float, home_lon: float, north: float, east: float) -> tuple[float, float]:
    """(lat, lon) in degrees of a point `north`, `east` metres from home."""
    lat = home_lat + north / METRES_PER_DEG
    lon = home_lon + east / (METRES_PER_DEG * _lon_scale(home_lat))
    return lat, lon


def global_to_local(home_lat: float, home_lon: float, lat: float, lon: float) -> tuple[float, float]:
    """(north, east) metres from home of a point at (lat, lon) degrees."""
    return (lat - home_lat) * METRES_PER_DEG, (lon - home_lon) * METRES_PER_DEG * _lon_scale(home_lat)


def _lon_scale(lat: float) -> float:
    return max(math.cos(math.radians(lat)), 0.01)


def yaw_quaternion(yaw: float) -> list[float]:
    """[w, x, y, z] of a level attitude with heading `yaw` (rad, clockwise from north)."""
    return [math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)]


def heading_cdeg(yaw: float) -> int:
    """Heading in centidegrees, 0..35999."""
    return int(round(math.degrees(yaw) * 100.0)) % 36000


# --- project dialect ------------------------------------------------------------------------
def ellipse_obstacle(ob: EllipseObstacle, time_usec: int, simulated: bool = False,
                     removed: bool = False) -> d.MAVLink_usv_ellipse_obstacle_message:
    """USV_ELLIPSE_OBSTACLE for one obstacle (local NED, orientation from north toward east)."""
    flags = d.USV_ELLIPSE_FLAGS_VELOCITY_VALID | d.USV_ELLIPSE_FLAGS_TURN_RATE_VALID
    if ob.vn == 0.0 and ob.ve == 0.0 and ob.turn_rate == 0.0:
        flags |= d.USV_ELLIPSE_FLAGS_STATIC
    if simulated:
        flags |= d.USV_ELLIPSE_FLAGS_SIMULATED
    if removed:
        flags |= d.USV_ELLIPSE_FLAGS_REMOVED
    return d.MAVLink_usv_ellipse_obstacle_message(
        int(time_usec), int(ob.id) & 0xFFFF, d.MAV_FRAME_LOCAL_NED, flags, ob.north, ob.east,
        ob.a, ob.b, ob.orientation, ob.vn, ob.ve, ob.turn_rate)


def ellipse_from_message(msg) -> EllipseObstacle:
    """EllipseObstacle from USV_ELLIPSE_OBSTACLE; BadMessage if a field is unusable."""
    vals = (msg.north, msg.east, msg.semi_major, msg.semi_minor, msg.orientation)
    if not all(math.isfinite(v) for v in vals):
        raise BadMessage("non-finite ellipse field")
    if msg.frame != d.MAV_FRAME_LOCAL_NED:
        raise BadMessage(f"unsupported frame {msg.frame}")
    if not (msg.semi_major > 0.0 and 0.0 < msg.semi_minor <= msg.semi_major):
        raise BadMessage("semi-axes must satisfy semi_major >= semi_minor > 0")
    vn = msg.vn if msg.flags & d.USV_ELLIPSE_FLAGS_VELOCITY_VALID and math.isfinite(msg.vn) else 0.0
    ve = msg.ve if msg.flags & d.USV_ELLIPSE_FLAGS_VELOCITY_VALID and math.isfinite(msg.ve) else 0.0
    w = msg.turn_rate if msg.flags & d.USV_ELLIPSE_FLAGS_TURN_RATE_VALID and math.isfinite(msg.turn_rate) else 0.0
    return EllipseObstacle(msg.id, msg.north, msg.east, msg.semi_major, msg.semi_minor,
                           msg.orientation, vn, ve, w)


def exact_thrust(port_n: float, starboard_n: float, time_usec: int = 0, target_system: int = 1,
                 target_component: int = 1, stop: bool = False) -> d.MAVLink_usv_exact_thrust_message:
    """USV_EXACT_THRUST: propeller force demands in newtons."""
    flags = d.USV_THRUST_FLAGS_STOP if stop else 0
    return d.MAVLink_usv_exact_thrust_message(int(time_usec), target_system, target_component,
                                              flags, float(port_n), float(starboard_n))


def thrust_from_message(msg, limit_n: float = 1e4) -> tuple[float, float]:
    """(port_n, starboard_n) from USV_EXACT_THRUST; BadMessage if non-finite or beyond limit_n."""
    if msg.flags & d.USV_THRUST_FLAGS_STOP:
        return 0.0, 0.0
    p, s = msg.port_n, msg.starboard_n
    if not (math.isfinite(p) and math.isfinite(s)):
        raise BadMessage("non-finite thrust")
    if abs(p) > limit_n or abs(s) > limit_n:
        raise BadMessage(f"thrust beyond {limit_n} N")
    return p, s


# --- standard messages ----------------------------------------------------------------------
#: STATUSTEXT carries at most 50 characters
STATUSTEXT_LEN = 50


def statustext(severity: int, text: str) -> d.MAVLink_statustext_message:
    """STATUSTEXT of `text`, cut to the 50 characters the message holds."""
    return d.MAVLink_statustext_message(severity, text[:STATUSTEXT_LEN].encode())


def command_long(target_system: int, target_component: int, command: int,
                 *params: float) -> d.MAVLink_command_long_message:
    """COMMAND_LONG with up to seven parameters (the rest zero), first transmission."""
    p = list(params) + [0.0] * (7 - len(params))
    return d.MAVLink_command_long_message(target_system, target_component, command, 0, *p)


def param_name(raw) -> str:
    """A parameter id as text (bytes from a locally built message, str from a parsed one)."""
    name = raw.decode("ascii", "replace") if isinstance(raw, (bytes, bytearray)) else str(raw)
    return name.split("\0", 1)[0]


def rc_override(channels: dict[int, int], target_system: int = 1,
                target_component: int = 1) -> d.MAVLink_rc_channels_override_message:
    """RC_CHANNELS_OVERRIDE setting the given channels (1-based -> PWM µs); others unchanged.

    Unset channels 1-8 carry UINT16_MAX and 9-18 carry 0, both meaning "ignore this field".
    Use PWM 0 on channels 1-8 to release an override back to the RC radio.
    """
    vals = [0xFFFF] * 8 + [0] * 10
    for ch, pwm in channels.items():
        if not 1 <= ch <= 18:
            raise ValueError(f"RC channel {ch} out of 1..18")
        vals[ch - 1] = int(pwm)
    return d.MAVLink_rc_channels_override_message(target_system, target_component, *vals)


def ais_vessel(ob: EllipseObstacle, home_lat: float, home_lon: float, mmsi: int,
               name: str = "") -> d.MAVLink_ais_vessel_message:
    """AIS_VESSEL for an ellipse-shaped vessel: hull length 2a, beam 2b, heading = orientation."""
    lat, lon = local_to_global(home_lat, home_lon, ob.north, ob.east)
    speed = math.hypot(ob.vn, ob.ve)
    cog = math.atan2(ob.ve, ob.vn) if speed > 0 else ob.orientation
    half_len = min(int(round(ob.a)), 0xFFFF)
    half_beam = min(int(round(ob.b)), 0xFF)
    rot = int(round(math.degrees(ob.turn_rate) * 10.0))          # 0.1 deg/s, int8
    rot = max(-127, min(127, rot))
    flags = (d.AIS_FLAGS_POSITION_ACCURACY | d.AIS_FLAGS_VALID_COG | d.AIS_FLAGS_VALID_VELOCITY
             | d.AIS_FLAGS_VALID_TURN_RATE | d.AIS_FLAGS_VALID_DIMENSIONS | d.AIS_FLAGS_VALID_NAME)
    return d.MAVLink_ais_vessel_message(
        mmsi, int(round(lat * 1e7)), int(round(lon * 1e7)), heading_cdeg(cog), heading_cdeg(ob.orientation),
        min(int(round(speed * 100.0)), 0xFFFF), rot, d.AIS_NAV_STATUS_UNDER_WAY, d.AIS_TYPE_OTHER,
        half_len, half_len, half_beam, half_beam,
        b"", (name or f"OBST{ob.id}")[:20].encode(), 0, flags)
