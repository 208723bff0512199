"""MAVLink helpers shared by the SITL and the companion daemon.

Importing this package sets ``MAVLINK20=1`` (before pymavlink.mavutil is first imported, so
pymavlink speaks MAVLink 2: ODOMETRY, AIS_VESSEL and signing need it) and installs the project
dialect (`usv.xml`: common.xml plus the USV_* messages) as mavutil's message set.

    from usv_companion.mavlink import mavutil, dialect, connect
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402

from . import usv as dialect  # noqa: E402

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


def install_dialect() -> None:
    """Make mavutil build every new connection with the project dialect (a superset of common)."""
    mavutil.mavlink = dialect


install_dialect()


def connect(device: str, source_system: int = 255, source_component: int = 190, **kwargs):
    """`mavutil.mavlink_connection` speaking MAVLink 2 with the project dialect."""
    install_dialect()
    conn = mavutil.mavlink_connection(device, source_system=source_system,
                                      source_component=source_component, **kwargs)
    if not isinstance(conn.mav, dialect.MAVLink):
        conn.mav = dialect.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    return conn


def signing_key(text: str) -> bytes:
    """A 32-byte MAVLink 2 signing key from 64 hex digits, or else sha256 of a passphrase."""
    import hashlib

    s = text.strip()
    if len(s) == 64:
        try:
            return bytes.fromhex(s)
        except ValueError:
            pass
    return hashlib.sha256(s.encode()).digest()


__all__ = ["mavutil", "dialect", "connect", "install_dialect", "signing_key", "GENERATED_WITH_PYMAVLINK"]
