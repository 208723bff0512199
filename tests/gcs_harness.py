"""A pymavlink ground station for end-to-end tests of usv-sitl's Rover behaviours (issue 15).

`Gcs` drives a lockstep SITL (`sitl.testing.SitlProcess`, timeout 0: time moves only when told):
`run(seconds)` steps the world with RC overrides of channel 8, which no mode reads, in batches,
and waits (bounded) for the pose of the last period; every message from the vehicle is kept in
`seen`. Nothing sleeps.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

from sitl.testing import ROOT, SitlProcess
from sitl.vehicle import THRUSTER_COMMANDS
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm

CASE1 = ROOT / "config" / "scenarios" / "paper_sim_case1.yaml"
VESSEL = ROOT / "config" / "vessels" / "paper_usv.yaml"
HOME = (-35.363261, 149.165230)
PERIOD_MS = 10

#: light telemetry: the pose every period, the sensors off (the tests judge the pose)
LIGHT = """
sitl:
  streams: {gps_raw_int_hz: 1, servo_output_raw_hz: 10, vfr_hud_hz: 1}
  sensors:
    ellipse: {enabled: false}
    ais: {enabled: false}
    obstacle_distance: {enabled: false}
    follow_target: {enabled: false}
"""


def scenario(tmp_path: Path, extra: str = "", name: str = "gcs.yaml") -> Path:
    text = CASE1.read_text().replace("../vessels/paper_usv.yaml", str(VESSEL))
    p = tmp_path / name
    p.write_text(text + LIGHT + extra)
    return p


def latlon_e7(north: float, east: float) -> tuple[int, int]:
    lat, lon = mm.local_to_global(HOME[0], HOME[1], north, east)
    return int(round(lat * 1e7)), int(round(lon * 1e7))


STEP = mm.rc_override({8: 1500})


class Gcs:
    def __init__(self, sim: SitlProcess):
        self.sim = sim
        self.mav = sim.conn.mav
        self.seen: dict[str, list] = defaultdict(list)
        self.t_ms = 0                       # simulated time of the last pose read
        self.steps = 0                      # thruster commands sent: each is one period
        sim.conn.message_hooks.append(self._hook)
        sim.connect()
        for mid in (d.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, d.MAVLINK_MSG_ID_ODOMETRY):   # fewer datagrams
            assert self.command(d.MAV_CMD_SET_MESSAGE_INTERVAL, mid, -1) == d.MAV_RESULT_ACCEPTED

    def _hook(self, conn, m):
        if m.get_srcSystem() == 1:
            self.seen[m.get_type()].append(m)

    # --- time ---------------------------------------------------------------------------
    def send(self, msg):
        """Send a message; a thruster command steps the lockstep world by one period."""
        self.sim.send(msg)
        if msg.get_type() in THRUSTER_COMMANDS:
            self.steps += 1

    def rc(self, channels: dict[int, int]):
        self.send(mm.rc_override(channels, 1, 1))

    def run(self, seconds: float, until=None, batch: int = 25) -> bool:
        """Step `seconds` of simulated time (or until `until()` holds); True if it held."""
        steps = int(round(seconds * 1000 / PERIOD_MS))
        done = 0
        while done < steps:
            k = min(batch, steps - done)
            for _ in range(k):
                self.send(STEP)
            done += k
            target = self.steps * PERIOD_MS
            self.t_ms = self.sim.wait("LOCAL_POSITION_NED", lambda m: m.time_boot_ms >= target,
                                      timeout=10).time_boot_ms
            if until is not None and until():
                return True
        return bool(until()) if until is not None else False

    # --- state --------------------------------------------------------------------------
    def pose(self):
        return self.seen["LOCAL_POSITION_NED"][-1]

    def poses_since(self, t_ms: int) -> list:
        return [m for m in self.seen["LOCAL_POSITION_NED"] if m.time_boot_ms >= t_ms]

    def distance_to(self, north: float, east: float) -> float:
        p = self.pose()
        return math.hypot(p.x - north, p.y - east)

    def closest_approach(self, north: float, east: float, since_ms: int = 0) -> float:
        return min(math.hypot(m.x - north, m.y - east) for m in self.poses_since(since_ms))

    def texts(self) -> list[str]:
        return [m.text for m in self.seen["STATUSTEXT"]]

    def reached(self) -> list[int]:
        return [m.seq for m in self.seen["MISSION_ITEM_REACHED"]]

    def mode(self) -> int:
        hb = [m for m in self.seen["HEARTBEAT"] if m.get_srcComponent() == 1]
        return hb[-1].custom_mode

    # --- commands -----------------------------------------------------------------------
    def command(self, cmd: int, *params: float):
        return self.sim.command(cmd, *params).result

    def command_int(self, cmd: int, frame: int, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0, y=0, z=0.0):
        self.mav.command_int_send(1, 1, frame, cmd, 0, 0, p1, p2, p3, p4, x, y, z)
        return self.sim.wait("COMMAND_ACK", lambda m: m.command == cmd).result

    def set_mode(self, number: int) -> int:
        return self.command(d.MAV_CMD_DO_SET_MODE, d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number)

    def arm(self) -> int:
        return self.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def param(self, name: str, value: float):
        self.mav.param_set_send(1, 1, name.encode(), value, d.MAV_PARAM_TYPE_REAL32)
        self.sim.wait("PARAM_VALUE", lambda m: m.param_id == name and abs(m.param_value - value) < 1e-6)

    def upload(self, points: list[tuple[float, float]], home_item: bool = True,
               command: int = d.MAV_CMD_NAV_WAYPOINT, mavsdk_current: bool = False) -> int:
        """Upload waypoints (local north, east). `home_item`: item 0 is a placeholder for home, as
        QGroundControl and MAVProxy send to ArduPilot; without it item 0 is the first waypoint, as
        MAVSDK's Mission plugin sends (with current = 1 on it)."""
        items = ([(0.0, 0.0, d.MAV_CMD_NAV_WAYPOINT)] if home_item else []) + [(n, e, command) for n, e in points]
        self.mav.mission_count_send(1, 1, len(items), 0)
        while True:
            m = self.sim.wait(["MISSION_REQUEST_INT", "MISSION_ACK"])
            if m.get_type() == "MISSION_ACK":
                return m.type
            n, e, cmd = items[m.seq]
            lat, lon = latlon_e7(n, e)
            current = int(mavsdk_current and m.seq == 0)
            # MAVSDK's waypoint: param1 hold 0.5 s (not fly-through), param2 acceptance 1 m, yaw NaN
            p1, p2, p4 = (0.5, 1.0, float("nan")) if mavsdk_current else (0.0, 0.0, 0.0)
            self.mav.mission_item_int_send(1, 1, m.seq, d.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, current, 1,
                                           p1, p2, 0, p4, lat, lon, 0.0, 0)

    def download(self) -> list:
        self.mav.mission_request_list_send(1, 1, 0)
        count = self.sim.wait("MISSION_COUNT", lambda m: m.mission_type == 0).count
        out = []
        for seq in range(count):
            self.mav.mission_request_int_send(1, 1, seq, 0)
            out.append(self.sim.wait("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s))
        self.mav.mission_ack_send(1, 1, d.MAV_MISSION_ACCEPTED, 0)
        return out

    def mission_current(self):
        return self.seen["MISSION_CURRENT"][-1] if self.seen["MISSION_CURRENT"] else None


def mavsdk_is_mission_finished(gcs: Gcs, uploaded: int) -> bool:
    """MAVSDK's MissionImpl::is_mission_finished (mission_impl.cpp), as it decides from the last
    MISSION_CURRENT and MISSION_ITEM_REACHED it saw, for a mission of `uploaded` items."""
    cur = gcs.mission_current()
    reached = gcs.reached()
    if cur is None or not reached or uploaded == 0:
        return False
    if cur.mission_state == d.MISSION_STATE_UNKNOWN:
        return reached[-1] + 1 >= uploaded
    return cur.mission_state == d.MISSION_STATE_COMPLETE
