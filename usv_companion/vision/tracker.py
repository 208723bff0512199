"""The camera tracker: one frame in, one Observation out (vessel pose, target, obstacles).

Per frame: whole-frame checks (dark, saturated, blurred frames give no pose); a colour search
on a reduced copy (`search_width_px` wide) that finds candidate LEDs and obstacle regions;
each candidate refined on the full-size image inside a small window; pixels to metres through
the calibration; target and obstacles followed by tracks (ids, velocities, turn rates).
Nothing in here raises on bad input: a frame that cannot be used yields `pose=None` and flags,
and the daemon's stale-pose failsafe takes it from there.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Optional, Union

import cv2
import numpy as np

from ..core.types import EllipseObstacle, Pose, TargetState
from .aruco import ArucoLocator
from ..config import ConfigError
from .calibration import Calibration, LedCalibration
from .markers import Blob, BodyFix, body_pose, find_blobs, pair_markers, refine_blob
from .obstacles import EllipseFit, largest_contour, obstacle_fit
from .quality import assess
from .settings import BodyConfig, TrackerConfig, load_camera_config
from .tracks import Detection, TrackSet

log = logging.getLogger(__name__)

_MAX_CANDIDATES = 8            # per LED colour and frame


@dataclass(frozen=True)
class Observation:
    """What one frame showed. `timestamp` is the frame's (the source's clock); `pose` is the
    measured vessel pose or None; `target` and `obstacles` come from their tracks (velocities,
    turn rates); `flags` say what went wrong: dark, saturated, blurred, invalid_frame,
    uncalibrated, vessel_lost, target_lost, obstacles_skipped, obstacle_clipped."""

    timestamp: float
    pose: Optional[Pose]
    target: Optional[TargetState]
    obstacles: tuple[EllipseObstacle, ...]
    flags: frozenset = frozenset()
    frame_index: int = -1
    processing_s: float = 0.0
    markers_ne: dict = field(default_factory=dict)   # bow/stern points found, for logs and debugging

    @property
    def ok(self) -> bool:
        return self.pose is not None


class Tracker:
    """Frame -> Observation with a calibration and a TrackerConfig; keeps tracks between frames."""

    def __init__(self, config: TrackerConfig, calibration: Union[Calibration, LedCalibration]):
        self.config = config
        self.led_calibration = calibration if isinstance(calibration, LedCalibration) else None
        self.calibration: Optional[Calibration] = None if self.led_calibration else calibration
        self._calibration_failures = 0
        self.target_tracks = TrackSet(config.tracks)
        self.obstacle_tracks = TrackSet(config.tracks)
        self._aruco = {}
        for name, body in (("vessel", config.vessel), ("target", config.target)):
            if body.markers == "aruco":
                self._aruco[name] = ArucoLocator(body.aruco_dictionary, body.aruco_id)
        self._last_pose: Optional[Pose] = None
        self._frames = 0
        self._scale_cache: Optional[tuple] = None

    @classmethod
    def from_yaml(cls, path, key: Optional[str] = None, calibration: Optional[Calibration] = None) -> "Tracker":
        """A tracker from a YAML camera section (`key` selects a sub-mapping, e.g. "camera")."""
        cfg = load_camera_config(path, key)
        cal = calibration or cfg.calibration
        if cal is None:
            raise ConfigError(str(path), f"{key}.calibration" if key else "calibration", "is required")
        return cls(cfg.tracker, cal)

    def reset(self):
        self.target_tracks.reset()
        self.obstacle_tracks.reset()
        self._last_pose = None

    # --- the pipeline -------------------------------------------------------------------
    def process(self, image: Optional[np.ndarray], timestamp: float, frame_index: int = -1) -> Observation:
        """One frame (BGR uint8) at `timestamp` seconds -> Observation. Never raises on bad frames."""
        t0 = time.perf_counter()
        try:
            obs = self._process(image, timestamp, frame_index)
        except cv2.error as exc:                       # a frame OpenCV cannot digest
            log.warning("frame %d unusable: %s", frame_index, exc)
            obs = self._empty(timestamp, frame_index, {"invalid_frame"})
        return _with_time(obs, time.perf_counter() - t0)

    def _empty(self, t: float, index: int, flags: set) -> Observation:
        self._last_pose = None
        return Observation(t, None, self._target_estimate(t), self._obstacle_estimates(t),
                           frozenset(flags | {"vessel_lost"}), index)

    def _process(self, image, t: float, index: int) -> Observation:
        self._frames += 1
        if (image is None or not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3
                or image.dtype != np.uint8 or image.shape[0] < 16 or image.shape[1] < 16):
            return self._empty(t, index, {"invalid_frame"})
        cfg = self.config
        h, w = image.shape[:2]
        s = min(1.0, cfg.search_width_px / w)
        small = cv2.resize(image, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA) if s < 1 else image
        # the quality checks run on a thumbnail: the search copy is one when it is as wide (one
        # reduction of the frame instead of two, and no full-size grey conversion)
        q = assess(small if small.shape[1] == min(cfg.quality.thumbnail_width_px, w) else image, cfg.quality)
        if q.flags:
            return self._empty(t, index, set(q.flags))
        if self.calibration is None and not self._self_calibrate(image):
            return self._empty(t, index, {"uncalibrated"})
        hsv_small = cv2.cvtColor(small, cv2.COLOR_BGR2HSV)
        flags: set = set()
        markers: dict = {}

        vessel = self._body("vessel", cfg.vessel, image, hsv_small, s, self._last_pose)
        pose = vessel.pose if vessel else None
        if vessel is None:
            flags.add("vessel_lost")
        else:
            markers["vessel"] = (vessel.bow_ne, vessel.stern_ne)
        self._last_pose = pose

        target_fix = None
        if cfg.target.markers != "none":
            prior = self._target_estimate(t)
            target_fix = self._body("target", cfg.target, image, hsv_small, s,
                                    Pose(prior.north, prior.east, 0.0) if prior else None)
            if target_fix is None:
                flags.add("target_lost")
            else:
                markers["target"] = (target_fix.bow_ne, target_fix.stern_ne)
                self.target_tracks.update(t, [Detection(target_fix.pose.north, target_fix.pose.east)])
                self._keep_one_target()
        target = self._target_estimate(t)

        ob = cfg.obstacles
        if ob.enabled:
            if (self._frames - 1) % ob.every_n_frames == 0:
                bodies = [(vessel.pose, cfg.vessel)] if vessel else []
                if target_fix is not None:
                    bodies.append((target_fix.pose, cfg.target))
                fits, clipped = self._segment(image, hsv_small, s, bodies)
                if clipped:
                    flags.add("obstacle_clipped")
                self.obstacle_tracks.update(t, [Detection(f.north, f.east, f.a, f.b, f.orientation) for f in fits])
            else:
                flags.add("obstacles_skipped")
                self.obstacle_tracks.expire(t)
        return Observation(t, pose, target, self._obstacle_estimates(t), frozenset(flags), index, 0.0, markers)

    def _self_calibrate(self, image) -> bool:
        try:
            self.calibration = self.led_calibration.calibrate(image)
        except ConfigError as exc:
            self._calibration_failures += 1
            if self._calibration_failures in (1, 10, 100) or self._calibration_failures % 1000 == 0:
                log.warning("camera not calibrated yet (%d frames): %s", self._calibration_failures, exc.expected)
            return False
        log.info("camera calibrated from %d LEDs, RMS residual %.1f mm",
                 len(self.led_calibration.points), self.calibration.residual_m * 1000)
        return True

    # --- bodies -------------------------------------------------------------------------
    def _body(self, name: str, body: BodyConfig, image, hsv_small, s: float, prior: Optional[Pose]) -> Optional[BodyFix]:
        if body.markers == "aruco":
            return self._aruco_body(name, body, image, prior)
        if body.markers != "leds":
            return None
        bows = self._leds(body.bow, body, image, hsv_small, s)
        if not bows:
            return None
        prior_ne = (prior.north, prior.east) if prior is not None else None
        if body.stern is None:
            pts = bows
            if prior_ne is not None:
                pts = sorted(pts, key=lambda p: (p[0] - prior_ne[0]) ** 2 + (p[1] - prior_ne[1]) ** 2)
            n, e = pts[0]
            return BodyFix(Pose(n, e, float("nan")), (n, e), None)
        sterns = self._leds(body.stern, body, image, hsv_small, s)
        if not sterns:
            return None
        pair = pair_markers(np.array(bows), np.array(sterns), body.baseline_m, body.baseline_tolerance_m, prior_ne)
        if pair is None:
            return None
        b, st = bows[pair[0]], sterns[pair[1]]
        pose = body_pose(b, st, body.offset_forward_m, body.offset_starboard_m, body.heading_offset_rad)
        return BodyFix(pose, tuple(b), tuple(st))

    def _leds(self, colour_name: str, body: BodyConfig, image, hsv_small, s: float) -> list:
        """LED centres of one colour, in metres (parallax-corrected)."""
        colour = self.config.colour(colour_name)
        coarse = find_blobs(colour.mask(hsv_small), min_area_px=max(0.5, body.min_area_px * s * s * 0.25),
                            max_area_px=body.max_area_px * s * s * 4.0)[:_MAX_CANDIDATES]
        if not coarse:
            return []
        pts = []
        for c in coarse:
            u, v = (c.u + 0.5) / s - 0.5, (c.v + 0.5) / s - 0.5
            half = int(math.ceil((math.sqrt(c.area / math.pi) + 2.0) / s)) + 2
            fine = self._refine(image, colour, u, v, half, body)
            if fine is not None:
                pts.append((fine.u, fine.v))
        if not pts:
            return []
        ne = self.calibration.to_metres(np.array(pts))
        ne = self.calibration.correct_parallax(ne, body.marker_height_m)
        return [tuple(p) for p in ne]

    @staticmethod
    def _refine(image, colour, u: float, v: float, half: int, body: BodyConfig) -> Optional[Blob]:
        h, w = image.shape[:2]
        x0, y0 = max(int(u) - half, 0), max(int(v) - half, 0)
        x1, y1 = min(int(u) + half + 1, w), min(int(v) + half + 1, h)
        if x1 <= x0 or y1 <= y0:
            return None
        hsv = cv2.cvtColor(image[y0:y1, x0:x1], cv2.COLOR_BGR2HSV)
        return _shift(refine_blob(hsv, colour, u - x0, v - y0, half, body.min_area_px, body.max_area_px), x0, y0)

    def _aruco_body(self, name: str, body: BodyConfig, image, prior: Optional[Pose]) -> Optional[BodyFix]:
        loc = self._aruco[name]
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners = None
        if prior is not None:
            u, v = self.calibration.to_pixels(np.array([[prior.north, prior.east]]))[0]
            r = 0.5 / self._mpp(image)                 # half a metre around the last pose
            h, w = gray.shape
            roi = (max(int(u - r), 0), max(int(v - r), 0), min(int(u + r) + 1, w), min(int(v + r) + 1, h))
            if roi[2] > roi[0] and roi[3] > roi[1]:
                corners = loc.corners(gray, roi)
        if corners is None:
            corners = loc.corners(gray)
        if corners is None:
            return None
        pose = loc.pose(corners, self.calibration, body.offset_forward_m, body.offset_starboard_m, body.heading_offset_rad)
        ne = self.calibration.to_metres(corners)
        return BodyFix(pose, tuple(0.5 * (ne[0] + ne[1])), tuple(0.5 * (ne[2] + ne[3])))

    def _mpp(self, image) -> float:
        h, w = image.shape[:2]
        if self._scale_cache is None or self._scale_cache[0] != (w, h):
            self._scale_cache = ((w, h), self.calibration.metres_per_pixel(((w - 1) / 2.0, (h - 1) / 2.0)))
        return self._scale_cache[1]

    def _keep_one_target(self):
        """There is one target: keep only its freshest track."""
        tracks = self.target_tracks.tracks
        if len(tracks) > 1:
            newest = max(tracks, key=lambda tr: (tr.last_seen, tr.hits))
            self.target_tracks.tracks = [newest]

    def _target_estimate(self, t: float) -> Optional[TargetState]:
        tracks = self.target_tracks.confirmed(t)
        return tracks[0].target(t) if tracks else None

    def _obstacle_estimates(self, t: float) -> tuple:
        return tuple(tr.obstacle(t) for tr in sorted(self.obstacle_tracks.confirmed(t), key=lambda tr: tr.id))

    # --- obstacles ----------------------------------------------------------------------
    def _segment(self, image, hsv_small, s: float, bodies: list) -> tuple[list, bool]:
        """Obstacle regions of each obstacle colour, fitted with enclosing ellipses (metres)."""
        cfg = self.config.obstacles
        h, w = image.shape[:2]
        mpp = self._mpp(image)
        min_area_small = cfg.min_area_m2 / (mpp * mpp) * s * s
        footprints = [self._footprint(p, b, cfg.body_margin_m) for p, b in bodies]
        fits: list[EllipseFit] = []
        clipped = False
        pad = int(math.ceil(2.0 / s)) + 2
        for name in cfg.colours:
            colour = self.config.colour(name)
            contours, _ = cv2.findContours(colour.mask(hsv_small), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            for c in contours:
                if cv2.contourArea(c) < min_area_small:
                    continue
                x, y, bw, bh = cv2.boundingRect(c)
                x0, y0 = max(int(x / s) - pad, 0), max(int(y / s) - pad, 0)
                x1, y1 = min(int((x + bw) / s) + pad, w), min(int((y + bh) / s) + pad, h)
                roi_mask = colour.mask(cv2.cvtColor(image[y0:y1, x0:x1], cv2.COLOR_BGR2HSV))
                for fp in footprints:
                    cv2.fillPoly(roi_mask, [np.round((fp - (x0, y0)) * 16).astype(np.int32)], 0, cv2.LINE_8, 4)
                contour = largest_contour(roi_mask, min_area_px=cfg.min_area_m2 / (mpp * mpp))
                if contour is None:
                    continue
                contour += (x0, y0)
                if (contour[:, 0].min() <= 0 or contour[:, 1].min() <= 0 or contour[:, 0].max() >= w - 1
                        or contour[:, 1].max() >= h - 1):
                    clipped = True
                fits.append(obstacle_fit(contour, self.calibration, cfg.fit, cfg.edge_px, cfg.margin_m))
        return fits, clipped

    def _footprint(self, pose: Pose, body: BodyConfig, margin: float) -> np.ndarray:
        """A boat's hull rectangle (a square if its heading is unknown) in image pixels."""
        L, B = body.length_m / 2.0 + margin, body.beam_m / 2.0 + margin
        yaw = pose.yaw
        if not math.isfinite(yaw):
            yaw, B = 0.0, L
        c, sn = math.cos(yaw), math.sin(yaw)
        pts = [(f, st) for f, st in ((L, -B), (L, B), (-L, B), (-L, -B))]
        ne = np.array([(pose.north + f * c - st * sn, pose.east + f * sn + st * c) for f, st in pts])
        return self.calibration.to_pixels(ne)


def _shift(b: Optional[Blob], x0: int, y0: int) -> Optional[Blob]:
    return None if b is None else Blob(b.u + x0, b.v + y0, b.area)


def _with_time(obs: Observation, dt: float) -> Observation:
    return Observation(obs.timestamp, obs.pose, obs.target, obs.obstacles, obs.flags, obs.frame_index, dt, obs.markers_ne)
