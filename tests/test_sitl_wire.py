"""The SITL as a separate process on a real UDP link, driven with pymavlink (lockstep).

Acceptance checks of issue 3: heartbeat as a boat, parameters, modes, arming, RC override
through Rover's skid-steer mixer, override timeout, lockstep repeatability, bad input.
"""

import json
import math
import socket
import subprocess
import sys

import pytest

from sitl.testing import ROOT, SitlProcess
from usv_companion.mavlink.transport import free_udp_port
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm

pytestmark = pytest.mark.slow          # the SITL over the wire

CASE1 = ROOT / "config" / "scenarios" / "paper_sim_case1.yaml"
VESSEL = ROOT / "config" / "vessels" / "paper_usv.yaml"

DISTURBED = """
sitl:
  streams: {servo_output_raw_hz: 100}
  disturbances:
    current: {north_mps: 0.02, east_mps: -0.01, variation_mps: 0.01, time_constant_s: 20}
    wind: {force_n: 0.2, from_deg: 45, gust_n: 0.1, gust_time_constant_s: 1.0, yaw_arm_m: 0.02}
    waves: {drift_force_n: 0.05, toward_deg: 90, variation_n: 0.05}
  noise: {position_m: 0.02, heading_deg: 1.0, velocity_mps: 0.01, yaw_rate_rad_s: 0.01}
  faults:
    pose_dropouts: [{start_s: 0.5, end_s: 0.6}]
    gps_jump: {at_s: 0.8, north_m: 1.0, east_m: 0.0, duration_s: 0.1}
    propeller_failure: {at_s: 1.5, propeller: starboard}
"""


def scenario_with(tmp_path, sitl_text: str, name="s.yaml"):
    text = CASE1.read_text().replace("../vessels/paper_usv.yaml", str(VESSEL))
    path = tmp_path / name
    path.write_text(text + sitl_text)
    return path


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    truth = tmp_path_factory.mktemp("sitl") / "truth.json"
    s = SitlProcess(CASE1, lockstep=True, truth=truth, seed=1)
    try:
        s.connect()
        yield s
    finally:
        s.stop()


def test_heartbeat_is_an_ardupilot_boat(sim):
    hb = sim.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1)
    assert hb.type == d.MAV_TYPE_SURFACE_BOAT
    assert hb.autopilot == d.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.get_srcComponent() == 1
    assert hb.base_mode & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def test_param_list_and_set(sim):
    sim.drain()
    sim.conn.mav.param_request_list_send(1, 1)
    first = sim.wait("PARAM_VALUE")
    names = {first.param_id: first.param_value}
    while len(names) < first.param_count:
        m = sim.wait("PARAM_VALUE", timeout=5)
        names[m.param_id] = m.param_value
    assert names["MAV_GCS_SYSID"] == 255 and names["RC_OVERRIDE_TIME"] == 3       # Rover 4.8's names
    assert "SYSID_MYGCS" not in names and "ARMING_CHECK" not in names and names["ARMING_SKIPCHK"] == 0
    assert names["SERVO1_FUNCTION"] == 73 and names["SERVO3_FUNCTION"] == 74
    assert "MOT_STR_THR_MIX" in names and "SIM_WIND_F" in names
    sim.conn.mav.param_set_send(1, 1, b"SIM_WIND_F", 0.25, d.MAV_PARAM_TYPE_REAL32)
    m = sim.wait("PARAM_VALUE", lambda m: m.param_id == "SIM_WIND_F")
    assert m.param_value == pytest.approx(0.25)
    sim.conn.mav.param_set_send(1, 1, b"SIM_WIND_F", 0.0, d.MAV_PARAM_TYPE_REAL32)
    sim.wait("PARAM_VALUE", lambda m: m.param_id == "SIM_WIND_F" and m.param_value == 0.0)
    sim.conn.mav.param_request_read_send(1, 1, b"RC_OVERRIDE_TIME", -1)
    assert sim.wait("PARAM_VALUE", lambda m: m.param_id == "RC_OVERRIDE_TIME").param_value == 3.0


def test_unknown_command_is_unsupported(sim):
    assert sim.command(31999, 1.0).result == d.MAV_RESULT_UNSUPPORTED
    sim.conn.mav.command_int_send(1, 1, 0, 31998, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    assert sim.wait("COMMAND_ACK", lambda m: m.command == 31998).result == d.MAV_RESULT_UNSUPPORTED


def test_requests_clients_make_on_connect(sim):
    ack = sim.command(d.MAV_CMD_REQUEST_MESSAGE, d.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == d.MAV_RESULT_ACCEPTED
    assert sim.wait("AUTOPILOT_VERSION").capabilities & d.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert sim.command(d.MAV_CMD_GET_HOME_POSITION).result == d.MAV_RESULT_ACCEPTED
    home = sim.wait("HOME_POSITION")
    assert home.latitude == round(-35.363261 * 1e7)
    for mt in (0, 1, 2):
        sim.conn.mav.mission_request_list_send(1, 1, mt)
        m = sim.wait("MISSION_COUNT", lambda m, mt=mt: m.mission_type == mt)
        assert m.count == (1 if mt == 0 else 0)                  # Rover: the mission's item 0 is home
    sim.conn.mav.timesync_send(0, 12345)
    assert sim.wait("TIMESYNC", lambda m: m.ts1 == 12345).tc1 >= 0
    sim.conn.mav.file_transfer_protocol_send(0, 1, 1, [0] * 251)
    ftp = sim.wait("FILE_TRANSFER_PROTOCOL")
    assert ftp.payload[3] == 129                                 # NAK
    ack = sim.command(d.MAV_CMD_SET_MESSAGE_INTERVAL, d.MAVLINK_MSG_ID_SYSTEM_TIME, 250000)
    assert ack.result == d.MAV_RESULT_ACCEPTED
    ack = sim.command(d.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 100000)
    assert ack.result == d.MAV_RESULT_DENIED


def test_mission_upload(sim):
    sim.conn.mav.mission_count_send(1, 1, 2, 0)
    for seq in range(2):
        req = sim.wait("MISSION_REQUEST_INT", lambda m, s=seq: m.seq == s)
        lat, lon = mm.local_to_global(-35.363261, 149.165230, 3.0 * seq, 1.0)
        sim.conn.mav.mission_item_int_send(1, 1, req.seq, d.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                           d.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                                           int(lat * 1e7), int(lon * 1e7), 0.0, 0)
    assert sim.wait("MISSION_ACK").type == d.MAV_MISSION_ACCEPTED
    sim.conn.mav.mission_request_list_send(1, 1, 0)
    assert sim.wait("MISSION_COUNT", lambda m: m.mission_type == 0).count == 2
    sim.conn.mav.mission_clear_all_send(1, 1, 0)
    assert sim.wait("MISSION_ACK").type == d.MAV_MISSION_ACCEPTED


def test_manual_arm_override_mixes_like_rover_and_moves(sim):
    ack = sim.command(d.MAV_CMD_DO_SET_MODE, d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)   # HOLD
    assert ack.result == d.MAV_RESULT_ACCEPTED
    sim.conn.mav.set_mode_send(1, d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0)           # MANUAL (#11)
    assert sim.wait("COMMAND_ACK", lambda m: m.command == d.MAVLINK_MSG_ID_SET_MODE).result == 0
    assert sim.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1 and m.custom_mode == 0)
    assert sim.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == d.MAV_RESULT_ACCEPTED
    start = sim.step(mm.rc_override({8: 1500}))
    for _ in range(150):                                       # 1.5 s of simulated time
        pose = sim.step(mm.rc_override({1: 1700, 3: 1800}))
    servo = sim.latest("SERVO_OUTPUT_RAW")
    assert servo.time_usec >= pose.time_boot_ms * 1000 - 100000
    # as Rover 4.8's SITL: steering 1627/4500 and throttle 57 % beyond RC1_DZ/RC3_DZ (30 us)
    assert (servo.servo1_raw, servo.servo3_raw) == (1965, 1604)
    hb = sim.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1)
    assert hb.base_mode & d.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == 0
    assert math.hypot(pose.x - start.x, pose.y - start.y) > 0.3
    assert pose.time_boot_ms - start.time_boot_ms == 1500      # simulated time, 10 ms a command

    # the override times out after RC_OVERRIDE_TIME (3 s): only channel 8 is refreshed; the
    # throttle then slews to zero at MOT_SLEWRATE (100 %/s) from 60 %
    for _ in range(400):
        pose = sim.step(mm.rc_override({8: 1500}))
    servo = sim.latest("SERVO_OUTPUT_RAW")
    assert servo.time_usec >= pose.time_boot_ms * 1000 - 100000
    assert (servo.servo1_raw, servo.servo3_raw) == (1500, 1500)
    sim.stop()
    truth = sim.read_truth()
    cols = truth["columns"]
    rows = truth["trajectory"]
    port, stbd = cols.index("port_n"), cols.index("starboard_n")
    moving = [r for r in rows if 1.0 <= r[0] <= 1.5]
    assert moving and all(r[port] == pytest.approx(2.2 * 0.93) and r[stbd] == pytest.approx(2.2 * 0.208)
                          for r in moving)
    assert rows[-1][port] == 0.0 and rows[-1][stbd] == 0.0
    assert truth["path_length_m"] > 0.3
    assert truth["sim_time_s"] == pytest.approx(5.51)


def run_script(scenario, truth, seed):
    with SitlProcess(scenario, lockstep=True, truth=truth, seed=seed) as s:
        s.connect()
        s.command(d.MAV_CMD_DO_SET_MODE, 1, 0)
        s.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        for i in range(200):
            s.step(mm.rc_override({1: 1500 + (i % 50) * 8, 3: 1800}), "SERVO_OUTPUT_RAW")
        for _ in range(20):
            s.step(mm.exact_thrust(0.5, -0.3), "SERVO_OUTPUT_RAW")
    return truth.read_bytes()


def test_lockstep_is_bit_for_bit_repeatable(tmp_path):
    scen = scenario_with(tmp_path, DISTURBED)
    a = run_script(scen, tmp_path / "a.json", seed=7)
    b = run_script(scen, tmp_path / "b.json", seed=7)
    assert a == b
    t = json.loads(a)
    assert t["sim_time_s"] == pytest.approx(2.2)
    assert any(e["event"] == "propeller_failed" for e in t["events"])


def test_garbage_is_counted_and_ignored(tmp_path):
    truth = tmp_path / "g.json"
    with SitlProcess(CASE1, lockstep=True, truth=truth) as s:
        s.connect()
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        raw.bind(("127.0.0.1", 0))
        target = ("127.0.0.1", s.port)
        good = mm.exact_thrust(1.0, 1.0).pack(d.MAVLink(None, 255, 190))
        garbage = [b"\x00" * 10, bytes(range(256)), b"\xfd\xff\x00\x00\x00", good[:-3],
                   good[:-2] + bytes([good[-2] ^ 0xFF, good[-1]]),            # bad CRC
                   b"\xfd\x09\x00\x00\x00\xff\xbe\x9f\xab\x00" + b"\x00" * 11]  # unknown id 43935
        for g in garbage:
            raw.sendto(g, target)
        raw.close()
        s.command(d.MAV_CMD_DO_SET_MODE, 1, 0)
        s.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        nan = float("nan")
        s.send(mm.exact_thrust(nan, 1.0))
        s.send(d.MAVLink_usv_exact_thrust_message(0, 1, 1, 0, float("inf"), 0.0))
        s.conn.mav.param_set_send(1, 1, b"SIM_CUR_N", nan, d.MAV_PARAM_TYPE_REAL32)
        s.wait("PARAM_VALUE", lambda m: m.param_id == "SIM_CUR_N" and m.param_value == 0.0)
        s.rc({1: 5000, 3: 1500})
        s.send(d.MAVLink_set_position_target_local_ned_message(0, 1, 1, d.MAV_FRAME_LOCAL_NED, 0b110111000111,
                                                               0, 0, 0, nan, 0.0, 0, 0, 0, 0, 0, 0))
        assert s.command(d.MAV_CMD_COMPONENT_ARM_DISARM, nan).result == d.MAV_RESULT_DENIED
        pose = s.step(mm.exact_thrust(1.0, 1.0))                 # still alive and obeying
        for _ in range(50):
            pose = s.step(mm.exact_thrust(1.0, 1.0))
        assert pose.x != 0.0 or pose.y != 0.0
        assert s.proc.poll() is None
    c = s.read_truth()["counters"]
    assert c["malformed"] >= 4 and "bad_signature" not in c
    assert c["unknown_message"] >= 1
    assert c["invalid_field"] >= 4
    assert c["param_refused"] >= 1
    assert c["bad_input_total"] >= 9
    assert s.proc.returncode == 0
    assert "bad input ignored" in s.stderr


def test_sensors_and_exact_thrust_and_passthrough(tmp_path):
    scen = scenario_with(tmp_path, """
sitl:
  params: {SERVO1_FUNCTION: 51, SERVO3_FUNCTION: 53}
  sensors:
    ais: {min_length_m: 3.0, rate_hz: 10}
  streams: {sys_status_hz: 10}
""")
    with SitlProcess(scen, lockstep=True) as s:
        s.connect()
        seen = {}
        s.conn.message_hooks.append(lambda conn, m: seen.setdefault(m.get_type(), []).append(m))
        for _ in range(25):                                   # 0.25 s: every sensor has reported
            s.step(mm.rc_override({8: 1500}))
        assert {m.id for m in seen["USV_ELLIPSE_OBSTACLE"]} == {1, 2, 3, 4}
        e4 = [m for m in seen["USV_ELLIPSE_OBSTACLE"] if m.id == 4][0]
        assert (e4.semi_major, e4.semi_minor) == (2.0, 1.0)
        assert e4.orientation == pytest.approx(math.pi / 2, abs=0.01)
        assert e4.flags & d.USV_ELLIPSE_FLAGS_SIMULATED
        assert {m.MMSI - 990000000 for m in seen["AIS_VESSEL"]} == {1, 2, 3, 4}   # 2a >= 3 m
        od = seen["OBSTACLE_DISTANCE"][-1]
        assert len(od.distances) == 72 and od.frame == d.MAV_FRAME_BODY_FRD
        assert min(od.distances) < od.max_distance                 # obstacle 4 is 1.7 m away
        assert seen["FOLLOW_TARGET"][-1].vel[1] == pytest.approx(0.08)
        odo = seen["ODOMETRY"][-1]
        assert (odo.frame_id, odo.child_frame_id) == (d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_BODY_FRD)
        assert len(seen["ODOMETRY"]) >= 24 and len(seen["GLOBAL_POSITION_INT"]) >= 24
        st = seen["SYS_STATUS"][-1]
        for bit in (d.MAV_SYS_STATUS_PREARM_CHECK, d.MAV_SYS_STATUS_GEOFENCE):
            assert st.onboard_control_sensors_present & bit and st.onboard_control_sensors_enabled & bit
            assert st.onboard_control_sensors_health & bit
        s.command(d.MAV_CMD_DO_SET_MODE, 1, 0)
        s.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        for _ in range(12):                                   # pass-through: ch1 port, ch3 starboard
            s.step(mm.rc_override({1: 1750, 3: 1250}))
        servo = s.latest("SERVO_OUTPUT_RAW")
        assert (servo.servo1_raw, servo.servo3_raw) == (1750, 1250)
        for _ in range(12):                                   # exact thrust wins while fresh
            s.step(mm.exact_thrust(0.66, -0.66))
        servo = s.latest("SERVO_OUTPUT_RAW")
        assert (servo.servo1_raw, servo.servo3_raw) == (1650, 1350)
        att = s.latest("ATTITUDE")
        assert att.yawspeed > 0.1                             # port pushes, bow turns to starboard


def test_bad_config_exits_2_naming_the_key(tmp_path):
    scen = scenario_with(tmp_path, "sitl:\n  disturbances:\n    wind: {forse_n: 1}\n")
    r = subprocess.run([sys.executable, "-m", "sitl.cli", str(scen), "--out", "udpin:127.0.0.1:0"],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "sitl.disturbances.wind.forse_n" in r.stderr and str(scen) in r.stderr
    assert "Traceback" not in r.stderr


def test_signing_drops_unsigned_and_accepts_signed(tmp_path):
    keyfile = tmp_path / "key"
    keyfile.write_text("correct horse battery staple\n")
    from usv_companion.mavlink import signing_key
    with SitlProcess(CASE1, lockstep=True, extra=("--signing-key-file", str(keyfile))) as s:
        s.conn.setup_signing(signing_key("correct horse battery staple"), sign_outgoing=True)
        s.connect()
        assert s.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == d.MAV_RESULT_ACCEPTED
        s.conn.mav.signing.sign_outgoing = False
        s.conn.mav.command_long_send(1, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0)
        with pytest.raises(TimeoutError):
            s.wait("COMMAND_ACK", lambda m: m.command == 31999, timeout=1.0)
        assert s.wait("HEARTBEAT").get_signed()                   # the vehicle signs its packets
    assert s.proc.returncode == 0 and "bad input ignored: 1" in s.stderr


def test_free_running_over_tcp_and_a_serial_pty(tmp_path):
    import os
    import pty
    import tty

    from usv_companion.mavlink import connect
    master, slave = pty.openpty()
    tty.setraw(master)
    port = free_udp_port()
    cmd = [sys.executable, "-m", "sitl.cli", str(ROOT / "config/scenarios/paper_experiment.yaml"),
           "--out", f"tcpin:127.0.0.1:{port}", "--out", f"{os.ttyname(slave)}:115200",
           "--speedup", "20", "-q"]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready = proc.stderr.readline()                        # printed once the links are open
        assert "tcpin" in ready, ready + proc.stderr.read()
        conn = connect(f"tcp:127.0.0.1:{port}", retries=0)
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
        assert hb is not None and hb.type == d.MAV_TYPE_SURFACE_BOAT
        late = None
        while late is None:                                  # free-running: time moves by itself
            m = conn.recv_match(type="SYSTEM_TIME", blocking=True, timeout=10)
            assert m is not None
            late = m if m.time_boot_ms >= 3000 else None
        parser = d.MAVLink(None)
        got = None
        while got is None:
            for msg in parser.parse_buffer(os.read(master, 4096)) or []:
                if msg.get_type() == "GLOBAL_POSITION_INT":
                    got = msg
        assert abs(got.lat - round(mm.local_to_global(-35.363261, 149.16523, 0.984, 0.375)[0] * 1e7)) < 5
        conn.close()
    finally:
        proc.terminate()
        proc.wait(10)
        os.close(master)
        os.close(slave)
    assert proc.returncode == 0
