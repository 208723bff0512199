"""Run logs, written off the control loop by a background thread.

- `.tlog`: each packet, received and sent, behind an 8-byte big-endian timestamp in
  microseconds: here vehicle time (mavlogdump.py, MAVExplorer and QGroundControl read it).
- `.jsonl`: the planner's decisions (switches with the obstacles then known), events
  (failsafes, mode changes, catch) and the control steps, one JSON object a line.
"""

from __future__ import annotations

import json
import logging
import struct
import threading
from collections import deque
from pathlib import Path
from typing import Optional

log = logging.getLogger(__name__)


class BackgroundWriter:
    """Append-only file written by a daemon thread; `write` never blocks the caller.

    `write` appends to a deque (no lock, no wake-up: a wake-up per packet would hand the GIL to
    the writer thread at every packet, which costs the control loop more than the write); the
    thread empties it every `flush_s`. If the disk falls behind and more than `max_pending`
    writes wait, the newest are dropped and counted rather than stalling the control loop.
    """

    def __init__(self, path: Path, max_pending: int = 100000, flush_s: float = 0.05):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._q: deque = deque()
        self.max_pending, self.flush_s = max_pending, flush_s
        self.dropped = 0
        self._stop = threading.Event()
        self._fh = open(self.path, "wb")
        self._thread = threading.Thread(target=self._run, name=f"writer-{self.path.name}", daemon=True)
        self._thread.start()

    def write(self, data: bytes):
        if len(self._q) >= self.max_pending:
            self.dropped += 1
            return
        self._q.append(data)

    def _drain(self):
        q = self._q
        chunks = []
        while q:
            chunks.append(q.popleft())
        if chunks:
            try:
                self._fh.write(b"".join(chunks))
            except OSError as exc:            # a full disk must not take the boat down
                self.dropped += len(chunks)
                log.error("log write failed (%s): %s", self.path, exc)

    def _run(self):
        while not self._stop.wait(self.flush_s):
            self._drain()
        self._drain()

    def close(self):
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._drain()
        self._fh.close()


class TlogWriter(BackgroundWriter):
    def packet(self, time_us: int, raw: bytes):
        self.write(struct.pack(">Q", max(int(time_us), 0)) + bytes(raw))


class JsonlWriter(BackgroundWriter):
    def record(self, obj: dict):
        self.write((json.dumps(obj, separators=(",", ":"), default=_jsonable) + "\n").encode())


def _jsonable(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return str(v)


def read_jsonl(path) -> list[dict]:
    out = []
    with open(path) as fh:
        for line in fh:
            line = line.strip()
            if line:
                out.append(json.loads(line))
    return out


def open_logs(directory: Optional[str], name: str, tlog: bool, decisions: bool):
    if directory is None:
        return None, None
    d = Path(directory)
    return (TlogWriter(d / f"{name}.tlog") if tlog else None,
            JsonlWriter(d / f"{name}.jsonl") if decisions else None)
