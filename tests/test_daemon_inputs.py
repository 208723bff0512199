"""The daemon's other input paths: LOCAL/GLOBAL_POSITION + ATTITUDE poses, a target that is
another system, AIS and OBSTACLE_DISTANCE obstacles, and camera observations."""

import dataclasses
import math

import pytest

from helpers import SCENARIOS
from test_daemon_companion import HOME, follow, heartbeat, home, odometry, thrust, wire
from usv_companion.config import load_scenario
from usv_companion.core.types import EllipseObstacle, Pose, TargetState
from usv_companion.daemon.companion import Companion
from usv_companion.daemon.demo import mission_for
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink.messages import ais_vessel, local_to_global


def companion(**inputs):
    sc = load_scenario(SCENARIOS / "paper_sim_case2.yaml")
    m = mission_for(sc, "udpin:127.0.0.1:1")
    c = Companion(dataclasses.replace(m, inputs=dataclasses.replace(m.inputs, **inputs)))
    c.on_message(heartbeat(), 0.0)
    c.on_message(home(), 0.0)
    return c


def attitude(t, yaw):
    return wire(d.MAVLink_attitude_message(int(t * 1000), 0.0, 0.0, yaw, 0.0, 0.0, 0.0))


def test_local_position_with_attitude():
    c = companion(pose="local_position")
    c.on_message(follow(0.0, 11.0, 10.0), 0.0)
    assert thrust(c.on_message(wire(d.MAVLink_local_position_ned_message(10, 0.5, 0.2, 0, 0, 0, 0)), 0.0)) == []
    c.on_message(attitude(0.02, 0.7), 0.0)                                  # pose needs a heading
    out = c.on_message(wire(d.MAVLink_local_position_ned_message(30, 0.5, 0.2, 0, 0, 0, 0)), 0.0)
    assert len(thrust(out)) == 1 and c.last_status.estimate[2] == pytest.approx(0.7)


def test_global_position_through_the_origin():
    c = companion(pose="global_position")
    c.on_message(follow(0.0, 11.0, 10.0), 0.0)
    c.on_message(attitude(0.01, 0.3), 0.0)
    lat, lon = local_to_global(*HOME, 1.5, -2.0)
    gpi = d.MAVLink_global_position_int_message(20, int(lat * 1e7), int(lon * 1e7), 0, 0, 0, 0, 0, 3000)
    out = c.on_message(wire(gpi), 0.0)
    assert len(thrust(out)) == 1
    n, e = c.last_status.estimate[:2]
    assert (n, e) == pytest.approx((1.5, -2.0), abs=0.02)


def test_target_from_another_systems_global_position():
    c = companion(target="system", target_system=7)
    lat, lon = local_to_global(*HOME, 6.0, 4.0)
    other = d.MAVLink_global_position_int_message(50, int(lat * 1e7), int(lon * 1e7), 0, 0, 10, -20, 0, 0)
    c.on_message(wire(other, src=7, comp=1), 0.0)
    c.on_message(wire(other, src=8, comp=1), 0.0)                           # someone else: ignored
    tgt = c.target_in.at(0.05)
    assert (tgt.north, tgt.east, tgt.vn, tgt.ve) == pytest.approx((6.0, 4.0, 0.1, -0.2), abs=0.02)


def test_ais_and_range_sensor_obstacles_become_tracks():
    c = companion(obstacles=("ais", "obstacle_distance"))
    c.on_message(follow(0.0, 11.0, 10.0), 0.0)
    c.on_message(odometry(0.01, 0.0, 0.0, 0.0), 0.0)
    boat = EllipseObstacle(1, 20.0, 5.0, 6.0, 2.0, 0.5, 1.0, 0.0, 0.0)
    c.on_message(wire(ais_vessel(boat, *HOME, 123456789)), 0.0)
    # a wall of returns 3 m ahead, +-10 deg, in the body frame
    ranges = [65535] * 72
    for i in range(-2, 3):
        ranges[i % 72] = int(300 / math.cos(math.radians(5 * i)))
    od = d.MAVLink_obstacle_distance_message(20000, d.MAV_DISTANCE_SENSOR_LASER, ranges, 5, 20, 2000, 0.0,
                                             0.0, d.MAV_FRAME_BODY_FRD)
    c.on_message(wire(od), 0.0)
    obs = c.obstacles(0.02)
    ais = [o for o in obs if o.id >= 30000 and o.id < 40000]
    rng = [o for o in obs if 20000 <= o.id < 30000]
    assert len(ais) == 1 and ais[0].a > 5.0 and ais[0].vn == pytest.approx(1.0, abs=0.05)
    assert len(rng) == 1 and rng[0].north == pytest.approx(3.0, abs=0.4) and abs(rng[0].east) < 0.3


class FakeCamera:
    """Stands in for the tracker thread: the daemon only polls observations."""

    obstacles = ()

    def obstacles_at(self, t):
        return [EllipseObstacle(50001, 2.0, 3.0, 1.0, 0.5)]


class Obs:
    def __init__(self, pose, target):
        self.pose, self.target, self.obstacles = pose, target, ()


def test_camera_observations_step_the_pilot_on_vehicle_time():
    sc = load_scenario(SCENARIOS / "paper_sim_case2.yaml")
    m = mission_for(sc, "udpin:127.0.0.1:1")
    m = dataclasses.replace(m, inputs=dataclasses.replace(m.inputs, pose="camera", target="camera",
                                                          obstacles=("camera",)))
    c = Companion(m, camera=FakeCamera())
    c.on_message(heartbeat(), 0.0)
    assert c.on_camera(Obs(Pose(0, 0, 0.5), TargetState(11, 10)), 0.0) == []   # no vehicle clock yet
    c.on_message(attitude(1.0, 0.5), 0.0)
    out = c.on_camera(Obs(Pose(0, 0, 0.5), TargetState(11, 10)), 0.0)
    assert len(thrust(out)) == 1 and c.last_status.obstacle_id == 50001
    out = c.on_camera(Obs(Pose(0, 0, 0.5), TargetState(11, 10)), 0.0)       # same vehicle time: later
    assert len(thrust(out)) == 1
    assert c.on_camera(Obs(None, None), 0.0) == []                           # vessel lost: nothing
    assert c.counters["camera_no_pose"] == 1
    c.on_message(attitude(1.5, 0.5), 0.0)
    out = c.on_camera(Obs(None, None), 0.0)                                  # ... then stale: stop
    assert thrust(out)[0].flags & d.USV_THRUST_FLAGS_STOP
