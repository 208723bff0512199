"""Run logs, written off the control loop by a background thread.

- `.tlog`: each packet, received and sent, behind an 8-byte big-endian timestamp in
  microseconds: here vehicle time (mavlogdump.py, MAVExplorer and QGroundControl read it).
- `.jsonl`: the planner's decisions (switches with the obstacles then known), events
  (failsafes, mode changes, catch) and the control steps, one JSON object a line.
"""

from __future__ import annotations

import json
import logging
import queue
import struct
import threading
from pathlib import Path
from typing import Optional

log = logging.getLogger(__name__)


class BackgroundWriter:
    """Append-only file written by a daemon thread; `write` never blocks the caller.

    If the disk falls behind, the oldest pending writes are dropped and counted rather than
    stalling the control loop.
    """

    def __init__(self, path: Path, max_pending: int = 100000):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._q: queue.Queue = queue.Queue(max_pending)
        self.dropped = 0
        self._fh = open(self.path, "wb")
        self._thread = threading.Thread(target=self._run, name=f"writer-{self.path.name}", daemon=True)
        self._thread.start()

    def write(self, data: bytes):
        try:
            self._q.put_nowait(data)
        except queue.Full:
            self.dropped += 1

    def _run(self):
        while True:
            item = self._q.get()
            if item is None:
                break
            try:
                self._fh.write(item)
            except OSError as exc:            # a full disk must not take the boat down
                self.dropped += 1
                log.error("log write failed (%s): %s", self.path, exc)

    def close(self):
        self._q.put(None)
        self._thread.join(timeout=5.0)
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
