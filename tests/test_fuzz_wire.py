"""Seeded, bounded MAVLink fuzzing from the vehicle's own address (issue 11).

Mutations (sitl.testing.WireFuzzer): fields at extremes (NaN, +-inf, 1e38, the ends of their
integer types) re-packed with a valid CRC, bit flips in valid frames, truncated frames, replays,
junk. Asserted: no exception and no traceback, everything the daemon sends can go on the wire
and is in range, an absurd pose never becomes thrust, what is refused is counted, and the run
still catches with no collision. `scripts/fuzz_wire.py` runs the same at 10^5 mutants.
"""

import logging
import math
import random

import pytest

from helpers import SCENARIOS
from sitl.testing import UdpRelay, WireFuzzer
from usv_companion.config import load_scenario
from usv_companion.core.types import EllipseObstacle
from usv_companion.daemon import demo
from usv_companion.daemon.companion import Companion
from usv_companion.daemon.demo import mission_for, run_demo
from usv_companion.daemon.plausibility import MAX_RANGE_M
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink.messages import ais_vessel, ellipse_obstacle, local_to_global
from usv_companion.mavlink.transport import MavlinkLink, Transport

HOME = (-35.363261, 149.165230)
SKID = {"RCMAP_ROLL": 1, "RCMAP_THROTTLE": 3, "MOT_THST_ASYM": 1.0, "MOT_THST_EXPO": 0.0, "MOT_THR_MIN": 0,
        "SYSID_MYGCS": 255, "RC1_MIN": 1000, "RC1_TRIM": 1500, "RC1_MAX": 2000, "RC1_DZ": 0,
        "RC3_MIN": 1000, "RC3_TRIM": 1500, "RC3_MAX": 2000, "RC3_DZ": 0}


def vehicle_stream(seconds: float, rng: random.Random):
    """(vehicle time, message) of a vehicle holding a slow course with all the inputs the
    daemon reads (the genuine stream the fuzzer mutates)."""
    t, n, e, yaw = 0.0, 0.0, 0.0, 0.8
    for i in range(int(seconds * 100)):
        t = 0.01 * (i + 1)
        n, e = n + 0.003 * math.cos(yaw), e + 0.003 * math.sin(yaw)
        ms = int(t * 1000)
        if i % 100 == 0:
            yield t, d.MAVLink_heartbeat_message(d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                 d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | d.MAV_MODE_FLAG_SAFETY_ARMED,
                                                 0, 4, 3)
            lat, lon = local_to_global(*HOME, 11.0, 10.0)
            yield t, d.MAVLink_follow_target_message(ms, 3, int(lat * 1e7), int(lon * 1e7), 0.0, [0, 0, 0],
                                                     [0, 0, 0], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0], 0)
            yield t, d.MAVLink_home_position_message(int(HOME[0] * 1e7), int(HOME[1] * 1e7), 0, 0, 0, 0,
                                                     [1, 0, 0, 0], 0, 0, 0, int(t * 1e6))
            yield t, ellipse_obstacle(EllipseObstacle(4, 2.0, 3.0, 1.0, 0.5), int(t * 1e6))
            yield t, ais_vessel(EllipseObstacle(7, -20.0, 5.0, 3.0, 1.0), *HOME, 123456789)
            name = rng.choice(sorted(SKID))
            yield t, d.MAVLink_param_value_message(name.encode(), float(SKID[name]), d.MAV_PARAM_TYPE_REAL32, 100, 0)
        if i % 20 == 0:
            yield t, d.MAVLink_obstacle_distance_message(int(t * 1e6), 0, [3000 if 10 < k < 14 else 65535 for k in range(72)],
                                                         5, 20, 4000, 0.0, 0.0, d.MAV_FRAME_BODY_FRD)
            yield t, d.MAVLink_rc_channels_message(ms, 8, *([0] * 18), 255)
            yield t, d.MAVLink_system_time_message(0, ms)
        yield t, d.MAVLink_attitude_message(ms, 0.0, 0.0, yaw, 0.0, 0.0, 0.0)
        q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        yield t, d.MAVLink_odometry_message(int(t * 1e6), d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_BODY_FRD, n, e, 0.0, q,
                                            0.3, 0, 0, 0, 0, 0, [math.nan] * 21, [math.nan] * 21, 0, 0, 100)


def absurd_pose(msg) -> bool:
    if msg.get_type() != "ODOMETRY":
        return False
    vals = [msg.x, msg.y, *msg.q]
    if not all(math.isfinite(v) for v in vals) or max(abs(msg.x), abs(msg.y)) > MAX_RANGE_M:
        return True
    norm = math.sqrt(sum(v * v for v in msg.q))
    return not 0.5 < norm < 1.5 or msg.time_usec >= 10 ** 15


@pytest.mark.parametrize("profile", ["ardupilot_skid", "sitl_exact"])
def test_state_machine_under_fuzzing(profile, caplog):
    rng = random.Random(11)
    sc = load_scenario(SCENARIOS / "paper_sim_case2.yaml")
    m = mission_for(sc, "udpin:127.0.0.1:1", profile=profile)
    import dataclasses
    m = dataclasses.replace(m, inputs=dataclasses.replace(m.inputs, obstacles=("ellipse", "ais", "obstacle_distance")),
                            safety=dataclasses.replace(m.safety, arm=False, mode=None))
    c = Companion(m)
    tx = MavlinkLink(Transport(), 1, 1)
    rx = MavlinkLink(Transport(), 1, 191)
    out_link = MavlinkLink(Transport(), 1, 191)
    fuzz = WireFuzzer(seed=5, rate=0.5)
    f_max = m.pilot.vessel.max_forward_n
    absurd_steps = moving = 0
    caplog.set_level(logging.ERROR)
    for t, msg in vehicle_stream(25.0, rng):
        wall = t
        for datagram in fuzz(tx.pack(msg)):
            got = rx.parse(datagram)
            steps = c.steps
            out = c.on_messages([(g, wall) for g in got], wall) + c.on_tick(wall)
            if any(absurd_pose(g) for g in got if g.get_type() != "BAD_DATA") and c.steps > steps:
                absurd_steps += 1
            for o in out:
                out_link.pack(o.msg, o.source_system)          # everything can go on the wire
                if o.msg.get_type() == "RC_CHANNELS_OVERRIDE":
                    for ch in (o.msg.chan1_raw, o.msg.chan3_raw):
                        assert ch in (0, 0xFFFF) or 1000 <= ch <= 2000
                    moving += (o.msg.chan1_raw, o.msg.chan3_raw) not in ((1500, 1500), (0, 0))
                if o.msg.get_type() == "USV_EXACT_THRUST":
                    assert math.isfinite(o.msg.port_n) and math.isfinite(o.msg.starboard_n)
                    assert max(abs(o.msg.port_n), abs(o.msg.starboard_n)) <= f_max + 1e-6
                    moving += bool(o.msg.port_n or o.msg.starboard_n)
    assert absurd_steps == 0                                   # an absurd pose never became thrust
    assert fuzz.mutants > 2500 and moving > 500                # and the genuine stream still drives
    dropped = sum(c.dropped().values())
    assert dropped >= 0.5 * fuzz.mutants, (dropped, fuzz.counters, c.dropped())
    assert not [r for r in caplog.records if r.exc_info], "a traceback was logged"
    assert c.counters["report_error"] == 0


@pytest.mark.slow
def test_a_fuzzed_flight_still_catches_with_no_collision(tmp_path, monkeypatch, caplog):
    """Every kind of mutant but forged operator actions (a well-formed "disarmed" heartbeat is
    obeyed: the state-machine test above has those)."""
    fuzz = WireFuzzer(seed=2, rate=0.3, operator_actions=False)
    real = demo.start_sitl
    relays = []

    def start(scenario_path, port, *args, **kwargs):
        relays.append(UdpRelay(port, fuzz))
        return real(scenario_path, relays[-1].port, *args, **kwargs)

    monkeypatch.setattr(demo, "start_sitl", start)
    caplog.set_level(logging.ERROR)
    try:
        code, res = run_demo(SCENARIOS / "paper_experiment.yaml", tmp_path, lockstep=True, quiet=True, plot=False)
    finally:
        for r in relays:
            r.stop()
    summary = {k: res[k] for k in ("caught", "collided", "collided_with", "daemon_counters")}
    assert res["caught"] and not res["collided"], summary
    assert fuzz.mutants > 500, fuzz.counters
    assert not [r for r in caplog.records if r.exc_info], "a traceback was logged"
    assert "report_error" not in res["daemon_counters"]
