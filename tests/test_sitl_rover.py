"""Issue 10, the SITL side: usv-sitl behaves as ArduPilot Rover 4.8 on a real boat where the
daemon got it wrong, so that the daemon's tests catch it without ArduPilot. Each expected number
was measured on Rover 4.8.0-dev's own SITL (motorboat-skid; docs/ardupilot.md).

1. arming: RC1 (steering), RC4 (lateral) and RC3 (throttle) must be neutral (within TRIM +- DZ,
   dead zones of 30 us by default), "Arm: ... is not neutral", the force values, the PREARM bit;
2. the parameter names of Rover 4.7+ (MAV_GCS_SYSID, ARMING_SKIPCHK) and before (SYSID_MYGCS,
   ARMING_CHECK), by `sitl.rover_version`, and AUTOPILOT_VERSION;
3. PILOT_STEER_TYPE: the sides swap when backing up (0, 2), two paddles (1), unchanged (3);
4. GUIDED SET_POSITION_TARGET_LOCAL_NED: velocity alone goes forward along it, velocity with a
   yaw and vx < 0 drives astern;
5. a boat that yaws only while it moves (the scenario's `plant.speed_dependent_yaw`), as Rover's
   motorboat model.
"""

import math

import pytest
import yaml

from gcs_harness import Gcs, scenario
from sitl.testing import ROOT, SitlProcess
from usv_companion.config import ConfigError, load_scenario
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm
from usv_companion.simulation.plant import plant_for

pytestmark = pytest.mark.slow          # the SITL flown as Rover

MANUAL, RTL, GUIDED = 0, 11, 15
FAILED, ACCEPTED = d.MAV_RESULT_FAILED, d.MAV_RESULT_ACCEPTED
PREARM = d.MAV_SYS_STATUS_PREARM_CHECK
MOTORBOAT = ROOT / "config" / "scenarios" / "ardupilot_motorboat.yaml"


def with_sitl(tmp_path, sitl: dict, base=None, name="rover.yaml", **top):
    """The harness's light scenario (or `base`) with more `sitl:` keys and top-level keys."""
    doc = yaml.safe_load((base or scenario(tmp_path)).read_text())
    if base is not None:
        doc["vessel"] = str((base.parent / doc["vessel"]).resolve())
        light = yaml.safe_load(scenario(tmp_path).read_text())["sitl"]
        doc["sitl"] = {**light, **doc.get("sitl", {})}
    doc["sitl"] = {**doc["sitl"], **sitl}
    doc.update(top)
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc))
    return p


def servos(gcs) -> tuple[int, int]:
    s = gcs.seen["SERVO_OUTPUT_RAW"][-1]
    return s.servo1_raw, s.servo3_raw


def sync(gcs):
    """A round trip: everything the vehicle sent before its answer has been read (one link,
    handled in order)."""
    gcs.mav.param_request_read_send(1, 1, b"RC_OVERRIDE_TIME", -1)
    gcs.sim.wait("PARAM_VALUE", lambda m: m.param_id == "RC_OVERRIDE_TIME")


def arm_result(gcs, *param2) -> tuple[int, list[str]]:
    """COMMAND_ACK of an arm command and the STATUSTEXTs it caused."""
    n = len(gcs.seen["STATUSTEXT"])
    result = gcs.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 1, *param2)
    sync(gcs)
    return result, [m.text for m in gcs.seen["STATUSTEXT"][n:]]


def disarm(gcs):
    n = len(gcs.seen["STATUSTEXT"])
    assert gcs.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 0) == ACCEPTED
    sync(gcs)
    assert [m.text for m in gcs.seen["STATUSTEXT"][n:]] == ["Throttle disarmed"]


def quiet_steps(gcs, seconds: float):
    """Let time pass without any RC input: lockstep steps by (unused, disarmed) exact thrust."""
    for _ in range(int(round(seconds * 100))):
        gcs.send(mm.exact_thrust(0.0, 0.0))
    target = gcs.steps * 10
    gcs.sim.wait("LOCAL_POSITION_NED", lambda m: m.time_boot_ms >= target, timeout=10)


def prearm_bit(gcs, want: tuple[bool, bool]) -> tuple[bool, bool]:
    """(enabled, healthy) of SYS_STATUS's PREARM_CHECK once it shows `want` (the checks run
    once a second, SYS_STATUS goes at 1 Hz), or after 3 s."""
    def bits():
        s = gcs.seen["SYS_STATUS"][-1]
        return bool(s.onboard_control_sensors_enabled & PREARM), bool(s.onboard_control_sensors_health & PREARM)
    n = len(gcs.seen["SYS_STATUS"])
    gcs.run(3.0, until=lambda: len(gcs.seen["SYS_STATUS"]) > n and bits() == want)
    return bits()


def param_answers(gcs, *names) -> dict:
    """PARAM_REQUEST_READ each name, then one that exists: whatever answered before that last
    one is all the vehicle will say (it answers in order)."""
    n = len(gcs.seen["PARAM_VALUE"])
    for name in names + ("RC_OVERRIDE_TIME",):
        gcs.mav.param_request_read_send(1, 1, name.encode(), -1)
    gcs.sim.wait("PARAM_VALUE", lambda m: m.param_id == "RC_OVERRIDE_TIME")
    return {m.param_id: m.param_value for m in gcs.seen["PARAM_VALUE"][n:] if m.param_id != "RC_OVERRIDE_TIME"}


def sw_version(gcs) -> int:
    assert gcs.command(d.MAV_CMD_REQUEST_MESSAGE, d.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == ACCEPTED
    return gcs.sim.wait("AUTOPILOT_VERSION").flight_sw_version


# --- 1. arming ----------------------------------------------------------------------------
def test_arming_needs_neutral_sticks_as_rover(tmp_path):
    with SitlProcess(scenario(tmp_path), lockstep=True) as sim:
        gcs = Gcs(sim)
        assert gcs.set_mode(MANUAL) == ACCEPTED
        assert param_answers(gcs, "RC1_DZ", "RC2_DZ", "RC3_DZ", "RC4_DZ", "RC_OPTIONS") == \
            {"RC1_DZ": 30, "RC2_DZ": 0, "RC3_DZ": 30, "RC4_DZ": 30, "RC_OPTIONS": 32}
        # the daemon's case: thrust overrides before the vehicle is armed
        gcs.rc({1: 1700, 3: 1300})
        assert prearm_bit(gcs, (True, True)) == (True, True)      # the sticks are not a pre-arm check
        assert arm_result(gcs) == (FAILED, ["Arm: Roll (RC1) is not neutral",
                                            "Arm: Throttle (RC3) is not neutral"])
        for channels, text in (({1: 1531, 3: 1500}, "Arm: Roll (RC1) is not neutral"),      # 1 us past DZ
                               ({1: 1500, 3: 1535}, "Arm: Throttle (RC3) is not neutral"),  # 1 %
                               ({1: 1500, 3: 1465}, "Arm: Throttle (RC3) is not neutral"),
                               ({1: 1500, 3: 1500, 4: 1540}, "Arm: Yaw (RC4) is not neutral")):
            gcs.rc({1: 0, 2: 0, 3: 0, 4: 0})                  # release, then only these
            gcs.rc(channels)
            assert arm_result(gcs) == (FAILED, [text]), channels
        gcs.rc({4: 0})
        gcs.mav.manual_control_send(1, 0, 300, 0, 0, 0)       # a joystick counts too (-> RC1 1650)
        gcs.run(0.1)
        assert arm_result(gcs) == (FAILED, ["Arm: Roll (RC1) is not neutral"])
        gcs.mav.manual_control_send(1, 0, 0x7FFF, 0x7FFF, 0, 0)
        # inside the dead zones, within the 1 % truncation, and RC2 (Rover never reads pitch)
        gcs.rc({1: 1530, 2: 1800, 3: 1534})
        assert arm_result(gcs) == (ACCEPTED, ["Throttle armed"])
        gcs.run(0.3)
        assert servos(gcs) == (1500, 1500)                    # no thrust inside the dead zones
        disarm(gcs)
        # force (GCS_MAVLINK's two magic values) arms with the sticks anywhere
        for magic in (21196, 2989):
            gcs.rc({1: 1700, 3: 1700})
            assert arm_result(gcs, magic) == (ACCEPTED, ["Throttle armed"])
            disarm(gcs)
        # the RC checks skipped (ARMING_SKIPCHK bit 6), or none left: a warning
        gcs.param("ARMING_SKIPCHK", 64)
        gcs.rc({1: 1700, 3: 1700})
        assert arm_result(gcs) == (ACCEPTED, ["Throttle armed"])
        disarm(gcs)
        gcs.param("ARMING_SKIPCHK", -1)
        assert prearm_bit(gcs, (False, False)) == (False, False)
        gcs.rc({1: 1700, 3: 1700})
        assert arm_result(gcs) == (ACCEPTED, ["Throttle armed", "Warning: Arming Checks Disabled"])
        disarm(gcs)
        gcs.param("ARMING_SKIPCHK", 0)
        # a pre-arm failure: the bit drops, "PreArm: ..." is announced, arming says "Arm: ..."
        gcs.rc({1: 1500, 3: 1500})
        assert gcs.set_mode(RTL) == ACCEPTED
        assert prearm_bit(gcs, (True, False)) == (True, False)
        assert gcs.run(6.0, until=lambda: "PreArm: Mode not armable" in gcs.texts())
        assert arm_result(gcs) == (FAILED, ["Arm: Mode not armable"])
        assert gcs.set_mode(MANUAL) == ACCEPTED
        assert prearm_bit(gcs, (True, True)) == (True, True)
        # no RC input for more than a second: not checked (AP_Arming::rc_arm_checks), though
        # the overrides themselves last RC_OVERRIDE_TIME (3 s)
        gcs.rc({1: 1700, 3: 1700})
        quiet_steps(gcs, 0.5)
        assert arm_result(gcs)[0] == FAILED
        quiet_steps(gcs, 0.6)
        assert arm_result(gcs) == (ACCEPTED, ["Throttle armed"])


# --- 2. parameter names by Rover version --------------------------------------------------
def test_rover_4_8_names_and_version(tmp_path):
    with SitlProcess(scenario(tmp_path), lockstep=True) as sim:
        gcs = Gcs(sim)
        assert param_answers(gcs, "SYSID_MYGCS", "SYSID_THISMAV", "ARMING_CHECK", "MAV_GCS_SYSID", "MAV_SYSID",
                             "MAV_GCS_SYSID_HI", "ARMING_SKIPCHK") == \
            {"MAV_GCS_SYSID": 255, "MAV_SYSID": 1, "MAV_GCS_SYSID_HI": 0, "ARMING_SKIPCHK": 0}
        assert sw_version(gcs) == (4 << 24) | (8 << 16) | 255
        # overrides count from MAV_GCS_SYSID, or a range up to MAV_GCS_SYSID_HI
        gcs.set_mode(MANUAL)
        gcs.param("MOT_SLEWRATE", 0)
        assert gcs.arm() == ACCEPTED
        other = d.MAVLink(None, srcSystem=250, srcComponent=190)
        gcs.sim.conn.write(d.MAVLink_rc_channels_override_message(1, 1, 1500, 0, 1800, 0, 0, 0, 0, 0).pack(other))
        gcs.run(0.2)
        assert servos(gcs) == (1500, 1500)
        gcs.param("MAV_GCS_SYSID", 250)
        gcs.rc({3: 1800})                                     # from 255: no longer the GCS
        gcs.run(0.2)
        assert servos(gcs) == (1500, 1500)
        gcs.param("MAV_GCS_SYSID_HI", 255)                    # 250..255 are all ground stations
        gcs.rc({1: 1500, 3: 1800})
        gcs.run(0.2)
        assert servos(gcs) == (1785, 1785)                    # 57 %, as Rover's SITL


def test_rover_4_6_names_and_version(tmp_path):
    with SitlProcess(with_sitl(tmp_path, {"rover_version": "4.6.2"}), lockstep=True) as sim:
        gcs = Gcs(sim)
        assert param_answers(gcs, "SYSID_MYGCS", "SYSID_THISMAV", "ARMING_CHECK", "MAV_GCS_SYSID", "MAV_SYSID",
                             "MAV_GCS_SYSID_HI", "ARMING_SKIPCHK") == \
            {"SYSID_MYGCS": 255, "SYSID_THISMAV": 1, "ARMING_CHECK": 1}
        assert sw_version(gcs) == (4 << 24) | (6 << 16) | (2 << 8) | 255
        gcs.set_mode(MANUAL)
        gcs.rc({1: 1700, 3: 1500})
        assert arm_result(gcs) == (FAILED, ["Arm: Roll (RC1) is not neutral"])
        gcs.param("ARMING_CHECK", 64)                         # checks to *run*: the RC ones only
        assert arm_result(gcs) == (FAILED, ["Arm: Roll (RC1) is not neutral"])
        gcs.param("ARMING_CHECK", 0)
        assert arm_result(gcs) == (ACCEPTED, ["Throttle armed", "Warning: Arming Checks Disabled"])


def test_rover_version_setting_is_checked(tmp_path):
    from sitl.config import sitl_config
    from sitl.runner import Runner
    for bad in ("3.6", "four", [4, 8]):
        with pytest.raises(ConfigError, match="sitl.rover_version"):
            sitl_config(load_scenario(with_sitl(tmp_path, {"rover_version": bad})))
    assert str(sitl_config(load_scenario(with_sitl(tmp_path, {"rover_version": 4.6}))).rover_version) == "4.6.0"
    sc = load_scenario(with_sitl(tmp_path, {"params": {"SYSID_MYGCS": 250}}))
    with pytest.raises(ConfigError, match=r"sitl.params.SYSID_MYGCS.*MAV_GCS_SYSID"):
        Runner(sc, sitl_config(sc), 0, [])


# --- 3. PILOT_STEER_TYPE ------------------------------------------------------------------
#: Rover 4.8's SITL, MANUAL, MOT_SLEWRATE 0: (PILOT_STEER_TYPE, RC1, RC3) -> (SERVO1, SERVO3)
ROVER_MIX = {
    (0, 1700, 1300): (1140, 1500), (0, 1300, 1300): (1500, 1140), (0, 1600, 1400): (1356, 1504),
    (0, 1700, 1700): (1860, 1500), (0, 1800, 1600): (1857, 1283), (0, 1700, 1500): (1680, 1320),
    (1, 1700, 1300): (1680, 1320), (1, 1300, 1300): (1320, 1320), (1, 1600, 1400): (1574, 1426),
    (1, 1700, 1500): (1680, 1500), (1, 1800, 1600): (1787, 1574),
    (2, 1700, 1300): (1140, 1500), (2, 1300, 1300): (1500, 1140), (2, 1600, 1400): (1356, 1504),
    (3, 1700, 1300): (1500, 1140), (3, 1300, 1300): (1140, 1500), (3, 1600, 1400): (1504, 1356),
    (3, 1700, 1700): (1860, 1500), (3, 1800, 1600): (1857, 1283),
}


def test_pilot_steer_type_mixes_as_rover(tmp_path):
    with SitlProcess(scenario(tmp_path), lockstep=True) as sim:
        gcs = Gcs(sim)
        gcs.set_mode(MANUAL)
        gcs.param("MOT_SLEWRATE", 0)
        assert gcs.arm() == ACCEPTED
        got = {}
        for kind, ch1, ch3 in ROVER_MIX:
            gcs.param("PILOT_STEER_TYPE", kind)
            gcs.rc({1: ch1, 3: ch3})
            gcs.run(0.2)
            got[kind, ch1, ch3] = servos(gcs)
        assert got == ROVER_MIX
        # the throttle slew (MOT_SLEWRATE 100 %/s) crossing zero: types 0 and 2 reverse the
        # steering twice until the slewed throttle has turned too (Rover's SITL: left above right
        # while it still drives ahead, below once it backs up), type 3 not at all
        gcs.param("MOT_SLEWRATE", 100)
        for kind, sides_while_ahead, sides_astern in ((0, 1, -1), (2, 1, -1), (3, 1, 1)):
            gcs.param("PILOT_STEER_TYPE", kind)
            for _ in range(10):
                gcs.rc({1: 1500, 3: 1800})
                gcs.run(0.2)
            gcs.rc({1: 1700, 3: 1200})
            gcs.run(0.2)
            left, right = servos(gcs)
            assert (left - right) * sides_while_ahead > 0 and left + right > 3000, (kind, left, right)
            for _ in range(10):
                gcs.rc({1: 1700, 3: 1200})
                gcs.run(0.2)
            left, right = servos(gcs)
            assert (left - right) * sides_astern > 0 and left + right < 3000, (kind, left, right)
            assert {0: (1035, 1396), 2: (1035, 1396), 3: (1396, 1035)}[kind] == (left, right)


# --- 4. GUIDED velocity and yaw -----------------------------------------------------------
VEL = 0b110111000111           # velocity only
VEL_YAW = 0b100111000111       # velocity and yaw


def local_target(gcs, mask, vx, vy, yaw=0.0, frame=d.MAV_FRAME_LOCAL_NED):
    gcs.send(d.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, 0, 0, 0, vx, vy, 0,
                                                              0, 0, 0, yaw, 0))


def fly(gcs, seconds, *target):
    for _ in range(int(seconds * 10)):
        local_target(gcs, *target)
        gcs.run(0.1)
    a = gcs.seen["ATTITUDE"][-1]
    p = gcs.pose()
    return a.yaw, p.vx * math.cos(a.yaw) + p.vy * math.sin(a.yaw), p.vx   # heading, forward speed, north speed


def test_guided_local_ned_velocity_as_rover(tmp_path):
    with SitlProcess(scenario(tmp_path), lockstep=True) as sim:     # starts heading 060
        gcs = Gcs(sim)
        assert gcs.set_mode(GUIDED) == ACCEPTED
        assert gcs.arm() == ACCEPTED
        # velocity alone: the heading of the vector, forward, at most WP_SPEED (0: CRUISE 0.5 m/s)
        yaw, forward, north = fly(gcs, 12.0, VEL, -2.0, 0.0)
        assert abs(abs(yaw) - math.pi) < 0.15 and forward == pytest.approx(0.5, abs=0.05) and north < -0.45
        # velocity south and a yaw south, as the daemon's guided_velocity sends: Rover backs up
        # (speed_dir from vx < 0) holding the yaw, so the boat moves north
        yaw, forward, north = fly(gcs, 6.0, VEL_YAW, -0.4, 0.0, math.pi)
        assert abs(abs(yaw) - math.pi) < 0.15 and forward == pytest.approx(-0.4, abs=0.05) and north > 0.35
        # a positive vx with that yaw goes forward along it (what works in every direction)
        yaw, forward, north = fly(gcs, 6.0, VEL_YAW, 0.4, 0.0, math.pi)
        assert forward == pytest.approx(0.4, abs=0.05) and north < -0.35
        # body frame: the vector is turned by the heading at receipt: (0, 0.4) is 90 deg right
        # of south, i.e. west
        local_target(gcs, VEL, 0.0, 0.4, 0.0, d.MAV_FRAME_BODY_NED)
        gcs.run(2.9)
        assert abs(gcs.seen["ATTITUDE"][-1].yaw + math.pi / 2) < 0.2
        n = len(gcs.texts())
        local_target(gcs, 0b110000000111, 0.4, 0.0)           # acceleration not ignored: refused
        gcs.run(0.1)
        assert "Ignoring SET_POSITION_TARGET_LOCAL_NED; set ACC_IGNORE in mask" in "".join(gcs.texts()[n:])


# --- 5. a boat that yaws only while it moves ------------------------------------------------
def test_speed_dependent_yaw_in_the_plant(tmp_path):
    sc = load_scenario(MOTORBOAT)
    v = sc.pilot.vessel
    assert sc.truth.yaw_reference_speed_mps == 2.0

    def rate_after(plant, port, stbd, seconds=2.0):
        for _ in range(int(seconds / 0.005)):
            plant.step(0.005, port, stbd)
        return plant.state[5], plant.state[3]

    pivot = 10.0                                              # +-10 N: a yaw moment, no surge force
    motorboat = plant_for(sc)
    assert rate_after(motorboat, pivot, -pivot) == (0.0, 0.0)                # cannot pivot
    doc = yaml.safe_load(MOTORBOAT.read_text())
    doc["vessel"] = str((MOTORBOAT.parent / doc.pop("vessel")).resolve())
    del doc["plant"]
    (tmp_path / "pivoting.yaml").write_text(yaml.safe_dump(doc))
    pivoting = plant_for(load_scenario(tmp_path / "pivoting.yaml"))
    assert rate_after(pivoting, pivot, -pivot)[0] > 1.0                      # the same hull without it
    rates = {}
    for thrust in (2.0, 8.0, -2.0):                           # mean thrust per propeller: speeds
        p = plant_for(sc)
        rate_after(p, thrust, thrust, 10.0)
        rates[thrust] = rate_after(p, thrust + 2.5, thrust - 2.5)
    (w1, v1), (w2, v2), (wa, va) = rates[2.0], rates[8.0], rates[-2.0]
    assert v2 > 1.8 * v1 > 0 and w2 / v2 == pytest.approx(w1 / v1, rel=0.15)  # yaw rate ~ speed
    assert va < 0 and wa < 0                                  # astern it turns the other way
    # the fit: about 1.14 v (left - right) rad/s, as the motorboat's 1.8 m turning circle
    assert w1 / (v1 * 5.0 / v.max_forward_n) == pytest.approx(1.14, rel=0.15)


def test_bundled_sitl_turns_like_rovers_motorboat(tmp_path):
    """The motorboat scenario over MAVLink: a pivot input does not turn the boat at rest (Rover's
    model pivots slowly only before the boat has ever moved); under way the same servo outputs as
    Rover's SITL give its speed and yaw rate within 10 and 6 %."""
    with SitlProcess(with_sitl(tmp_path, {}, base=MOTORBOAT), lockstep=True) as sim:
        gcs = Gcs(sim)
        gcs.set_mode(MANUAL)
        gcs.param("MOT_SLEWRATE", 0)
        assert gcs.arm() == ACCEPTED
        for _ in range(20):
            gcs.rc({1: 1700, 3: 1500})                        # pivot: servo 1680 / 1320
            gcs.run(0.1)
        assert servos(gcs) == (1680, 1320)
        assert abs(gcs.seen["ATTITUDE"][-1].yawspeed) < 0.01 and math.hypot(gcs.pose().vx, gcs.pose().vy) < 0.01
        for _ in range(40):
            gcs.rc({1: 1500, 3: 1600})
            gcs.run(0.1)
        for _ in range(40):
            gcs.rc({1: 1650, 3: 1600})                        # Rover's SITL: servo 1697 / 1443
            gcs.run(0.1)
        assert servos(gcs) == (1697, 1443)
        p, a = gcs.pose(), gcs.seen["ATTITUDE"][-1]
        assert math.hypot(p.vx, p.vy) == pytest.approx(3.77, rel=0.1)       # Rover's SITL: 3.77 m/s
        assert a.yawspeed == pytest.approx(2.21, rel=0.06)                  # and 2.21 rad/s
