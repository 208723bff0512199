"""Camera tracker: overhead-camera frames to vessel pose, target and ellipse obstacles (OpenCV).

Typical use::

    from usv_companion.vision import Tracker, open_source, TrackerThread
    tracker = Tracker.from_yaml("mission.yaml", key="camera")
    thread = TrackerThread(open_source("http://127.0.0.1:8080/stream.mjpg"), tracker).start()
    obs = thread.latest()          # Observation(timestamp, pose, target, obstacles, flags) or None
"""

from ..extras import require

require("cv2", "the camera tracker (usv_companion.vision)")

from .calibration import Calibration, calibrate_from_leds  # noqa: E402
from .colour import DEFAULT_COLOURS, HsvRange  # noqa: E402
from .settings import (BodyConfig, CameraConfig, ObstacleConfig, SourceConfig, TrackerConfig,
                       camera_config_from, load_camera_config, tracker_config_from)  # noqa: E402
from .tracker import Observation, Tracker  # noqa: E402

__all__ = ["Calibration", "calibrate_from_leds", "DEFAULT_COLOURS", "HsvRange", "BodyConfig",
           "CameraConfig", "ObstacleConfig", "SourceConfig", "TrackerConfig", "camera_config_from",
           "load_camera_config", "tracker_config_from", "Observation", "Tracker"]
