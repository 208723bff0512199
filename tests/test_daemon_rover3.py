"""Issue 10 on Rover's own SITL, the daemon's side (docs/ardupilot.md), sans I/O: arming waits
for a pose; the steering filter; GUIDED's speed parameters; a denied stream rate is said."""

import math

import pytest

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
    assert texts(out).count("USV: arming when a pose arrives") == 1
    c.on_message(odometry(5.0, 0.0, 0.0, 0.8), 5.0)
    arm = commands(ticks(c, 5.0, 7.0), d.MAV_CMD_COMPONENT_ARM_DISARM)
    assert arm and arm[0].param1 == 1
