"""Frame sources (anything cv2.VideoCapture opens, or a folder of images), timestamped, and a
background thread that runs the tracker off the control thread.

Timestamps: live sources (device, network stream) stamp frames with `clock()` when read
(time.monotonic by default); video files use their own stream time (CAP_PROP_POS_MSEC);
folders use `timestamps.csv` (file,t_s) when present, else index / fps, else `clock()`.
"""

from __future__ import annotations

import csv
import logging
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Optional, Union

import cv2
import numpy as np

log = logging.getLogger(__name__)

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
_LIVE_SCHEMES = ("rtsp://", "rtsps://", "http://", "https://", "udp://", "tcp://", "rtmp://", "srt://")


@dataclass(frozen=True)
class Frame:
    """One image (BGR uint8, or None for an unreadable file) with its timestamp (s) and index."""

    image: Optional[np.ndarray]
    timestamp: float
    index: int


class FrameSource:
    """An iterator of Frames. `read()` returns the next Frame, or None when none is ready (a live
    source that dropped out: it keeps trying) or at the end (`ended` is then True).

    Subclasses set `_closing` (a threading.Event) and `_start` (None) in their constructor."""

    ended: bool = False
    _closing: threading.Event
    _start: Optional[float] = None

    def read(self) -> Optional[Frame]:
        raise NotImplementedError

    def interrupt(self):
        """Make a blocked or waiting `read()` return soon (safe from any thread)."""
        self._closing.set()

    def _pace(self, ts: float):
        """Wait until stream time `ts` is due on the wall clock (realtime delivery)."""
        now = time.monotonic()
        if self._start is None:
            self._start = now - ts
        delay = self._start + ts - now
        if delay > 0:
            self._closing.wait(delay)

    def close(self):
        """Release the source (from the reading thread, or when no read is under way)."""

    def __iter__(self) -> Iterator[Frame]:
        while not self.ended:
            f = self.read()
            if f is not None:
                yield f

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class VideoSource(FrameSource):
    """A cv2.VideoCapture source: device index, video file, or RTSP/HTTP/MJPEG URL.

    A live source that fails is reopened after `reconnect_s` (`read()` returns None meanwhile);
    a file ends. `realtime=True` paces a file at its own frame times.
    """

    def __init__(self, spec: Union[int, str], clock: Callable[[], float] = time.monotonic,
                 reconnect_s: float = 1.0, realtime: bool = False, api: int = cv2.CAP_ANY,
                 timeout_s: float = 5.0):
        self.spec, self.clock, self.reconnect_s, self.realtime, self.api = spec, clock, reconnect_s, realtime, api
        self.timeout_ms = int(timeout_s * 1000)
        self.live = isinstance(spec, int) or str(spec).lower().startswith(_LIVE_SCHEMES)
        self.ended = False
        self._index = 0
        self._closing = threading.Event()
        self._start: Optional[float] = None
        self._cap: Optional[cv2.VideoCapture] = None
        self._open()

    def _open(self) -> bool:
        if self._cap is not None:
            self._cap.release()
        params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, self.timeout_ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, self.timeout_ms]
        self._cap = cv2.VideoCapture(self.spec, self.api, params)
        ok = self._cap.isOpened()
        if ok:
            log.info("camera source %s opened (%s)", self.spec, self._cap.getBackendName())
        else:
            log.warning("camera source %s cannot be opened", self.spec)
            if not self.live:
                self.ended = True
        return ok

    @property
    def opened(self) -> bool:
        return self._cap is not None and self._cap.isOpened()

    def read(self) -> Optional[Frame]:
        if self.ended or self._closing.is_set():
            self.ended = True
            return None
        ok, img = (self._cap.read() if self.opened else (False, None))
        if not ok or img is None:
            if not self.live:
                self.ended = True
                return None
            log.warning("camera source %s gave no frame; reopening in %.1f s", self.spec, self.reconnect_s)
            if self._closing.wait(self.reconnect_s):
                self.ended = True
                return None
            self._open()
            return None
        if self.live:
            ts = self.clock()
        else:
            ts = self._cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
            if self.realtime:
                self._pace(ts)
        frame = Frame(img, ts, self._index)
        self._index += 1
        return frame

    def close(self):
        self._closing.set()
        if self._cap is not None:
            self._cap.release()
            self._cap = None
        self.ended = True


class FolderSource(FrameSource):
    """The images of a folder in name order (see the module docstring for timestamps)."""

    def __init__(self, folder, fps: Optional[float] = None, clock: Callable[[], float] = time.monotonic,
                 realtime: bool = False, loop: bool = False):
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise FileNotFoundError(f"{self.folder}: not a folder")
        self.files = sorted(p for p in self.folder.iterdir() if p.suffix.lower() in IMAGE_EXTENSIONS)
        self.fps, self.clock, self.realtime, self.loop = fps, clock, realtime, loop
        self.times = self._read_times()
        self.ended = not self.files
        self._i = 0
        self._start: Optional[float] = None
        self._closing = threading.Event()

    def _read_times(self) -> dict:
        path = self.folder / "timestamps.csv"
        if not path.exists():
            return {}
        out = {}
        with open(path, newline="") as fh:
            for row in csv.DictReader(fh):
                try:
                    out[row["file"]] = float(row["t_s"])
                except (KeyError, TypeError, ValueError):
                    log.warning("%s: bad row %r", path, row)
        return out

    def read(self) -> Optional[Frame]:
        if self.ended or self._closing.is_set():
            self.ended = True
            return None
        n = len(self.files)
        if self._i >= n:
            if not self.loop:
                self.ended = True
                return None
        path = self.files[self._i % n]
        lap = self._i // n
        if path.name in self.times:
            ts = self.times[path.name]
            if lap:
                ts += lap * (max(self.times.values()) - min(self.times.values()) + (1.0 / self.fps if self.fps else 0.0))
        elif self.fps:
            ts = self._i / self.fps
        else:
            ts = self.clock()
        if self.realtime and (path.name in self.times or self.fps):
            self._pace(ts)
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None:
            log.warning("%s: not a readable image", path)
        frame = Frame(img, ts, self._i)
        self._i += 1
        return frame

    def close(self):
        self._closing.set()
        self.ended = True


def open_source(spec: Union[int, str, Path], fps: Optional[float] = None, realtime: bool = False,
                reconnect_s: float = 1.0, clock: Callable[[], float] = time.monotonic) -> FrameSource:
    """A FrameSource for a device index (int or "0"), a folder, a video file or a stream URL."""
    if isinstance(spec, str) and spec.strip().isdigit():
        spec = int(spec.strip())
    if isinstance(spec, int):
        return VideoSource(spec, clock, reconnect_s)
    if Path(spec).is_dir():
        return FolderSource(spec, fps, clock, realtime)
    return VideoSource(str(spec), clock, reconnect_s, realtime)


class TrackerThread:
    """Runs `tracker.process` on every frame of `source` in a background thread.

    `latest()` is the newest Observation (None before the first); `updated_at` is `clock()` when
    it arrived, so the control loop can judge how stale it is. When the source ends or stops
    delivering, the observation simply ages and the daemon's stale-pose failsafe acts.
    """

    def __init__(self, source: FrameSource, tracker, on_observation: Optional[Callable] = None,
                 clock: Callable[[], float] = time.monotonic, name: str = "camera-tracker"):
        self.source, self.tracker, self.on_observation, self.clock = source, tracker, on_observation, clock
        self._cond = threading.Condition()
        self._latest = None
        self.updated_at: Optional[float] = None
        self.frames = 0
        self.errors = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> "TrackerThread":
        self._thread.start()
        return self

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    @property
    def ended(self) -> bool:
        return self.source.ended

    def latest(self):
        with self._cond:
            return self._latest

    def wait_for_frames(self, count: int, timeout: float) -> bool:
        """Block until `count` frames have been processed (True) or `timeout` s passed (False)."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self.frames < count:
                left = deadline - time.monotonic()
                if left <= 0 or (not self._thread.is_alive() and self.frames < count):
                    return self.frames >= count
                self._cond.wait(min(left, 0.1))
            return True

    def stop(self, timeout: float = 10.0):
        """Stop the thread; it releases the source when its current read returns."""
        self._stop.set()
        self.source.interrupt()
        if not self._thread.is_alive() and self._thread.ident is None:
            self.source.close()                    # never started
        elif threading.current_thread() is not self._thread:
            self._thread.join(timeout)
            if self._thread.is_alive():
                log.warning("camera thread still blocked in a read after %.1f s", timeout)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def _run(self):
        while not self._stop.is_set():
            try:
                frame = self.source.read()
            except Exception:                          # a driver fault must not kill the thread
                log.exception("camera source failed")
                self.errors += 1
                frame = None
                if self._stop.wait(0.5):
                    break
            if frame is None:
                if self.source.ended:
                    log.info("camera source ended after %d frames", self.frames)
                    break
                continue
            try:
                obs = self.tracker.process(frame.image, frame.timestamp, frame.index)
            except Exception:                          # the tracker should never raise; log if it does
                log.exception("tracker failed on frame %d", frame.index)
                self.errors += 1
                continue
            with self._cond:
                self._latest = obs
                self.updated_at = self.clock()
                self.frames += 1
                self._cond.notify_all()
            if self.on_observation is not None:
                try:
                    self.on_observation(obs)
                except Exception:
                    log.exception("observation callback failed")
        self.source.close()
        with self._cond:
            self._cond.notify_all()
