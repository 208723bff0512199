"""The camera tracker (usv_companion.vision) as a daemon input.

The tracker runs in its own thread (TrackerThread); the daemon's loop polls for the newest
Observation and stamps it with the vehicle time at which it arrived (frames carry the
camera's own clock). A frame without a pose (dark, saturated, blurred, marker lost) simply
brings none, so the stale-pose failsafe acts when they persist.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from ..config import ConfigError, Section
from ..core.types import EllipseObstacle

#: camera obstacle ids are offset so that they cannot clash with other sources'
CAMERA_ID_OFFSET = 50000


class CameraInput:
    def __init__(self, raw: dict, mission_file: str):
        from ..vision import Tracker, camera_config_from

        sec = Section(raw, mission_file, "inputs.camera")
        self.cfg = camera_config_from(sec, Path(mission_file).parent)
        if self.cfg.source.spec is None:
            raise ConfigError(mission_file, "inputs.camera.source", "is required (device, file, URL or folder)")
        if self.cfg.calibration is None:
            raise ConfigError(mission_file, "inputs.camera.calibration", "is required")
        self.tracker = Tracker(self.cfg.tracker, self.cfg.calibration)
        self.thread = None
        self._seen = None
        self.obstacles: tuple[EllipseObstacle, ...] = ()

    def start(self):
        from ..vision.sources import TrackerThread, open_source

        s = self.cfg.source
        self.thread = TrackerThread(open_source(s.spec, s.fps, s.realtime, s.reconnect_s), self.tracker).start()

    def poll(self):
        """The newest Observation not seen before, or None."""
        if self.thread is None:
            return None
        obs = self.thread.latest()
        if obs is None or obs.frame_index == self._seen:
            return None
        self._seen = obs.frame_index
        self.obstacles = tuple(o._replace(id=o.id + CAMERA_ID_OFFSET) for o in obs.obstacles)
        return obs

    def obstacles_at(self, t: Optional[float]) -> list[EllipseObstacle]:
        return list(self.obstacles)

    def stop(self):
        if self.thread is not None:
            self.thread.stop()
            self.thread = None
