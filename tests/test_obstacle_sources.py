"""AIS_VESSEL and OBSTACLE_DISTANCE to obstacle ellipses (usv_companion.daemon.obstacle_sources)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usv_companion.core.geometry import level, signed_distance
from usv_companion.core.types import EllipseObstacle
from usv_companion.daemon import obstacle_sources as osrc
from usv_companion.daemon.obstacle_sources import (BadField, clusters, covers_full_circle,
                                                   ellipse_from_ais, ellipse_from_points,
                                                   ellipses_from_obstacle_distance,
                                                   points_from_obstacle_distance)
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink.messages import ais_vessel, global_to_local, local_to_global

LAT0, LON0 = 47.3769, 8.5417
ALL_VALID = (d.AIS_FLAGS_POSITION_ACCURACY | d.AIS_FLAGS_VALID_COG | d.AIS_FLAGS_VALID_VELOCITY
             | d.AIS_FLAGS_VALID_TURN_RATE | d.AIS_FLAGS_VALID_DIMENSIONS)


def wire(msg):
    """The message after a MAVLink 2 encode/decode round trip."""
    mav = d.MAVLink(None, srcSystem=1, srcComponent=1)
    return mav.decode(bytearray(msg.pack(mav)))


# --- AIS_VESSEL ------------------------------------------------------------------------------
def ais(north=12.3, east=-4.5, cog=9000, heading=3000, speed=150, rot=0, bow=6, stern=4,
        port=1, stbd=3, flags=ALL_VALID, mmsi=211000001):
    lat, lon = local_to_global(LAT0, LON0, north, east)
    return wire(d.MAVLink_ais_vessel_message(
        mmsi, int(round(lat * 1e7)), int(round(lon * 1e7)), cog, heading, speed, rot,
        d.AIS_NAV_STATUS_UNDER_WAY, d.AIS_TYPE_OTHER, bow, stern, port, stbd, b"", b"TEST", 0, flags))


def reference(msg):
    return global_to_local(LAT0, LON0, msg.lat * 1e-7, msg.lon * 1e-7)


def corners(msg, heading, bow, stern, port, stbd):
    n0, e0 = reference(msg)
    f = np.array([math.cos(heading), math.sin(heading)])
    s = np.array([-math.sin(heading), math.cos(heading)])
    return [np.array([n0, e0]) + x * f + y * s for x in (bow, -stern) for y in (stbd, -port)]


@pytest.mark.parametrize("heading_deg", [0.0, 30.0, 135.0, 270.0, 359.99])
def test_ais_ellipse_is_minimal_box_enclosure(heading_deg):
    msg = ais(heading=int(round(heading_deg * 100)))
    mmsi, ob = ellipse_from_ais(msg, LAT0, LON0)
    assert mmsi == 211000001 and ob.id == 0
    h = math.radians(msg.heading / 100.0)
    for c in corners(msg, h, 6, 4, 1, 3):
        assert abs(level(ob, *c)) < 1e-9                   # every corner on the boundary
    assert ob.a == pytest.approx(math.sqrt(2) * 5) and ob.b == pytest.approx(math.sqrt(2) * 2)
    # centre of the box: 1 m forward and 1 m to starboard of the reference point
    n0, e0 = reference(msg)
    assert ob.north == pytest.approx(n0 + math.cos(h) - math.sin(h))
    assert ob.east == pytest.approx(e0 + math.sin(h) + math.cos(h))
    assert math.cos(2 * (ob.orientation - h)) == pytest.approx(1.0)


def test_ais_beam_wider_than_length_turns_major_axis():
    msg = ais(heading=0, bow=1, stern=1, port=3, stbd=3)
    _, ob = ellipse_from_ais(msg, LAT0, LON0)
    assert ob.a == pytest.approx(3 * math.sqrt(2)) and ob.b == pytest.approx(math.sqrt(2))
    assert abs(math.sin(ob.orientation)) == pytest.approx(1.0)
    for c in corners(msg, 0.0, 1, 1, 3, 3):
        assert abs(level(ob, *c)) < 1e-9


@pytest.mark.parametrize("heading", [36000, 65535])
def test_ais_heading_unavailable_falls_back_to_cog(heading):
    msg = ais(heading=heading, cog=6000)
    _, ob = ellipse_from_ais(msg, LAT0, LON0)
    for c in corners(msg, math.radians(60.0), 6, 4, 1, 3):
        assert abs(level(ob, *c)) < 1e-9


def test_ais_no_heading_no_cog_gives_circle_for_any_orientation():
    msg = ais(heading=36000, flags=ALL_VALID & ~d.AIS_FLAGS_VALID_COG)
    _, ob = ellipse_from_ais(msg, LAT0, LON0)
    assert ob.a == ob.b == pytest.approx(math.hypot(6, 3))
    assert (ob.north, ob.east) == pytest.approx(reference(msg))
    for h in np.linspace(0, 2 * math.pi, 37):
        for c in corners(msg, h, 6, 4, 1, 3):
            assert level(ob, *c) <= 1e-9
    assert (ob.vn, ob.ve) == (0.0, 0.0) and not osrc.ais_has_velocity(msg)


def test_ais_default_size_without_valid_dimensions():
    msg = ais(flags=ALL_VALID & ~d.AIS_FLAGS_VALID_DIMENSIONS)
    _, ob = ellipse_from_ais(msg, LAT0, LON0)
    assert (ob.north, ob.east) == pytest.approx(reference(msg))
    assert ob.a == pytest.approx(5 * math.sqrt(2)) and ob.b == pytest.approx(2 * math.sqrt(2))
    _, ob = ellipse_from_ais(msg, LAT0, LON0, default_length_m=2.0, default_beam_m=1.0)
    assert ob.a == pytest.approx(math.sqrt(2)) and ob.b == pytest.approx(0.5 * math.sqrt(2))
    # zero dimensions mean "not available" in AIS, even with the valid flag
    _, ob = ellipse_from_ais(ais(bow=0, stern=0, port=0, stbd=0), LAT0, LON0)
    assert ob.a == pytest.approx(5 * math.sqrt(2)) and ob.b == pytest.approx(2 * math.sqrt(2))


def test_ais_large_dimension_flags_are_lower_bounds():
    msg = ais(bow=300, stern=20, port=10, stbd=10, heading=0,
              flags=ALL_VALID | d.AIS_FLAGS_LARGE_BOW_DIMENSION | d.AIS_FLAGS_LARGE_STARBOARD_DIMENSION)
    _, ob = ellipse_from_ais(msg, LAT0, LON0)
    for c in corners(msg, 0.0, 511, 20, 10, 63):
        assert abs(level(ob, *c)) < 1e-9


def test_ais_position_accuracy_flag_grows_ellipse():
    _, good = ellipse_from_ais(ais(), LAT0, LON0)
    msg = ais(flags=ALL_VALID & ~d.AIS_FLAGS_POSITION_ACCURACY)
    _, poor = ellipse_from_ais(msg, LAT0, LON0)
    assert poor.a == pytest.approx(good.a + 10.0) and poor.b == pytest.approx(good.b + 10.0)
    _, poor = ellipse_from_ais(msg, LAT0, LON0, inaccurate_margin_m=0.0)
    assert poor.a == pytest.approx(good.a)


def test_ais_velocity_from_cog_and_sog():
    msg = ais(cog=9000, speed=150)
    _, ob = ellipse_from_ais(msg, LAT0, LON0)
    assert (ob.vn, ob.ve) == pytest.approx((0.0, 1.5), abs=1e-12) and osrc.ais_has_velocity(msg)
    _, ob = ellipse_from_ais(ais(cog=22500, speed=200), LAT0, LON0)
    assert (ob.vn, ob.ve) == pytest.approx((-math.sqrt(2), -math.sqrt(2)))
    for msg in (ais(flags=ALL_VALID & ~d.AIS_FLAGS_VALID_VELOCITY), ais(speed=65535),
                ais(flags=ALL_VALID & ~d.AIS_FLAGS_VALID_COG), ais(cog=36000)):
        _, ob = ellipse_from_ais(msg, LAT0, LON0)
        assert (ob.vn, ob.ve) == (0.0, 0.0) and not osrc.ais_has_velocity(msg)


def test_ais_turn_rate_units_and_unknowns():
    _, ob = ellipse_from_ais(ais(rot=50), LAT0, LON0)           # 0.1 deg/s units
    assert ob.turn_rate == pytest.approx(math.radians(5.0))
    _, ob = ellipse_from_ais(ais(rot=-12), LAT0, LON0)
    assert ob.turn_rate == pytest.approx(math.radians(-1.2))
    for msg in (ais(rot=-128), ais(rot=40, flags=ALL_VALID & ~d.AIS_FLAGS_VALID_TURN_RATE)):
        _, ob = ellipse_from_ais(msg, LAT0, LON0)
        assert ob.turn_rate == 0.0 and not osrc.ais_has_turn_rate(msg)
    _, ob = ellipse_from_ais(ais(rot=-127, flags=ALL_VALID | d.AIS_FLAGS_TURN_RATE_SIGN_ONLY), LAT0, LON0)
    assert ob.turn_rate == pytest.approx(-math.radians(5.0 / 30.0))


def test_ais_bad_fields_raise():
    with pytest.raises(BadField):
        ellipse_from_ais(ais(), float("nan"), LON0)
    for field, value in (("lat", 91 * 10**7), ("lon", -181 * 10**7), ("lat", float("nan")),
                         ("turn_rate", 200), ("velocity", float("inf")), ("heading", -5)):
        msg = ais()
        setattr(msg, field, value)
        with pytest.raises(BadField):
            ellipse_from_ais(msg, LAT0, LON0)
    assert issubclass(BadField, ValueError)


def test_ais_from_the_sitl_builder_encloses_the_simulated_hull():
    ob = EllipseObstacle(3, 20.0, -7.0, 3.0, 1.0, math.radians(40.0), 0.3, 0.2, 0.05)
    msg = wire(ais_vessel(ob, LAT0, LON0, 5003))
    mmsi, got = ellipse_from_ais(msg, LAT0, LON0)
    assert mmsi == 5003
    th = np.linspace(0, 2 * math.pi, 360, endpoint=False)
    c, s = math.cos(ob.orientation), math.sin(ob.orientation)
    for t in th:                                           # the simulated ellipse is inside
        x, y = ob.a * math.cos(t), ob.b * math.sin(t)
        assert level(got, ob.north + c * x - s * y, ob.east + s * x + c * y) < 0.02
    assert (got.vn, got.ve) == pytest.approx((0.3, 0.2), abs=0.01)
    assert got.turn_rate == pytest.approx(0.05, abs=math.radians(0.05))   # 0.1 deg/s steps


# --- OBSTACLE_DISTANCE -----------------------------------------------------------------------
def cast(n0, e0, bearing, obstacles):
    """Range along a NED bearing to the nearest ellipse (inf if none): solve |T(p0 + r u)| = 1."""
    best = math.inf
    u = np.array([math.cos(bearing), math.sin(bearing)])
    for ob in obstacles:
        rot = np.array([[math.cos(ob.orientation), math.sin(ob.orientation)],
                        [-math.sin(ob.orientation), math.cos(ob.orientation)]])
        scale = np.array([1.0 / ob.a, 1.0 / ob.b])
        p = scale * (rot @ np.array([n0 - ob.north, e0 - ob.east]))
        v = scale * (rot @ u)
        qa, qb, qc = v @ v, 2 * p @ v, p @ p - 1.0
        disc = qb * qb - 4 * qa * qc
        if disc >= 0:
            r = (-qb - math.sqrt(disc)) / (2 * qa)
            if r >= 0:
                best = min(best, r)
    return best


def scan(pose, obstacles, frame=d.MAV_FRAME_BODY_FRD, step=5.0, offset=0.0, use_float=True,
         min_cm=20, max_cm=2000, sectors=72):
    """OBSTACLE_DISTANCE of a perfect sensor at pose (n, e, yaw), encoded as the spec says."""
    n0, e0, yaw = pose
    base = yaw if frame in (d.MAV_FRAME_BODY_FRD,) else 0.0
    dist = []
    for j in range(72):
        if j >= sectors:
            dist.append(65535)
            continue
        r = cast(n0, e0, base + math.radians(offset + j * step), obstacles)
        dist.append(max_cm + 1 if r * 100 > max_cm else max(min_cm, int(round(r * 100))))
    inc = int(round(abs(step))) if not use_float else 0
    return wire(d.MAVLink_obstacle_distance_message(
        0, d.MAV_DISTANCE_SENSOR_LASER, dist, inc, min_cm, max_cm,
        float(step) if use_float else 0.0, offset, frame))


OBS = [EllipseObstacle(1, 6.0, 1.0, 1.5, 0.6, 0.4), EllipseObstacle(2, -3.0, -5.0, 1.0, 1.0, 0.0)]
POSE = (1.0, 2.0, 0.7)


def assert_on_boundaries(points, obstacles, tol=0.006):
    assert points
    for p in points:
        assert min(abs(signed_distance(ob, *p)) for ob in obstacles) < tol


@pytest.mark.parametrize("frame", [d.MAV_FRAME_BODY_FRD, d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_GLOBAL])
def test_points_lie_on_true_boundaries(frame):
    msg = scan(POSE, OBS, frame=frame)
    pts = points_from_obstacle_distance(msg, *POSE)
    assert_on_boundaries(pts, OBS)
    assert len(pts) >= 6


def test_body_frame_rotates_with_heading_and_global_legacy_option():
    body = scan(POSE, OBS, frame=d.MAV_FRAME_BODY_FRD)
    # the same body-frame ranges read as north-aligned would be wrong
    wrong = points_from_obstacle_distance(body, *POSE) != points_from_obstacle_distance(
        wire(d.MAVLink_obstacle_distance_message(0, 0, body.distances, 0, 20, 2000, 5.0, 0.0,
                                                 d.MAV_FRAME_LOCAL_NED)), *POSE)
    assert wrong
    legacy = wire(d.MAVLink_obstacle_distance_message(0, 0, body.distances, 0, 20, 2000, 5.0,
                                                      0.0, d.MAV_FRAME_GLOBAL))
    assert points_from_obstacle_distance(legacy, *POSE, global_is_body=True) == \
        points_from_obstacle_distance(body, *POSE)


def test_increment_vs_increment_f_and_offsets():
    a = points_from_obstacle_distance(scan(POSE, OBS, use_float=False), *POSE)
    b = points_from_obstacle_distance(scan(POSE, OBS, use_float=True), *POSE)
    assert np.allclose(a, b) and len(a) == len(b)
    # increment_f wins over increment when both are set
    msg = scan(POSE, OBS, step=2.5, offset=-90.0, use_float=True)
    msg.increment = 5
    pts = points_from_obstacle_distance(msg, *POSE)
    assert_on_boundaries(pts, OBS)
    assert not covers_full_circle(msg)
    # counter-clockwise sectors (negative increment_f)
    pts = points_from_obstacle_distance(scan(POSE, OBS, step=-5.0, offset=45.0), *POSE)
    assert_on_boundaries(pts, OBS)


def test_fewer_sectors_than_the_array():
    msg = scan(POSE, OBS, step=10.0, sectors=36)
    assert osrc.sector_count(msg) == 36 and covers_full_circle(msg)
    assert_on_boundaries(points_from_obstacle_distance(msg, *POSE), OBS)


def test_sentinels_and_limits():
    dist = [65535] * 72
    dist[0], dist[1], dist[2], dist[3], dist[4] = 2001, 500, 0, 10, 2000
    msg = wire(d.MAVLink_obstacle_distance_message(0, 0, dist, 5, 20, 2000, 0.0, 0.0,
                                                   d.MAV_FRAME_LOCAL_NED))
    pts = points_from_obstacle_distance(msg, 0.0, 0.0, 0.0)
    expect = [(5.0 * math.cos(math.radians(5)), 5.0 * math.sin(math.radians(5))),
              (0.2 * math.cos(math.radians(10)), 0.2 * math.sin(math.radians(10))),
              (20.0 * math.cos(math.radians(20)), 20.0 * math.sin(math.radians(20)))]
    assert len(pts) == len(expect) and np.allclose(pts, expect)
    assert len(points_from_obstacle_distance(msg, 0.0, 0.0, 0.0, touching=False)) == 2


def test_obstacle_distance_bad_fields():
    good = scan(POSE, OBS)
    for field, value in (("increment_f", float("nan")), ("angle_offset", float("inf")),
                         ("frame", d.MAV_FRAME_GLOBAL_INT), ("max_distance", 10)):
        msg = scan(POSE, OBS)
        setattr(msg, field, value)
        with pytest.raises(BadField):
            points_from_obstacle_distance(msg, *POSE)
    good.increment_f, good.increment = 0.0, 0
    with pytest.raises(BadField):
        points_from_obstacle_distance(good, *POSE)
    with pytest.raises(BadField):
        points_from_obstacle_distance(scan(POSE, OBS), float("nan"), 0.0, 0.0)


def test_matches_the_sitl_range_sensor():
    from sitl.sensors import RangeSensor
    rs = RangeSensor(np.random.default_rng(1))
    dist = rs.scan_cm(POSE[0], POSE[1], POSE[2], OBS)
    msg = wire(d.MAVLink_obstacle_distance_message(       # as sitl.telemetry builds it
        0, d.MAV_DISTANCE_SENSOR_LASER, dist, int(round(rs.increment_deg)),
        int(round(rs.min_range_m * 100)), int(round(rs.max_range_m * 100)),
        float(rs.increment_deg), 0.0, d.MAV_FRAME_BODY_FRD))
    assert_on_boundaries(points_from_obstacle_distance(msg, *POSE), OBS)


def test_clustering_separates_obstacles_and_joins_wraparound():
    pose = (0.0, 0.0, 0.0)
    obs = [EllipseObstacle(1, 4.0, 0.0, 1.5, 0.6, math.pi / 2),  # straddles the bow (sector 0)
           EllipseObstacle(2, -4.0, 0.5, 1.0, 0.8, 0.3)]
    msg = scan(pose, obs)
    pts = points_from_obstacle_distance(msg, *pose)
    wrapped = clusters(pts, gap_m=0.6, wrap=covers_full_circle(msg))
    assert len(wrapped) == 2
    assert len(clusters(pts, gap_m=0.6, wrap=False)) == 3        # the bow obstacle split in two
    for cl in wrapped:
        near = [min(range(2), key=lambda i: abs(signed_distance(obs[i], *p))) for p in cl]
        assert len(set(near)) == 1                               # each cluster is one obstacle
    ells = ellipses_from_obstacle_distance(msg, *pose)
    assert len(ells) == 2
    for cl in wrapped:
        assert any(all(level(ob, *p) <= 0 for p in cl) for ob in ells)


def test_clusters_gap_and_min_points():
    pts = [(0.0, 0.0), (0.3, 0.0), (0.6, 0.0), (2.0, 0.0), (5.0, 0.0), (5.2, 0.0)]
    assert clusters(pts, gap_m=0.5, min_points=2) == [pts[:3], pts[4:]]
    assert clusters(pts, gap_m=0.5, min_points=1) == [pts[:3], [pts[3]], pts[4:]]
    assert clusters([], 0.5) == []
    # range-proportional gap: 1.4 m jumps at 10 m range are one surface with 0.2 m per metre
    far = [(10.0, 1.4 * k) for k in range(4)]
    assert len(clusters(far, 0.5, origin=(0.0, 0.0), gap_per_m=0.2)) == 1
    assert len(clusters(far, 0.5, min_points=1)) == 4


# --- ellipse_from_points ---------------------------------------------------------------------
def boundary(ob, k=72):
    th = np.linspace(0, 2 * math.pi, k, endpoint=False)
    c, s = math.cos(ob.orientation), math.sin(ob.orientation)
    x, y = ob.a * np.cos(th), ob.b * np.sin(th)
    return np.c_[ob.north + c * x - s * y, ob.east + s * x + c * y]


def test_ellipse_from_points_encloses_and_is_tight():
    rng = np.random.default_rng(7)
    for _ in range(25):
        a = rng.uniform(0.3, 5.0)
        true = EllipseObstacle(0, rng.uniform(-20, 20), rng.uniform(-20, 20), a,
                               a * rng.uniform(0.1, 1.0), rng.uniform(-math.pi, math.pi))
        pts = boundary(true) + rng.normal(scale=0.01, size=(72, 2))
        ob = ellipse_from_points(pts)
        assert all(level(ob, *p) <= 1e-12 for p in pts)
        assert ob.a >= ob.b >= 0.2
        assert ob.a * ob.b <= 2.0 * true.a * true.b
        exact = boundary(true, 360)
        tight = ellipse_from_points(exact, margin_m=0.0, min_semi_minor_m=1e-6)
        assert tight.a * tight.b == pytest.approx(true.a * true.b, rel=0.01)


def test_ellipse_from_points_random_clouds_and_degenerate_sets():
    rng = np.random.default_rng(3)
    for n in (3, 4, 10, 200):
        pts = rng.normal(size=(n, 2)) * rng.uniform(0.1, 3.0, size=2)
        ob = ellipse_from_points(pts, margin_m=0.0, min_semi_minor_m=1e-6)
        assert max(level(ob, *p) for p in pts) <= 1e-12
        assert max(level(ob, *p) for p in pts) > -1e-3          # some point on the boundary
    one = ellipse_from_points([(1.0, 2.0)])
    assert (one.north, one.east, one.a, one.b) == pytest.approx((1.0, 2.0, 0.2, 0.2))
    line = ellipse_from_points([(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)])
    assert line.b == 0.2 and line.a == pytest.approx(math.sqrt(2) + 0.1)
    assert math.tan(line.orientation) == pytest.approx(1.0)
    assert all(level(line, *p) < 0 for p in [(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)])
    with pytest.raises(ValueError):
        ellipse_from_points([])


def test_near_face_arc_gets_minimum_depth():
    true = EllipseObstacle(0, 5.0, 0.0, 1.0, 1.0, 0.0)
    pts = points_from_obstacle_distance(scan((0.0, 0.0, 0.0), [true]), 0.0, 0.0, 0.0)
    ob = ellipse_from_points(pts)
    assert ob.b >= 0.2 and all(level(ob, *p) <= 0 for p in pts)
