"""Issue 10, the daemon's side: what a real ArduPilot Rover needs (docs/ardupilot.md), sans I/O.

1. nothing but neutral (or no) overrides and a Pilot that does not step until the vehicle is
   armed, and again after a disarm; 2. renamed parameters and parameters that never come;
5. `output.guided_autopilot` is gone; 7. the output stage's rate limit. Items 3 and 4 (the
PILOT_STEER_TYPE inverse, GUIDED velocity never astern) are in test_daemon_outputs.py.
"""

import dataclasses

import pytest

from helpers import SCENARIOS
from test_daemon_companion import odometry, wire
from test_daemon_safety import MANUAL, commands, fly, make, param, ready, texts
from usv_companion.config import ConfigError, load_scenario
from usv_companion.daemon.companion import Companion
from usv_companion.daemon.demo import mission_for
from usv_companion.daemon.handshake import PARAM_TIMEOUT_S, Handshake
from usv_companion.daemon.mission import load_mission
from usv_companion.daemon.records import DecisionLog
from usv_companion.mavlink import dialect as d


def overrides(outs):
    return [(o.msg.chan1_raw, o.msg.chan3_raw) for out in outs for o in out
            if o.msg.get_type() == "RC_CHANNELS_OVERRIDE"]


def answered(c):
    """The skid profile's parameters answered with the mission's values (as a Rover would)."""
    c.on_message(param("RC_OVERRIDE_TIME", 0.5), 0.0)
    for name, value in c.profile.configured_parameters().items():
        c.on_message(param(name, value), 0.0)
    return c


# --- 1. until armed, and after a disarm --------------------------------------------------------
def test_item1_no_thrust_and_a_held_pilot_until_armed_and_after_a_disarm():
    c = answered(ready(make("ardupilot_skid"), armed=False, mode=MANUAL))
    before = fly(c, 0.0, 2.0)
    assert all(ch == (1500, 1500) for ch in overrides(before)) and c.steps == 0
    assert c.control.pilot._t is None                       # the estimator was fed nothing
    c.on_message(wire(d.MAVLink_heartbeat_message(d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                  d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | d.MAV_MODE_FLAG_SAFETY_ARMED,
                                                  MANUAL, d.MAV_STATE_ACTIVE, 3)), 2.0)
    flying = fly(c, 2.0, 4.0, wall=2.0)
    assert c.steps > 100 and any(ch != (1500, 1500) for ch in overrides(flying))
    out = c.on_message(wire(d.MAVLink_heartbeat_message(d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                        d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MANUAL,
                                                        d.MAV_STATE_STANDBY, 3)), 4.0)
    assert overrides([out]) == [(1500, 1500), (0, 0)]     # neutral, then released
    steps = c.steps
    after = fly(c, 4.0, 6.0, wall=4.0)
    assert overrides(after) == [] and c.steps == steps     # nothing while disarmed, Pilot held


# --- 2. parameters under both names; never waiting forever -------------------------------------
def test_item2_a_parameter_that_never_comes_falls_back_loudly():
    """Rover 4.8 answers MAV_GCS_SYSID (not SYSID_MYGCS) and, say, no RC3_DZ: after
    PARAM_TIMEOUT_S the daemon stops asking, warns, takes the mission's value, and the arming
    it was asked to do goes ahead."""
    c = ready(make("ardupilot_skid", arm=True, mode="MANUAL"), armed=False, mode=MANUAL)
    c.on_message(param("RC_OVERRIDE_TIME", 0.5), 0.0)
    values = c.profile.configured_parameters()
    values.pop("RC3_DZ")
    values["MAV_GCS_SYSID"] = 250.0
    values.pop("SYSID_MYGCS")
    values["RC1_DZ"] = 30.0
    for name, value in values.items():
        c.on_message(param(name, value), 0.0)
    c.on_message(odometry(0.0, 0.0, 0.0, 0.8), 0.0)                    # (arming also waits for a pose)
    out = []
    for i in range(1, 40):
        out += c.on_tick(0.5 * i)
        if i * 0.5 < PARAM_TIMEOUT_S:
            assert not commands(out, d.MAV_CMD_COMPONENT_ARM_DISARM)   # waits for the parameters ...
    assert any("RC3_DZ" in s for s in texts(out))                        # ... not forever, and says so
    asked = [o.msg.param_id for o in c.on_tick(30.0) + c.on_tick(31.5) if o.msg.get_type() == "PARAM_REQUEST_READ"]
    assert asked == []
    assert c.profile.calibration[1][3] == 30 and c.profile.calibration[3][3] == 0   # RC3_DZ: the mission's
    assert c.profile.gcs_system_id == 250
    assert commands(out, d.MAV_CMD_COMPONENT_ARM_DISARM)


def test_item2_a_renamed_parameter_is_set_under_either_name():
    """The mission sets ARMING_CHECK 1 (all checks): Rover 4.7+ has ARMING_SKIPCHK, where the
    same is 0; SYSID_MYGCS is MAV_GCS_SYSID there."""
    hs = Handshake(1, 1, {}, {"ARMING_CHECK": 1.0, "SYSID_MYGCS": 254.0}, (), DecisionLog(), lambda: True)
    sets = {(o.msg.param_id, o.msg.param_value) for o in hs.tick(0.0) if o.msg.get_type() == "PARAM_SET"}
    assert sets == {("ARMING_CHECK", 1.0), ("ARMING_SKIPCHK", 0.0), ("SYSID_MYGCS", 254.0), ("MAV_GCS_SYSID", 254.0)}
    hs.on_param_value("ARMING_SKIPCHK", 0.0)
    hs.on_param_value("MAV_GCS_SYSID", 254.0)
    assert not hs.params_pending


# --- 5. guided_autopilot is gone ---------------------------------------------------------------
def test_item5_guided_autopilot_is_not_a_key_any_more(tmp_path):
    """It was parsed and used nowhere (PX4 OFFBOARD was never implemented): now it is refused."""
    p = tmp_path / "m.yaml"
    p.write_text("vessel: " + str((SCENARIOS / "../vessels/paper_usv.yaml").resolve()) + "\n"
                 "output: {profile: guided_velocity, guided_autopilot: ardupilot}\n")
    with pytest.raises(ConfigError, match="output.guided_autopilot: unknown key"):
        load_mission(p)


# --- 7. the output stage's rate limit ----------------------------------------------------------
def test_item7_the_command_rate_limit_bounds_every_step_and_the_pilot_knows():
    sc = load_scenario(SCENARIOS / "paper_sim_case2.yaml")
    m = mission_for(sc, "udpin:127.0.0.1:1", profile="ardupilot_skid")
    m = dataclasses.replace(m, output=dataclasses.replace(m.output, max_command_rate_per_s=2.0))
    c = answered(ready(Companion(m), armed=True, mode=MANUAL))
    c.on_message(param("RC1_DZ", 0.0), 0.0)
    cmds = []
    t = 0.0
    for i in range(300):                                      # a boat far from its target: full thrust wanted
        t = 0.01 * (i + 1)
        c.on_message(odometry(t, 0.0, 0.0, 0.8), 0.0)
        cmds.append((c.last_cmd.port_cmd, c.last_cmd.starboard_cmd))
    steps = [max(abs(a[0] - b[0]), abs(a[1] - b[1])) for a, b in zip(cmds, cmds[1:])]
    assert max(steps) <= 2.0 * 0.01 + 1e-9 and max(abs(x) for x in cmds[0]) <= 0.02 + 1e-9
    assert max(max(abs(p), abs(s)) for p, s in cmds) > 0.5   # it does get there
    assert c.counters["command_rate_limited"] > 10
    # the Pilot's estimator predicted with the limited thrust, not with what it asked for
    f, _ = c.control.pilot._applied
    assert f == pytest.approx(c.last_cmd.port_n + c.last_cmd.starboard_n)


def test_item7_the_rate_limit_is_a_checked_mission_key(tmp_path):
    text = (SCENARIOS / "../missions/ardupilot_motorboat_sitl.yaml").read_text() \
        .replace("../vessels/", str((SCENARIOS / "../vessels").resolve()) + "/")
    p = tmp_path / "m.yaml"
    p.write_text(text)
    assert load_mission(p).output.max_command_rate_per_s == 4.0
    p.write_text(text.replace("max_command_rate_per_s: 4.0", "max_command_rate_per_s: 0.0"))
    with pytest.raises(ConfigError, match="max_command_rate_per_s"):
        load_mission(p)
