"""The companion state machine without sockets: messages in, messages out."""

import math

import pytest

from helpers import SCENARIOS
from usv_companion.config import load_scenario
from usv_companion.core.types import ThrustCommand
from usv_companion.daemon.companion import Companion
from usv_companion.daemon.control import point_in_polygon
from usv_companion.daemon.demo import mission_for
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink.messages import local_to_global

HOME = (-35.363261, 149.165230)


def wire(msg, src=1, comp=1):
    """The message as a receiver sees it: packed by a sender, parsed back with its header."""
    tx = d.MAVLink(None, srcSystem=src, srcComponent=comp)
    rx = d.MAVLink(None)
    out = rx.parse_buffer(msg.pack(tx))
    assert out and len(out) == 1
    return out[0]


def odometry(t, n, e, yaw, x=None):
    q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    return wire(d.MAVLink_odometry_message(int(t * 1e6), d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_BODY_FRD,
                                           n if x is None else x, e, 0.0, q, 0, 0, 0, 0, 0, 0,
                                           [math.nan] * 21, [math.nan] * 21, 0, 0, 100))


def follow(t, n, e, vn=0.0, ve=0.0):
    lat, lon = local_to_global(*HOME, n, e)
    return wire(d.MAVLink_follow_target_message(int(t * 1000), 3, int(lat * 1e7), int(lon * 1e7), 0.0,
                                                [vn, ve, 0], [0, 0, 0], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0], 0))


def home():
    return wire(d.MAVLink_home_position_message(int(HOME[0] * 1e7), int(HOME[1] * 1e7), 0, 0, 0, 0,
                                                [1, 0, 0, 0], 0, 0, 0))


def heartbeat(armed=True, mode=0):
    base = d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (d.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return wire(d.MAVLink_heartbeat_message(d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, 4, 3))


def ellipse(t, oid, n, e):
    return wire(d.MAVLink_usv_ellipse_obstacle_message(int(t * 1e6), oid, d.MAV_FRAME_LOCAL_NED,
                                                       d.USV_ELLIPSE_FLAGS_STATIC, n, e, 1.0, 0.5, 0, 0, 0, 0))


def servo(t):
    """A message that only moves the vehicle clock (SYSTEM_TIME: time_boot_ms)."""
    return wire(d.MAVLink_system_time_message(0, int(t * 1000)))


def kinds(out):
    return [o.msg.get_type() for o in out]


@pytest.fixture
def comp():
    sc = load_scenario(SCENARIOS / "paper_sim_case2.yaml")
    c = Companion(mission_for(sc, "udpin:127.0.0.1:1"))
    c.on_message(heartbeat(), 0.0)
    c.on_message(home(), 0.0)
    c.on_message(follow(0.0, 11.0, 10.0), 0.0)
    c.on_message(ellipse(0.0, 4, 2.0, 3.0), 0.0)
    return c


def thrust(out):
    return [o.msg for o in out if o.msg.get_type() == "USV_EXACT_THRUST"]


def test_one_command_per_new_pose_on_vehicle_time(comp):
    out = comp.on_message(odometry(0.01, 0.0, 0.0, 1.0), 0.0)
    (cmd,) = thrust(out)
    assert cmd.flags == 0 and math.isfinite(cmd.port_n) and math.isfinite(cmd.starboard_n)
    assert "STATUSTEXT" in kinds(out)                          # the first plan is announced
    assert thrust(comp.on_message(odometry(0.01, 0.0, 0.0, 1.0), 0.0)) == []   # a repeat: nothing
    assert comp.last_status.obstacle_id == 4


def test_non_finite_and_garbled_fields_are_dropped_and_counted(comp):
    comp.on_message(odometry(0.01, 0.0, 0.0, 1.0), 0.0)
    assert thrust(comp.on_message(odometry(0.02, 0.0, 0.0, 1.0, x=math.nan), 0.0)) == []
    assert comp.counters["dropped_ODOMETRY"] == 1
    bad_q = wire(d.MAVLink_odometry_message(30000, d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_BODY_FRD, 0, 0, 0,
                                            [0, 0, 0, 0], 0, 0, 0, 0, 0, 0, [0] * 21, [0] * 21, 0, 0, 0))
    assert thrust(comp.on_message(bad_q, 0.0)) == []
    bad_ellipse = wire(d.MAVLink_usv_ellipse_obstacle_message(0, 9, d.MAV_FRAME_LOCAL_NED, 0, 1.0, 1.0,
                                                              math.inf, 0.5, 0, 0, 0, 0))
    comp.on_message(bad_ellipse, 0.0)
    assert comp.counters["dropped_USV_ELLIPSE_OBSTACLE"] == 1
    assert all(o.id != 9 for o in comp.tracks.active(0.1))
    comp.on_message(d.MAVLink_bad_data(b"\xfe\x00garbage", "bad"), 0.0)
    assert comp.counters["bad_data"] == 1
    out = comp.on_message(odometry(0.04, 0.0, 0.0, 1.0), 0.0)
    assert len(thrust(out)) == 1                              # and control carries on


def test_stale_pose_on_vehicle_time_stops_the_propellers_and_resumes(comp):
    comp.on_message(odometry(0.01, 0.0, 0.0, 1.0), 0.0)
    assert comp.on_message(servo(0.3), 0.0) == []             # 0.29 s old: fine
    out = comp.on_message(servo(0.6), 0.0)                    # 0.59 s without a pose
    (stop,) = thrust(out)
    assert stop.flags & d.USV_THRUST_FLAGS_STOP and "STATUSTEXT" in kinds(out)
    assert comp.failsafe == "pose stale"
    assert thrust(comp.on_message(servo(0.7), 0.0))[0].flags & d.USV_THRUST_FLAGS_STOP
    out = comp.on_message(odometry(0.8, 0.0, 0.0, 1.0), 0.0)
    assert comp.failsafe is None and thrust(out)[0].flags == 0


def test_silent_link_on_wall_time_stops_the_propellers(comp):
    comp.on_message(odometry(0.01, 0.0, 0.0, 1.0), 10.0)
    assert comp.m.safety.watchdog_s == 2.0
    assert thrust(comp.on_tick(11.5)) == []
    out = comp.on_tick(12.2)
    assert thrust(out)[0].flags & d.USV_THRUST_FLAGS_STOP and comp.failsafe == "link silent"


def test_geofence_holds(comp):
    import dataclasses
    m = dataclasses.replace(comp.m, safety=dataclasses.replace(comp.m.safety, geofence=((-1, -1), (-1, 1), (1, 1), (1, -1))))
    c = Companion(m)
    for msg in (heartbeat(), home(), follow(0.0, 11.0, 10.0)):
        c.on_message(msg, 0.0)
    assert thrust(c.on_message(odometry(0.01, 0.5, 0.5, 1.0), 0.0))[0].flags == 0
    out = c.on_message(odometry(0.3, 1.5, 0.5, 1.0), 0.0)
    assert thrust(out)[0].flags & d.USV_THRUST_FLAGS_STOP and c.failsafe == "outside geofence"
    out = c.on_message(odometry(0.31, 1.5, 0.5, 1.0), 0.0)                # still outside: held
    assert thrust(out)[0].flags & d.USV_THRUST_FLAGS_STOP and "STATUSTEXT" not in kinds(out)
    assert point_in_polygon(0, 0, [(-1, -1), (-1, 1), (1, 1), (1, -1)])


def commands_of(out, cmd):
    return [o.msg for o in out if o.msg.get_type() == "COMMAND_LONG" and o.msg.command == cmd]


def test_setup_requests_streams_home_mode_and_arming():
    sc = load_scenario(SCENARIOS / "paper_sim_case2.yaml")
    c = Companion(mission_for(sc, "udpin:127.0.0.1:1"))
    out = c.on_tick(0.0)
    (hb,) = [o.msg for o in out if o.msg.get_type() == "HEARTBEAT"]
    assert hb.type == d.MAV_TYPE_ONBOARD_CONTROLLER and hb.autopilot == d.MAV_AUTOPILOT_INVALID
    out = c.on_message(heartbeat(armed=False, mode=4), 0.0)       # HOLD, disarmed
    cmds = {(o.msg.command, o.msg.param1) for o in out if o.msg.get_type() == "COMMAND_LONG"}
    assert (d.MAV_CMD_SET_MESSAGE_INTERVAL, d.MAVLINK_MSG_ID_ODOMETRY) in cmds
    assert (d.MAV_CMD_REQUEST_MESSAGE, d.MAVLINK_MSG_ID_HOME_POSITION) in cmds
    assert "STATUSTEXT" in kinds(out)                              # "vehicle in HOLD"
    # the command timeout comes first (a bounded stop before any thrust), then mode and arming
    (ps,) = [o.msg for o in out if o.msg.get_type() == "PARAM_SET"]
    assert (ps.param_id, ps.param_value) == ("RC_OVERRIDE_TIME", 0.5)
    assert not any(cmd == d.MAV_CMD_DO_SET_MODE for cmd, _ in cmds)
    c.on_message(wire(d.MAVLink_param_value_message(b"RC_OVERRIDE_TIME", 0.5, d.MAV_PARAM_TYPE_REAL32, 1, 0)), 0.0)
    out = c.on_tick(1.0)
    assert not commands_of(out, d.MAV_CMD_DO_SET_MODE)              # no pose yet: no mode either
    c.on_message(odometry(0.05, 0.0, 0.0, 0.8), 1.5)
    out = c.on_tick(2.5)
    assert any(o.msg.get_type() == "COMMAND_LONG" and o.msg.command == d.MAV_CMD_DO_SET_MODE for o in out)
    out = c.on_message(heartbeat(armed=False, mode=0), 0.0) + c.on_tick(5.0)
    assert (d.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) in {(o.msg.command, o.msg.param1) for o in out
                                                      if o.msg.get_type() == "COMMAND_LONG"}


def test_skid_parameters_are_read_from_the_autopilot():
    sc = load_scenario(SCENARIOS / "paper_sim_case2.yaml")
    m = mission_for(sc, "udpin:127.0.0.1:1", profile="ardupilot_skid")
    c = Companion(m)
    out = c.on_message(heartbeat(), 0.0)
    asked = {o.msg.param_id for o in out if o.msg.get_type() == "PARAM_REQUEST_READ"}
    assert {"RC1_MIN", "RC3_DZ", "MOT_THST_ASYM", "SYSID_MYGCS"} <= {a if isinstance(a, str) else a.decode() for a in asked}
    values = {"RCMAP_ROLL": 1, "RCMAP_THROTTLE": 3, "MOT_THST_ASYM": 2.0, "MOT_THST_EXPO": 0.0, "MOT_THR_MIN": 0,
              "PILOT_STEER_TYPE": 0, "SYSID_MYGCS": 250, "RC1_MIN": 1100, "RC1_TRIM": 1500, "RC1_MAX": 1900, "RC1_DZ": 30,
              "RC3_MIN": 1100, "RC3_TRIM": 1500, "RC3_MAX": 1900, "RC3_DZ": 30}
    for name, v in values.items():
        c.on_message(wire(d.MAVLink_param_value_message(name.encode(), float(v), d.MAV_PARAM_TYPE_REAL32, 100, 0)), 0.0)
    (stop,) = c.profile.stop(0)
    assert stop.source_system == 250                                   # SYSID_MYGCS
    assert (stop.msg.chan1_raw, stop.msg.chan3_raw) == (1500, 1500)
    # half reverse on both: MOT_THST_ASYM 2 halves the throttle, RC3's dead zone and range apply
    (back,) = c.profile.command(ThrustCommand(0.0, 0.0, -0.5, -0.5), None, 0)
    assert (back.msg.chan1_raw, back.msg.chan3_raw) == (1500, 1500 - 30 - round(0.25 * (1470 - 1100)))


@pytest.mark.parametrize("profile", ["sitl_exact", "ardupilot_skid"])
def test_stop_zeroes_then_releases(profile):
    sc = load_scenario(SCENARIOS / "paper_sim_case2.yaml")
    c = Companion(mission_for(sc, "udpin:127.0.0.1:1", profile=profile))
    for msg in (heartbeat(), home(), follow(0.0, 11.0, 10.0)):
        c.on_message(msg, 0.0)
    for i in range(1, 30):
        c.on_message(odometry(0.01 * i, 0.0, 0.0, 1.0), 0.0)
    out = c.on_stop(1.0)
    assert "STATUSTEXT" in kinds(out)
    if profile == "sitl_exact":
        stops = thrust(out)
        assert stops and all(m.flags & d.USV_THRUST_FLAGS_STOP for m in stops)
        return
    rc = [(o.source_system, o.msg.chan1_raw, o.msg.chan3_raw) for o in out if o.msg.get_type() == "RC_CHANNELS_OVERRIDE"]
    assert rc[0] == (255, 1500, 1500)                   # neutral first (zero thrust) ...
    assert rc[-1] == (255, 0, 0)                        # ... then released to the radio
    assert kinds(out).index("RC_CHANNELS_OVERRIDE") < len(out) - 1
