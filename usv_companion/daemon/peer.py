"""Which address of a listening UDP link is the vehicle.

Sans I/O. A listening UDP socket hears anyone who can reach it; `PeerLock` decides, per
datagram, whether it is parsed at all (`screen`) and, per message, whether it is delivered
(`accept`). The lock goes to an address that sends a vehicle HEARTBEAT (not a ground station's
or an onboard computer's) from the configured system and autopilot component; datagrams from
other addresses are then dropped unparsed (share the vehicle with a GCS through mavlink-router).
When the locked address has sent nothing from the autopilot for `relock_after_s` (the vehicle
restarted and speaks from a new port, or a stranger's one heartbeat won the race before the
vehicle spoke), other addresses are heard again and the next vehicle heartbeat re-locks.

On an unsigned link anyone who can reach the port can still pose as the vehicle while it is
silent, or keep a lock it won by sending heartbeats: sign the link (link.signing_key_*) to make
the vehicle's identity a cryptographic one. Links that are not listening UDP (TCP, serial,
udpout) have one peer by construction: everything passes.
"""

from __future__ import annotations

from collections import Counter
from typing import Optional

from ..mavlink import dialect as d

#: HEARTBEAT types that are not a vehicle's autopilot
NOT_A_VEHICLE = (d.MAV_TYPE_GCS, d.MAV_TYPE_ONBOARD_CONTROLLER, d.MAV_TYPE_GIMBAL, d.MAV_TYPE_ADSB,
                 d.MAV_TYPE_CAMERA, d.MAV_TYPE_CHARGING_STATION, d.MAV_TYPE_FLARM, d.MAV_TYPE_SERVO,
                 d.MAV_TYPE_ODID, d.MAV_TYPE_GENERIC, d.MAV_TYPE_BATTERY, d.MAV_TYPE_LOG,
                 d.MAV_TYPE_OSD, d.MAV_TYPE_IMU, d.MAV_TYPE_GPS, d.MAV_TYPE_WINCH)


class PeerLock:
    def __init__(self, target_system: int, target_component: int, listening: bool,
                 relock_after_s: float = 1.0):
        self.target_system, self.target_component = target_system, target_component
        self.listening, self.relock_after_s = listening, relock_after_s
        self.peer: Optional[tuple] = None
        self.peer_seen = -float("inf")           # wall time of the peer's last autopilot frame
        self.locks = self.relocks = 0
        self.counters: Counter = Counter()

    def _from_autopilot(self, msg) -> bool:
        return msg.get_type() != "BAD_DATA" and msg.get_srcSystem() == self.target_system and \
            self.target_component in (0, msg.get_srcComponent())

    def is_vehicle_heartbeat(self, msg) -> bool:
        return self._from_autopilot(msg) and msg.get_type() == "HEARTBEAT" and \
            msg.type not in NOT_A_VEHICLE and msg.autopilot != d.MAV_AUTOPILOT_INVALID

    def peer_silent(self, wall: float) -> bool:
        return wall - self.peer_seen > self.relock_after_s

    def screen(self, addr: Optional[tuple], wall: float) -> bool:
        """True when a datagram from `addr` is to be parsed."""
        return not self.listening or self.peer is None or addr == self.peer or self.peer_silent(wall)

    def accept(self, msg, addr: Optional[tuple], wall: float) -> bool:
        """True when a parsed message is to be delivered; may (re)lock the peer. After `accept`
        returns, `peer` is where replies go."""
        if not self.listening:
            return True
        if self.peer is not None and addr == self.peer:
            if self._from_autopilot(msg):
                self.peer_seen = wall
            return True
        if self.is_vehicle_heartbeat(msg) and (self.peer is None or self.peer_silent(wall)):
            if self.peer is not None:
                self.relocks += 1
            self.peer, self.peer_seen = addr, wall
            self.locks += 1
            return True
        self.counters["before_lock" if self.peer is None else "foreign_parsed"] += 1
        return False

    def reset(self) -> None:
        self.peer, self.peer_seen = None, -float("inf")
