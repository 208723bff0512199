"""ArUco tags as body markers: position and heading from a tag's four corners.

The tag lies flat on the body with its top edge toward the bow. Its corners go through the
calibration to metres one by one (so perspective and lens distortion are handled); the centre
is the mean of the four, the heading the least-squares rotation of the tag's square onto them.
"""

from __future__ import annotations

import logging
import math
from typing import Optional

import cv2
import numpy as np

from ..core.types import Pose
from .markers import body_pose

log = logging.getLogger(__name__)


class ArucoLocator:
    """Finds one tag (or the first one, `marker_id=None`) and returns the body's pose."""

    def __init__(self, dictionary: str = "DICT_4X4_50", marker_id: Optional[int] = None):
        self.marker_id = marker_id
        dic = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
        self._full = cv2.aruco.ArucoDetector(dic, self._params(0.01))
        # perimeter limits are relative to the searched image: a small window needs larger ones
        self._window = cv2.aruco.ArucoDetector(dic, self._params(0.05))

    @staticmethod
    def _params(min_perimeter_rate: float):
        p = cv2.aruco.DetectorParameters()
        # line fits along the contour: on small tags (~20 px) several times more precise than SUBPIX
        p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_CONTOUR
        # small tags (~3 px per cell): sample each cell more finely before reading its bit
        p.perspectiveRemovePixelPerCell = 8
        p.minMarkerPerimeterRate = min_perimeter_rate
        return p

    def corners(self, gray: np.ndarray, roi: Optional[tuple[int, int, int, int]] = None) -> Optional[np.ndarray]:
        """Pixel corners (4, 2) TL, TR, BR, BL of the tag in a grey image (or in `roi` x0, y0, x1, y1)."""
        x0 = y0 = 0
        img, detector = gray, self._full
        if roi is not None:
            x0, y0, x1, y1 = roi
            img, detector = gray[y0:y1, x0:x1], self._window
            if img.size == 0:
                return None
        found, ids, _ = detector.detectMarkers(img)
        if ids is None:
            return None
        for c, i in zip(found, ids.ravel()):
            if self.marker_id is None or int(i) == self.marker_id:
                return c.reshape(4, 2).astype(np.float64) + np.array([x0, y0], dtype=np.float64)
        return None

    def pose(self, corners_px: np.ndarray, calibration, offset_forward_m: float = 0.0,
             offset_starboard_m: float = 0.0, heading_offset_rad: float = 0.0) -> Pose:
        """The body pose from tag corners in raw pixels."""
        ne = calibration.to_metres(corners_px)
        centre = ne.mean(axis=0)
        q = ne - centre
        # corners TL, TR, BR, BL in body axes (forward, starboard): least-squares rotation
        p = np.array([[1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0]])
        yaw = math.atan2(float(np.sum(p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0])),
                         float(np.sum(p[:, 0] * q[:, 0] + p[:, 1] * q[:, 1])))
        c, s = math.cos(yaw), math.sin(yaw)
        return body_pose(centre + (c, s), centre - (c, s), offset_forward_m, offset_starboard_m, heading_offset_rad)
