"""The imperative shell around `Companion`: the MAVLink link, the loop, signals, logs.

The loop waits on the link's sockets, hands every message to the companion, sends what it
returns, and runs the companion's tick at least every `tick_s`. Disk writes go through
background writers, so neither logging nor a slow disk delays a thruster command. The link is
the project's transport (`usv_companion.mavlink.transport`): one parser per link, each UDP
datagram parsed on its own, MAVLink 2 signing verified before any signing state changes.
"""

from __future__ import annotations

import logging
import select
import threading
import time
from pathlib import Path
from typing import Callable, Optional

from ..mavlink import transport as tp
from .companion import Companion
from .logs import open_logs
from .mission import Mission
from .outputs import Outgoing
from .peer import PeerLock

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
        self.link: Optional[tp.MavlinkLink] = None
        self.peer: Optional[PeerLock] = None
        name = Path(mission.source).stem
        self.tlog, self.jsonl = open_logs(log_dir or mission.logs.directory, name,
                                          mission.logs.tlog, mission.logs.decisions)
        self.sent = 0
        self.received = 0
        self._foreign_closed = 0                 # foreign datagrams of links closed before
        self.latencies_ns = None                 # set to a list to record pose -> command times

    # --- link -----------------------------------------------------------------------------
    @property
    def foreign(self) -> int:
        """Datagrams from other addresses than the vehicle's, dropped unparsed."""
        return self._foreign_closed + (self.link.counters["screened_out"] if self.link else 0)

    def dropped(self) -> dict[str, int]:
        """Everything received and not acted on, by kind: foreign datagrams, messages from
        other addresses before the lock, and the companion's own drops (malformed,
        implausible, refused steps, stale backlog, ...)."""
        out = dict(self.companion.dropped())
        if self.foreign:
            out["foreign_datagrams"] = self.foreign
        if self.peer is not None:
            out.update({f"peer_{k}": v for k, v in self.peer.counters.items() if v})
        return out

    def open(self):
        link = self.mission.link
        try:
            key = tp.load_signing_key(link.signing_key_file, link.signing_key_env)
            signing = tp.Signing(key, allow_unsigned=link.allow_unsigned) if key is not None else None
            self.link = tp.open_link(self.device, link.system_id, link.component_id, signing,
                                     udp="udpin", follow_sender=False)
        except (tp.LinkError, tp.SigningKeyError) as exc:
            raise LinkSetupError(f"cannot open {self.device}: {exc}") from exc
        self.peer = PeerLock(link.target_system, link.target_component, isinstance(self.link.transport, tp.UdpIn),
                             relock_after_s=self.mission.safety.watchdog_s)
        if self.camera is not None and self.camera.thread is None:
            self.camera.start()
        log.info("link open on %s (system %d, component %d)", self.device, link.system_id, link.component_id)

    def close(self):
        if self.link is not None:
            try:
                self.send(self.companion.on_stop(time.monotonic()))
            finally:
                self._close_link()
        if self.camera is not None:
            self.camera.stop()
        self._flush_records()
        for w in (self.tlog, self.jsonl):
            if w is not None:
                w.close()

    def _close_link(self):
        link, self.link = self.link, None
        if link is not None:
            self._foreign_closed += link.counters["screened_out"]
            try:
                link.close()
            except OSError:
                pass

    # --- loop -----------------------------------------------------------------------------
    def stop(self):
        self._stop.set()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def run(self, until: Optional[Callable[[Companion], bool]] = None,
            progress: Optional[Callable[[Companion], None]] = None, progress_s: float = 0.5):
        if self.link is None:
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

    def _wait(self, timeout: float) -> None:
        fds = self.link.fds()
        if fds:
            select.select(fds, [], [], timeout)

    def _pump(self):
        """Everything that has arrived, handed over at once: the companion acts on the newest
        pose (a backlog after a stall is not replayed) and sees how long it waited."""
        self._wait(self.tick_s)
        peer = self.peer
        wall = time.monotonic()
        batch = []
        relocks = peer.relocks
        for r in self.link.receive(lambda addr: peer.screen(addr, wall)):
            msg = r.msg
            self.received += 1
            if not peer.accept(msg, r.addr, wall):
                continue
            if self.tlog is not None and msg.get_type() != "BAD_DATA":
                self.tlog.packet(self._stamp_us(), msg.get_msgbuf())
            batch.append((msg, r.rx_time))
        if peer.peer is not None and getattr(self.link.transport, "peer", None) != peer.peer:
            self.link.transport.peer = peer.peer
            if peer.relocks != relocks:
                log.warning("the vehicle speaks from %s now: re-locked", peer.peer)
                self.companion.on_relocked()
        if not batch:
            return
        pose_before = self.companion.last_pose_msg
        out = self.companion.on_messages(batch, time.monotonic())
        self.send(out)
        if self.latencies_ns is not None and out and self.companion.last_pose_msg is not pose_before:
            rx = next(r for m, r in reversed(batch) if m is self.companion.last_pose_msg)
            self.latencies_ns.append(int((time.monotonic() - rx) * 1e9))

    def _reconnect(self):
        """Reopen the link: at once, then every `link.reconnect_s` until it opens or we stop."""
        self._close_link()
        while not self._stop.is_set():
            try:
                self.open()
                return
            except LinkSetupError as exc:
                log.warning("%s", exc)
            self._stop.wait(self.mission.link.reconnect_s)

    def send(self, outgoing: list[Outgoing]):
        link = self.link
        if link is None:
            return
        for item in outgoing:
            data = link.pack(item.msg, item.source_system)
            if link.write(data):
                self.sent += 1
            if self.tlog is not None:
                self.tlog.packet(self._stamp_us(), data)

    def _stamp_us(self) -> int:
        return int((self.companion.clock.now or 0.0) * 1e6)

    def _flush_records(self):
        recs = self.companion.records
        while recs:
            rec = recs.popleft()
            if self.jsonl is not None:
                self.jsonl.record(rec)
