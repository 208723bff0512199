"""Issue 10 on Rover's own SITL, the daemon's side (docs/ardupilot.md), sans I/O: arming waits
for a pose; the steering filter; GUIDED's speed parameters; a denied stream rate is said."""

import math


from test_daemon_companion import odometry, wire
from test_daemon_rover import answered
from test_daemon_safety import MANUAL, commands, make, ready, texts
from usv_companion.mavlink import dialect as d


def disarmed_heartbeat(mode=MANUAL):
    return wire(d.MAVLink_heartbeat_message(d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                            d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode, d.MAV_STATE_STANDBY, 3))


def ticks(c, w0, w1, dt=0.1):
    out, w = [], w0
    while w < w1:
        out += c.on_tick(w)
        w += dt
    return out


def test_the_daemon_arms_only_once_a_pose_has_arrived():
    """Rover arms in MANUAL before its EKF has a position: on its SITL the daemon armed 18 s
    before the first LOCAL_POSITION_NED, engaged, and the run's time counted the wait."""
    c = answered(ready(make("ardupilot_skid", arm=True, mode="MANUAL"), armed=False, mode=MANUAL))
    out = ticks(c, 0.0, 5.0)
    assert commands(out, d.MAV_CMD_COMPONENT_ARM_DISARM) == []
    assert texts(out).count("USV: mode and arming when a pose arrives") == 1
    c.on_message(odometry(5.0, 0.0, 0.0, 0.8), 5.0)
    arm = commands(ticks(c, 5.0, 7.0), d.MAV_CMD_COMPONENT_ARM_DISARM)
    assert arm and arm[0].param1 == 1


# --- the steering filter ---------------------------------------------------------------------
def _loop_reversals(steering_filter_s, period=0.02, duration=20.0):
    """The Pilot against the bundled plant of Rover's motorboat (config/scenarios/
    ardupilot_motorboat.yaml) at the daemon's 50 Hz, through the daemon's ControlStep: the
    steering's sign changes per second (outside 30/470 of full steering, Rover's dead zone)."""
    import dataclasses
    from collections import Counter

    from helpers import SCENARIOS
    from usv_companion.config import load_scenario
    from usv_companion.core.types import Pose
    from usv_companion.daemon.control import ControlStep
    from usv_companion.daemon.demo import mission_for
    from usv_companion.simulation.plant import plant_for
    sc = load_scenario(SCENARIOS / "ardupilot_motorboat.yaml")
    m = mission_for(sc, "udpin:127.0.0.1:1", profile="ardupilot_skid")
    m = dataclasses.replace(m, pilot=sc.pilot, link=dataclasses.replace(m.link, stream_rate_hz=1 / period),
                            output=dataclasses.replace(m.output, steering_filter_s=steering_filter_s))
    step, plant = ControlStep(m, Counter()), plant_for(sc)
    dt = sc.simulation.dt_s
    per = int(round(period / dt))
    cmd, signs = None, []
    for i in range(int(duration / dt)):
        if i % per == 0:
            n, e, yaw = plant.pose
            cmd = step.step(i * dt, Pose(n, e, yaw), sc.target.state(i * dt), sc.obstacles).command
            s = (cmd.port_cmd - cmd.starboard_cmd) / 2
            if abs(s) > 30 / 470:
                signs.append(math.copysign(1, s))
        plant.step(dt, cmd.port_n, cmd.starboard_n)
    return sum(a != b for a, b in zip(signs, signs[1:])) / duration, plant.pose


def test_the_steering_filter_stops_the_steering_reversing_every_step():
    """At 50 Hz the yaw law alternates the steering every other step (as on Rover's SITL, ~20
    reversals/s); `output.steering_filter_s` 0.05 leaves the turns and removes the chatter."""
    raw, _ = _loop_reversals(None)
    filtered, (n, e, _) = _loop_reversals(0.05)
    assert raw > 10.0
    assert filtered < 1.0
    assert n > 25.0                                  # still under way past the second ellipse


def test_the_steering_filter_passes_throttle_and_steady_steering():
    from usv_companion.core.types import ThrustCommand
    from usv_companion.core.vessel import Vessel
    from usv_companion.daemon.steering_filter import SteeringFilter
    curve = Vessel().thrusters
    f = SteeringFilter(0.05, curve, 0.02)
    c = lambda p, s: ThrustCommand(curve.force(p), curve.force(s), p, s)   # noqa: E731
    outs = [f.filter(0.02 * i, c(0.3 + (0.1 if i % 2 else -0.1), 0.3 - (0.1 if i % 2 else -0.1)))[0] for i in range(50)]
    assert all(abs((o.port_cmd + o.starboard_cmd) / 2 - 0.3) < 1e-9 for o in outs)        # throttle whole
    assert max(abs(o.port_cmd - o.starboard_cmd) / 2 for o in outs[10:]) < 0.03             # +-0.1 damped
    for i in range(50, 100):
        o, _ = f.filter(0.02 * i, c(0.5, 0.1))
    assert abs(o.port_cmd - 0.5) < 1e-3 and abs(o.starboard_cmd - 0.1) < 1e-3             # a turn passes
    f.reset()
    o, changed = f.filter(10.0, c(0.5, 0.1))
    assert changed and o.port_cmd < 0.5                                                   # from zero after a stop


# --- GUIDED's speed parameters ---------------------------------------------------------------
def test_guided_sets_rovers_speeds_to_the_planners_cap():
    """Rover's speed loop starts from speed x CRUISE_THROTTLE / CRUISE_SPEED (3 m/s at 75 % on
    its skid boat): a 2 m/s target began at 50 % throttle and the motorboat overshot to 3.1 m/s."""
    import dataclasses

    from usv_companion.daemon.mission import load_mission
    from usv_companion.daemon.companion import Companion
    from helpers import ROOT
    m = load_mission(ROOT / "config" / "missions" / "ardupilot_motorboat_sitl.yaml")
    m = dataclasses.replace(m, output=dataclasses.replace(m.output, profile="guided_velocity"),
                            safety=dataclasses.replace(m.safety, mode="GUIDED"))
    c = Companion(m)
    out = c.on_message(wire(d.MAVLink_heartbeat_message(d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                        d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MANUAL,
                                                        d.MAV_STATE_STANDBY, 3)), 0.0)
    sets = {o.msg.param_id: o.msg.param_value for o in out if o.msg.get_type() == "PARAM_SET"}
    # 2 m/s against 0.5 v^2 = 2 N of drag: 1 N of 25 per propeller, 4 %
    assert sets["WP_SPEED"] == 2.0 and sets["CRUISE_SPEED"] == 2.0 and sets["CRUISE_THROTTLE"] == 4.0
    assert sets["MOT_SLEWRATE"] == 0.0
    m2 = dataclasses.replace(m, autopilot_params=tuple(m.autopilot_params) + (("WP_SPEED", 1.5),))
    out = Companion(m2).on_message(wire(d.MAVLink_heartbeat_message(
        d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA, d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MANUAL,
        d.MAV_STATE_STANDBY, 3)), 0.0)
    assert {o.msg.param_id: o.msg.param_value for o in out if o.msg.get_type() == "PARAM_SET"}["WP_SPEED"] == 1.5


# --- a denied stream rate --------------------------------------------------------------------
def test_a_denied_stream_rate_is_counted_and_said_with_the_rate_it_gets():
    """Rover's SITL answers DENIED to 50 Hz (its loop rate) and goes on at 1 Hz."""
    c = ready(make("sitl_exact"), armed=False, mode=MANUAL)
    out = c.on_message(wire(d.MAVLink_command_ack_message(d.MAV_CMD_SET_MESSAGE_INTERVAL, d.MAV_RESULT_DENIED)), 1.0)
    asked = {m.param1 for m in commands(out, d.MAV_CMD_GET_MESSAGE_INTERVAL)}
    assert d.MAVLINK_MSG_ID_ODOMETRY in asked
    assert c.counters["stream_rate_denied"] == 1
    out = c.on_message(wire(d.MAVLink_message_interval_message(d.MAVLINK_MSG_ID_ODOMETRY, 1000000)), 1.1)
    assert any("ODOMETRY" in s and "denied" in s and "1 Hz" in s for s in texts(out)), texts(out)
    again = c.on_message(wire(d.MAVLink_message_interval_message(d.MAVLINK_MSG_ID_ODOMETRY, 1000000)), 1.2)
    assert texts(again) == []                                     # said once
    ok = c.on_message(wire(d.MAVLink_command_ack_message(d.MAV_CMD_SET_MESSAGE_INTERVAL, d.MAV_RESULT_ACCEPTED)), 1.3)
    assert commands(ok, d.MAV_CMD_GET_MESSAGE_INTERVAL) == [] and c.counters["stream_rate_denied"] == 1


def test_nothing_is_read_or_set_while_the_vehicle_is_initialising():
    """Rover answers RC1_DZ 0 while INITIALISING and sets its default of 30 later (its SITL,
    connected early): the daemon's steering then fell inside the dead zone."""
    c = make("ardupilot_skid")
    init = c.on_message(disarmed_heartbeat(mode=16), 0.0) + ticks(c, 0.0, 3.0)
    assert not [o for o in init if o.msg.get_type() in ("PARAM_REQUEST_READ", "PARAM_SET", "COMMAND_LONG")]
    out = c.on_message(disarmed_heartbeat(), 3.0) + ticks(c, 3.0, 4.0)
    assert any(o.msg.get_type() == "PARAM_REQUEST_READ" and o.msg.param_id == "RC1_DZ" for o in out)


def test_a_steering_that_is_really_zero_is_sent_as_neutral():
    """On Rover's SITL the filtered steering flickered between 1469 and 1531 µs (+-0.1 % just
    past the 30 µs dead zone: zero for Rover), 8 'reversals' a second."""
    from usv_companion.core.types import ThrustCommand
    from usv_companion.core.vessel import Vessel
    from usv_companion.daemon.outputs import make_profile
    from usv_companion.daemon.mission import OutputConfig, SkidProfile
    prof = make_profile(OutputConfig(profile="ardupilot_skid", skid=SkidProfile(rc_dead_zone=30)), Vessel(), 1, 1)
    c = lambda p, s: ThrustCommand(0.0, 0.0, p, s)   # noqa: E731
    assert prof.channels(c(0.302, 0.298))[1] == 1500 and prof.channels(c(0.298, 0.302))[1] == 1500
    assert prof.channels(c(0.33, 0.27))[1] > 1530 and prof.channels(c(0.27, 0.33))[1] < 1470
