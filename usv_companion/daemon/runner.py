"""The imperative shell around `Companion`: the MAVLink link, the loop, signals, logs.

The loop waits on the link's socket, hands every message to the companion, sends what it
returns, and runs the companion's tick at least every `tick_s`. Disk writes go through
background writers, so neither logging nor a slow disk delays a thruster command.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from pathlib import Path
from typing import Callable, Optional

from ..mavlink import connect, signing_key
from ..mavlink.usv import HEADER_LEN_V1 as mavlink_header_v1
from .companion import Companion
from .logs import open_logs
from .mission import Mission
from .outputs import Outgoing

log = logging.getLogger(__name__)


class LinkSetupError(RuntimeError):
    pass


class Runner:
    def __init__(self, mission: Mission, device: Optional[str] = None, log_dir: Optional[str] = None,
                 camera=None, tick_s: float = 0.02):
        self.mission = mission
        self.device = device or mission.link.connect
        if camera is None and mission.inputs.camera is not None:
            from .camera_input import CameraInput
            camera = CameraInput(mission.inputs.camera, mission.source)
        self.camera = camera
        self.companion = Companion(mission, camera=camera)
        self.tick_s = tick_s
        self._stop = threading.Event()
        self.conn = None
        name = Path(mission.source).stem
        self.tlog, self.jsonl = open_logs(log_dir or mission.logs.directory, name,
                                          mission.logs.tlog, mission.logs.decisions)
        self.sent = 0
        self.received = 0
        self.foreign = 0                         # datagrams from other addresses than the peer
        self.latencies_ns = None                 # set to a list to record pose -> command times
        self._peer = None

    # --- link -----------------------------------------------------------------------------
    def open(self):
        link = self.mission.link
        try:
            self.conn = connect(self.device, source_system=link.system_id, source_component=link.component_id,
                                robust_parsing=True, autoreconnect=True)
        except Exception as exc:                  # pymavlink raises many kinds on bad devices
            raise LinkSetupError(f"cannot open {self.device}: {exc}") from exc
        self._last_from = None
        if getattr(self.conn, "udp_server", False):
            self.conn.clients = set()            # nobody to send to until the vehicle speaks
        if self.camera is not None and self.camera.thread is None:
            self.camera.start()
        key = self._signing_key()
        if key is not None:
            allow = (lambda msg, link_id: True) if link.allow_unsigned else None
            self.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=allow)
        log.info("link open on %s (system %d, component %d)", self.device, link.system_id, link.component_id)

    def _signing_key(self) -> Optional[bytes]:
        link = self.mission.link
        if link.signing_key_file:
            try:
                text = Path(link.signing_key_file).read_text()
            except OSError as exc:
                raise LinkSetupError(f"{link.signing_key_file}: cannot read signing key ({exc.strerror})") from None
            return signing_key(text)
        env = os.environ.get(link.signing_key_env, "").strip()
        return signing_key(env) if env else None

    def close(self):
        if self.conn is not None:
            try:
                self.send(self.companion.on_stop(time.monotonic()))
            finally:
                self.conn.close()
                self.conn = None
        if self.camera is not None:
            self.camera.stop()
        self._flush_records()
        for w in (self.tlog, self.jsonl):
            if w is not None:
                w.close()

    # --- loop -----------------------------------------------------------------------------
    def stop(self):
        self._stop.set()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def run(self, until: Optional[Callable[[Companion], bool]] = None,
            progress: Optional[Callable[[Companion], None]] = None, progress_s: float = 0.5):
        if self.conn is None:
            self.open()
        next_tick = next_progress = 0.0
        while not self._stop.is_set():
            try:
                self._pump()
            except OSError as exc:
                log.warning("link error on %s: %s; reconnecting in %.1f s", self.device, exc,
                            self.mission.link.reconnect_s)
                self._reconnect()
                continue
            now = time.monotonic()
            if self.camera is not None:
                obs = self.camera.poll()
                if obs is not None:
                    self.send(self.companion.on_camera(obs, now))
            if now >= next_tick:
                next_tick = now + self.tick_s
                self.send(self.companion.on_tick(now))
                self._flush_records()
            if progress is not None and now >= next_progress:
                next_progress = now + progress_s
                progress(self.companion)
            if until is not None and until(self.companion):
                break

    def _pump(self):
        conn = self.conn
        port = getattr(conn, "port", None)
        if port is not None and hasattr(port, "fileno") and conn.fd != port.fileno():
            conn.fd = port.fileno()              # pymavlink's TCP reconnect opened a new socket
        conn.select(self.tick_s)
        while True:
            t0 = time.perf_counter_ns()
            msgs = self._receive()
            if msgs is None:
                return
            for msg in msgs:
                self.received += 1
                if self._peer is None:
                    self._lock_peer(msg)
                wall = time.monotonic()
                if self.tlog is not None and msg.get_type() != "BAD_DATA":
                    self.tlog.packet(self._stamp_us(), msg.get_msgbuf())
                out = self.companion.on_message(msg, wall)
                self.send(out)
                if self.latencies_ns is not None and out and self.companion.last_pose_msg is msg:
                    self.latencies_ns.append(time.perf_counter_ns() - t0)

    def _receive(self) -> Optional[list]:
        """The messages of the next datagram (UDP server) or the next message; None if none.

        On a listening UDP link each datagram is parsed on its own, from its own sender:
        pymavlink's udpin sends to every address that ever sent it a datagram and parses
        them all with one parser, so a stray sender would receive the thruster commands,
        could swallow the vehicle's frames into its own broken ones, and a frame of its that
        passes the CRC could pose as the vehicle. Here the first address that speaks for the
        target system becomes the peer; datagrams from any other address are counted as
        foreign and dropped unparsed (share the vehicle with a GCS through mavlink-router).
        """
        conn = self.conn
        if not getattr(conn, "udp_server", False):
            msg = conn.recv_msg()
            return None if msg is None else [msg]
        try:
            data, addr = conn.port.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            return None
        if self._peer is not None and addr != self._peer:
            self.foreign += 1
            return []
        self._last_from = addr
        mav = conn.mav
        msgs = mav.parse_buffer(data) or []
        # a MAVLink frame never spans datagrams: drop whatever partial frame is left
        mav.buf, mav.buf_index = bytearray(), 0
        mav.expected_length, mav.have_prefix_error = mavlink_header_v1 + 2, False
        for m in msgs:
            conn.post_message(m)
        return msgs

    def _lock_peer(self, msg):
        if self._last_from is not None and msg.get_type() != "BAD_DATA" \
                and msg.get_srcSystem() == self.mission.link.target_system:
            self._peer = self._last_from
            self.conn.clients = {self._peer}

    def _reconnect(self):
        try:
            self.conn.close()
        except Exception:                         # noqa: BLE001 - already broken
            pass
        self.conn = None
        self._peer = None
        while not self._stop.wait(self.mission.link.reconnect_s):
            try:
                self.open()
                return
            except LinkSetupError as exc:
                log.warning("%s", exc)

    def send(self, outgoing: list[Outgoing]):
        conn = self.conn
        if conn is None:
            return
        mav = conn.mav
        for item in outgoing:
            own = mav.srcSystem
            if item.source_system is not None:
                mav.srcSystem = item.source_system
            try:
                mav.send(item.msg)
                self.sent += 1
            except OSError as exc:
                log.debug("send failed: %s", exc)
            finally:
                mav.srcSystem = own
            if self.tlog is not None:
                self.tlog.packet(self._stamp_us(), item.msg.get_msgbuf())

    def _stamp_us(self) -> int:
        return int((self.companion.clock.now or 0.0) * 1e6)

    def _flush_records(self):
        recs = self.companion.records
        while recs:
            rec = recs.popleft()
            if self.jsonl is not None:
                self.jsonl.record(rec)
