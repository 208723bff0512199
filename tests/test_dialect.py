"""The project dialect: the committed module is what mavgen makes of usv.xml, and the USV_*
messages round-trip through pymavlink."""

import math

import pymavlink
import pytest

from usv_companion.core.types import EllipseObstacle
from usv_companion.mavlink import GENERATED_WITH_PYMAVLINK, dialect as d
from usv_companion.mavlink import generate
from usv_companion.mavlink import messages as mm


def test_regenerating_reproduces_the_committed_module_byte_for_byte():
    if pymavlink.__version__ != GENERATED_WITH_PYMAVLINK:
        pytest.skip(f"module generated with pymavlink {GENERATED_WITH_PYMAVLINK}, "
                    f"installed {pymavlink.__version__}: run python -m usv_companion.mavlink.generate")
    assert generate.generate() == generate.MODULE.read_text()


def test_dialect_ids_and_fields():
    assert d.MAVLINK_MSG_ID_USV_ELLIPSE_OBSTACLE == 44000
    assert d.MAVLINK_MSG_ID_USV_EXACT_THRUST == 44001
    assert d.MAVLink_usv_ellipse_obstacle_message.fieldnames == [
        "time_usec", "id", "frame", "flags", "north", "east", "semi_major", "semi_minor",
        "orientation", "vn", "ve", "turn_rate"]
    assert d.MAVLink_usv_exact_thrust_message.fieldnames == [
        "time_usec", "target_system", "target_component", "flags", "port_n", "starboard_n"]
    assert d.WIRE_PROTOCOL_VERSION == "2.0"
    assert d.MAVLINK_MSG_ID_ODOMETRY in d.mavlink_map          # common.xml is included


def _roundtrip(msg):
    tx = d.MAVLink(None, srcSystem=1, srcComponent=1)
    rx = d.MAVLink(None)
    out = rx.parse_buffer(msg.pack(tx))
    assert out and len(out) == 1
    return out[0]


def test_ellipse_roundtrip():
    ob = EllipseObstacle(7, 3.5, -2.25, 2.0, 1.0, math.radians(30), 0.1, -0.05, 0.01)
    m = _roundtrip(mm.ellipse_obstacle(ob, 123456, simulated=True))
    assert m.get_type() == "USV_ELLIPSE_OBSTACLE" and m.time_usec == 123456
    back = mm.ellipse_from_message(m)
    for a, b in zip((back.north, back.east, back.a, back.b, back.orientation, back.vn, back.ve, back.turn_rate),
                    (ob.north, ob.east, ob.a, ob.b, ob.orientation, ob.vn, ob.ve, ob.turn_rate)):
        assert a == pytest.approx(b, rel=1e-6, abs=1e-7)
    assert back.id == 7


def test_ellipse_reader_refuses_bad_fields():
    bad = d.MAVLink_usv_ellipse_obstacle_message(0, 1, d.MAV_FRAME_LOCAL_NED, 3, float("nan"), 0, 1, 1, 0, 0, 0, 0)
    with pytest.raises(ValueError):
        mm.ellipse_from_message(bad)
    flipped = d.MAVLink_usv_ellipse_obstacle_message(0, 1, d.MAV_FRAME_LOCAL_NED, 3, 0, 0, 1, 2, 0, 0, 0, 0)
    with pytest.raises(ValueError):
        mm.ellipse_from_message(flipped)


def test_exact_thrust_roundtrip_and_limits():
    m = _roundtrip(mm.exact_thrust(0.75, -0.5, 99, 1, 1))
    assert mm.thrust_from_message(m) == (0.75, -0.5)
    assert mm.thrust_from_message(_roundtrip(mm.exact_thrust(1, 1, stop=True))) == (0.0, 0.0)
    with pytest.raises(ValueError):
        mm.thrust_from_message(_roundtrip(mm.exact_thrust(float("inf"), 0.0)))


def test_local_global_roundtrip():
    lat, lon = mm.local_to_global(-35.0, 149.0, 100.0, -50.0)
    n, e = mm.global_to_local(-35.0, 149.0, lat, lon)
    assert (n, e) == (pytest.approx(100.0), pytest.approx(-50.0))
    assert lat > -35.0 and lon < 149.0


def test_rc_override_builder_leaves_other_channels_alone():
    m = mm.rc_override({1: 1700, 3: 1800})
    assert (m.chan1_raw, m.chan2_raw, m.chan3_raw, m.chan9_raw) == (1700, 65535, 1800, 0)


def test_c_crc_fallback_matches_the_reference():
    import random

    from usv_companion.mavlink import _X25CrcC
    rng = random.Random(3)
    for _ in range(300):
        buf = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 300)))
        ref = d._x25crc_slow(buf)
        fast = _X25CrcC(buf)
        assert fast.crc == ref.crc
        ref.accumulate(b"\x07")
        fast.accumulate(b"\x07")
        assert fast.crc == ref.crc
