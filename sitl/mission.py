"""Missions: the MAVLink mission protocol (missions, fences, rally points) and the execution state
ArduPilot's AP_Mission keeps for the mission.

Item 0 of Rover's mission is home: a download returns the current home there, and an uploaded
item 0 is acknowledged but discarded. MAVSDK's Mission plugin sends its first waypoint as item 0
(to ArduPilot too), so on a real Rover that waypoint is lost; with the vehicle parameter
SIM_MIS_ITEM0 = 1 (read when an upload starts) the SITL keeps an uploaded item 0 as the first
mission item instead, the convention of PX4 and of that plugin, and reports sequence numbers
and totals in it.

Execution follows AP_Mission: a state (stopped, running, complete), the current navigation
command and the rules of `start`, `resume`, `set_current` and `advance`. Do-commands between
navigation commands are handed to the caller once (DO_CHANGE_SPEED); what a navigation command
does is the AUTO mode's business (`sitl/navigation.py`).

Sans-I/O: protocol handlers return the replies to send to the peer that spoke.
"""

from __future__ import annotations

from typing import Callable, Optional

from usv_companion.mavlink import dialect as d

STOPPED, RUNNING, COMPLETE = "stopped", "running", "complete"
MAX_ITEMS = 1000
ITEM0_IS_HOME, ITEM0_IS_FIRST = 0, 1


def is_nav_command(command: int) -> bool:
    """AP_Mission's split of commands into navigation commands and do/condition commands."""
    return command <= d.MAV_CMD_NAV_LAST or command in (d.MAV_CMD_NAV_SET_YAW_SPEED,
                                                         d.MAV_CMD_NAV_SCRIPT_TIME)


def _item(frame: int, command: int, autocontinue: int, params, x: int, y: int, z: float) -> dict:
    return {"frame": frame, "command": command, "autocontinue": autocontinue, "params": tuple(params),
            "x": x, "y": y, "z": float(z)}


class MissionStore:
    """Mission, fence and rally items; the mission's execution state.

    `home()` gives home as (lat degE7, lon degE7, alt m); `item0_mode()` the SIM_MIS_ITEM0 value.
    """

    def __init__(self, home: Callable[[], tuple[int, int, float]] = lambda: (0, 0, 0.0),
                 item0_mode: Callable[[], int] = lambda: ITEM0_IS_HOME):
        self.home = home
        self.item0_mode = item0_mode
        self._items: dict[int, list] = {0: [], 1: [], 2: []}
        self.home_at_0 = True                   # convention of the stored mission
        self._upload: dict[int, dict] = {}      # mission_type -> {"count", "next", "items", "peer", "home_at_0"}
        self.state = STOPPED
        self.nav_index: Optional[int] = None    # AP_Mission's _nav_cmd.index (None: none)
        self.nav_loaded = False
        self.version = 0                        # incremented by every upload and clear
        self.notes: list[str] = []              # SITL remarks for the operator (STATUSTEXT)

    # --- contents -----------------------------------------------------------------------
    @property
    def first(self) -> int:
        """Index of the first real mission item (1 when item 0 is home)."""
        return 1 if self.home_at_0 else 0

    def num_commands(self) -> int:
        """Items on the wire, home included where it is item 0."""
        return len(self._items[0]) + self.first

    def total(self) -> int:
        """MISSION_CURRENT.total: the mission items without home."""
        return len(self._items[0])

    def present(self) -> bool:
        return bool(self._items[0])

    def get(self, seq: int) -> Optional[dict]:
        """Mission item `seq` as on the wire (item 0 is the current home in Rover's convention)."""
        if self.home_at_0 and seq == 0:
            lat, lon, alt = self.home()
            return _item(d.MAV_FRAME_GLOBAL, d.MAV_CMD_NAV_WAYPOINT, 1, (0, 0, 0, 0), lat, lon, alt)
        i = seq - self.first
        items = self._items[0]
        return items[i] if 0 <= i < len(items) else None

    def items(self, mission_type: int) -> list:
        """The stored items of a type (for the mission: without Rover's home item)."""
        return list(self._items.get(mission_type, []))

    def _count(self, mt: int) -> int:
        return self.num_commands() if mt == 0 else len(self._items[mt])

    def _wire_item(self, mt: int, seq: int) -> Optional[dict]:
        if mt == 0:
            return self.get(seq)
        items = self._items[mt]
        return items[seq] if 0 <= seq < len(items) else None

    # --- protocol -----------------------------------------------------------------------
    def _valid_type(self, mt: int) -> bool:
        return mt in self._items

    def request_list(self, peer: tuple[int, int], mt: int) -> list:
        if not self._valid_type(mt):
            return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_UNSUPPORTED, mt)]
        return [d.MAVLink_mission_count_message(peer[0], peer[1], self._count(mt), mt)]

    def request_item(self, peer: tuple[int, int], seq: int, mt: int, as_int: bool = True) -> list:
        """MISSION_ITEM_INT for MISSION_REQUEST_INT; MISSION_ITEM (degrees as floats) for the
        deprecated MISSION_REQUEST, as ArduPilot answers it."""
        it = self._wire_item(mt, seq) if self._valid_type(mt) else None
        if it is None:
            return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_INVALID_SEQUENCE, mt)]
        current = int(mt == 0 and self.nav_index is not None and seq == self.nav_index)
        if as_int:
            return [d.MAVLink_mission_item_int_message(peer[0], peer[1], seq, it["frame"], it["command"],
                                                       current, it["autocontinue"], *it["params"],
                                                       it["x"], it["y"], it["z"], mt)]
        scale = 1e4 if it["frame"] in (d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_LOCAL_ENU) else 1e7
        return [d.MAVLink_mission_item_message(peer[0], peer[1], seq, it["frame"], it["command"], current,
                                               it["autocontinue"], *it["params"], it["x"] / scale,
                                               it["y"] / scale, it["z"], mt)]

    def start_upload(self, peer: tuple[int, int], count: int, mt: int) -> list:
        if not self._valid_type(mt):
            return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_UNSUPPORTED, mt)]
        if count > MAX_ITEMS:
            return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_NO_SPACE, mt)]
        if count == 0:
            self._upload.pop(mt, None)
            return self.clear(peer, mt)
        home_at_0 = mt != 0 or int(self.item0_mode()) != ITEM0_IS_FIRST
        self._upload[mt] = {"count": count, "next": 0, "items": [], "peer": peer, "home_at_0": home_at_0}
        return [d.MAVLink_mission_request_int_message(peer[0], peer[1], 0, mt)]

    def item(self, peer: tuple[int, int], msg, is_int: bool) -> list:
        mt = getattr(msg, "mission_type", 0)
        up = self._upload.get(mt)
        if up is None:
            return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_DENIED, mt)]
        if msg.seq != up["next"]:
            # resend the request for the one we need (the peer's item was a duplicate or early)
            return [d.MAVLink_mission_request_int_message(peer[0], peer[1], up["next"], mt)]
        x, y = (msg.x, msg.y) if is_int else (int(round(msg.x * 1e7)), int(round(msg.y * 1e7)))
        if not is_int and msg.frame in (d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_LOCAL_ENU):
            x, y = int(round(msg.x * 1e4)), int(round(msg.y * 1e4))
        up["items"].append(_item(msg.frame, msg.command, msg.autocontinue,
                                 (msg.param1, msg.param2, msg.param3, msg.param4), x, y, msg.z))
        up["next"] += 1
        if up["next"] < up["count"]:
            return [d.MAVLink_mission_request_int_message(peer[0], peer[1], up["next"], mt)]
        del self._upload[mt]
        if mt == 0:
            self._store_mission(up["items"], up["home_at_0"])
        else:
            self._items[mt] = up["items"]
        return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_ACCEPTED, mt)]

    def _store_mission(self, items: list, home_at_0: bool):
        if home_at_0:
            dropped = items[0]
            items = items[1:]                     # Rover: item 0 is home, whatever was sent
            if is_nav_command(dropped["command"]) and (dropped["x"], dropped["y"]) != (0, 0):
                self.notes.append("SITL: item 0 is home; uploaded item 0 dropped (SIM_MIS_ITEM0)")
        self._items[0] = items
        self.home_at_0 = home_at_0
        self.version += 1
        if self.nav_index is not None and self.nav_index >= self.num_commands():
            self.nav_index, self.nav_loaded = None, False
        if self.state == RUNNING and not self.present():
            self.state = STOPPED

    def clear(self, peer: tuple[int, int], mt: int) -> list:
        if mt == d.MAV_MISSION_TYPE_ALL:
            types = list(self._items)
        elif self._valid_type(mt):
            types = [mt]
        else:
            return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_UNSUPPORTED, mt)]
        for k in types:
            self._items[k] = []
        if 0 in types:
            self.nav_index, self.nav_loaded, self.state = None, False, STOPPED
            self.version += 1
        return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_ACCEPTED, mt)]

    # --- execution (AP_Mission) ---------------------------------------------------------
    def mavlink_state(self) -> int:
        """MISSION_CURRENT.mission_state."""
        if not self.present():
            return d.MISSION_STATE_NO_MISSION
        return {STOPPED: d.MISSION_STATE_NOT_STARTED, RUNNING: d.MISSION_STATE_ACTIVE,
                COMPLETE: d.MISSION_STATE_COMPLETE}[self.state]

    def current_seq(self) -> int:
        """MISSION_CURRENT.seq: the current navigation command (0 when there is none)."""
        return 0 if self.nav_index is None else self.nav_index

    def nav_item(self) -> Optional[dict]:
        """The navigation command being run, while running."""
        if self.state != RUNNING or not self.nav_loaded or self.nav_index is None:
            return None
        return self.get(self.nav_index)

    def start(self) -> list:
        self.state = RUNNING
        self.nav_index, self.nav_loaded = None, False
        return self.advance()

    def stop(self):
        if self.state == RUNNING:
            self.state = STOPPED

    def resume(self) -> list:
        if self.state == COMPLETE or self.nav_index is None or self.get(self.nav_index) is None:
            return self.start()
        self.state = RUNNING
        return self._load_from(self.nav_index)      # restart the current navigation command

    def start_or_resume(self, restart: bool) -> list:
        return self.start() if restart else self.resume()

    def set_current(self, seq: int) -> tuple[bool, list]:
        """AP_Mission::set_current_cmd: (done, do-commands met on the way)."""
        if seq >= self.num_commands() or not self.present():
            return False, []
        if seq < self.first or self.state == COMPLETE:
            seq = max(seq, self.first)
        if self.state != RUNNING:
            i = seq
            while True:
                it = self.get(i)
                if it is None:
                    self.nav_index, self.nav_loaded = None, False
                    return False, []
                if is_nav_command(it["command"]):
                    break
                i += 1
            self.nav_index, self.nav_loaded, self.state = i, True, STOPPED
            return True, []
        self.nav_loaded = False
        dos = self._load_from(seq)
        return self.state == RUNNING, dos

    def nav_done(self):
        """The current navigation command completed (its verify returned true)."""
        self.nav_loaded = False

    def advance(self) -> list:
        """Load the next navigation command after the current one; completes the mission at the
        end. Returns the do-commands passed on the way (to be run once)."""
        if self.state != RUNNING or self.nav_loaded:
            return []
        start = self.first if self.nav_index is None else self.nav_index + 1
        return self._load_from(start)

    def _load_from(self, seq: int) -> list:
        dos = []
        i = seq
        while True:
            it = self.get(i)
            if it is None:
                self.state = COMPLETE                 # nav_index stays: MISSION_CURRENT keeps it
                self.nav_loaded = False
                return dos
            if is_nav_command(it["command"]):
                self.nav_index, self.nav_loaded = i, True
                return dos
            dos.append(it)
            i += 1
