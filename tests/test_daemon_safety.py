"""Issue 11, over the wire, at the state machine: absurd but finite input is rejected and
counted and control goes on; the operator's disarm, mode change and RC takeover win and only
the operator re-engages. Each test names the item it covers; each fails on the code before."""

import dataclasses
import math

import pytest

from helpers import SCENARIOS
from test_daemon_companion import HOME, follow, heartbeat, home, odometry, servo, thrust, wire
from usv_companion.config import load_scenario
from usv_companion.daemon.companion import Companion
from usv_companion.daemon.demo import mission_for
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink.messages import local_to_global

MANUAL, HOLD = 0, 4


def make(profile="sitl_exact", **safety):
    m = mission_for(load_scenario(SCENARIOS / "paper_sim_case2.yaml"), "udpin:127.0.0.1:1", profile=profile)
    m = dataclasses.replace(m, safety=dataclasses.replace(m.safety, **safety))
    return Companion(m)


def ready(c, armed=True, mode=MANUAL):
    for msg in (heartbeat(armed=armed, mode=mode), home(), follow(0.0, 11.0, 10.0)):
        c.on_message(msg, 0.0)
    return c


def moving(out) -> bool:
    """A thrust command that is not a stop: USV_EXACT_THRUST without STOP and non-zero, or an
    RC override off neutral."""
    rc = [o.msg for o in out if o.msg.get_type() == "RC_CHANNELS_OVERRIDE"]
    return any(not m.flags & d.USV_THRUST_FLAGS_STOP and (m.port_n or m.starboard_n) for m in thrust(out)) or \
        any(m.chan1_raw not in (0, 1500, 0xFFFF) or m.chan3_raw not in (0, 1500, 0xFFFF) for m in rc)


def fly(c, t0, t1, dt=0.01, wall=0.0, n=0.0, e=0.0, yaw=0.8):
    outs = []
    t = t0
    while t < t1 - 1e-9:
        outs.append(c.on_message(odometry(t, n, e, yaw), wall))
        t += dt
    return outs


def texts(out):
    return [o.msg.text for o in out if o.msg.get_type() == "STATUSTEXT"]


def commands(out, cmd):
    return [o.msg for o in out if o.msg.get_type() == "COMMAND_LONG" and o.msg.command == cmd]


# --- item 1: a finite but absurd pose --------------------------------------------------------
@pytest.mark.parametrize("source", ["odometry", "local_position"])
def test_item1_one_absurd_position_is_rejected_and_control_goes_on(source):
    c = ready(make())
    c = Companion(dataclasses.replace(c.m, inputs=dataclasses.replace(c.m.inputs, pose=source)))
    ready(c)

    def pose(t, x):
        if source == "odometry":
            return odometry(t, x, 0.0, 0.8)
        return wire(d.MAVLink_local_position_ned_message(int(t * 1000), x, 0.0, 0, 0, 0, 0))

    att = lambda t: wire(d.MAVLink_attitude_message(int(t * 1000), 0, 0, 0.8, 0, 0, 0))  # noqa: E731
    for i in range(1, 5):
        c.on_message(att(i * 0.01), 0.0)
        c.on_message(pose(i * 0.01, 0.0), 0.0)
    c.on_message(att(0.05), 0.0)
    assert not moving(c.on_message(pose(0.05, 1e38), 0.0))
    later = []
    for i in range(6, 40):
        c.on_message(att(i * 0.01), 0.0)
        later.append(c.on_message(pose(i * 0.01, 0.0), 0.0))
    assert all(moving(o) for o in later)                       # every later step commands thrust
    assert sum(v for k, v in c.counters.items() if k.startswith("pose_rejected")) == 1
    assert c.failsafe is None


def test_item1_an_implausible_pose_stream_is_a_failsafe_that_recovers():
    c = ready(make())
    fly(c, 0.01, 0.1)
    outs = [c.on_message(odometry(0.1 + 0.01 * i, 50.0, 0.0, 0.8), 0.0) for i in range(5)]
    assert not any(moving(o) for o in outs)
    assert c.failsafe == "pose implausible"
    assert any("pose implausible" in s for o in outs for s in texts(o))
    assert thrust(outs[-1]) and thrust(outs[-1])[0].flags & d.USV_THRUST_FLAGS_STOP
    back = fly(c, 0.15, 0.3)                                   # the real stream again
    assert c.failsafe is None and moving(back[-1])


def test_item1_a_real_jump_of_the_position_source_is_taken_after_it_persists():
    c = ready(make())
    fly(c, 0.01, 0.1)
    outs = fly(c, 0.1, 0.4, n=3.0)                             # a GPS re-acquisition: 3 m over
    assert c.counters["pose_rejected_jump"] >= 3 and moving(outs[-1])
    assert c.last_status.estimate[0] == pytest.approx(3.0, abs=0.1)


# --- item 2: an absurd time stamp -------------------------------------------------------------
def test_item2_one_pose_stamped_in_the_far_future_changes_nothing():
    c = ready(make())
    fly(c, 0.01, 0.1)
    far = wire(d.MAVLink_odometry_message(2 * 10 ** 15, d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_BODY_FRD, 0, 0, 0,
                                          [math.cos(0.4), 0, 0, math.sin(0.4)], 0, 0, 0, 0, 0, 0,
                                          [math.nan] * 21, [math.nan] * 21, 0, 0, 100))
    assert not moving(c.on_message(far, 0.0))
    later = fly(c, 0.1, 0.4)
    assert all(moving(o) for o in later)
    near_future = wire(d.MAVLink_odometry_message(9 * 10 ** 14, d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_BODY_FRD, 0, 0,
                                                  0, [math.cos(0.4), 0, 0, math.sin(0.4)], 0, 0, 0, 0, 0, 0,
                                                  [math.nan] * 21, [math.nan] * 21, 0, 0, 100))
    c.on_message(near_future, 0.0)                             # 28 years after boot: a clock jump
    assert all(moving(o) for o in fly(c, 0.4, 0.6)) and c.clock.reboots == 0


# --- item 3: origins ------------------------------------------------------------------------------
def test_item3_a_nan_home_is_refused_and_a_good_one_taken_after():
    c = make()
    c.on_message(heartbeat(), 0.0)
    nan_home = wire(d.MAVLink_home_position_message(int(HOME[0] * 1e7), int(HOME[1] * 1e7), 0, math.nan, 0, 0,
                                                    [1, 0, 0, 0], 0, 0, 0))
    c.on_message(nan_home, 0.0)
    c.on_message(home(), 0.0)
    c.on_message(follow(0.0, 11.0, 10.0), 0.0)
    out = fly(c, 0.01, 0.05)
    assert moving(out[-1])
    assert c.last_status.distance_to_target_m == pytest.approx(math.hypot(11.0, 10.0), abs=0.1)


def test_item3_an_origin_off_the_earth_is_refused():
    c = ready(make())
    bad = wire(d.MAVLink_gps_global_origin_message(2147483647, int(HOME[1] * 1e7), 0))   # 214.7 deg
    c.on_message(bad, 0.0)
    c.on_message(follow(0.0, 11.0, 10.0), 0.0)
    fly(c, 0.01, 0.05)
    assert c.last_status.distance_to_target_m == pytest.approx(math.hypot(11.0, 10.0), abs=0.1)
    assert c.counters["dropped_GPS_GLOBAL_ORIGIN"] == 1


# --- item 4: parameter values -----------------------------------------------------------------
SKID = {"RCMAP_ROLL": 1, "RCMAP_THROTTLE": 3, "MOT_THST_ASYM": 1.0, "MOT_THST_EXPO": 0.0, "MOT_THR_MIN": 0,
        "SYSID_MYGCS": 255, "RC1_MIN": 1000, "RC1_TRIM": 1500, "RC1_MAX": 2000, "RC1_DZ": 0,
        "RC3_MIN": 1000, "RC3_TRIM": 1500, "RC3_MAX": 2000, "RC3_DZ": 0}


def param(name, value):
    return wire(d.MAVLink_param_value_message(name.encode(), float(value), d.MAV_PARAM_TYPE_REAL32, 100, 0))


@pytest.mark.parametrize("name, value", [("SYSID_MYGCS", 300), ("RCMAP_ROLL", 1e30), ("RC3_TRIM", -5)])
def test_item4_an_out_of_range_parameter_is_refused_and_thrust_still_flows(name, value):
    c = ready(make("ardupilot_skid"))
    for n, v in {**SKID, name: value}.items():
        c.on_message(param(n, v), 0.0)
    out = fly(c, 0.01, 1.0)
    overrides = [o for batch in out for o in batch if o.msg.get_type() == "RC_CHANNELS_OVERRIDE"]
    assert len(overrides) == len(out)                           # one per pose
    for o in overrides:
        o.msg.pack(d.MAVLink(None, srcSystem=o.source_system, srcComponent=191))   # can go on the wire
        assert o.source_system == 255 and 1000 <= o.msg.chan1_raw <= 2000 and 1000 <= o.msg.chan3_raw <= 2000
    assert moving(out[-1])                                      # and they drive
    stop = c.on_stop(1.0)
    released = [o.msg for o in stop if o.msg.get_type() == "RC_CHANNELS_OVERRIDE"][-1]
    assert (released.chan1_raw, released.chan3_raw) == (0, 0)
    assert c.counters["param_out_of_range"] >= 1


# --- item 7: the operator always wins -------------------------------------------------------------
def run_ticks(c, wall0, seconds, armed, mode):
    """`seconds` of wall time at 10 Hz (vehicle time = wall time): heartbeats as given every
    second, poses, ticks."""
    out = []
    for i in range(int(round(seconds * 10))):
        wall = wall0 + 0.1 * i
        if i % 10 == 0:
            out += c.on_message(heartbeat(armed=armed, mode=mode), wall)
            out += c.on_message(follow(wall, 11.0, 10.0), wall)
        out += c.on_message(odometry(wall + 0.01, 0.0, 0.0, 0.8), wall)
        out += c.on_tick(wall)
    return out


def engaged_companion(profile="sitl_exact"):
    c = make(profile, arm=True, mode="MANUAL")
    ready(c, armed=False, mode=HOLD)
    c.on_message(param("RC_OVERRIDE_TIME", 0.5), 0.0)
    for name, value in c.profile.configured_parameters().items():   # the skid profile's reads
        c.on_message(param(name, value), 0.0)
    out = run_ticks(c, 0.0, 3.0, armed=False, mode=HOLD)
    assert commands(out, d.MAV_CMD_DO_SET_MODE)                # the configured start: MANUAL ...
    out = run_ticks(c, 3.0, 2.0, armed=False, mode=MANUAL)
    assert commands(out, d.MAV_CMD_COMPONENT_ARM_DISARM)       # ... then arm
    out = run_ticks(c, 5.0, 1.0, armed=True, mode=MANUAL)
    assert moving(out)
    return c


def test_item7_engaging_is_said():
    c = make(arm=True, mode="MANUAL")
    ready(c, armed=False, mode=HOLD)
    out = c.on_message(heartbeat(armed=True, mode=MANUAL), 1.0)
    assert any("engaged" in s for s in texts(out))


@pytest.mark.parametrize("armed, mode, why", [(False, MANUAL, "disarmed"), (True, HOLD, "mode HOLD")])
def test_item7_after_the_operators_disarm_or_mode_change_the_daemon_stays_out(armed, mode, why):
    c = engaged_companion()
    out = run_ticks(c, 6.0, 10.0, armed=armed, mode=mode)
    assert not commands(out, d.MAV_CMD_COMPONENT_ARM_DISARM) and not commands(out, d.MAV_CMD_DO_SET_MODE)
    assert not moving(out)
    sent = thrust(out)
    assert len(sent) <= 2 and all(m.flags & d.USV_THRUST_FLAGS_STOP for m in sent)   # one stop, then nothing
    assert any(why in s for s in texts(out)) and any("re-engage" in s for s in texts(out))


def test_item7_the_operator_re_engages_by_arming_in_the_mode():
    c = engaged_companion()
    run_ticks(c, 6.0, 3.0, armed=False, mode=MANUAL)
    out = run_ticks(c, 9.0, 2.0, armed=True, mode=MANUAL)
    assert moving(out) and any("engaged" in s for s in texts(out))


def test_item7_user_1_re_engages_and_releases():
    c = engaged_companion()
    user1 = lambda p: wire(d.MAVLink_command_long_message(1, 191, d.MAV_CMD_USER_1, 0, p, 0, 0, 0, 0, 0, 0),  # noqa: E731
                           src=255, comp=190)
    out = c.on_message(user1(0), 6.0)
    ack = [o.msg for o in out if o.msg.get_type() == "COMMAND_ACK"]
    assert ack and ack[0].result == d.MAV_RESULT_ACCEPTED and ack[0].target_system == 255
    out = run_ticks(c, 6.0, 3.0, armed=True, mode=MANUAL)
    assert not moving(out)                                     # latched: arming in MANUAL is not enough
    out = c.on_message(user1(1), 9.0) + run_ticks(c, 9.0, 1.0, armed=True, mode=MANUAL)
    assert moving(out)


def test_item7_an_rc_takeover_releases_the_overrides():
    c = engaged_companion("ardupilot_skid")
    out = []
    for i in range(5):
        out += c.on_message(odometry(6.01 + 0.01 * i, 0.0, 0.0, 0.8), 6.0 + 0.01 * i)
        rc = d.MAVLink_rc_channels_message(6010 + 10 * i, 8, 1900, 1500, 1100, 1500, 1500, 1500, 1500, 1500,
                                           *([0] * 10), 255)
        out += c.on_message(wire(rc), 6.0 + 0.01 * i)
    overrides = [o.msg for o in out if o.msg.get_type() == "RC_CHANNELS_OVERRIDE"]
    assert (overrides[-1].chan1_raw, overrides[-1].chan3_raw) == (0, 0)     # released
    assert any("RC takeover" in s for s in texts(out))
    out = run_ticks(c, 7.0, 5.0, armed=True, mode=MANUAL)
    assert not [o for o in out if o.msg.get_type() == "RC_CHANNELS_OVERRIDE"]


def test_rc_channels_long_after_the_last_override_change_nothing():
    """The soak's daemon died on this (IndexError): engaged with overrides sent, then more
    than RC_HISTORY_S without one (a held step), then the autopilot's RC_CHANNELS."""
    c = engaged_companion("ardupilot_skid")
    c.on_message(odometry(6.01, 0.0, 0.0, 0.8), 6.0)          # overrides sent at wall 6.0
    rc = d.MAVLink_rc_channels_message(9000, 8, 1500, 1500, 1500, 1500, 1500, 1500, 1500, 1500,
                                       *([0] * 10), 255)
    out = c.on_message(wire(rc), 9.0)                         # 3 s later: nothing recent to compare
    assert not any("RC takeover" in s for s in texts(out))
    out = c.on_message(odometry(9.01, 0.0, 0.0, 0.8), 9.01)
    assert [o for o in out if o.msg.get_type() == "RC_CHANNELS_OVERRIDE"]      # still flying


@pytest.mark.parametrize("relocked, skew", [(True, False), (False, False), (True, True)])
def test_item5_a_vehicle_restarted_within_a_second_at_a_new_address_is_seen_to_restart(relocked, skew):
    """The old vehicle spoke until 0.6 s (less than the clock's 1 s back tolerance); the link
    then hears one at a new address from 0.05 s: a restart, but only after the re-lock (without
    it a 0.55 s step back is jitter), and not when the new address carries the same timeline
    with message-type skew (NAT rebinding)."""
    c = make()
    for i in range(1, 7):
        c.on_message(servo(0.1 * i), 0.1 * i)
    assert c.clock.now == pytest.approx(0.6)
    if relocked:
        c.on_relocked()
    times = [0.58, 0.61, 0.62, 0.63] if skew else [0.05, 0.06, 0.07, 0.08]
    for k, t in enumerate(times):
        c.on_message(servo(t), 0.7 + 0.01 * k)
    assert c.clock.reboots == (1 if relocked and not skew else 0)


def test_item7_a_restart_is_not_mistaken_for_the_operators_disarm():
    c = engaged_companion()
    run_ticks(c, 6.0, 1.0, armed=True, mode=MANUAL)
    c.on_message(heartbeat(armed=False, mode=MANUAL), 7.0)     # the rebooted vehicle, disarmed ...
    out = []
    for i in range(5):                                         # ... and its clock from zero
        out += c.on_message(servo(0.01 * (i + 1)), 7.0 + 0.01 * i)
    assert c.clock.reboots == 1
    c.on_message(param("RC_OVERRIDE_TIME", 0.5), 7.1)
    out = run_ticks(c, 7.1, 2.0, armed=False, mode=MANUAL)
    assert commands(out, d.MAV_CMD_COMPONENT_ARM_DISARM)       # the configured start again


# --- the geofence no longer flaps ------------------------------------------------------------------
def test_outside_the_geofence_the_failsafe_is_said_once():
    c = ready(make(geofence=((-1, -1), (-1, 1), (1, 1), (1, -1))))
    fly(c, 0.01, 0.05)
    outs = fly(c, 0.4, 0.6, n=1.5)
    said = [s for o in outs for s in texts(o)]
    assert sum("geofence" in s for s in said) == 1 and not any("resumed" in s for s in said)


def test_item1_obstacles_and_targets_that_cannot_be_are_refused():
    c = ready(make())
    huge = wire(d.MAVLink_usv_ellipse_obstacle_message(0, 9, d.MAV_FRAME_LOCAL_NED, d.USV_ELLIPSE_FLAGS_STATIC,
                                                       2.0, 3.0, 1e38, 0.5, 0, 0, 0, 0))
    c.on_message(huge, 0.0)
    lat, lon = local_to_global(*HOME, 1e7, 0.0)
    far = wire(d.MAVLink_follow_target_message(0, 3, int(lat * 1e7), int(lon * 1e7), 0.0, [0, 0, 0], [0, 0, 0],
                                               [1, 0, 0, 0], [0, 0, 0], [0, 0, 0], 0))
    c.on_message(far, 0.0)
    out = fly(c, 0.01, 0.1)
    assert moving(out[-1]) and all(o.id != 9 for o in c.obstacles(0.1))
    assert c.counters["dropped_USV_ELLIPSE_OBSTACLE"] == 1
    assert c.last_status.distance_to_target_m == pytest.approx(math.hypot(11.0, 10.0), abs=0.1)


def test_item1_one_in_range_obstacle_report_that_cannot_follow_its_track_is_refused():
    """A well-formed obstacle report whose position is in range but jumps 4 m in 0.1 s (the
    wire fuzz's corrupted fields): dropped and counted, the obstacle stays where it was; a
    second report there confirms the jump."""
    c = ready(make())

    def report(t, north):
        return wire(d.MAVLink_usv_ellipse_obstacle_message(int(t * 1e6), 9, d.MAV_FRAME_LOCAL_NED,
                                                           d.USV_ELLIPSE_FLAGS_STATIC, north, 3.0, 0.5, 0.5,
                                                           0, 0, 0, 0))
    c.on_message(report(0.0, 2.0), 0.0)
    fly(c, 0.01, 0.05)
    c.on_message(report(0.1, 6.0), 0.1)
    assert c.counters["dropped_USV_ELLIPSE_OBSTACLE"] == 1
    assert [(o.id, o.north) for o in c.obstacles(0.1)] == [(9, 2.0)]
    c.on_message(report(0.2, 6.0), 0.2)
    assert [(o.id, o.north) for o in c.obstacles(0.2)] == [(9, 6.0)]
    assert c.counters["dropped_USV_ELLIPSE_OBSTACLE"] == 1


def test_item1_a_replayed_or_reordered_target_report_does_not_move_the_target_back():
    """A FOLLOW_TARGET no newer than the last one taken (a replay, a reordered datagram) is
    refused and counted: the wire fuzz once had the target jump back onto the vessel, which
    then reported it caught. A stamp ahead of the vehicle clock is refused without blocking later reports."""
    c = ready(make())
    c.on_message(servo(0.5), 0.5)                                    # the vehicle clock at 0.5 s
    c.on_message(follow(0.50, 5.0, 5.0), 0.5)
    c.on_message(follow(0.60, 5.1, 5.0), 0.6)
    dropped = c.counters["dropped_FOLLOW_TARGET"]
    c.on_message(follow(0.50, 5.0, 5.0), 0.61)                       # the first one, replayed
    c.on_message(follow(0.60, 0.0, 0.0), 0.62)                       # same stamp, other place
    assert c.counters["dropped_FOLLOW_TARGET"] == dropped + 2
    assert c.picture.target.at(0.62).north == pytest.approx(5.1, abs=0.02)
    c.on_message(follow(4.0, 0.0, 0.0), 0.63)                        # 3.5 s ahead: refused ...
    c.on_message(follow(0.70, 5.2, 5.0), 0.7)                        # ... and not a lockout
    assert c.counters["dropped_FOLLOW_TARGET"] == dropped + 3
    assert c.picture.target.at(0.7).north == pytest.approx(5.2, abs=0.02)


# --- under load -------------------------------------------------------------------------------------
def test_under_load_only_the_newest_pose_is_stepped():
    c = ready(make())
    fly(c, 0.01, 0.1)
    steps = c.steps
    batch = [(odometry(0.1 + 0.01 * i, 0.0, 0.0, 0.8), 10.0 - 0.1 + 0.003 * i) for i in range(30)]
    out = c.on_messages(batch, 10.0)
    assert c.steps == steps + 1 and c.counters["stale_backlog"] == 29 and len(thrust(out)) == 1
    assert c.last_status.t == pytest.approx(0.39)


def test_a_pose_that_waited_too_long_stops_the_propellers_until_fresh_ones_come():
    c = ready(make())
    fly(c, 0.01, 0.1)
    late = c.on_messages([(odometry(0.1, 0.0, 0.0, 0.8), 9.5)], 10.0)          # waited 0.5 s
    assert c.failsafe == "lagging" and thrust(late)[0].flags & d.USV_THRUST_FLAGS_STOP
    assert any("lagging" in s for s in texts(late)) and c.lag.max_s == pytest.approx(0.5)
    fresh = c.on_messages([(odometry(0.11, 0.0, 0.0, 0.8), 10.0)], 10.0)
    assert c.failsafe is None and moving(fresh)


def test_falling_behind_slows_the_boat_down_and_catching_up_speeds_it_up():
    c = ready(make())
    f_max = c.m.pilot.vessel.max_forward_n
    slow = fly(c, 0.01, 3.0, dt=0.06)                    # every 6 design periods
    assert c.control.thrust_scale == 0.5 and any("thrust 50 %" in s for o in slow for s in texts(o))
    late = [m for o in slow[-20:] for m in thrust(o)]
    assert max(max(abs(m.port_n), abs(m.starboard_n)) for m in late) <= 0.5 * f_max + 1e-9
    fast = fly(c, 3.0, 7.0, dt=0.01)
    assert c.control.thrust_scale == 1.0
    assert sum("thrust" in s for o in slow + fast for s in texts(o)) <= 8    # a few levels, no flapping


def test_a_thrust_limit_limits_the_rc_commands_too():
    c = ready(make("ardupilot_passthrough", max_thrust_fraction=0.5))
    out = fly(c, 0.01, 2.0)
    pwm = [v for o in out for m in (x.msg for x in o) if m.get_type() == "RC_CHANNELS_OVERRIDE"
           for v in (m.chan1_raw, m.chan3_raw)]
    assert max(abs(v - 1500) for v in pwm) <= 250 + 1 and max(abs(v - 1500) for v in pwm) > 200


def test_a_long_gap_or_a_refused_step_restarts_the_estimate():
    from collections import Counter

    from usv_companion.core.types import Pose, TargetState
    from usv_companion.daemon.control import ControlStep
    m = make().m
    counters = Counter()
    cs = ControlStep(m, counters, max_speed_mps=4.0, max_yaw_rate=6.3)
    for i in range(1, 50):
        assert cs.step(0.01 * i, Pose(0.001 * i, 0, 0.8), TargetState(11, 10), []).command is not None
    res = cs.step(2.0, Pose(0.05, 0, 0.8), TargetState(11, 10), [])         # 1.5 s later
    assert counters["estimate_restarted_after_gap"] == 1 and res.command is not None
    assert math.hypot(*res.status.estimate[3:5]) < 0.1                      # started afresh
    real = cs.pilot.step
    cs.pilot.step = lambda *a: (_ for _ in ()).throw(ArithmeticError("overflow"))
    assert cs.step(2.01, Pose(0.05, 0, 0.8), TargetState(11, 10), []).command is None
    cs.pilot.step = real
    assert cs.step(2.02, Pose(0.05, 0, 0.8), TargetState(11, 10), []).command is not None
    assert counters["pilot_refused"] == 1
