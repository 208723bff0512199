"""SITL building blocks in-process: Rover mixer, hull collision, range sensor, configuration,
stream schedule, disturbances, faults, the protocol state machine."""

import math

import numpy as np
import pytest

from usv_companion.config import ConfigError, load_scenario
from usv_companion.core.types import EllipseObstacle
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm
from sitl import mixer
from sitl.config import sitl_config
from sitl.disturbances import Disturbances
from sitl.faults import Impairment
from sitl.params import ParamTable
from sitl.sensors import RangeSensor, ray_ranges
from sitl.streams import StreamSchedule
from sitl.testing import ROOT
from usv_companion.simulation.truth import hull_hits_ellipse
from sitl.vehicle import Vehicle
from sitl.world import World

CASE1 = ROOT / "config" / "scenarios" / "paper_sim_case1.yaml"


def test_skid_steer_acceptance_point():
    st = mixer.rc_normalised(1700, 1000, 1500, 2000)
    th = mixer.rc_normalised(1800, 1000, 1500, 2000)
    left, right = mixer.skid_steer(st, th)
    assert (mixer.servo_pwm(left, 1000, 1500, 2000), mixer.servo_pwm(right, 1000, 1500, 2000)) == (2000, 1600)


def test_skid_steer_saturation_gives_steering_priority():
    left, right = mixer.skid_steer(0.8, 0.8, steer_throttle_mix=1.0)
    assert left == pytest.approx(1.0) and right == pytest.approx(-0.6)     # full steering kept
    left, right = mixer.skid_steer(0.8, 0.8, steer_throttle_mix=0.5)       # proportional
    assert left == pytest.approx(1.0) and left - right == pytest.approx(2 * 0.8 / 1.6)
    left, right = mixer.skid_steer(0.0, -1.0, asymmetry=2.0)               # reverse is weaker
    assert left == right == pytest.approx(-1.0)


def test_rc_dead_zone_and_reverse():
    assert mixer.rc_normalised(1520, 1000, 1500, 2000, dz=30) == 0.0
    assert mixer.rc_normalised(2000, 1000, 1500, 2000, dz=30) == 1.0
    assert mixer.rc_normalised(1250, 1000, 1500, 2000, reversed_=True) == 0.5


def test_mixer_slew_and_pilot_saturation():
    p = ParamTable()
    m = mixer.RoverMixer(p.__getitem__)
    rc = {1: 1500, 3: 2000}.get
    st, th = m.pilot(rc, 0.1)
    assert th == pytest.approx(0.1)                      # MOT_SLEWRATE 100 %/s
    m.output(True, st, th, 0.1)
    p.set("MOT_SLEWRATE", 0)
    st, th = m.pilot({1: 2000, 3: 2000}.get, 0.1)        # |s| + |t| = 2: both halved
    assert (st, th) == (pytest.approx(0.5), pytest.approx(0.5))
    assert m.pilot(lambda ch: None, 0.1) == (0.0, 0.0)   # no RC at all: neutral


def test_hull_collision_is_exact_at_edges_and_corners():
    ob = EllipseObstacle(1, 0.0, 0.0, 1.0, 1.0)
    # hull 0.4 x 0.2 heading north: its stern edge reaches the unit circle at centre north = 1.2
    assert not hull_hits_ellipse(ob, 1.2 + 1e-6, 0.0, 0.0, 0.4, 0.2)
    assert hull_hits_ellipse(ob, 1.2 - 1e-6, 0.0, 0.0, 0.4, 0.2)
    # a corner (-0.2, -0.1) from the centre touching the circle on the diagonal
    k = 1.0 / math.sqrt(2.0)
    for eps, hit in ((1e-6, False), (-1e-6, True)):
        assert hull_hits_ellipse(ob, k * (1 + eps) + 0.2, k * (1 + eps) + 0.1, 0.0, 0.4, 0.2) is hit
    # the same against a rotated, elongated ellipse, through its semi-minor axis
    ob2 = EllipseObstacle(2, 0.0, 0.0, 3.0, 0.5, math.pi / 2)         # major axis east-west
    assert not hull_hits_ellipse(ob2, 0.5 + 0.2 + 1e-6, 0.0, 0.0, 0.4, 0.2)
    assert hull_hits_ellipse(ob2, 0.5 + 0.2 - 1e-6, 0.0, 0.0, 0.4, 0.2)
    assert hull_hits_ellipse(ob, 0.0, 0.0, 1.0, 0.4, 0.2)                   # hull inside
    assert hull_hits_ellipse(EllipseObstacle(1, 0, 0, 0.05, 0.05), 0.0, 0.0, 0.3, 0.4, 0.2)  # ellipse inside hull


def test_ray_ranges_against_an_ellipse():
    ob = EllipseObstacle(1, 5.0, 0.0, 2.0, 1.0, math.pi / 2)   # major axis east-west
    r = ray_ranges(0.0, 0.0, np.array([0.0, math.pi / 2, math.pi]), [ob])
    assert r[0] == pytest.approx(4.0) and math.isinf(r[1]) and math.isinf(r[2])
    rs = RangeSensor(np.random.default_rng(0), 72, 0.2, 20.0)
    cm = rs.scan_cm(0.0, 0.0, 0.0, [ob])
    assert cm[0] == 400 and cm[18] == 2001 and len(cm) == 72


def test_sitl_config_defaults_and_errors(tmp_path):
    sc = load_scenario(CASE1)
    cfg = sitl_config(sc)
    assert cfg.plant_rate_hz == 200 and cfg.pose_hz == pytest.approx(100)
    bad = CASE1.read_text().replace("../vessels/", str(ROOT / "config" / "vessels") + "/")
    for text, key in [("sitl: {plant_rate_hz: 100}", "sitl.plant_rate_hz"),
                      ("sitl: {faults: {packet_loss: 2}}", "sitl.faults.packet_loss"),
                      ("sitl: {sensors: {ais: {enabeld: true}}}", "sitl.sensors.ais.enabeld"),
                      ("sitl: {faults: {propeller_failure: {at_s: 1, propeller: left}}}",
                       "sitl.faults.propeller_failure.propeller"),
                      ("sitl: {faults: {pose_dropouts: [{start_s: 2, end_s: 1}]}}",
                       "sitl.faults.pose_dropouts[0].end_s")]:
        p = tmp_path / "x.yaml"
        p.write_text(bad + "\n" + text + "\n")
        with pytest.raises(ConfigError) as e:
            sitl_config(load_scenario(p))
        assert e.value.key == key and e.value.file == str(p)


def test_stream_schedule_intervals():
    s = StreamSchedule({0: 1.0, 30: 100.0})
    assert s.due(0) == [0, 30]
    assert s.due(10_000) == [30]
    assert s.set_interval(30, -1, 10_000) and s.due(20_000) == []
    assert s.set_interval(30, 0, 20_000) and s.due(20_000) == [30]     # 0 restores the default
    assert not s.set_interval(12345, 1000, 0)


def test_disturbances_are_seeded():
    from sitl.config import Current, Waves, Wind
    def run(seed):
        dist = Disturbances(Current(0.1, 0.0, 0.05, 5.0), Wind(0.5, 0.3, 0.2, 1.0, 0.02),
                            Waves(0.1, 1.0, 0.1), np.random.default_rng(seed))
        out = []
        for _ in range(500):
            dist.step(0.005)
            out.append((*dist.current(), *dist.body_force(0.4)))
        return out
    a, b, c = run(1), run(1), run(2)
    assert a == b and a != c
    gusts = np.array([f[2] for f in a])
    assert gusts.std() > 0.0


def test_impairment_drops_and_delays():
    imp = Impairment(np.random.default_rng(0), loss=0.5, latency_s=0.1, jitter_s=0.0)
    sent = sum(imp.offer(i, 0) for i in range(1000))
    assert 400 < sent < 600 and imp.dropped == 1000 - sent
    assert imp.due(99_999) == [] and len(imp.due(100_000)) == sent


def test_world_advances_and_fails_a_propeller(tmp_path):
    text = CASE1.read_text().replace("../vessels/", str(ROOT / "config" / "vessels") + "/")
    p = tmp_path / "w.yaml"
    p.write_text(text + "\nsitl: {faults: {propeller_failure: {at_s: 0.5, propeller: port}}}\n")
    sc = load_scenario(p)
    w = World(sc, sitl_config(sc), 0)
    for _ in range(100):
        w.advance(1.0, 1.0)
    assert w.t_us == 1_000_000
    assert w.plant.port_failed and w.plant.port_n == pytest.approx(0.0)
    assert w.plant.state[5] < 0                              # only starboard pushes: bow to port
    assert any(e["event"] == "propeller_failed" for e in w.truth.events)


class _Link:
    def __init__(self):
        self.schedule = StreamSchedule({30: 10.0})


def _msg(m, src=255):
    m._header = d.MAVLink_header(m.id, srcSystem=src, srcComponent=190)
    return m


def test_vehicle_protocol_in_process():
    sc = load_scenario(CASE1)
    v = Vehicle(ParamTable(), sc.pilot.vessel, -35.0, 149.0)
    link = _Link()
    ack = v.handle(_msg(d.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)), 0, link)[0]
    assert ack.result == d.MAV_RESULT_ACCEPTED and v.armed
    # overrides from another system id are refused
    v.handle(_msg(mm.rc_override({1: 1700, 3: 1800}), src=42), 0, link)
    assert v.counters["rc_override_wrong_sysid"] == 1 and not v.overrides
    v.params.set("MOT_SLEWRATE", 0)
    v.handle(_msg(mm.rc_override({1: 1700, 3: 1800})), 0, link)
    port, stbd = v.actuate(10_000, 0.01, (0, 0, 0, 0, 0, 0))
    # Rover 4.8's SITL gives 1965 / 1604: steering 1627/4500 and throttle 57 % past RC1/RC3_DZ 30
    assert (v.servo_pwm[0], v.servo_pwm[2]) == (1965, 1604)
    assert (port, stbd) == (pytest.approx(2.2 * 0.93), pytest.approx(2.2 * 0.208))
    port, stbd = v.actuate(3_020_000, 0.01, (0, 0, 0, 0, 0, 0))          # RC_OVERRIDE_TIME passed
    assert (port, stbd) == (0.0, 0.0) and (v.servo_pwm[0], v.servo_pwm[2]) == (1500, 1500)
    # AUTO needs a mission; GUIDED tracks a velocity
    ack = v.handle(_msg(d.MAVLink_command_long_message(1, 1, 176, 0, 1, 10, 0, 0, 0, 0, 0)), 0, link)[0]
    assert ack.result == d.MAV_RESULT_FAILED
    v.handle(_msg(d.MAVLink_set_mode_message(1, 1, 15)), 0, link)
    v.handle(_msg(d.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, d.MAV_FRAME_LOCAL_NED, 0b100111000111, 0, 0, 0, 0.5, 0.0, 0, 0, 0, 0, 0, 0)), 0, link)
    port, stbd = v.actuate(10_000, 0.01, (0, 0, 0, 0, 0, 0))
    assert port > 0 and stbd > 0 and port == pytest.approx(stbd)


def _upload(v, link, items):
    v.handle(_msg(d.MAVLink_mission_count_message(1, 1, len(items), 0)), 0, link)
    out = []
    for seq, (n, e) in enumerate(items):
        lat, lon = mm.local_to_global(-35.0, 149.0, n, e)
        out = v.handle(_msg(d.MAVLink_mission_item_int_message(
            1, 1, seq, d.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, d.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
            int(lat * 1e7), int(lon * 1e7), 0.0, 0)), 0, link)
    return out


def test_auto_mode_flies_the_mission_then_holds_in_auto():
    """Rover: item 0 is home (the uploaded one is dropped); at the end "Mission Complete", the
    mission state is COMPLETE and the boat stays in AUTO (MIS_DONE_BEHAVE 0: hold)."""
    sc = load_scenario(CASE1)
    w = World(sc, sitl_config(sc), 0)
    v = Vehicle(ParamTable(), w.vessel, -35.0, 149.0)
    link = _Link()
    assert _upload(v, link, [(0.0, 0.0), (3.0, 2.0)])[0].type == d.MAV_MISSION_ACCEPTED
    v.arm(True)
    assert v.set_mode(10) == d.MAV_RESULT_ACCEPTED
    for _ in range(6000):                                   # at most 60 s
        n, e, yaw = w.plant.pose
        vn, ve = w.ground_velocity()
        port, stbd = v.actuate(w.t_us, 0.01, (n, e, yaw, vn, ve, w.plant.state[5]))
        w.advance(port, stbd)
        if v.missions.state == "complete":
            break
    assert v.mode == 10 and v.missions.mavlink_state() == d.MISSION_STATE_COMPLETE
    assert (d.MAV_SEVERITY_NOTICE, "Mission Complete") in v.statustext
    n, e, _ = w.plant.pose
    assert math.hypot(n - 3.0, e - 2.0) < 1.0


def _runner_with(tmp_path, sitl_text):
    import socket

    from sitl.runner import Runner
    text = CASE1.read_text().replace("../vessels/", str(ROOT / "config" / "vessels") + "/")
    p = tmp_path / "r.yaml"
    p.write_text(text + "\n" + sitl_text + "\n")
    sc = load_scenario(p)
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    r = Runner(sc, sitl_config(sc), 3, [f"udp:127.0.0.1:{sink.getsockname()[1]}"], lockstep=True,
               lockstep_timeout_s=0)
    return r, sink


def _poses(sink) -> list[int]:
    import select
    parser = d.MAVLink(None)
    out = []
    while select.select([sink], [], [], 0.05)[0]:
        for m in parser.parse_buffer(sink.recv(65535)) or []:
            if m.get_type() == "LOCAL_POSITION_NED":
                out.append(m.time_boot_ms)
    return out


def test_link_latency_delays_poses_on_simulated_time(tmp_path):
    r, sink = _runner_with(tmp_path, "sitl: {faults: {latency_s: 0.05}}")
    try:
        r.publish()
        for _ in range(10):
            r.advance()
        assert _poses(sink) == [0, 10, 20, 30, 40, 50]       # t = 100 ms, 50 ms behind
    finally:
        r.close()
        sink.close()


def test_packet_loss_drops_a_seeded_fraction(tmp_path):
    r, sink = _runner_with(tmp_path, "sitl: {faults: {packet_loss: 0.5}}")
    try:
        got = []
        for _ in range(200):
            r.advance()
            got += _poses(sink) if _ % 20 == 19 else []
        got += _poses(sink)
        assert 60 < len(got) < 140 and r.counters()["packets_lost_out"] > 300
    finally:
        r.close()
        sink.close()
