"""The daemon with an `excitation:` section: it flies the program instead of the Pilot, stops
it for good after a failsafe, and refuses a mission without a fence (sans I/O)."""

import pytest
import yaml

from helpers import VESSELS
from test_daemon_companion import heartbeat, odometry, servo, thrust
from test_architecture import _violations
from usv_companion.config import ConfigError
from usv_companion.daemon.companion import Companion
from usv_companion.daemon.mission import load_mission
from usv_companion.identify.excitation import ExcitationProgram

FENCE = [[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]]


def texts(out):
    return [o.msg.text.decode() if isinstance(o.msg.text, bytes) else o.msg.text
            for o in out if o.msg.get_type() == "STATUSTEXT"]


def mission_file(tmp_path, **changes):
    doc = {"name": "id", "vessel": str(VESSELS / "paper_usv.yaml"),
           "link": {"connect": "udpin:127.0.0.1:1", "stream_rate_hz": 20},
           "inputs": {"pose": "odometry", "obstacles": []}, "output": {"profile": "sitl_exact"},
           "safety": {"geofence": FENCE, "pose_stale_s": 0.3},
           "excitation": {"start": {"north_m": 0.0, "east_m": 0.0},
                          "manoeuvres": [{"kind": "run", "thrust": 0.6, "duration_s": 5.0, "heading_deg": 0.0},
                                         {"kind": "turn", "thrust": 0.3, "differential": 0.2,
                                          "direction": "port", "duration_s": 5.0, "heading_deg": 0.0}]}}
    for key, value in changes.items():
        section, _, leaf = key.partition("__")
        if value is None:
            doc[section].pop(leaf) if leaf else doc.pop(section)
        elif leaf:
            doc[section][leaf] = value
        else:
            doc[section] = value
    p = tmp_path / "id.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def test_the_mission_builds_the_program_instead_of_the_pilot(tmp_path):
    c = Companion(load_mission(mission_file(tmp_path)))
    assert isinstance(c.pilot, ExcitationProgram)
    c.on_message(heartbeat(), 0.0)
    forces = []
    for k in range(1, 200):                          # at rest at the start, heading 0: it runs
        (cmd,) = thrust(c.on_message(odometry(0.05 * k, 0.0, 0.0, 0.0), 0.0))
        forces.append(cmd.port_n)
    assert max(forces) == pytest.approx(0.6 * 2.2, rel=1e-6)


def test_a_stale_pose_stops_the_program_for_good(tmp_path):
    c = Companion(load_mission(mission_file(tmp_path)))
    c.on_message(heartbeat(), 0.0)
    t = 0.0
    while c.pilot.p.phase != "execute":
        t += 0.05
        c.on_message(odometry(t, 0.0, 0.0, 0.0), 0.0)
    (cmd,) = thrust(c.on_message(odometry(t + 0.05, 0.0, 0.0, 0.0), 0.0))
    assert cmd.port_n > 0.0
    # no pose for a second (other messages keep vehicle time): the daemon's failsafe
    out = c.on_message(servo(t + 1.2), 0.0)
    assert "USV failsafe: pose stale: thrust zero" in texts(out)
    for k in range(1, 60):                           # poses again: the program stays stopped
        out = c.on_message(odometry(t + 1.2 + 0.05 * k, 0.0, 0.0, 0.0), 0.0)
        (cmd,) = thrust(out)
        assert (cmd.port_n, cmd.starboard_n) == (0.0, 0.0)
    assert c.pilot.stopped == "failsafe"


def test_each_manoeuvre_is_announced_to_the_operator(tmp_path):
    """(The poses stand still: a boat that would not move; the program still runs through.)"""
    c = Companion(load_mission(mission_file(tmp_path)))
    c.on_message(heartbeat(), 0.0)
    said = []
    for k in range(1, 4000):
        said += texts(c.on_message(odometry(0.05 * k, 0.0, 0.0, 0.0), 0.0))
        if c.pilot.done:
            break
    assert said == ["USV identify 1/2: run+60", "USV identify 2/2: turn_port+30", "USV identify: all stop: complete"]


@pytest.mark.parametrize("change, key", [({"safety__geofence": None}, "safety.geofence"),
                                         ({"excitation__start": {"north_m": 50.0, "east_m": 0.0}}, "excitation.start"),
                                         ({"excitation__manoeuvres": []}, "excitation.manoeuvres"),
                                         ({"excitation__on_failsafe": "carry on"}, "excitation.on_failsafe"),
                                         ({"output__profile": "guided_velocity"}, "output.profile")])
def test_a_bad_excitation_mission_names_the_key(tmp_path, change, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_mission(mission_file(tmp_path, **change))


def test_the_flying_part_imports_only_the_core():
    """The program and its YAML section run in the daemon: no simulation, plotting or SITL."""
    forbidden = ("usv_companion.simulation", "usv_companion.daemon", "sitl", "matplotlib", "scipy")
    bad = [v for v in _violations("usv_companion.identify", forbidden)
           if v.split(" imports ")[0].endswith(("excitation.py", "mission_file.py", "flightlog.py"))]
    assert bad == []
    assert not any("identify/excitation.py" in v for v in _violations("usv_companion.identify", ("usv_companion.config",)))


def test_the_program_waits_for_arming_and_ends_when_the_operator_takes_over(tmp_path):
    c = Companion(load_mission(mission_file(tmp_path)))
    c.on_message(heartbeat(armed=False), 0.0)
    for k in range(1, 100):                          # disarmed: nothing flown, nothing used up
        assert all(cmd.port_n == 0.0 for cmd in thrust(c.on_message(odometry(0.05 * k, 0.0, 0.0, 0.0), 0.0)))
    assert not c.pilot.started and c.pilot.p.index == 0
    c.on_message(heartbeat(armed=True), 0.0)
    t, forces = 5.0, []
    while c.pilot.p.phase != "execute":
        t += 0.05
        c.on_message(odometry(t, 0.0, 0.0, 0.0), 0.0)
    for _ in range(20):
        t += 0.05
        forces.append(thrust(c.on_message(odometry(t, 0.0, 0.0, 0.0), 0.0))[0].port_n)
    assert min(forces) > 0.0
    said = texts(c.on_message(heartbeat(armed=True, mode=4), 0.0))   # HOLD from the radio
    for k in range(1, 40):                           # released: a stop, then nothing
        out = c.on_message(odometry(t + 0.05 * k, 0.0, 0.0, 0.0), 0.0)
        said += texts(out)
        assert all(cmd.port_n == 0.0 for cmd in thrust(out))
    said += texts(c.on_message(heartbeat(armed=True, mode=0), 0.0))   # back to MANUAL: still over
    for k in range(40, 80):
        assert all(cmd.port_n == 0.0 for cmd in thrust(c.on_message(odometry(t + 0.05 * k, 0.0, 0.0, 0.0), 0.0)))
    assert c.pilot.stopped == "takeover" and "USV identify: all stop: takeover" in said
