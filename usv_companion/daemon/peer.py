"""Which address of a listening UDP link is the vehicle.

Sans I/O. A listening UDP socket hears anyone who can reach it; `PeerLock` decides, per
datagram, whether it is parsed at all (`screen`) and, per message, whether it is delivered
(`accept`). The first address that sends a message of the target system becomes the peer;
after that, datagrams from any other address are dropped unparsed (share the vehicle with a
GCS through mavlink-router). Links that are not listening UDP (TCP, serial, udpout) have one
peer by construction: everything passes.
"""

from __future__ import annotations

from typing import Optional


class PeerLock:
    def __init__(self, target_system: int, listening: bool):
        self.target_system = target_system
        self.listening = listening
        self.peer: Optional[tuple] = None
        self.locks = 0

    def screen(self, addr: Optional[tuple], wall: float = 0.0) -> bool:
        """True when a datagram from `addr` is to be parsed."""
        return not self.listening or self.peer is None or addr == self.peer

    def accept(self, msg, addr: Optional[tuple], wall: float = 0.0) -> bool:
        """True when a parsed message is to be delivered; may lock the peer. After `accept`
        returns, `peer` is where replies go."""
        if not self.listening:
            return True
        if self.peer is None and msg.get_type() != "BAD_DATA" and msg.get_srcSystem() == self.target_system:
            self.peer = addr
            self.locks += 1
        return self.peer is None or addr == self.peer

    def reset(self) -> None:
        self.peer = None
