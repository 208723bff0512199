"""Obstacle ellipses from standard MAVLink messages: AIS_VESSEL and OBSTACLE_DISTANCE.

Pure translators (no I/O): AIS_VESSEL's hull box becomes its minimum-area enclosing ellipse;
OBSTACLE_DISTANCE's range sectors become local NED points, clusters of neighbouring points and
an enclosing ellipse per cluster (paper Eq. 9 obstacles). Fields that cannot be used raise
`BadField`, which callers count and drop.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from usv_companion.core.types import EllipseObstacle
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink.messages import global_to_local

from ..core.enclosing import enclosing_ellipse

SQRT2 = math.sqrt(2.0)
UINT16_MAX = 0xFFFF
#: AIS_VESSEL turn_rate (int8, 0.1 deg/s): AIS "no turn information available".
AIS_TURN_RATE_UNKNOWN = -128
#: With AIS_FLAGS_TURN_RATE_SIGN_ONLY the rate is only known to exceed 5 deg per 30 s.
AIS_SIGN_ONLY_RATE = math.radians(5.0 / 30.0)
#: AIS saturates dimensions here; the LARGE_*_DIMENSION flags say the value is a lower bound.
AIS_LARGE_BOW_STERN_M = 511.0
AIS_LARGE_SIDE_M = 63.0

#: OBSTACLE_DISTANCE frames whose sector 0 (plus angle_offset) is north / the vehicle's bow.
NORTH_FRAMES = (d.MAV_FRAME_GLOBAL, d.MAV_FRAME_LOCAL_NED)
BODY_FRAMES = (d.MAV_FRAME_BODY_FRD, d.MAV_FRAME_LOCAL_FRD)


class BadField(ValueError):
    """A message field is non-finite, out of range or unsupported: drop the message."""


def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(float(v)):
            raise BadField(f"{name} is not finite")


# --- AIS_VESSEL ------------------------------------------------------------------------------
def ellipse_from_ais(msg, origin_lat: float, origin_lon: float, *, default_length_m: float = 10.0,
                     default_beam_m: float = 4.0,
                     inaccurate_margin_m: float = 10.0) -> tuple[int, EllipseObstacle]:
    """(MMSI, ellipse with id 0) of one AIS_VESSEL report, in local NED about the origin.

    The hull box (dimension_bow/stern/port/starboard, metres from the reported position)
    becomes its minimum-area enclosing ellipse, semi-axes sqrt(2) times the half-sides, centred
    on the box centre and oriented along the heading (COG when the heading is unavailable).
    With neither, the box may point anywhere: a circle about the reported position through the
    farthest corner. Dimensions without AIS_FLAGS_VALID_DIMENSIONS, or zero ("not available" in
    AIS), take `default_length_m` x `default_beam_m` centred on the position; LARGE_* flags make
    the value a lower bound of 511 m / 63 m. Without AIS_FLAGS_POSITION_ACCURACY (error
    > 10 m) both semi-axes grow by `inaccurate_margin_m`. Velocity is SOG along COG when both
    are valid, else zero; see `ais_has_velocity`, `ais_has_turn_rate`.
    """
    _finite("origin", origin_lat, origin_lon)
    lat, lon = float(msg.lat), float(msg.lon)
    _finite("lat/lon", lat, lon)
    if abs(lat) > 90e7 or abs(lon) > 180e7:
        raise BadField(f"lat/lon out of range ({lat:.0f}, {lon:.0f} degE7)")
    north, east = global_to_local(origin_lat, origin_lon, lat * 1e-7, lon * 1e-7)
    bow, stern, port, stbd = _ais_box(msg, default_length_m, default_beam_m)
    heading = _ais_heading(msg)
    if heading is None:
        radius = math.hypot(max(bow, stern), max(port, stbd))
        n, e, a, b, phi = north, east, radius, radius, 0.0
    else:
        n, e, a, b, phi = _box_ellipse(north, east, heading, bow, stern, port, stbd)
    if not int(msg.flags) & d.AIS_FLAGS_POSITION_ACCURACY:
        a, b = a + inaccurate_margin_m, b + inaccurate_margin_m
    vn, ve = _ais_velocity(msg)
    w = _ais_turn_rate(msg)
    return int(msg.MMSI), EllipseObstacle(0, n, e, a, b, phi, vn, ve, w if w is not None else 0.0)


def ais_has_velocity(msg) -> bool:
    """True when AIS_VESSEL carries a usable velocity (valid SOG and COG)."""
    return _ais_cog(msg) is not None and _ais_speed(msg) is not None


def ais_has_turn_rate(msg) -> bool:
    """True when AIS_VESSEL carries a usable turn rate."""
    return _ais_turn_rate(msg) is not None


def _ais_box(msg, default_length: float, default_beam: float) -> tuple[float, float, float, float]:
    """(bow, stern, port, starboard) metres from the reported position."""
    if not (default_length > 0.0 and default_beam > 0.0):
        raise BadField("default vessel size must be positive")
    flags = int(msg.flags)
    dims = [float(msg.dimension_bow), float(msg.dimension_stern),
            float(msg.dimension_port), float(msg.dimension_starboard)]
    _finite("dimensions", *dims)
    if any(v < 0.0 for v in dims):
        raise BadField("negative dimension")
    if not flags & d.AIS_FLAGS_VALID_DIMENSIONS:
        dims = [0.0] * 4
    for i, (flag, floor) in enumerate(((d.AIS_FLAGS_LARGE_BOW_DIMENSION, AIS_LARGE_BOW_STERN_M),
                                       (d.AIS_FLAGS_LARGE_STERN_DIMENSION, AIS_LARGE_BOW_STERN_M),
                                       (d.AIS_FLAGS_LARGE_PORT_DIMENSION, AIS_LARGE_SIDE_M),
                                       (d.AIS_FLAGS_LARGE_STARBOARD_DIMENSION, AIS_LARGE_SIDE_M))):
        if flags & d.AIS_FLAGS_VALID_DIMENSIONS and flags & flag:
            dims[i] = max(dims[i], floor)
    bow, stern, port, stbd = dims
    if bow + stern == 0.0:
        bow = stern = 0.5 * default_length
    if port + stbd == 0.0:
        port = stbd = 0.5 * default_beam
    return bow, stern, port, stbd


def _box_ellipse(north: float, east: float, heading: float, bow: float, stern: float,
                 port: float, stbd: float) -> tuple[float, float, float, float, float]:
    """Minimum-area ellipse of the hull box: centre, semi-axes sqrt(2) x half-sides, angle."""
    ch, sh = math.cos(heading), math.sin(heading)
    fwd, side = 0.5 * (bow - stern), 0.5 * (stbd - port)     # box centre in the hull frame
    n = north + fwd * ch - side * sh
    e = east + fwd * sh + side * ch
    half_len, half_beam = 0.5 * (bow + stern), 0.5 * (port + stbd)
    if half_len >= half_beam:
        return n, e, SQRT2 * half_len, SQRT2 * half_beam, _wrap_pi(heading)
    return n, e, SQRT2 * half_beam, SQRT2 * half_len, _wrap_pi(heading + 0.5 * math.pi)


def _wrap_pi(x: float) -> float:
    return (x + math.pi) % (2.0 * math.pi) - math.pi


def _cdeg(value: float) -> Optional[float]:
    """Radians of a 0..35999 cdeg angle; None for 36000 and above (AIS/MAVLink "unknown")."""
    v = float(value)
    _finite("angle", v)
    if v < 0.0:
        raise BadField("negative angle")
    return None if v >= 36000.0 else math.radians(v / 100.0)


def _ais_cog(msg) -> Optional[float]:
    return _cdeg(msg.COG) if int(msg.flags) & d.AIS_FLAGS_VALID_COG else None


def _ais_heading(msg) -> Optional[float]:
    """True heading, else COG, else None."""
    h = _cdeg(msg.heading)
    return h if h is not None else _ais_cog(msg)


def _ais_speed(msg) -> Optional[float]:
    v = float(msg.velocity)
    _finite("velocity", v)
    if not int(msg.flags) & d.AIS_FLAGS_VALID_VELOCITY or v >= UINT16_MAX:
        return None
    if v < 0.0:
        raise BadField("negative speed")
    return v / 100.0                    # with AIS_FLAGS_HIGH_VELOCITY: a lower bound


def _ais_velocity(msg) -> tuple[float, float]:
    cog, speed = _ais_cog(msg), _ais_speed(msg)
    if cog is None or speed is None:
        return 0.0, 0.0
    return speed * math.cos(cog), speed * math.sin(cog)


def _ais_turn_rate(msg) -> Optional[float]:
    """rad/s (clockwise positive) from int8 0.1 deg/s; None when invalid or -128 (unknown)."""
    flags = int(msg.flags)
    r = float(msg.turn_rate)
    _finite("turn_rate", r)
    if not flags & d.AIS_FLAGS_VALID_TURN_RATE or r == AIS_TURN_RATE_UNKNOWN:
        return None
    if not -127.0 <= r <= 127.0:
        raise BadField(f"turn_rate {r} outside int8")
    if flags & d.AIS_FLAGS_TURN_RATE_SIGN_ONLY:
        return math.copysign(AIS_SIGN_ONLY_RATE, r) if r != 0.0 else 0.0
    return math.radians(r * 0.1)


# --- OBSTACLE_DISTANCE -----------------------------------------------------------------------
def sector_step_deg(msg) -> float:
    """Sector width (deg, + clockwise): increment_f when non-zero, else increment."""
    inc_f = float(getattr(msg, "increment_f", 0.0) or 0.0)
    _finite("increment_f", inc_f)
    step = inc_f if inc_f != 0.0 else float(msg.increment)
    if step == 0.0 or abs(step) > 360.0:
        raise BadField(f"sector increment {step} deg")
    return step


def sector_count(msg) -> int:
    """Sectors in use: one turn at most (further sectors would repeat bearings)."""
    return min(len(msg.distances), math.ceil(360.0 / abs(sector_step_deg(msg)) - 1e-9))


def covers_full_circle(msg) -> bool:
    """True when the sectors span 360 degrees, so the last is the first's neighbour."""
    return sector_count(msg) * abs(sector_step_deg(msg)) >= 360.0 - 1e-6


def points_from_obstacle_distance(msg, pose_north: float, pose_east: float, pose_yaw: float, *,
                                  global_is_body: bool = False,
                                  touching: bool = True) -> list[tuple[float, float]]:
    """Local NED (north, east) of every valid range in OBSTACLE_DISTANCE, in sector order.

    Sector j points at angle_offset + j * step degrees (step from `sector_step_deg`,
    clockwise positive) from the frame's reference: the vehicle's bow for MAV_FRAME_BODY_FRD
    (and LOCAL_FRD), north for MAV_FRAME_LOCAL_NED and MAV_FRAME_GLOBAL (the spec: "Defaults to
    MAV_FRAME_GLOBAL, which is north aligned"). Senders that predate the frame field and mean
    the bow (ArduPilot ignores the field) need `global_is_body=True`. Valid ranges lie in
    [min_distance, max_distance]; max_distance + 1 and above (no obstacle) and UINT16_MAX
    (unknown) are skipped, and so are readings below min_distance, except 0 ("practically
    touching the sensor", placed at min_distance) when `touching`.
    """
    _finite("pose", pose_north, pose_east, pose_yaw)
    lo, hi = float(msg.min_distance), float(msg.max_distance)
    if not 0.0 <= lo < hi:
        raise BadField(f"min_distance {lo} / max_distance {hi}")
    offset = float(getattr(msg, "angle_offset", 0.0) or 0.0)
    _finite("angle_offset", offset)
    frame = int(getattr(msg, "frame", d.MAV_FRAME_GLOBAL) or 0)
    if frame in BODY_FRAMES or (frame == d.MAV_FRAME_GLOBAL and global_is_body):
        base = pose_yaw
    elif frame in NORTH_FRAMES:
        base = 0.0
    else:
        raise BadField(f"unsupported frame {frame}")
    step = sector_step_deg(msg)
    out = []
    for j in range(sector_count(msg)):
        r = _range_m(msg.distances[j], lo, hi, touching)
        if r is not None:
            bearing = base + math.radians(offset + j * step)
            out.append((pose_north + r * math.cos(bearing), pose_east + r * math.sin(bearing)))
    return out


def _range_m(cm: int, lo: float, hi: float, touching: bool) -> Optional[float]:
    if cm == UINT16_MAX or cm > hi:
        return None
    if cm < lo:
        return lo / 100.0 if cm == 0 and touching else None
    return cm / 100.0


def clusters(points: Sequence[tuple[float, float]], gap_m: float = 0.5, min_points: int = 2, *,
             wrap: bool = False, origin: Optional[tuple[float, float]] = None,
             gap_per_m: float = 0.0) -> list[list[tuple[float, float]]]:
    """Split points given in sector order into runs of close neighbours.

    A new cluster starts where consecutive points are more than gap_m + gap_per_m * r apart
    (r: the farther point's range from `origin`; sectors fan out with range). With `wrap`
    (the sensor covers 360 degrees, see `covers_full_circle`), the last cluster joins the first
    when they are that close. Clusters with fewer than `min_points` points are dropped.
    """
    pts = [(float(n), float(e)) for n, e in points]
    if not pts:
        return []
    if gap_per_m and origin is None:
        raise ValueError("gap_per_m needs origin")

    def far(p, q) -> bool:
        limit = gap_m
        if gap_per_m:
            limit += gap_per_m * max(math.hypot(p[0] - origin[0], p[1] - origin[1]),
                                     math.hypot(q[0] - origin[0], q[1] - origin[1]))
        return math.hypot(p[0] - q[0], p[1] - q[1]) > limit

    runs = [[pts[0]]]
    for p in pts[1:]:
        if far(runs[-1][-1], p):
            runs.append([p])
        else:
            runs[-1].append(p)
    if wrap and len(runs) > 1 and not far(runs[-1][-1], runs[0][0]):
        runs[0] = runs.pop() + runs[0]
    return [run for run in runs if len(run) >= min_points]


def ellipse_from_points(points, margin_m: float = 0.1,
                        min_semi_minor_m: float = 0.2) -> EllipseObstacle:
    """Ellipse (id 0, at rest) enclosing every point, grown by `margin_m`; b >= min_semi_minor_m.

    The minimum-volume enclosing ellipse (Khachiyan, `tracks.enclosing_ellipse`, scaled so that
    every point has level <= 0), then both semi-axes grow by the margin. A range sensor sees
    only the obstacle's near face, so a cluster is a thin arc and the MVEE is flat: the floor on
    b gives the unseen depth some room, but the far side is not observed and may reach beyond.
    """
    if margin_m < 0.0 or min_semi_minor_m <= 0.0:
        raise ValueError("margin_m must be >= 0 and min_semi_minor_m > 0")
    n, e, a, b, phi = enclosing_ellipse(np.asarray(points, dtype=float))
    b = max(b + margin_m, min_semi_minor_m)
    a = max(a + margin_m, b)               # a short cluster becomes a circle of radius b
    return EllipseObstacle(0, n, e, a, b, phi)


def ellipses_from_obstacle_distance(msg, pose_north: float, pose_east: float, pose_yaw: float, *,
                                    gap_m: float = 0.5, min_points: int = 2,
                                    gap_per_sector: float = 2.0, margin_m: float = 0.1,
                                    min_semi_minor_m: float = 0.2,
                                    global_is_body: bool = False) -> list[EllipseObstacle]:
    """OBSTACLE_DISTANCE to cluster ellipses (id 0): points, clusters, `ellipse_from_points`.

    The neighbour gap grows by `gap_per_sector` sector chords per metre of range.
    """
    pts = points_from_obstacle_distance(msg, pose_north, pose_east, pose_yaw,
                                        global_is_body=global_is_body)
    per_m = gap_per_sector * 2.0 * math.sin(math.radians(abs(sector_step_deg(msg))) / 2.0)
    groups = clusters(pts, gap_m, min_points, wrap=covers_full_circle(msg),
                      origin=(pose_north, pose_east), gap_per_m=per_m)
    return [ellipse_from_points(g, margin_m, min_semi_minor_m) for g in groups]
