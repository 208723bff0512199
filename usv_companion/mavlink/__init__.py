"""MAVLink helpers shared by the SITL and the companion daemon.

    from usv_companion.mavlink import dialect            # the project dialect (usv.xml), MAVLink 2
    from usv_companion.mavlink.transport import open_link  # the project's own links (daemon, SITL)

`dialect` is pymavlink's generated module of `usv.xml` (common.xml plus the USV_* messages);
it speaks MAVLink 2 by itself. Importing this package changes nothing in pymavlink: `connect()`
gives a `mavutil` connection with the project dialect for tools and tests that want pymavlink's
client API (recv_match, message hooks, ...), and patches nothing globally.
"""

from __future__ import annotations

import binascii
import os
import struct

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


_HEADER_V2 = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_generated_pack = dialect.MAVLink_message._pack


def _pack_v2(self, mav, crc_extra: int, payload: bytes, force_mavlink1: bool = False) -> bytes:
    """`MAVLink_message._pack` for MAVLink 2 with the same frame and the same attributes set
    (`_payload`, `_header`, `_msgbuf`, `_crc`), without its per-byte Python loops: trailing
    zeros stripped by `rstrip`, the header packed by one precompiled struct, the CRC by
    `binascii.crc_hqx` in one pass (the SITL packs hundreds of frames per simulated second)."""
    if force_mavlink1 or dialect.WIRE_PROTOCOL_VERSION != "2.0":
        return _generated_pack(self, mav, crc_extra, payload, force_mavlink1)
    body = payload.rstrip(b"\0") or payload[:1]
    self._payload = body
    signed = mav.signing.sign_outgoing
    msg_id = self._header.msgId
    self._header = h = dialect.MAVLink_header(msg_id, 1 if signed else 0, 0, len(body), mav.seq,
                                              mav.srcSystem, mav.srcComponent)
    head = _HEADER_V2.pack(253, h.mlen, h.incompat_flags, 0, h.seq, h.srcSystem, h.srcComponent,
                           msg_id & 0xFFFF, msg_id >> 16)
    rev = _X25CrcC._REV8
    crc = binascii.crc_hqx((head[1:] + body + bytes((crc_extra,))).translate(rev), 0xFFFF)
    crc = (rev[crc & 0xFF] << 8) | rev[crc >> 8]
    self._crc = crc
    self._msgbuf = bytearray(head + body + _CRC.pack(crc))
    if signed:
        self.sign_packet(mav)
    return bytes(self._msgbuf)


dialect.MAVLink_message._pack = _pack_v2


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
