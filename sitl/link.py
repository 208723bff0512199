"""MAVLink endpoints of the SITL, on the project's transport (`usv_companion.mavlink.transport`).

Device strings (each `--out`):
  udp:HOST:PORT / udpout:HOST:PORT   send to HOST:PORT from an ephemeral port (ArduPilot/MAVProxy
                                     `--out` style); replies from the peer are read.
  udpin:HOST:PORT                    listen; send to whoever spoke last.
  tcpin:HOST:PORT                    TCP server, one client at a time (a new one replaces it).
  tcp:HOST:PORT                      TCP client.
  /dev/ttyX[:BAUD] | serial:/dev/ttyX[:BAUD]   serial device, raw 8N1 (default 57600 baud).

An `Endpoint` owns one link (transport, parser, packer, signing), its stream schedule and the
link impairments of the fault model.
"""

from __future__ import annotations

from typing import Optional

from usv_companion.mavlink import transport as tp
from usv_companion.mavlink.transport import LinkError, Transport

from .faults import Impairment
from .streams import StreamSchedule

__all__ = ["Endpoint", "LinkError", "Transport", "open_transport"]

SYSID, COMPID = 1, 1


def open_transport(device: str) -> Transport:
    """A transport for a device string (see the module docstring): `udp:` sends."""
    return tp.open_transport(device, udp="udpout", follow_sender=True)


class Endpoint:
    """One MAVLink link: parse what arrives, pack and (impaired) send what goes out."""

    def __init__(self, device: str, transport: Transport, schedule: StreamSchedule,
                 out_impair: Impairment, in_impair: Impairment, signing_key: Optional[bytes] = None,
                 link_id: int = 0):
        self.device, self.transport, self.schedule = device, transport, schedule
        self.out_impair, self.in_impair = out_impair, in_impair
        signing = tp.Signing(signing_key, link_id) if signing_key is not None else None
        self.link = tp.MavlinkLink(transport, SYSID, COMPID, signing, device)

    @property
    def bytes_in(self) -> int:
        return self.link.bytes_in

    @property
    def bytes_out(self) -> int:
        return self.link.bytes_out

    @property
    def packets_out(self) -> int:
        return self.link.packets_out

    def receive(self) -> list:
        """Messages (including BAD_DATA for what did not parse) from what has arrived."""
        return [r.msg for r in self.link.receive()]

    def send(self, msg, now_us: int) -> None:
        buf = self.link.pack(msg)
        if self.out_impair.active:
            self.out_impair.offer(buf, now_us)
        else:
            self.link.write(buf)

    def flush(self, now_us: int) -> None:
        """Deliver packets whose (simulated) latency has passed."""
        for buf in self.out_impair.due(now_us):
            self.link.write(buf)

    def close(self):
        self.link.close()
