"""Issue 15, items 7 and 8: the project dialect in mavlogdump (`usv-companion logdump`), and a
ground station alone on a lockstep usv-sitl (time runs while nobody steps it)."""

import json
import math
import struct
import subprocess
import sys

import pytest

from gcs_harness import latlon_e7, scenario
from sitl.clock import Lockstep
from sitl.testing import ROOT, SitlProcess
from usv_companion.mavlink import dialect as d

pytestmark = pytest.mark.slow          # the SITL and the ground-station tools


def _tlog(path):
    """A .tlog (8-byte big-endian µs stamp before each packet) with a heartbeat and an ellipse."""
    mav = d.MAVLink(None, 1, 1)
    msgs = [d.MAVLink_heartbeat_message(d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 0, 3, 3),
            d.MAVLink_usv_ellipse_obstacle_message(1234, 7, d.MAV_FRAME_LOCAL_NED, d.USV_ELLIPSE_FLAGS_SIMULATED,
                                                   1.0, 2.0, 3.0, 1.5, 0.25, 0.0, 0.0, 0.0)]
    with open(path, "wb") as f:
        for i, m in enumerate(msgs):
            f.write(struct.pack(">Q", 1735689600000000 + 1000 * i) + m.pack(mav))


def test_logdump_decodes_the_project_dialect_where_mavlogdump_cannot(tmp_path):
    """Item 7: pymavlink's own mavlogdump shows UNKNOWN_44000; `usv-companion logdump` runs the
    same tool with the dialect and prints the message and its fields, in any of its formats."""
    log = tmp_path / "run.tlog"
    _tlog(log)
    plain = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", str(log)],
                           capture_output=True, text=True, timeout=60)
    assert "UNKNOWN_44000" in plain.stdout and "USV_ELLIPSE_OBSTACLE" not in plain.stdout
    ours = subprocess.run([sys.executable, "-m", "usv_companion.cli", "logdump", str(log)],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert ours.returncode == 0, ours.stderr
    line = [x for x in ours.stdout.splitlines() if "USV_ELLIPSE_OBSTACLE" in x]
    assert line and "semi_major : 3.0" in line[0] and "id : 7" in line[0]
    assert "UNKNOWN" not in ours.stdout and "HEARTBEAT" in ours.stdout
    js = subprocess.run([sys.executable, "-m", "usv_companion.cli", "logdump", str(log), "--format", "json",
                         "--types", "USV_ELLIPSE_OBSTACLE"], capture_output=True, text=True, timeout=60, cwd=ROOT)
    rows = [json.loads(x) for x in js.stdout.splitlines() if x.strip()]
    assert [r["meta"]["type"] for r in rows] == ["USV_ELLIPSE_OBSTACLE"]
    assert rows[0]["data"]["semi_minor"] == 1.5


def test_lockstep_clock_runs_by_itself_only_while_nobody_steps_it():
    """Item 8, the clock: idle after `timeout_s` without a thruster command, then N x wall time;
    a command makes it lockstep again; idle_speedup 0 keeps one period per timeout."""
    now = [0.0]
    c = Lockstep(0.5, now=lambda: now[0], idle_speedup=2.0, period_us=10_000)
    assert c.periods_due() == 0
    now[0] = 0.49
    assert c.periods_due() == 0 and c.wait_s() == pytest.approx(0.01)
    now[0] = 0.5
    assert c.periods_due() == 1
    c.advanced()
    now[0] = 0.6                                        # 0.1 s wall at 2x = 20 periods in all
    due = c.periods_due()
    assert due == 20
    for _ in range(due):
        c.advanced()
    assert c.periods_due() == 0 and c.wait_s() == pytest.approx(0.005)
    c.commanded()                                       # a companion steps it again
    now[0] = 0.9
    assert c.periods_due() == 0
    old = Lockstep(0.5, now=lambda: now[0], idle_speedup=0.0)
    now[0] = 1.5
    assert old.periods_due() == 1
    old.advanced()
    assert old.periods_due() == 0
    never = Lockstep(0.0, now=lambda: now[0], idle_speedup=5.0)
    now[0] = 100.0
    assert never.periods_due() == 0


def test_a_ground_station_alone_can_arm_and_fly_a_lockstep_sitl(tmp_path):
    """Item 8 on the wire: `--lockstep` with no companion; time runs (here 20x, after 0.2 s
    idle), SYS_STATUS keeps coming with PREARM healthy (MAVSDK's is_armable), and the GCS arms
    and sends the boat somewhere with DO_REPOSITION."""
    with SitlProcess(scenario(tmp_path), lockstep=True, lockstep_timeout=0.2,
                     extra=("--idle-speedup", "20")) as sim:
        sim.connect()
        st = sim.wait("SYS_STATUS", lambda m: True, timeout=10)
        assert st.onboard_control_sensors_health & d.MAV_SYS_STATUS_PREARM_CHECK
        t = sim.wait("SYSTEM_TIME", lambda m: m.time_boot_ms >= 3000, timeout=30)
        assert t is not None
        assert sim.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == d.MAV_RESULT_ACCEPTED
        lat, lon = latlon_e7(2.0, -2.0)
        sim.conn.mav.command_int_send(1, 1, d.MAV_FRAME_GLOBAL_INT, d.MAV_CMD_DO_REPOSITION, 0, 0, 0,
                                      d.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, 0, lat, lon, 0)
        assert sim.wait("COMMAND_ACK", lambda m: m.command == d.MAV_CMD_DO_REPOSITION).result == \
            d.MAV_RESULT_ACCEPTED
        assert sim.wait("MISSION_ITEM_REACHED", timeout=30).seq == 0
        p = sim.wait("LOCAL_POSITION_NED")
        assert math.hypot(p.x - 2.0, p.y + 2.0) < 0.7
