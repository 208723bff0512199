"""Per-link stream schedule on simulated time: which message ids are due at an instant.

Intervals are integer microseconds (-1 off). SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM
change one link's schedule only, as ArduPilot keeps stream rates per channel.
"""

from __future__ import annotations

from usv_companion.mavlink import dialect as d

# REQUEST_DATA_STREAM groups (ArduPilot's assignment of messages to streams, in outline).
DATA_STREAMS = {
    d.MAV_DATA_STREAM_EXTENDED_STATUS: (d.MAVLINK_MSG_ID_SYS_STATUS, d.MAVLINK_MSG_ID_GPS_RAW_INT,
                                        d.MAVLINK_MSG_ID_MISSION_CURRENT),
    d.MAV_DATA_STREAM_RC_CHANNELS: (d.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, d.MAVLINK_MSG_ID_RC_CHANNELS),
    d.MAV_DATA_STREAM_POSITION: (d.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, d.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    d.MAV_DATA_STREAM_EXTRA1: (d.MAVLINK_MSG_ID_ATTITUDE,),
    d.MAV_DATA_STREAM_EXTRA2: (d.MAVLINK_MSG_ID_VFR_HUD,),
    d.MAV_DATA_STREAM_EXTRA3: (d.MAVLINK_MSG_ID_SYSTEM_TIME,),
}


def hz_to_interval_us(hz: float) -> int:
    return -1 if hz <= 0 else max(int(round(1e6 / hz)), 1)


class StreamSchedule:
    def __init__(self, default_hz: dict[int, float], now_us: int = 0):
        self.default_us = {mid: hz_to_interval_us(hz) for mid, hz in default_hz.items()}
        self.interval_us = dict(self.default_us)
        self.next_us = {mid: now_us for mid in self.interval_us}

    def streamable(self, msg_id: int) -> bool:
        return msg_id in self.interval_us

    def set_interval(self, msg_id: int, interval_us: int, now_us: int) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics: -1 off, 0 default, else microseconds."""
        if msg_id not in self.interval_us:
            return False
        if interval_us == 0:
            interval_us = self.default_us[msg_id]
        elif interval_us < 0:
            interval_us = -1
        self.interval_us[msg_id] = int(interval_us)
        self.next_us[msg_id] = now_us
        return True

    def set_group(self, stream_id: int, hz: float, now_us: int):
        ids = [m for group in DATA_STREAMS.values() for m in group] if stream_id == d.MAV_DATA_STREAM_ALL \
            else DATA_STREAMS.get(stream_id, ())
        for mid in ids:
            self.set_interval(mid, hz_to_interval_us(hz), now_us)

    def due(self, now_us: int) -> list[int]:
        """Message ids due at now_us (each advanced to its next slot)."""
        out = []
        for mid, iv in self.interval_us.items():
            if iv > 0 and now_us >= self.next_us[mid]:
                out.append(mid)
                nxt = self.next_us[mid] + iv
                self.next_us[mid] = nxt if nxt > now_us else now_us + iv
        return out
