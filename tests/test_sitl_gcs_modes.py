"""Issue 15, items 1, 5 and 6, end to end with pymavlink against a lockstep usv-sitl:
MANUAL_CONTROL, SET_POSITION_TARGET_GLOBAL_INT, DO_REPOSITION (MAVSDK goto_location),
DO_CHANGE_SPEED, RTL, SMART_RTL, LOITER, ACRO, STEERING and ATTITUDE_QUATERNION, each as an
ArduPilot Rover user expects (Rover's GCS_MAVLink_Rover.cpp and mode_*.cpp)."""

import math

import pytest

from gcs_harness import Gcs, latlon_e7, scenario
from sitl.testing import SitlProcess
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm

pytestmark = pytest.mark.slow          # the SITL flown by a ground station

MANUAL, ACRO, STEERING, HOLD, LOITER, RTL, SMART_RTL, GUIDED = 0, 1, 3, 4, 5, 11, 12, 15
INVALID = 0x7FFF


@pytest.fixture
def gcs(tmp_path):
    with SitlProcess(scenario(tmp_path), lockstep=True) as sim:
        yield Gcs(sim)


def speed(gcs) -> float:
    p = gcs.pose()
    return math.hypot(p.vx, p.vy)


def yaw_rate(gcs) -> float:
    return gcs.seen["ATTITUDE"][-1].yawspeed


def servos(gcs) -> tuple[int, int]:
    s = gcs.seen["SERVO_OUTPUT_RAW"][-1]
    return s.servo1_raw, s.servo3_raw


def test_manual_control_is_rovers_joystick(gcs):
    """Item 1: y -> steering (RCMAP_ROLL), z -> throttle (RCMAP_THROTTLE), scaled to
    RCn_MIN..MAX like an RC override and timing out like one (RC_OVERRIDE_TIME); x and r are not
    Rover's axes; only the GCS id (MAV_GCS_SYSID) and target 1 count. MANUAL, ACRO and STEERING read it."""
    gcs.param("MOT_SLEWRATE", 0)
    gcs.set_mode(MANUAL)
    gcs.arm()
    gcs.mav.manual_control_send(1, 1000, 0, 0, 1000, 0)          # x and r: ignored by Rover
    gcs.run(0.5)
    assert servos(gcs) == (1500, 1500)
    other = d.MAVLink(None, srcSystem=42, srcComponent=190)      # not MAV_GCS_SYSID: ignored
    gcs.sim.conn.write(d.MAVLink_manual_control_message(1, 0, 400, 600, 0, 0).pack(other))
    gcs.mav.manual_control_send(0, 0, 400, 600, 0, 0)            # target 0: not aimed at us
    gcs.run(0.5)
    assert servos(gcs) == (1500, 1500)
    gcs.mav.manual_control_send(1, 0, 400, 600, 0, 0)            # -> ch1 1700, ch3 1800
    gcs.run(0.5)
    assert servos(gcs) == (1965, 1604)                           # as Rover 4.8's SITL (dead zones 30 us)
    assert gcs.command(d.MAV_CMD_REQUEST_MESSAGE, d.MAVLINK_MSG_ID_RC_CHANNELS) == d.MAV_RESULT_ACCEPTED
    rc = gcs.sim.wait("RC_CHANNELS")
    assert (rc.chan1_raw, rc.chan3_raw) == (1700, 1800)
    gcs.run(3.1)                                                 # no refresh: the override times out
    assert servos(gcs) == (1500, 1500)
    gcs.mav.manual_control_send(1, 0, 400, 600, 0, 0)
    gcs.mav.manual_control_send(1, 0, INVALID, INVALID, 0, 0)    # INT16_MAX releases the axes
    gcs.run(0.3)
    assert servos(gcs) == (1500, 1500)

    # ACRO reads it too: throttle half-way -> half the top speed (CRUISE_SPEED / CRUISE_THROTTLE)
    gcs.param("MOT_SLEWRATE", 100)
    assert gcs.set_mode(ACRO) == d.MAV_RESULT_ACCEPTED
    for _ in range(8):
        gcs.mav.manual_control_send(1, 0, 0, 500, 0, 0)
        gcs.run(1.0)
    assert speed(gcs) == pytest.approx(0.5, abs=0.1)
    assert abs(yaw_rate(gcs)) < 0.05


def test_acro_and_steering_from_rc(gcs):
    """Item 6: ACRO (throttle -> speed, steering -> turn rate up to ACRO_TURN_RATE) and
    STEERING (pivot turn at zero speed, lateral acceleration when moving)."""
    gcs.set_mode(ACRO)
    gcs.arm()
    for _ in range(6):
        gcs.rc({1: 1500, 3: 1750})
        gcs.run(1.0)
    assert speed(gcs) == pytest.approx(0.5, abs=0.1)
    for _ in range(3):
        gcs.rc({1: 1750, 3: 1750})
        gcs.run(0.5)
    assert yaw_rate(gcs) > 0.2                                   # bow to starboard
    assert gcs.set_mode(STEERING) == d.MAV_RESULT_ACCEPTED
    for _ in range(8):
        gcs.rc({1: 1750, 3: 1500})                           # no throttle: pivot
        gcs.run(1.0)
    assert speed(gcs) < 0.1 and yaw_rate(gcs) > 0.2
    for _ in range(8):
        gcs.rc({1: 1500, 3: 1750})
        gcs.run(1.0)
    assert speed(gcs) == pytest.approx(0.5, abs=0.1) and abs(yaw_rate(gcs)) < 0.05
    # ATTITUDE_QUATERNION on request and as a stream
    assert gcs.command(d.MAV_CMD_REQUEST_MESSAGE, d.MAVLINK_MSG_ID_ATTITUDE_QUATERNION) == d.MAV_RESULT_ACCEPTED
    q = gcs.sim.wait("ATTITUDE_QUATERNION")
    att = gcs.seen["ATTITUDE"][-1]
    assert [q.q1, q.q2, q.q3, q.q4] == pytest.approx(mm.yaw_quaternion(att.yaw), abs=1e-6)
    assert gcs.command(d.MAV_CMD_SET_MESSAGE_INTERVAL, d.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, 100000) == \
        d.MAV_RESULT_ACCEPTED
    n = len(gcs.seen["ATTITUDE_QUATERNION"])
    gcs.run(1.0)
    assert len(gcs.seen["ATTITUDE_QUATERNION"]) - n == 10, [m.time_boot_ms for m in gcs.seen["ATTITUDE_QUATERNION"]]


def target_global(gcs, mask, north=0.0, east=0.0, vx=0.0, vy=0.0, yaw=0.0, yaw_rate=0.0,
                  frame=d.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
    lat, lon = latlon_e7(north, east)
    gcs.send(d.MAVLink_set_position_target_global_int_message(0, 1, 1, frame, mask, lat, lon, 0.0, vx, vy, 0.0,
                                                              0.0, 0.0, 0.0, yaw, yaw_rate))


POS = 0b110111111000          # position only (velocity, acceleration, yaw, yaw rate ignored)
VEL = 0b110111000111          # velocity only
VEL_YAW = 0b100111000111      # velocity and yaw


def test_set_position_target_global_int_in_guided(gcs):
    """Item 5: the position and velocity forms with Rover's type_mask rules."""
    target_global(gcs, POS, 3.0, -2.0)                           # not GUIDED: ignored
    gcs.set_mode(GUIDED)
    gcs.arm()
    gcs.run(1.0)
    assert speed(gcs) < 0.05
    target_global(gcs, POS | 0b100, 3.0, -2.0)                   # z ignored = position ignored (Rover)
    gcs.run(1.0)
    assert speed(gcs) < 0.05
    target_global(gcs, POS, 3.0, -2.0)
    assert gcs.run(30.0, until=lambda: gcs.reached() == [0])     # GUIDED reports item 0 reached
    assert gcs.distance_to(3.0, -2.0) <= 0.5
    gcs.run(5.0)
    assert gcs.distance_to(3.0, -2.0) <= 0.7                     # and loiters there
    # velocity: heading from (vx, vy), speed |v| (at most WP_SPEED / CRUISE_SPEED)
    for _ in range(8):
        target_global(gcs, VEL, vx=0.0, vy=-0.3)
        gcs.run(1.0)
    p = gcs.pose()
    assert p.vy == pytest.approx(-0.3, abs=0.08) and abs(p.vx) < 0.08
    # velocity and yaw with vx < 0: astern with the bow on the yaw (Rover's speed_dir rule)
    for _ in range(10):
        target_global(gcs, VEL_YAW, vx=-0.3, vy=0.0, yaw=math.pi / 2)
        gcs.run(1.0)
    p, att = gcs.pose(), gcs.seen["ATTITUDE"][-1]
    assert abs(math.remainder(att.yaw - math.pi / 2, 2 * math.pi)) < 0.15
    assert p.vy == pytest.approx(-0.3, abs=0.08)                 # moving west, bow east
    # no update for 3 s: Rover stops (a boat loiters)
    assert gcs.run(4.0, until=lambda: "target not received last 3secs, stopping" in gcs.texts())
    gcs.run(5.0)
    assert speed(gcs) < 0.1
    # acceleration not ignored: refused with Rover's message
    target_global(gcs, 0b110000000111, vx=0.3)
    assert gcs.sim.wait("STATUSTEXT", lambda m: m.text.startswith("Ignoring SET_POSITION_TARGET_GLOBAL_INT"))


def test_goto_location_change_speed_and_rtl(gcs):
    """Item 6: MAVSDK's goto_location (GUIDED, then DO_REPOSITION as COMMAND_INT with the
    change-mode flag), DO_CHANGE_SPEED, return_to_launch (RTL mode) and its loiter at home."""
    gcs.arm()
    lat, lon = latlon_e7(4.0, -3.0)
    assert gcs.command_int(d.MAV_CMD_DO_REPOSITION, d.MAV_FRAME_GLOBAL_INT, -1, 0, 0, 0, lat, lon) == \
        d.MAV_RESULT_DENIED                                      # MANUAL, no change-mode flag
    assert gcs.command(d.MAV_CMD_DO_CHANGE_SPEED, 1, 0.3) == d.MAV_RESULT_FAILED   # MANUAL has no speed
    assert gcs.set_mode(GUIDED) == d.MAV_RESULT_ACCEPTED       # MAVSDK: Offboard -> GUIDED first
    assert gcs.command_int(d.MAV_CMD_DO_REPOSITION, d.MAV_FRAME_GLOBAL_INT, float("nan"),
                           d.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, 0.5, lat, lon, 600.0) == d.MAV_RESULT_ACCEPTED
    gcs.run(3.0)
    assert speed(gcs) == pytest.approx(0.5, abs=0.1)             # CRUISE_SPEED
    assert gcs.command(d.MAV_CMD_DO_CHANGE_SPEED, 1, 0.25) == d.MAV_RESULT_ACCEPTED
    assert gcs.command(d.MAV_CMD_DO_CHANGE_SPEED, 2, 0.25) == d.MAV_RESULT_DENIED   # climb speed
    gcs.run(3.0)
    assert speed(gcs) == pytest.approx(0.25, abs=0.06)
    assert gcs.run(40.0, until=lambda: gcs.reached() == [0])
    assert gcs.distance_to(4.0, -3.0) <= 0.5                     # goto_location moved it there
    gcs.run(4.0)
    assert gcs.distance_to(4.0, -3.0) <= 0.7
    assert gcs.command_int(d.MAV_CMD_DO_REPOSITION, d.MAV_FRAME_GLOBAL_INT, 0, 1, 0, 0, 0, 0) == \
        d.MAV_RESULT_DENIED                                      # no position
    # return_to_launch: MAVSDK sets RTL mode; Rover goes home, says so, then loiters
    gcs.param("SIM_CUR_N", 0.03)
    assert gcs.set_mode(RTL) == d.MAV_RESULT_ACCEPTED
    assert gcs.run(40.0, until=lambda: "Reached destination" in gcs.texts())
    assert gcs.distance_to(0.0, 0.0) <= 0.5
    t = gcs.t_ms
    gcs.run(15.0)
    assert max(math.hypot(m.x, m.y) for m in gcs.poses_since(t)) < 0.5 + 0.4   # LOIT_RADIUS, with current
    assert gcs.mode() == RTL
    gcs.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert gcs.arm() == d.MAV_RESULT_FAILED                      # RTL is not an armable mode
    assert gcs.sim.wait("STATUSTEXT", lambda m: "Mode not armable" in m.text)
    gcs.set_mode(MANUAL)
    assert gcs.command(d.MAV_CMD_NAV_RETURN_TO_LAUNCH) == d.MAV_RESULT_ACCEPTED
    gcs.run(1.1)
    assert gcs.mode() == RTL


def test_smart_rtl_retraces_and_loiter_holds(gcs):
    """Item 6: SMART_RTL goes back along the way it came (here an L), to where it was armed;
    LOITER holds its point against a current that carries a boat in HOLD away."""
    assert gcs.set_mode(SMART_RTL) == d.MAV_RESULT_FAILED       # no path before arming
    gcs.set_mode(GUIDED)
    gcs.arm()
    for corner in ((3.0, 0.0), (3.0, -3.0)):
        target_global(gcs, POS, *corner)
        n = len(gcs.reached())
        assert gcs.run(30.0, until=lambda: len(gcs.reached()) > n)
    t = gcs.t_ms
    assert gcs.set_mode(SMART_RTL) == d.MAV_RESULT_ACCEPTED
    assert gcs.run(60.0, until=lambda: "Reached destination" in gcs.texts())
    assert gcs.closest_approach(3.0, 0.0, since_ms=t) <= 0.6    # by the corner, not straight home
    assert gcs.distance_to(0.0, 0.0) <= 0.6

    gcs.param("SIM_CUR_N", 0.08)
    gcs.set_mode(LOITER)
    gcs.run(2.0)
    t = gcs.t_ms
    p0 = gcs.pose()
    gcs.run(20.0)
    assert max(math.hypot(m.x - p0.x, m.y - p0.y) for m in gcs.poses_since(t)) < 0.5 + 0.4
    gcs.set_mode(HOLD)
    p0 = gcs.pose()
    gcs.run(20.0)
    assert gcs.distance_to(p0.x, p0.y) > 1.0                     # HOLD drifts (1.6 m in 20 s)
