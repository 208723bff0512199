"""Transports and MAVLink endpoints of the SITL.

Device strings (each `--out`):
  udp:HOST:PORT / udpout:HOST:PORT   send to HOST:PORT from an ephemeral port (ArduPilot/MAVProxy
                                     `--out` style); replies from the peer are read.
  udpin:HOST:PORT                    listen; send to whoever spoke last.
  tcpin:HOST:PORT                    TCP server, one client at a time (a new one replaces it).
  tcp:HOST:PORT                      TCP client.
  /dev/ttyX[:BAUD] | serial:/dev/ttyX[:BAUD]   serial device, raw 8N1 (default 57600 baud).

An `Endpoint` owns one transport, one pymavlink parser/packer (sequence numbers, signing), its
stream schedule and the link impairments of the fault model.
"""

from __future__ import annotations

import errno
import logging
import os
import socket
from typing import Optional

from usv_companion.mavlink import dialect as d

from .faults import Impairment
from .streams import StreamSchedule

log = logging.getLogger(__name__)


class LinkError(ValueError):
    """A device string that cannot be opened (bad syntax, port in use, ...)."""


def _hostport(s: str, device: str) -> tuple[str, int]:
    host, sep, port = s.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise LinkError(f"{device!r}: expected HOST:PORT")
    return host or "127.0.0.1", int(port)


class Transport:
    stream = False                   # byte stream (TCP, serial) rather than datagrams
    new_client = False               # a new peer appeared (greet it with a heartbeat)

    def fileno(self) -> int:
        raise NotImplementedError

    def recv(self) -> list[bytes]:
        raise NotImplementedError

    def send(self, data: bytes) -> None:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def fds(self) -> list[int]:
        return [self.fileno()]


class UdpOut(Transport):
    def __init__(self, host: str, port: int):
        self.addr = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        self.sock.bind(("0.0.0.0" if host not in ("127.0.0.1", "localhost") else "127.0.0.1", 0))
        self.sock.setblocking(False)

    def fileno(self):
        return self.sock.fileno()

    def recv(self):
        out = []
        while True:
            try:
                data, _ = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:      # ICMP from a peer not yet listening
                continue
            except OSError:
                return out
            out.append(data)

    def send(self, data):
        try:
            self.sock.sendto(data, self.addr)
        except (BlockingIOError, ConnectionRefusedError, InterruptedError):
            pass
        except OSError as exc:
            log.debug("udp send to %s failed: %s", self.addr, exc)

    def close(self):
        self.sock.close()


class UdpIn(UdpOut):
    def __init__(self, host: str, port: int):
        self.addr = None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            raise LinkError(f"udpin:{host}:{port}: cannot listen ({exc.strerror})") from None
        self.sock.setblocking(False)

    def recv(self):
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:
                return out
            if addr != self.addr:
                self.new_client = True
                log.info("udp peer %s:%d", *addr[:2])
            self.addr = addr
            out.append(data)

    def send(self, data):
        if self.addr is not None:
            super().send(data)


class TcpServer(Transport):
    stream = True

    def __init__(self, host: str, port: int):
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.server.bind((host, port))
        except OSError as exc:
            raise LinkError(f"tcpin:{host}:{port}: cannot listen ({exc.strerror})") from None
        self.server.listen(1)
        self.server.setblocking(False)
        self.client: Optional[socket.socket] = None
        self.new_client = False

    def fileno(self):
        return self.server.fileno()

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
            c.setblocking(False)
            c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.client = c
            self.new_client = True
            log.info("tcp client %s:%d connected", *addr[:2])

    def recv(self):
        self._accept()
        out = []
        while self.client is not None:
            try:
                data = self.client.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                data = b""
            if not data:
                self.client.close()
                self.client = None
                break
            out.append(data)
        return out

    def send(self, data):
        if self.client is None:
            return
        try:
            self.client.sendall(data)
        except (BlockingIOError, InterruptedError):
            pass                    # a slow client loses data rather than stalling the world
        except OSError:
            self.client.close()
            self.client = None

    def close(self):
        if self.client:
            self.client.close()
        self.server.close()


class TcpClient(TcpServer):
    def __init__(self, host: str, port: int):
        self.server = None
        try:
            c = socket.create_connection((host, port), timeout=5.0)
        except OSError as exc:
            raise LinkError(f"tcp:{host}:{port}: cannot connect ({exc.strerror or exc})") from None
        c.setblocking(False)
        c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.client = c
        self.new_client = False

    def fileno(self):
        return self.client.fileno() if self.client else -1

    def fds(self):
        return [self.client.fileno()] if self.client else []

    def _accept(self):
        pass

    def close(self):
        if self.client:
            self.client.close()


class Serial(Transport):
    stream = True

    def __init__(self, path: str, baud: int):
        import termios
        import tty
        try:
            self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise LinkError(f"{path}: cannot open ({exc.strerror})") from None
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

    def fileno(self):
        return self.fd

    def recv(self):
        out = []
        while True:
            try:
                data = os.read(self.fd, 4096)
            except BlockingIOError:
                return out
            except OSError:
                return out
            if not data:
                return out
            out.append(data)

    def send(self, data):
        try:
            os.write(self.fd, data)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK):
                log.debug("serial write failed: %s", exc)

    def close(self):
        os.close(self.fd)


def open_transport(device: str) -> Transport:
    """A transport for a device string (see the module docstring)."""
    kind, sep, rest = device.partition(":")
    if device.startswith("/") or kind == "serial":
        path = device[len("serial:"):] if kind == "serial" else device
        path, _, baud = path.partition(":")
        if "," in path:
            path, _, baud = path.partition(",")
        if baud and not baud.isdigit():
            raise LinkError(f"{device!r}: baud rate must be a number")
        return Serial(path, int(baud or 57600))
    if not sep:
        raise LinkError(f"{device!r}: expected udp:, udpout:, udpin:, tcp:, tcpin:, serial: or a /dev path")
    if kind in ("udp", "udpout"):
        return UdpOut(*_hostport(rest, device))
    if kind == "udpin":
        return UdpIn(*_hostport(rest, device))
    if kind == "tcpin":
        return TcpServer(*_hostport(rest, device))
    if kind == "tcp":
        return TcpClient(*_hostport(rest, device))
    raise LinkError(f"{device!r}: unknown link type {kind!r}")


class Endpoint:
    """One MAVLink link: parse what arrives, pack and (impaired) send what goes out."""

    def __init__(self, device: str, transport: Transport, schedule: StreamSchedule,
                 out_impair: Impairment, in_impair: Impairment, signing_key: Optional[bytes] = None,
                 link_id: int = 0):
        self.device, self.transport, self.schedule = device, transport, schedule
        self.out_impair, self.in_impair = out_impair, in_impair
        self.mav = d.MAVLink(None, srcSystem=1, srcComponent=1)
        self.mav.robust_parsing = True
        self.bytes_in = self.bytes_out = self.packets_out = 0
        if signing_key is not None:
            import time
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = int((max(time.time(), 1420070400) - 1420070400) * 1e5)

    def _reset_parser(self):
        self.mav.buf = bytearray()
        self.mav.buf_index = 0
        self.mav.expected_length = d.HEADER_LEN_V1 + 2

    def receive(self) -> list:
        """Messages (including BAD_DATA for what did not parse) from what has arrived."""
        out = []
        for data in self.transport.recv():
            self.bytes_in += len(data)
            try:
                msgs = self.mav.parse_buffer(data) or []
            except Exception as exc:                # noqa: BLE001 - never crash on input
                msgs = [d.MAVLink_bad_data(bytearray(data), f"parser error: {exc}")]
                self._reset_parser()
            out.extend(msgs)
            if not self.transport.stream and self.mav.buf_len() > 0:
                out.append(d.MAVLink_bad_data(self.mav.buf[self.mav.buf_index:], "truncated datagram"))
                self._reset_parser()
        return out

    def send(self, msg, now_us: int) -> None:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.packets_out += 1
        if self.out_impair.active:
            self.out_impair.offer(buf, now_us)
        else:
            self._write(buf)

    def _write(self, buf: bytes):
        self.bytes_out += len(buf)
        self.transport.send(buf)

    def flush(self, now_us: int) -> None:
        """Deliver packets whose (simulated) latency has passed."""
        for buf in self.out_impair.due(now_us):
            self._write(buf)

    def close(self):
        self.transport.close()
