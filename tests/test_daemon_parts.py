"""The daemon's parts one by one, without sockets: autopilot state, handshake, control step,
reporting, peer lock, profiles; and that a bug in a handler surfaces instead of being counted."""

import dataclasses
import math
from collections import Counter

import pytest

from helpers import SCENARIOS
from test_daemon_companion import heartbeat, odometry, wire
from usv_companion.config import load_scenario
from usv_companion.core.types import Pose, TargetState, ThrustCommand
from usv_companion.daemon.autopilot import AutopilotState
from usv_companion.daemon.companion import Companion
from usv_companion.daemon.control import ControlStep
from usv_companion.daemon.demo import mission_for
from usv_companion.daemon.handshake import PARAM_TIMEOUT_S, Handshake
from usv_companion.daemon.outputs import PROFILE_CLASSES
from usv_companion.config.profiles import PROFILE_MODES, PROFILES
from usv_companion.daemon.records import DecisionLog
from usv_companion.daemon.reporting import SHIELD_QUIET_S, Reporter
from usv_companion.mavlink import dialect as d


@pytest.fixture(scope="module")
def mission():
    return mission_for(load_scenario(SCENARIOS / "paper_sim_case2.yaml"), "udpin:127.0.0.1:1")


def test_autopilot_state_follows_heartbeats_clock_and_restarts():
    ap = AutopilotState(1, 1)
    assert not ap.found and not ap.is_autopilot(wire(heartbeat(), src=2))
    ch = ap.observe(heartbeat(armed=False, mode=4), 5.0)
    assert ch.found and ap.found and not ap.armed and ap.mode == 4
    ch = ap.observe(heartbeat(armed=True, mode=0), 6.0)
    assert not ch.found and ch.armed_changed and ch.mode_changed and ap.armed and ap.mode == 0
    assert not ap.observe(odometry(20.0, 0, 0, 0), 6.1).restarted
    # a clock going back is a restart once three messages agree on the new time line
    assert not ap.observe(odometry(0.5, 0, 0, 0), 6.2).restarted and ap.clock.now == 20.0
    assert not ap.observe(odometry(0.51, 0, 0, 0), 6.2).restarted
    assert ap.observe(odometry(0.52, 0, 0, 0), 6.2).restarted and ap.clock.now == 0.52
    assert not ap.silent(7.0, 1.0) and ap.silent(7.3, 1.0)


def test_handshake_retries_until_confirmed_then_gives_up():
    log = DecisionLog()
    hs = Handshake(1, 1, {d.MAVLINK_MSG_ID_ODOMETRY: 50.0}, {"MOT_SLEWRATE": 0.0}, ("RC1_MIN", "RC1_MAX"),
                   log, lambda: False)
    out = [o.msg for o in hs.tick(0.0)]
    kinds = sorted(m.get_type() for m in out)
    assert kinds == ["COMMAND_LONG"] * 3 + ["PARAM_REQUEST_READ"] * 2 + ["PARAM_SET"]
    assert hs.tick(0.5) == []                                          # retries wait a period
    hs.on_stream(d.MAVLINK_MSG_ID_ODOMETRY)
    assert hs.on_param_value("RC1_MIN", 1100.0) is None
    assert hs.on_param_value("RC1_MAX", 1900.0) == {"RC1_MIN": 1100.0, "RC1_MAX": 1900.0}
    again = [o.msg for o in hs.tick(2.0)]
    assert not any(m.get_type() == "COMMAND_LONG" and m.command == d.MAV_CMD_SET_MESSAGE_INTERVAL for m in again)
    assert not any(m.get_type() == "PARAM_REQUEST_READ" for m in again)
    assert hs.params_pending
    late = [o.msg for o in hs.tick(PARAM_TIMEOUT_S + 1.0)]
    assert not hs.params_pending and any(m.get_type() == "STATUSTEXT" for m in late)
    assert any(r["event"] == "param_timeout" for r in log.pending if r["type"] == "event")
    hs.restart()
    assert hs.params_pending                                           # asked again after a reboot


def test_handshake_confirms_a_param_only_at_the_value_set():
    hs = Handshake(1, 1, {}, {"RC_OVERRIDE_TIME": 0.5}, (), DecisionLog(), lambda: True)
    hs.on_param_value("RC_OVERRIDE_TIME", 3.0)
    assert hs.params_pending
    hs.on_param_value("RC_OVERRIDE_TIME", 0.5)
    assert not hs.params_pending


def test_control_step_geofence_refusals_and_thrust_limit(mission):
    import dataclasses
    fenced = dataclasses.replace(mission, safety=dataclasses.replace(
        mission.safety, geofence=((-1, -1), (-1, 1), (1, 1), (1, -1)), max_thrust_fraction=0.5))
    counters = Counter()
    cs = ControlStep(fenced, counters)
    assert cs.outside_geofence(Pose(2, 0, 0)) and not cs.outside_geofence(Pose(0, 0, 0))
    res = cs.step(0.01, Pose(0, 0, 0), TargetState(11, 10), [])
    f = mission.pilot.vessel.max_forward_n
    assert res.command is not None and max(res.command.port_n, res.command.starboard_n) <= 0.5 * f + 1e-9
    res = cs.step(0.005, Pose(0, 0, 0), TargetState(11, 10), [])         # time went back: refused
    assert res.command is None and "refused" in res.refused and counters["pilot_refused"] == 1


def test_reporter_says_switch_catch_and_inside_once(mission):
    log = DecisionLog()
    rep = Reporter(log, catch_radius_m=0.5, inflation_m=0.1, step_every=2, named_values_hz=0.0)
    cs = ControlStep(mission, Counter())
    from usv_companion.core.types import EllipseObstacle
    ob = EllipseObstacle(7, 0.0, 0.0, 1.0, 1.0)
    res = cs.step(0.01, Pose(0, 0, 0), TargetState(0.2, 0.0), [ob])
    texts = [o.msg.text for o in rep.after_step(0.01, Pose(0, 0, 0), res.status, res.command,
                                                TargetState(0.2, 0.0), [ob], 1)]
    assert any("caught" in t for t in texts) and any("inside obstacle 7" in t for t in texts)
    res = cs.step(0.02, Pose(0, 0, 0), TargetState(0.2, 0.0), [ob])
    texts = [o.msg.text for o in rep.after_step(0.02, Pose(0, 0, 0), res.status, res.command,
                                                TargetState(0.2, 0.0), [ob], 2)]
    assert not any("caught" in t or "inside" in t for t in texts)
    assert rep.caught_t == 0.01 and [r["t"] for r in log.pending if r["type"] == "step"] == [0.02]


def test_profile_names_live_in_one_table():
    assert sorted(PROFILE_CLASSES) == sorted(PROFILES) == sorted(PROFILE_MODES)
    from usv_companion.cli import _parser
    demo = next(a for a in _parser()._subparsers._group_actions[0].choices["demo"]._actions if a.dest == "profile")
    assert tuple(demo.choices) == PROFILES


def test_a_bug_in_a_handler_surfaces(mission):
    """Only malformed input is dropped and counted: a programming error propagates."""
    c = Companion(mission)
    c.on_message(heartbeat(), 0.0)

    class Broken:                                 # a HOME_POSITION without its fields
        def get_type(self):
            return "HOME_POSITION"

        def get_srcSystem(self):
            return 1

        def get_srcComponent(self):
            return 1

    with pytest.raises(AttributeError):
        c.on_message(Broken(), 0.0)
    assert not any(k.startswith("dropped") for k in c.counters)


def test_malformed_input_is_dropped_and_counted(mission):
    c = Companion(mission)
    c.on_message(heartbeat(), 0.0)
    bad = d.MAVLink_param_value_message(b"RC1_MIN", math.nan, d.MAV_PARAM_TYPE_REAL32, 1, 0)
    assert c.on_message(wire(bad), 0.0) == []
    assert c.counters["dropped_PARAM_VALUE"] == 1
    assert ThrustCommand.zero().is_finite()


def test_a_mission_with_an_origin_starts():
    """config/missions/ardupilot_boat.yaml (origin: ...) crashed at start before (issue 11)."""
    from helpers import ROOT
    from usv_companion.daemon.mission import load_mission
    c = Companion(load_mission(ROOT / "config" / "missions" / "ardupilot_boat.yaml"))
    assert c.picture.origin is not None
    assert any(r["type"] == "event" and r["event"] == "origin" for r in c.records)


def test_peer_lock_takes_a_vehicle_heartbeat_only_and_relocks_after_silence():
    from usv_companion.daemon.peer import PeerLock
    vehicle, stranger, gcs = ("127.0.0.1", 5000), ("127.0.0.1", 6000), ("127.0.0.1", 7000)
    gcs_hb = wire(d.MAVLink_heartbeat_message(d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3), src=1)
    lock = PeerLock(1, 1, listening=True, relock_after_s=1.0)
    assert lock.screen(gcs, 0.0) and not lock.accept(gcs_hb, gcs, 0.0)          # a GCS as system 1: no
    assert not lock.accept(odometry(0.1, 0, 0, 0), vehicle, 0.0)                 # no heartbeat yet
    assert lock.accept(heartbeat(), stranger, 0.0) and lock.peer == stranger     # first come ...
    assert not lock.screen(vehicle, 0.5)                                         # ... the others unparsed
    assert lock.screen(vehicle, 1.5)                                             # the peer fell silent
    assert not lock.accept(odometry(0.2, 0, 0, 0), vehicle, 1.5)
    assert lock.accept(heartbeat(), vehicle, 1.6) and lock.peer == vehicle and lock.relocks == 1
    assert lock.accept(odometry(0.3, 0, 0, 0), vehicle, 2.0)
    assert not lock.screen(stranger, 2.5) and not lock.accept(heartbeat(), stranger, 2.5)
    assert PeerLock(1, 1, listening=False).accept(gcs_hb, None, 0.0)             # TCP, serial: one peer


def test_a_renamed_parameter_is_read_under_either_name():
    """Rover 4.7 answers MAV_GCS_SYSID, not SYSID_MYGCS: the skid parameters still complete."""
    hs = Handshake(1, 1, {}, {}, ("RC1_MIN", "SYSID_MYGCS"), DecisionLog(), lambda: True)
    asked = {o.msg.param_id for o in hs.tick(0.0) if o.msg.get_type() == "PARAM_REQUEST_READ"}
    assert asked == {"RC1_MIN", "SYSID_MYGCS", "MAV_GCS_SYSID"}
    assert hs.on_param_value("RC1_MIN", 1100.0) is None
    assert hs.on_param_value("MAV_GCS_SYSID", 250.0) == {"RC1_MIN": 1100.0, "SYSID_MYGCS": 250.0}


def test_reporter_says_when_the_collision_shield_takes_over_and_records_each_time(mission):
    """A resting vessel, an ellipse closing abeam at 0.5 m/s: the shield takes over on the
    first step (one STATUSTEXT warning, one event record) and stays on for the next; taken over
    again it is recorded each time and said again only after the quiet time."""
    from usv_companion.core.types import EllipseObstacle
    log = DecisionLog()
    rep = Reporter(log, catch_radius_m=0.5, inflation_m=0.0, step_every=100, named_values_hz=0.0)
    cs = ControlStep(mission, Counter())
    target = TargetState(20.0, 0.0)
    said = []
    for k in (1, 2):
        t = 0.02 * k
        ob = EllipseObstacle(3, 0.0, -0.9 + 0.5 * t, 0.6, 0.4, 0.0, 0.0, 0.5)
        res = cs.step(t, Pose(0, 0, 0), target, [ob])
        assert res.status.mode == "shield"
        said += [o.msg.text for o in rep.after_step(t, Pose(0, 0, 0), res.status, res.command, target, [ob], k)]
    assert [s for s in said if "shield" in s] == ["USV collision shield: escaping a moving obstacle"]
    assert [r["event"] for r in log.pending if r["type"] == "event"] == ["shield"]
    # let go and taken over again: each engagement is recorded, said again only after SHIELD_QUIET_S
    for t, mode in ((1.0, "target"), (2.0, "shield"), (3.0, "target"), (0.04 + SHIELD_QUIET_S, "shield")):
        st = dataclasses.replace(res.status, t=t, mode=mode, switched=False)
        said += [o.msg.text for o in rep.after_step(t, Pose(0, 0, 0), st, res.command, target, [ob], 3)]
    assert len([s for s in said if "shield" in s]) == 2
    assert [r["t"] for r in log.pending if r["type"] == "event"] == [0.02, 2.0, 0.04 + SHIELD_QUIET_S]
