"""The minimal MAVLink mission protocol: download (REQUEST_LIST -> COUNT -> REQUEST_INT -> ITEM_INT
-> ACK) and upload (COUNT -> REQUEST_INT ... -> ACK) for missions, fences and rally points.

Sans-I/O: each handler returns the replies to send to the peer that spoke.
"""

from __future__ import annotations

from usv_companion.mavlink import dialect as d


class MissionStore:
    def __init__(self):
        self._items: dict[int, list] = {0: [], 1: [], 2: []}
        self._upload: dict[int, dict] = {}      # mission_type -> {"count", "next", "items", "peer"}
        self.current = 0

    def items(self, mission_type: int) -> list:
        return self._items.get(mission_type, [])

    def _valid_type(self, mt: int) -> bool:
        return mt in self._items

    def request_list(self, peer: tuple[int, int], mt: int) -> list:
        if not self._valid_type(mt):
            return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_UNSUPPORTED, mt)]
        return [d.MAVLink_mission_count_message(peer[0], peer[1], len(self._items[mt]), mt)]

    def request_item(self, peer: tuple[int, int], seq: int, mt: int) -> list:
        items = self.items(mt)
        if not 0 <= seq < len(items):
            return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_INVALID_SEQUENCE, mt)]
        it = items[seq]
        return [d.MAVLink_mission_item_int_message(peer[0], peer[1], seq, it["frame"], it["command"],
                                                   int(seq == self.current), it["autocontinue"],
                                                   *it["params"], it["x"], it["y"], it["z"], mt)]

    def start_upload(self, peer: tuple[int, int], count: int, mt: int) -> list:
        if not self._valid_type(mt):
            return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_UNSUPPORTED, mt)]
        if count > 1000:
            return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_NO_SPACE, mt)]
        if count == 0:
            self._items[mt] = []
            self._upload.pop(mt, None)
            return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_ACCEPTED, mt)]
        self._upload[mt] = {"count": count, "next": 0, "items": [], "peer": peer}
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
        up["items"].append({"frame": msg.frame, "command": msg.command, "autocontinue": msg.autocontinue,
                            "params": (msg.param1, msg.param2, msg.param3, msg.param4),
                            "x": x, "y": y, "z": float(msg.z)})
        up["next"] += 1
        if up["next"] < up["count"]:
            return [d.MAVLink_mission_request_int_message(peer[0], peer[1], up["next"], mt)]
        self._items[mt] = up["items"]
        del self._upload[mt]
        if mt == 0:
            self.current = 0
        return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_ACCEPTED, mt)]

    def clear(self, peer: tuple[int, int], mt: int) -> list:
        if mt == d.MAV_MISSION_TYPE_ALL:
            for k in self._items:
                self._items[k] = []
        elif self._valid_type(mt):
            self._items[mt] = []
        else:
            return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_UNSUPPORTED, mt)]
        self.current = 0
        return [d.MAVLink_mission_ack_message(peer[0], peer[1], d.MAV_MISSION_ACCEPTED, mt)]

    def waypoints(self) -> list[dict]:
        """NAV_WAYPOINT items after item 0, which is home (ArduPilot's convention)."""
        return [it for it in self._items[0][1:] if it["command"] == d.MAV_CMD_NAV_WAYPOINT]
