"""The project's MAVLink transport: one socket (or serial port) and one pymavlink parser per link.

Both the companion daemon (`usv_companion/daemon/runner.py`) and the SITL (`sitl/link.py`) talk
through it. It uses only pymavlink's public API: a `MAVLink` object to parse (`parse_buffer`,
`buf_len`), one `MAVLink` object per source system to pack (`send` into a byte sink), and the
message objects' accessors. It never touches pymavlink's parser state, never patches `mavutil`.

Device strings:

    udpin:HOST:PORT        listen on HOST:PORT
    udpout:HOST:PORT       send to HOST:PORT from an ephemeral port; read the replies
    udp:HOST:PORT          `udpin` or `udpout`, as the caller says (`udp=`): pymavlink and
                           MAVProxy's `--master udp:` listen, ArduPilot's and MAVProxy's
                           `--out udp:` send
    tcp:HOST:PORT          TCP client
    tcpin:HOST:PORT        TCP server, one client at a time (a new one replaces it)
    /dev/ttyX[:BAUD] | /dev/ttyX,BAUD | serial:/dev/ttyX[:BAUD]   raw 8N1, default 57600 baud

A MAVLink frame never spans UDP datagrams, so each datagram is parsed on its own: a frame cut
short at the end of one is reported as BAD_DATA and cannot swallow the start of the next.
Byte streams (TCP, serial) are parsed continuously.

MAVLink 2 signing (`Signing`) is checked here, before a frame reaches the parser and before any
signing state changes: pymavlink's generated `MAVLink.check_signature` stores a stream's new
timestamp *before* it compares the signature, so one forged frame with a future timestamp makes
every genuine frame after it look replayed. Here the signature is verified first.
"""

from __future__ import annotations

import errno
import hashlib
import hmac
import logging
import os
import socket
import struct
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Optional

from . import usv as d

log = logging.getLogger(__name__)

#: Linux SO_TIMESTAMPNS / SCM_TIMESTAMPNS (asm-generic; x86 and ARM): kernel receive times.
_SO_TIMESTAMPNS = 35
_TIMESPEC = struct.Struct("@ll")
_ANCILLARY = socket.CMSG_SPACE(_TIMESPEC.size) if hasattr(socket, "CMSG_SPACE") else 0
MAX_DATAGRAM = 65535
DEFAULT_BAUD = 57600

#: MAVLink 2 signing: 10 µs units since 2015-01-01 (the signing epoch); a new stream may start
#: at most one minute behind our own timestamp (as the MAVLink specification says).
SIGNING_EPOCH_UNIX_S = 1420070400
SIGNING_TICKS_PER_S = 100_000
NEW_STREAM_SLACK_TICKS = 60 * SIGNING_TICKS_PER_S
SIGNATURE_BLOCK_LEN = 13        # link id (1), timestamp (6), signature (6)
V2_MARKER, V1_MARKER = 0xFD, 0xFE
IFLAG_SIGNED = 0x01
#: frame bytes besides the payload: header and CRC (MAVLink 2: plus 13 when signed)
FRAME_V2_OVERHEAD, FRAME_V1_OVERHEAD = 12, 8


class LinkError(ValueError):
    """A device string that cannot be opened (bad syntax, port in use, no such device, ...)."""


class LinkClosed(ConnectionError):
    """The peer of a TCP link went away, or a serial device disappeared."""


class SigningKeyError(ValueError):
    """A signing key file that cannot be read or is empty."""


# --- small shared helpers ------------------------------------------------------------------------
def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port that was free a moment ago (for tests, the demo and scripts)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port that was free a moment ago (for tests and scripts)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def signing_key(text: str) -> bytes:
    """A 32-byte MAVLink 2 signing key from 64 hex digits, or else sha256 of a passphrase."""
    s = text.strip()
    if len(s) == 64:
        try:
            return bytes.fromhex(s)
        except ValueError:
            pass
    return hashlib.sha256(s.encode()).digest()


def load_signing_key(path: Optional[str] = None, env: Optional[str] = None) -> Optional[bytes]:
    """The signing key from a file (if given) or else an environment variable (if set).

    A file that cannot be read, or holds nothing but white space, is an error
    (`SigningKeyError`): a link the operator meant to sign must not silently run unsigned. An
    unset or blank environment variable means no signing.
    """
    if path:
        try:
            text = Path(path).read_text()
        except (OSError, UnicodeDecodeError) as exc:
            why = exc.strerror if isinstance(exc, OSError) else "not text"
            raise SigningKeyError(f"{path}: cannot read signing key ({why})") from None
        if not text.strip():
            raise SigningKeyError(f"{path}: signing key file is empty")
        return signing_key(text)
    value = os.environ.get(env, "") if env else ""
    return signing_key(value) if value.strip() else None


def signing_timestamp(unix_s: Optional[float] = None) -> int:
    """The MAVLink 2 signing timestamp (10 µs ticks since 2015-01-01) of a wall-clock time."""
    now = time.time() if unix_s is None else unix_s
    return int((max(now, SIGNING_EPOCH_UNIX_S) - SIGNING_EPOCH_UNIX_S) * SIGNING_TICKS_PER_S)


# --- transports ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Datagram:
    """Bytes as they arrived: a whole datagram (UDP) or a chunk of a byte stream.

    `addr` is the sender (UDP) or None; `rx_time` the arrival time on `time.monotonic()`'s
    clock, from the kernel's receive timestamp where the platform gives one (so a daemon that
    falls behind sees how long its input waited), else the time it was read.
    """

    data: bytes
    addr: Optional[tuple] = None
    rx_time: float = 0.0


class Transport:
    stream = False                   # byte stream (TCP, serial) rather than datagrams
    new_client = False               # a new peer appeared (the SITL greets it with a heartbeat)

    def fds(self) -> list[int]:
        raise NotImplementedError

    def recv(self) -> list[Datagram]:
        raise NotImplementedError

    def send(self, data: bytes) -> bool:
        raise NotImplementedError

    def close(self) -> None:
        pass


def _kernel_timestamps(sock: socket.socket) -> bool:
    if not _ANCILLARY or not hasattr(sock, "recvmsg"):
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    return True


class _Udp(Transport):
    """Shared receive path of the UDP transports."""

    sock: socket.socket
    timestamps = False

    def fds(self):
        return [self.sock.fileno()]

    def _recv_all(self) -> list[Datagram]:
        out = []
        while True:
            try:
                if self.timestamps:
                    data, anc, _, addr = self.sock.recvmsg(MAX_DATAGRAM, _ANCILLARY)
                else:
                    data, addr = self.sock.recvfrom(MAX_DATAGRAM)
                    anc = ()
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:      # ICMP from a peer not yet (or no longer) listening
                continue
            except OSError as exc:
                log.debug("udp receive failed: %s", exc)
                return out
            out.append(Datagram(data, addr, _arrival(anc)))

    def _sendto(self, data: bytes, addr) -> bool:
        try:
            self.sock.sendto(data, addr)
            return True
        except (BlockingIOError, ConnectionRefusedError, InterruptedError):
            return False
        except OSError as exc:
            log.debug("udp send to %s failed: %s", addr, exc)
            return False

    def close(self):
        self.sock.close()


def _arrival(ancillary) -> float:
    """monotonic() time of a kernel receive timestamp (CLOCK_REALTIME), or now."""
    mono = time.monotonic()
    for level, kind, payload in ancillary:
        if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(payload) >= _TIMESPEC.size:
            sec, nsec = _TIMESPEC.unpack_from(payload)
            waited = time.time() - (sec + nsec * 1e-9)
            if 0.0 <= waited < 60.0:             # else the wall clock was stepped: no measure
                return mono - waited
    return mono


class UdpOut(_Udp):
    """Send to one address from an ephemeral port; read what comes back."""

    def __init__(self, host: str, port: int):
        self.addr = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        local = "127.0.0.1" if host in ("127.0.0.1", "localhost") else "0.0.0.0"
        try:
            self.sock.bind((local, 0))
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"udpout:{host}:{port}: cannot open ({exc.strerror})") from None
        self.sock.setblocking(False)
        self.timestamps = _kernel_timestamps(self.sock)

    @property
    def peer(self):
        return self.addr

    def recv(self):
        return self._recv_all()

    def send(self, data):
        return self._sendto(data, self.addr)


class UdpIn(_Udp):
    """Listen on one port.

    With `follow_sender` (the SITL's default) replies go to whoever spoke last; without it
    (the daemon) to `peer` only, which the owner sets once it trusts an address, and nothing is
    sent before that.
    """

    def __init__(self, host: str, port: int, follow_sender: bool = True):
        self.follow_sender = follow_sender
        self.peer: Optional[tuple] = None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"udpin:{host}:{port}: cannot listen ({exc.strerror})") from None
        self.sock.setblocking(False)
        self.timestamps = _kernel_timestamps(self.sock)

    def recv(self):
        out = self._recv_all()
        if self.follow_sender:
            for dg in out:
                if dg.addr != self.peer:
                    self.new_client = True
                    log.info("udp peer %s:%d", *dg.addr[:2])
                self.peer = dg.addr
        return out

    def send(self, data):
        return self.peer is not None and self._sendto(data, self.peer)


class _TcpBase(Transport):
    stream = True
    client: Optional[socket.socket] = None

    def _read(self) -> list[Datagram]:
        out = []
        while self.client is not None:
            try:
                data = self.client.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                data = b""
            if not data:
                self._lost()
                break
            out.append(Datagram(data, None, time.monotonic()))
        return out

    def _lost(self):
        if self.client is not None:
            self.client.close()
        self.client = None

    def send(self, data):
        if self.client is None:
            return False
        try:
            self.client.sendall(data)
            return True
        except (BlockingIOError, InterruptedError):
            return False             # a slow peer loses data rather than stalling the sender
        except OSError:
            self._lost()
            return False


def _tcp_options(c: socket.socket):
    c.setblocking(False)
    c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


class TcpServer(_TcpBase):
    def __init__(self, host: str, port: int):
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.server.bind((host, port))
        except OSError as exc:
            self.server.close()
            raise LinkError(f"tcpin:{host}:{port}: cannot listen ({exc.strerror})") from None
        self.server.listen(1)
        self.server.setblocking(False)

    def fds(self):
        return [self.server.fileno()] + ([self.client.fileno()] if self.client else [])

    def _accept(self):
        while True:
            try:
                c, addr = self.server.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if self.client is not None:
                self.client.close()
            _tcp_options(c)
            self.client = c
            self.new_client = True
            log.info("tcp client %s:%d connected", *addr[:2])

    def recv(self):
        self._accept()
        return self._read()

    def close(self):
        self._lost()
        self.server.close()


class TcpClient(_TcpBase):
    """A TCP connection to a server; when the server goes away, `recv` raises `LinkClosed`."""

    def __init__(self, host: str, port: int, timeout_s: float = 5.0):
        try:
            c = socket.create_connection((host, port), timeout=timeout_s)
        except OSError as exc:
            raise LinkError(f"tcp:{host}:{port}: cannot connect ({exc.strerror or exc})") from None
        _tcp_options(c)
        self.client = c
        self.where = f"tcp:{host}:{port}"

    def fds(self):
        return [self.client.fileno()] if self.client else []

    def recv(self):
        if self.client is None:
            raise LinkClosed(f"{self.where}: connection closed")
        out = self._read()
        if self.client is None:
            if out:
                return out           # deliver what came before the close; raise next time
            raise LinkClosed(f"{self.where}: connection closed by the peer")
        return out

    def close(self):
        self._lost()


class Serial(Transport):
    stream = True

    def __init__(self, path: str, baud: int):
        import termios
        import tty
        try:
            self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise LinkError(f"{path}: cannot open ({exc.strerror})") from None
        self.path = path
        speed = getattr(termios, f"B{baud}", None)
        if speed is None:
            os.close(self.fd)
            raise LinkError(f"{path}: unsupported baud rate {baud}")
        try:
            tty.setraw(self.fd)
            attrs = termios.tcgetattr(self.fd)
            attrs[4] = attrs[5] = speed
            termios.tcsetattr(self.fd, termios.TCSANOW, attrs)
        except termios.error:
            pass                     # a pty or a pipe: no line settings to make

    def fds(self):
        return [self.fd]

    def recv(self):
        out = []
        while True:
            try:
                data = os.read(self.fd, 4096)
            except BlockingIOError:
                return out
            except OSError as exc:
                if exc.errno in (errno.EIO, errno.ENXIO, errno.ENODEV):
                    raise LinkClosed(f"{self.path}: {exc.strerror}") from None
                return out
            if not data:
                return out
            out.append(Datagram(data, None, time.monotonic()))

    def send(self, data):
        try:
            os.write(self.fd, data)
            return True
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK):
                log.debug("serial write failed: %s", exc)
            return False

    def close(self):
        os.close(self.fd)


def _hostport(s: str, device: str) -> tuple[str, int]:
    host, sep, port = s.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise LinkError(f"{device!r}: expected HOST:PORT")
    return host or "127.0.0.1", int(port)


def open_transport(device: str, udp: str = "udpin", follow_sender: bool = True) -> Transport:
    """A transport for a device string (see the module docstring).

    `udp` says what a bare `udp:` means ("udpin" or "udpout"); `follow_sender` is passed to a
    listening UDP transport.
    """
    kind, sep, rest = device.partition(":")
    if device.startswith("/") or kind == "serial":
        path = device[len("serial:"):] if kind == "serial" else device
        baud = ""
        if "," in path:
            path, _, baud = path.partition(",")
        elif ":" in path:
            path, _, baud = path.partition(":")
        if baud and not baud.isdigit():
            raise LinkError(f"{device!r}: baud rate must be a number")
        return Serial(path, int(baud or DEFAULT_BAUD))
    if not sep:
        raise LinkError(f"{device!r}: expected udpin:, udpout:, udp:, tcp:, tcpin:, serial: or a /dev path")
    if kind == "udp":
        kind = udp
    if kind == "udpout":
        return UdpOut(*_hostport(rest, device))
    if kind == "udpin":
        return UdpIn(*_hostport(rest, device), follow_sender=follow_sender)
    if kind == "tcpin":
        return TcpServer(*_hostport(rest, device))
    if kind == "tcp":
        return TcpClient(*_hostport(rest, device))
    raise LinkError(f"{device!r}: unknown link type {kind!r}")


# --- signing -------------------------------------------------------------------------------------
def is_signed(frame: bytes) -> bool:
    return len(frame) > 2 and frame[0] == V2_MARKER and bool(frame[2] & IFLAG_SIGNED)


class Signing:
    """MAVLink 2 signing of one link: verification of received frames, state for sending.

    `check` verifies a frame's 6-byte signature (sha256 of key + frame without the signature)
    *before* it looks at or updates any timestamp; only a frame that carries a valid signature
    may advance its stream's timestamp (link id, system, component) and ours. A stream's
    timestamps must increase (replays are refused); a new stream may start at most a minute
    behind our own time. Unsigned frames pass only with `allow_unsigned`.
    """

    def __init__(self, key: bytes, link_id: int = 0, allow_unsigned: bool = False,
                 unix_time: Callable[[], float] = time.time):
        if len(key) != 32:
            raise ValueError("a MAVLink 2 signing key has 32 bytes")
        self.key, self.link_id, self.allow_unsigned = bytes(key), link_id, allow_unsigned
        self.timestamp = signing_timestamp(unix_time())
        self.streams: dict[tuple[int, int, int], int] = {}
        self.counters: Counter = Counter()

    def check(self, frame: bytes, src_system: int, src_component: int) -> Optional[str]:
        """None when the frame may be used, else why not (the text contains "signature")."""
        if not is_signed(frame):
            if self.allow_unsigned:
                self.counters["unsigned_accepted"] += 1
                return None
            self.counters["unsigned_rejected"] += 1
            return "Invalid signature: unsigned frame on a signed link"
        if len(frame) < SIGNATURE_BLOCK_LEN + 12:
            self.counters["bad_signature"] += 1
            return "Invalid signature: frame too short"
        expected = hashlib.sha256(self.key + bytes(frame[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(frame[-6:])):
            self.counters["bad_signature"] += 1
            return "Invalid signature: signature mismatch"
        link_id = frame[-SIGNATURE_BLOCK_LEN]
        stamp = int.from_bytes(frame[-12:-6], "little")
        stream = (link_id, src_system, src_component)
        last = self.streams.get(stream)
        if last is not None and stamp <= last:
            self.counters["replayed"] += 1
            return "Invalid signature: old timestamp (replayed frame)"
        if last is None and stamp + NEW_STREAM_SLACK_TICKS < self.timestamp:
            self.counters["replayed"] += 1
            return "Invalid signature: new stream with an old timestamp"
        self.streams[stream] = stamp
        self.timestamp = max(self.timestamp, stamp)
        self.counters["good_signature"] += 1
        return None

    def sign_with(self, packer) -> None:
        """Make a pymavlink `MAVLink` packer sign what it sends (key, link id, our timestamp)."""
        packer.signing.secret_key = self.key
        packer.signing.link_id = self.link_id
        packer.signing.sign_outgoing = True
        packer.signing.timestamp = max(packer.signing.timestamp, self.timestamp)


# --- the link ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Received:
    """One parsed message (or pymavlink's BAD_DATA for bytes that did not make one)."""

    msg: object
    addr: Optional[tuple] = None
    rx_time: float = 0.0


class _Sink:
    """The byte sink a pymavlink packer writes into."""

    def __init__(self):
        self.data = b""

    def write(self, buf: bytes):
        self.data = bytes(buf)


def bad_data(data: bytes, reason: str):
    return d.MAVLink_bad_data(bytearray(data), reason)


class MavlinkLink:
    """A transport with one MAVLink parser and the packers of what we send.

    `receive(screen)` reads what has arrived; `screen(addr)` (optional) decides per datagram,
    before parsing, whether it is parsed at all (a locked peer filter); refused datagrams are
    counted in `counters["screened_out"]`. Frames that fail the signing check come back as
    BAD_DATA with the reason. `send(msg, source_system)` packs with the link's identity, or as
    another source system (RC overrides come from the GCS id), each with its own sequence.
    """

    def __init__(self, transport: Transport, source_system: int, source_component: int,
                 signing: Optional[Signing] = None, device: str = ""):
        self.transport, self.device = transport, device
        self.source_system, self.source_component = source_system, source_component
        self.signing = signing
        self._parser = self._new_parser()
        self._packers: dict[int, tuple[object, _Sink]] = {}
        self.counters: Counter = Counter()
        self.bytes_in = self.bytes_out = self.packets_out = 0

    @staticmethod
    def _new_parser():
        p = d.MAVLink(None)
        p.robust_parsing = True
        return p

    # --- receive ---------------------------------------------------------------------------------
    def fds(self) -> list[int]:
        return self.transport.fds()

    def receive(self, screen: Optional[Callable[[Optional[tuple]], bool]] = None) -> list[Received]:
        out: list[Received] = []
        for dg in self.transport.recv():
            if screen is not None and not screen(dg.addr):
                self.counters["screened_out"] += 1
                continue
            self.bytes_in += len(dg.data)
            out.extend(Received(m, dg.addr, dg.rx_time) for m in self.parse(dg.data, datagram=not self.transport.stream))
        return out

    def parse(self, data: bytes, datagram: bool = True) -> list:
        """Messages in `data` (BAD_DATA for what is not a usable frame), signing checked."""
        msgs = self._parser.parse_buffer(data) or []
        if datagram and self._parser.buf_len() > 0:
            # a frame never spans datagrams: what is left is a truncated frame; a fresh parser
            # (pymavlink keeps no other state between frames) starts the next datagram clean
            msgs.append(bad_data(data[len(data) - self._parser.buf_len():], "truncated frame"))
            self._parser = self._new_parser()
        return [self._checked(m) for m in msgs]

    def _checked(self, msg):
        if msg.get_type() == "BAD_DATA":
            self.counters["bad_data"] += 1
            return msg
        if self.signing is None:
            return msg
        frame = msg.get_msgbuf()
        why = self.signing.check(frame, msg.get_srcSystem(), msg.get_srcComponent())
        if why is None:
            for packer, _ in self._packers.values():
                packer.signing.timestamp = max(packer.signing.timestamp, self.signing.timestamp)
            return msg
        self.counters["bad_signature"] += 1
        return bad_data(frame, why)

    # --- send ------------------------------------------------------------------------------------
    def _packer(self, source_system: int):
        entry = self._packers.get(source_system)
        if entry is None:
            if not 0 <= source_system <= 255:
                raise ValueError(f"source system {source_system} outside 0..255")
            sink = _Sink()
            packer = d.MAVLink(sink, srcSystem=source_system, srcComponent=self.source_component)
            if self.signing is not None:
                self.signing.sign_with(packer)
            entry = self._packers[source_system] = (packer, sink)
        return entry

    def pack(self, msg, source_system: Optional[int] = None) -> bytes:
        """The frame of `msg` as we send it (sequence numbers advance, signed if signing)."""
        packer, sink = self._packer(self.source_system if source_system is None else source_system)
        packer.send(msg)
        return sink.data

    def write(self, data: bytes) -> bool:
        ok = self.transport.send(data)
        if ok:
            self.bytes_out += len(data)
            self.packets_out += 1
        else:
            self.counters["send_failed"] += 1
        return ok

    def send(self, msg, source_system: Optional[int] = None) -> bytes:
        data = self.pack(msg, source_system)
        self.write(data)
        return data

    def close(self):
        self.transport.close()


def open_link(device: str, source_system: int, source_component: int, signing: Optional[Signing] = None,
              udp: str = "udpin", follow_sender: bool = True) -> MavlinkLink:
    """`MavlinkLink` over `open_transport(device, udp, follow_sender)`."""
    return MavlinkLink(open_transport(device, udp, follow_sender), source_system, source_component,
                       signing, device)


def frames(msgs: Iterable) -> list[bytes]:
    """The raw frames of received messages (for logs)."""
    return [bytes(m.get_msgbuf()) for m in msgs]
