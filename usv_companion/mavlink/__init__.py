"""MAVLink helpers shared by the SITL and the companion daemon.

    from usv_companion.mavlink import dialect            # the project dialect (usv.xml), MAVLink 2
    from usv_companion.mavlink.transport import open_link  # the project's own links (daemon, SITL)

`dialect` is pymavlink's generated module of `usv.xml` (common.xml plus the USV_* messages);
it speaks MAVLink 2 by itself. Importing this package changes nothing in pymavlink: `connect()`
gives a `mavutil` connection with the project dialect for tools and tests that want pymavlink's
client API (recv_match, message hooks, ...), and patches nothing globally.
"""

from __future__ import annotations

import os

from . import usv as dialect
from .transport import load_signing_key, signing_key

#: pymavlink version the committed module `usv.py` was generated with.
GENERATED_WITH_PYMAVLINK = "2.4.50"


class _X25CrcC:
    """CRC-16/MCRF4XX via binascii.crc_hqx (C): the reflected CRC of bit-reversed bytes.

    Used by the dialect module when the optional `fastcrc` package is absent; the generated
    pure-Python fallback costs tens of microseconds per message.
    """

    _REV8 = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))

    def __init__(self, buf=None):
        self.crc = 0xFFFF
        if buf is not None:
            self.accumulate(buf)

    @classmethod
    def _rev16(cls, x: int) -> int:
        r = cls._REV8
        return (r[x & 0xFF] << 8) | r[x >> 8]

    def accumulate(self, buf) -> None:
        import binascii
        if isinstance(buf, str):
            buf = buf.encode()
        data = bytes(buf).translate(self._REV8)
        self.crc = self._rev16(binascii.crc_hqx(data, self._rev16(self.crc)))


if getattr(dialect, "mcrf4xx", None) is None:
    dialect.x25crc = _X25CrcC


def connect(device: str, source_system: int = 255, source_component: int = 190, **kwargs):
    """A pymavlink `mavutil.mavlink_connection` whose parser and packer is the project dialect.

    For clients (tests, tools): the daemon and the SITL use `transport.open_link`. pymavlink's
    mavutil picks MAVLink 1 unless MAVLINK20 is set when it is first imported, so this sets it
    (if unset) before that import; only this connection's `mav` is replaced, nothing global.
    """
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(device, source_system=source_system,
                                      source_component=source_component, **kwargs)
    conn.mav = dialect.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
    conn.mav.robust_parsing = bool(kwargs.get("robust_parsing", False))
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    return conn


def __getattr__(name: str):
    """`usv_companion.mavlink.mavutil`: pymavlink's mavutil, imported on first use (MAVLink 2 by
    default), unchanged."""
    if name == "mavutil":
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil
        return mavutil
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["dialect", "connect", "signing_key", "load_signing_key", "GENERATED_WITH_PYMAVLINK"]
