"""An overhead camera for the SITL: renders the scene and serves it as MJPEG over HTTP.

The renderer draws, from a pinhole camera looking down at the water (NED, surface at d = 0):
a pool (water with tile lines) on a grey deck, calibration LEDs at known pool positions, the
obstacles, the target and the vessel (hull, bow and stern LEDs, optionally an ArUco tag).

How a scene ellipse is drawn (so a tracker can be checked against it):
- `obstacle_shape: rectangle` (default, like the paper's flat squares and rectangles): the
  rectangle inscribed in the ellipse, half-sides a/sqrt(2) and b/sqrt(2), rotated by the
  ellipse orientation. The ellipse is then the rectangle's smallest enclosing ellipse.
- `obstacle_shape: ellipse`: the ellipse itself, filled.

Realism knobs, all seeded: sensor noise, Gaussian blur, ambient lighting changes (slow swing
and per-frame flicker, applied to reflective surfaces; LEDs are emitters), vignetting, radial
and tangential lens distortion (OpenCV's model). `MjpegServer` streams frames like an IP camera
(multipart/x-mixed-replace); `FrameWriter` writes them to a folder with their timestamps.
"""

from __future__ import annotations

import http.server
import logging
import math
import socketserver
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from usv_companion.extras import require

cv2 = require("cv2", "the SITL's overhead camera (usv-sitl --camera, sitl.camera)")

from usv_companion.config import ConfigError, Section
from usv_companion.core.types import EllipseObstacle, Pose, TargetState
from usv_companion.scenario import Scenario, TargetMotion

log = logging.getLogger(__name__)

#: Colours (BGR) the renderer paints with, by name.
PALETTE = {
    "deck": (90, 90, 90),
    "water": (140, 100, 35),
    "tile": (118, 82, 28),
    "white": (235, 235, 235),
    "yellow": (30, 200, 230),
    "dark_blue": (100, 40, 15),
    "light_yellow": (150, 225, 240),
    "red": (30, 30, 255),
    "green": (40, 255, 40),
    "magenta": (255, 40, 255),
    "orange": (0, 140, 255),
    "cyan": (255, 255, 0),
    "black": (0, 0, 0),
}

_SHIFT = 4                 # sub-pixel bits for cv2 drawing
_ONE = 1 << _SHIFT
_SUPER = 8                 # supersampling of shape edges
_NOISE_FIELDS = 4          # seeded noise fields, sampled at seeded offsets
_NOISE_PAD = 64


@dataclass(frozen=True)
class BodyLook:
    """How a boat is painted: hull colour, LED colours and the LEDs' distance from the centre."""

    hull: str
    bow_led: str
    stern_led: str


@dataclass(frozen=True)
class CameraSettings:
    """Everything the overhead camera renders and how (SI units, angles in radians)."""

    width_px: int = 640
    height_px: int = 480
    rate_hz: float = 1.0 / 0.06
    height_m: float = 3.0                 # camera above the water
    centre_north_m: float = 1.525         # the point below the camera
    centre_east_m: float = 2.44
    view_width_m: float = 5.7             # ground width across the image at the nadir
    yaw_rad: float = 0.0                  # image "up" direction, clockwise from north
    tilt_rad: float = 0.0                 # rotation about the image x axis (0 = straight down)
    dist_coeffs: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)   # k1 k2 p1 p2 k3
    noise_sigma: float = 0.0              # sensor noise, grey levels (0-255)
    blur_sigma_px: float = 0.0
    light_swing: float = 0.0              # ambient gain 1 + swing * sin(2 pi t / period)
    light_period_s: float = 20.0
    light_flicker: float = 0.0            # per-frame random ambient gain, standard deviation
    vignetting: float = 0.0               # brightness lost at the image corners (0-1)
    seed: int = 0
    jpeg_quality: int = 90
    pool_north_m: float = 3.05            # pool from (0, 0) to (pool_north_m, pool_east_m)
    pool_east_m: float = 4.88
    tile_m: float = 0.5                   # tile line spacing (0 = none)
    # pool corners and two side points, placed so that no rotation maps the set onto itself
    calibration_leds: tuple = ((0.0, 0.0), (0.0, 1.22), (0.0, 4.88),
                               (3.05, 4.88), (3.05, 2.44), (3.05, 0.0))
    calibration_led_colour: str = "cyan"
    led_radius_m: float = 0.025
    led_offset_m: float = 0.17            # bow LED this far ahead of the centre, stern behind
    obstacle_shape: str = "rectangle"     # "rectangle" (inscribed) or "ellipse"
    obstacle_colours: tuple = ("white", "yellow")   # cycled over the obstacles in order
    vessel: BodyLook = BodyLook("dark_blue", "red", "green")
    target: BodyLook = BodyLook("light_yellow", "magenta", "orange")
    draw_target: bool = True
    aruco_id: Optional[int] = None        # an ArUco tag on the vessel, top edge toward the bow
    aruco_dictionary: str = "DICT_4X4_50"
    aruco_size_m: float = 0.15            # black square side; a white quiet zone is added


class CameraModel:
    """Pinhole camera over the water plane: metres (north, east) <-> pixels, OpenCV's lens model."""

    def __init__(self, s: CameraSettings):
        self.width, self.height = s.width_px, s.height_px
        f = s.width_px * s.height_m / s.view_width_m
        self.K = np.array([[f, 0.0, (s.width_px - 1) / 2.0],
                           [0.0, f, (s.height_px - 1) / 2.0],
                           [0.0, 0.0, 1.0]])
        self.dist = np.array(s.dist_coeffs, dtype=float)
        cy, sy = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
        r0 = np.array([[-sy, cy, 0.0], [-cy, -sy, 0.0], [0.0, 0.0, 1.0]])
        ct, st = math.cos(s.tilt_rad), math.sin(s.tilt_rad)
        rx = np.array([[1.0, 0.0, 0.0], [0.0, ct, -st], [0.0, st, ct]])
        self.R = rx @ r0
        self.C = np.array([s.centre_north_m, s.centre_east_m, -s.height_m])
        self.t = -self.R @ self.C
        # water plane d = 0: ideal pixel ~ K [r1 r2 t] (north, east, 1)
        self.H_ideal = self.K @ np.column_stack([self.R[:, 0], self.R[:, 1], self.t])
        self.H_ideal /= self.H_ideal[2, 2]

    @property
    def distorted(self) -> bool:
        return bool(np.any(self.dist != 0.0))

    def pixels(self, ne: np.ndarray) -> np.ndarray:
        """Pixel coordinates (with lens distortion) of points (N, 2) north, east on the water."""
        ne = np.asarray(ne, dtype=float).reshape(-1, 2)
        obj = np.column_stack([ne, np.zeros(len(ne))])
        rvec, _ = cv2.Rodrigues(self.R)
        px, _ = cv2.projectPoints(obj, rvec, self.t, self.K, self.dist)
        return px.reshape(-1, 2)

    def calibration(self):
        """The exact calibration (homography, camera matrix, distortion) as a vision Calibration."""
        from usv_companion.vision.calibration import Calibration
        return Calibration(homography=np.linalg.inv(self.H_ideal),
                           camera_matrix=self.K.copy() if self.distorted else None,
                           dist_coeffs=self.dist.copy() if self.distorted else None,
                           image_size=(self.width, self.height))


def _body_to_world(pose: Pose, pts: np.ndarray) -> np.ndarray:
    """Body points (forward, starboard) to (north, east)."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    fwd, stb = pts[:, 0], pts[:, 1]
    return np.column_stack([pose.north + fwd * c - stb * s, pose.east + fwd * s + stb * c])


def _circle(n: float, e: float, r: float, k: int = 24) -> np.ndarray:
    a = np.linspace(0.0, 2 * math.pi, k, endpoint=False)
    return np.column_stack([n + r * np.cos(a), e + r * np.sin(a)])


def ellipse_outline(ob: EllipseObstacle, k: int = 180) -> np.ndarray:
    """Points (north, east) on an obstacle's ellipse."""
    a = np.linspace(0.0, 2 * math.pi, k, endpoint=False)
    return _oriented(ob, ob.a * np.cos(a), ob.b * np.sin(a))


def inscribed_rectangle(ob: EllipseObstacle) -> np.ndarray:
    """Corners (north, east) of the rectangle whose smallest enclosing ellipse is `ob`."""
    p, q = ob.a / math.sqrt(2.0), ob.b / math.sqrt(2.0)
    return _oriented(ob, np.array([p, p, -p, -p]), np.array([q, -q, -q, q]))


def _oriented(ob: EllipseObstacle, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    c, s = math.cos(ob.orientation), math.sin(ob.orientation)
    return np.column_stack([ob.north + u * c - v * s, ob.east + u * s + v * c])


def target_heading(motion: TargetMotion, t: float) -> float:
    """Heading of the target's motion at t (while holding, the heading it will move off on)."""
    for tt in (t, max(t, motion.hold_s) + 1e-3):
        s = motion.state(tt)
        if math.hypot(s.vn, s.ve) > 1e-9:
            return math.atan2(s.ve, s.vn)
    return 0.0


class OverheadRenderer:
    """Renders BGR frames of a Scenario at time t with the vessel at a given true pose."""

    def __init__(self, scenario: Optional[Scenario] = None, settings: CameraSettings = CameraSettings(),
                 vessel_length_m: Optional[float] = None, vessel_beam_m: Optional[float] = None):
        self.scenario, self.settings = scenario, settings
        vessel = scenario.pilot.vessel if scenario is not None else None
        self.length = vessel_length_m or (vessel.length_m if vessel else 0.45)
        self.beam = vessel_beam_m or (vessel.beam_m if vessel else 0.20)
        self.camera = CameraModel(settings)
        s = settings
        self._pad = self._padding()
        px, py = self._pad
        self._H = self.camera.H_ideal.copy()
        self._H[0] += px * self._H[2]
        self._H[1] += py * self._H[2]
        self._size = (s.width_px + 2 * px, s.height_px + 2 * py)
        self._background = self._draw_background()
        self._maps = self._distortion_maps() if self.camera.distorted else None
        self._vignette = self._vignette_map() if s.vignetting > 0 else None
        self._tag = self._make_tag() if s.aruco_id is not None else None
        self._noise: Optional[np.ndarray] = None

    # --- static parts -------------------------------------------------------------------
    def _padding(self) -> tuple[int, int]:
        """Canvas margin so that a distorted view only samples drawn pixels."""
        s = self.settings
        if not any(s.dist_coeffs):
            return 0, 0
        u, v = np.meshgrid(np.linspace(0, s.width_px - 1, 33), np.linspace(0, s.height_px - 1, 33))
        ideal = self._undistort(np.column_stack([u.ravel(), v.ravel()]))
        px = max(0.0, -ideal[:, 0].min(), ideal[:, 0].max() - (s.width_px - 1))
        py = max(0.0, -ideal[:, 1].min(), ideal[:, 1].max() - (s.height_px - 1))
        return int(math.ceil(px)) + 4, int(math.ceil(py)) + 4

    def _undistort(self, px: np.ndarray) -> np.ndarray:
        crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 50, 1e-9)
        out = cv2.undistortPoints(px.reshape(-1, 1, 2).astype(np.float64), self.camera.K,
                                  self.camera.dist, P=self.camera.K, criteria=crit)
        return out.reshape(-1, 2)

    def _distortion_maps(self):
        s = self.settings
        u, v = np.meshgrid(np.arange(s.width_px, dtype=np.float64), np.arange(s.height_px, dtype=np.float64))
        ideal = self._undistort(np.column_stack([u.ravel(), v.ravel()]))
        mx = (ideal[:, 0] + self._pad[0]).reshape(s.height_px, s.width_px).astype(np.float32)
        my = (ideal[:, 1] + self._pad[1]).reshape(s.height_px, s.width_px).astype(np.float32)
        return cv2.convertMaps(mx, my, cv2.CV_16SC2)

    def _vignette_map(self) -> np.ndarray:
        s = self.settings
        u, v = np.meshgrid(np.linspace(-1, 1, s.width_px), np.linspace(-1, 1, s.height_px))
        r2 = (u * u + v * v) / 2.0
        g = 1.0 - s.vignetting * r2
        return np.repeat(g[:, :, None], 3, axis=2).astype(np.float32)

    def _to_canvas(self, ne: np.ndarray) -> np.ndarray:
        """Canvas pixel coordinates (float) of points (north, east)."""
        p = cv2.perspectiveTransform(np.asarray(ne, float).reshape(-1, 1, 2), self._H)
        return p.reshape(-1, 2)

    def _fill(self, img: np.ndarray, ne: np.ndarray, colour):
        """Fill a polygon given in metres with exact area coverage at its edges.

        OpenCV's own anti-aliased fill grows shapes by about 0.6 px, which would bias every
        measured size; instead the polygon's coverage is computed on an 8x finer grid in its
        bounding box, averaged down (INTER_AREA) and alpha-blended, as a camera integrates light.
        """
        px = self._to_canvas(ne)
        h, w = img.shape[:2]
        x0, y0 = np.floor(px.min(axis=0) - 1).astype(int)
        x1, y1 = np.ceil(px.max(axis=0) + 2).astype(int)
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
        if x1 <= x0 or y1 <= y0:
            return
        f = _SUPER
        # fine-grid pixel i covers canvas [x0 + i / f - 0.5, x0 + (i + 1) / f - 0.5]; its centre:
        fine = (px - np.array([x0, y0]) + 0.5) * f - 0.5
        mask = np.zeros(((y1 - y0) * f, (x1 - x0) * f), np.uint8)
        cv2.fillPoly(mask, [np.round(fine * _ONE).astype(np.int32)], 255, lineType=cv2.LINE_8, shift=_SHIFT)
        alpha = cv2.resize(mask, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
        roi = img[y0:y1, x0:x1].astype(np.float32)
        a = alpha[:, :, None]
        img[y0:y1, x0:x1] = (roi + (np.array(colour, np.float32) - roi) * a + 0.5).astype(np.uint8)

    def _draw_background(self) -> np.ndarray:
        s = self.settings
        w, h = self._size
        img = np.empty((h, w, 3), np.uint8)
        img[:] = PALETTE["deck"]
        pool = np.array([[0, 0], [0, s.pool_east_m], [s.pool_north_m, s.pool_east_m], [s.pool_north_m, 0]])
        self._fill(img, pool, PALETTE["water"])
        if s.tile_m > 0:
            half = 0.01
            for n in np.arange(s.tile_m, s.pool_north_m - 1e-9, s.tile_m):
                self._fill(img, np.array([[n - half, 0], [n - half, s.pool_east_m],
                                          [n + half, s.pool_east_m], [n + half, 0]]), PALETTE["tile"])
            for e in np.arange(s.tile_m, s.pool_east_m - 1e-9, s.tile_m):
                self._fill(img, np.array([[0, e - half], [0, e + half],
                                          [s.pool_north_m, e + half], [s.pool_north_m, e - half]]), PALETTE["tile"])
        return img

    def _make_tag(self) -> np.ndarray:
        s = self.settings
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, s.aruco_dictionary))
        bits = d.markerSize + 2
        cell = 10
        tag = cv2.aruco.generateImageMarker(d, s.aruco_id, bits * cell)
        return cv2.copyMakeBorder(tag, cell, cell, cell, cell, cv2.BORDER_CONSTANT, value=255)

    # --- per frame ----------------------------------------------------------------------
    def render(self, t: float, pose: Pose, frame_index: Optional[int] = None) -> np.ndarray:
        """The frame at scenario time t with the vessel at `pose` (true pose, metres/radians)."""
        sc = self.scenario
        if sc is None:
            raise ValueError("render() needs a scenario; use render_scene() without one")
        target = sc.target.state(t) if self.settings.draw_target else None
        heading = target_heading(sc.target, t)
        return self.render_scene(pose, sc.obstacles_at(t), target, heading, t, frame_index)

    def render_scene(self, pose: Optional[Pose], obstacles: Sequence[EllipseObstacle],
                     target: Optional[TargetState] = None, target_heading_rad: float = 0.0,
                     t: float = 0.0, frame_index: Optional[int] = None) -> np.ndarray:
        """A frame of explicit scene content; `frame_index` seeds the noise (default from t)."""
        s = self.settings
        if frame_index is None:
            frame_index = int(round(t * s.rate_hz))
        rng = np.random.default_rng([s.seed, frame_index & 0xFFFFFFFF])
        img = self._background.copy()
        colours = s.obstacle_colours or ("white",)
        for i, ob in enumerate(obstacles):
            shape = inscribed_rectangle(ob) if s.obstacle_shape == "rectangle" else ellipse_outline(ob)
            self._fill(img, shape, PALETTE[colours[i % len(colours)]])
        bodies = []
        if target is not None:
            bodies.append((Pose(target.north, target.east, target_heading_rad), s.target, False))
        if pose is not None:
            bodies.append((pose, s.vessel, self._tag is not None))
        for body, look, tag in bodies:
            self._fill(img, _body_to_world(body, self._hull()), PALETTE[look.hull])
            if tag:
                self._draw_tag(img, body)
        gain = 1.0 + s.light_swing * math.sin(2 * math.pi * t / s.light_period_s)
        if s.light_flicker > 0:
            gain += s.light_flicker * rng.standard_normal()
        if abs(gain - 1.0) > 1e-6:
            img = cv2.convertScaleAbs(img, alpha=max(gain, 0.0))
        for body, look, _ in bodies:
            for off, name in ((s.led_offset_m, look.bow_led), (-s.led_offset_m, look.stern_led)):
                n, e = _body_to_world(body, np.array([[off, 0.0]]))[0]
                self._fill(img, _circle(n, e, s.led_radius_m), PALETTE[name])
        for n, e in s.calibration_leds:
            self._fill(img, _circle(n, e, s.led_radius_m), PALETTE[s.calibration_led_colour])
        img = self._finish(img, rng)
        return img

    def _hull(self) -> np.ndarray:
        L, B = self.length / 2.0, self.beam / 2.0
        return np.array([[L, 0.0], [0.55 * L, B], [-L, 0.85 * B], [-L, -0.85 * B], [0.55 * L, -B]])

    def _draw_tag(self, img: np.ndarray, pose: Pose):
        s = self.settings
        tag = self._tag
        full = s.aruco_size_m * tag.shape[0] / (tag.shape[0] - 20)   # with the quiet zone
        h = full / 2.0
        # tag image corners TL, TR, BR, BL; top edge toward the bow, right toward starboard
        body = np.array([[h, -h], [h, h], [-h, h], [-h, -h]])
        dst = self._to_canvas(_body_to_world(pose, body)).astype(np.float32)
        n = tag.shape[0]
        src = np.array([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]], np.float32)
        x0, y0 = np.floor(dst.min(axis=0)).astype(int) - 2
        x1, y1 = np.ceil(dst.max(axis=0)).astype(int) + 2
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, img.shape[1]), min(y1, img.shape[0])
        if x1 <= x0 or y1 <= y0:
            return
        M = cv2.getPerspectiveTransform(src, dst - np.array([x0, y0], np.float32))
        size = (x1 - x0, y1 - y0)
        warped = cv2.warpPerspective(tag, M, size, flags=cv2.INTER_LINEAR)
        alpha = cv2.warpPerspective(np.full_like(tag, 255), M, size, flags=cv2.INTER_LINEAR)
        roi = img[y0:y1, x0:x1].astype(np.float32)
        a = (alpha.astype(np.float32) / 255.0)[:, :, None]
        roi = roi * (1 - a) + warped.astype(np.float32)[:, :, None] * 0.92 * a
        img[y0:y1, x0:x1] = np.clip(roi, 0, 255).astype(np.uint8)

    def _finish(self, img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        s = self.settings
        if self._maps is not None:
            img = cv2.remap(img, self._maps[0], self._maps[1], cv2.INTER_LINEAR)
        elif self._pad != (0, 0):
            px, py = self._pad
            img = img[py:py + s.height_px, px:px + s.width_px]
        if self._vignette is not None:
            img = cv2.multiply(img.astype(np.float32), self._vignette)
        if s.blur_sigma_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), s.blur_sigma_px)
        if img.dtype != np.uint8:
            img = np.clip(img, 0, 255).astype(np.uint8)
        if s.noise_sigma > 0:
            img = self._add_noise(img, rng)
        return np.ascontiguousarray(img)

    def _add_noise(self, img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Gaussian sensor noise: a window at a seeded offset into one of a few seeded noise
        fields (drawing a fresh field per frame would cost more than the rest of the frame)."""
        h, w = img.shape[:2]
        if self._noise is None or self._noise.shape[1:3] != (h + _NOISE_PAD, w + _NOISE_PAD):
            nrng = np.random.default_rng([self.settings.seed, 0x4E4F495345])
            field = nrng.standard_normal((_NOISE_FIELDS, h + _NOISE_PAD, w + _NOISE_PAD, 3), dtype=np.float32)
            self._noise = np.round(field * np.float32(self.settings.noise_sigma)).astype(np.int16)
        k = int(rng.integers(_NOISE_FIELDS))
        dy, dx = (int(x) for x in rng.integers(_NOISE_PAD, size=2))
        noisy = cv2.add(img.astype(np.int16), self._noise[k, dy:dy + h, dx:dx + w], dtype=cv2.CV_16S)
        return np.clip(noisy, 0, 255, out=noisy).astype(np.uint8)

    # --- truth for calibration and tests ------------------------------------------------
    def calibration_pixels(self) -> np.ndarray:
        """Where the calibration LEDs appear in the image (pixels, with lens distortion)."""
        return self.camera.pixels(np.array(self.settings.calibration_leds, dtype=float))


# --- settings from YAML --------------------------------------------------------------------
def camera_settings_from(sec: Section) -> CameraSettings:
    """CameraSettings from a YAML mapping (keys as the dataclass fields; angles as *_deg/_rad)."""
    d = CameraSettings()
    kw: dict = {}
    for key in ("width_px", "height_px", "seed", "jpeg_quality"):
        if sec.has(key):
            kw[key] = sec.integer(key)
    for key in ("rate_hz", "height_m", "view_width_m", "blur_sigma_px", "noise_sigma",
                "light_swing", "light_period_s", "light_flicker", "vignetting", "pool_north_m",
                "pool_east_m", "tile_m", "led_radius_m", "led_offset_m", "aruco_size_m"):
        if sec.has(key):
            kw[key] = sec.number(key, minimum=0.0)
    for key in ("centre_north_m", "centre_east_m"):
        if sec.has(key):
            kw[key] = sec.number(key)
    kw["yaw_rad"] = sec.angle("yaw", d.yaw_rad)
    kw["tilt_rad"] = sec.angle("tilt", d.tilt_rad)
    if sec.has("dist_coeffs"):
        dc = sec.items("dist_coeffs")
        if len(dc) not in (4, 5, 8) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in dc):
            raise ConfigError(sec.file, sec._key("dist_coeffs"), "expected 4, 5 or 8 numbers (k1 k2 p1 p2 [k3 ...])")
        kw["dist_coeffs"] = tuple(float(x) for x in dc)
    if sec.has("obstacle_shape"):
        kw["obstacle_shape"] = sec.string("obstacle_shape", choices=("rectangle", "ellipse"))
    if sec.has("obstacle_colours"):
        cols = sec.items("obstacle_colours")
        for c in cols:
            if c not in PALETTE:
                raise ConfigError(sec.file, sec._key("obstacle_colours"), f"unknown colour {c!r}; known: {', '.join(PALETTE)}")
        kw["obstacle_colours"] = tuple(cols)
    if sec.has("calibration_leds"):
        pts = []
        for i, p in enumerate(sec.items("calibration_leds")):
            ps = Section(p, sec.file, f"{sec._key('calibration_leds')}[{i}]")
            pts.append((ps.number("north_m"), ps.number("east_m")))
            ps.done()
        kw["calibration_leds"] = tuple(pts)
    if sec.has("draw_target"):
        kw["draw_target"] = sec.boolean("draw_target")
    if sec.has("aruco_id"):
        v = sec.raw("aruco_id")
        kw["aruco_id"] = None if v is None else sec.integer("aruco_id")
    if sec.has("aruco_dictionary"):
        name = sec.string("aruco_dictionary")
        if not hasattr(cv2.aruco, name):
            raise ConfigError(sec.file, sec._key("aruco_dictionary"), f"unknown ArUco dictionary {name!r}")
        kw["aruco_dictionary"] = name
    sec.done()
    return CameraSettings(**kw)


# --- output: MJPEG over HTTP and folders ---------------------------------------------------
class _Latest:
    """The newest frame, JPEG-encoded once, shared by every client."""

    def __init__(self, provider: Optional[Callable[[], Optional[np.ndarray]]], quality: int):
        self.provider, self.quality = provider, quality
        self._lock = threading.Condition()
        self._frame: Optional[np.ndarray] = None
        self._seq = 0
        self._jpeg: Optional[bytes] = None
        self._jpeg_seq = -1

    def publish(self, frame: np.ndarray):
        with self._lock:
            self._frame, self._seq = frame, self._seq + 1
            self._lock.notify_all()

    def jpeg(self, after_seq: int, timeout: float) -> tuple[Optional[bytes], int]:
        """A frame newer than `after_seq`, waiting up to `timeout`, or the provider's next frame."""
        if self.provider is not None:
            frame = self.provider()
            if frame is None:
                return None, after_seq
            self.publish(frame)
        with self._lock:
            if self._seq <= after_seq:
                self._lock.wait(timeout)
            if self._frame is None or self._seq <= after_seq:
                return None, after_seq
            if self._jpeg_seq != self._seq:
                ok, buf = cv2.imencode(".jpg", self._frame, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
                self._jpeg, self._jpeg_seq = (buf.tobytes() if ok else None), self._seq
            return self._jpeg, self._seq


class MjpegServer:
    """An IP camera on `host:port`: `/stream.mjpg` (multipart/x-mixed-replace) and `/snapshot.jpg`.

    Frames come from `frame_provider()` (called at `rate_hz` for each client; may return None)
    or from `publish(frame)`. `port=0` picks a free port; `start()` returns the bound port.
    """

    BOUNDARY = "frame"

    def __init__(self, frame_provider: Optional[Callable[[], Optional[np.ndarray]]] = None,
                 host: str = "127.0.0.1", port: int = 0, rate_hz: float = 1.0 / 0.06, quality: int = 90):
        self.host, self.port, self.rate_hz = host, port, rate_hz
        self._latest = _Latest(frame_provider, quality)
        self._httpd: Optional[socketserver.ThreadingMixIn] = None
        self._thread: Optional[threading.Thread] = None
        self._stopping = threading.Event()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/stream.mjpg"

    def publish(self, frame: np.ndarray):
        """Make `frame` (BGR) the newest one served."""
        self._latest.publish(frame)

    def start(self) -> int:
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):
                path = self.path.split("?")[0]
                if path in ("/", "/stream.mjpg", "/video", "/mjpeg"):
                    server._stream(self)
                elif path in ("/snapshot.jpg", "/frame.jpg"):
                    server._snapshot(self)
                else:
                    self.send_error(404)

            def log_message(self, fmt, *args):
                log.debug("mjpeg %s: " + fmt, self.address_string(), *args)

        self._stopping.clear()
        self._httpd = http.server.ThreadingHTTPServer((self.host, self.port), Handler)
        self._httpd.daemon_threads = True
        self.port = self._httpd.server_address[1]
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.05},
                                        name="mjpeg-server", daemon=True)
        self._thread.start()
        log.info("MJPEG camera on %s", self.url)
        return self.port

    def stop(self):
        self._stopping.set()
        with self._latest._lock:
            self._latest._lock.notify_all()
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()
            self._httpd = None
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()

    def _stream(self, h: http.server.BaseHTTPRequestHandler):
        h.send_response(200)
        h.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={self.BOUNDARY}")
        h.send_header("Cache-Control", "no-cache, no-store")
        h.send_header("Pragma", "no-cache")
        h.send_header("Connection", "close")
        h.end_headers()
        period = 1.0 / self.rate_hz if self.rate_hz > 0 else 0.0
        seq, next_t = 0, time.monotonic()
        try:
            while not self._stopping.is_set():
                data, seq = self._latest.jpeg(seq, timeout=0.5)
                if data is not None:
                    h.wfile.write(b"--%s\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n"
                                  % (self.BOUNDARY.encode(), len(data)) + data + b"\r\n")
                    h.wfile.flush()
                next_t += period
                delay = next_t - time.monotonic()
                if delay > 0:
                    self._stopping.wait(delay)       # pacing at the camera rate
                else:
                    next_t = time.monotonic()
        except (BrokenPipeError, ConnectionResetError, OSError):
            log.debug("mjpeg client left")

    def _snapshot(self, h: http.server.BaseHTTPRequestHandler):
        data, _ = self._latest.jpeg(0, timeout=1.0)
        if data is None:
            h.send_error(503, "no frame yet")
            return
        h.send_response(200)
        h.send_header("Content-Type", "image/jpeg")
        h.send_header("Content-Length", str(len(data)))
        h.end_headers()
        h.wfile.write(data)


class FrameWriter:
    """Writes frames to a folder as `frame_000000.png` ... plus `timestamps.csv` (name, t)."""

    def __init__(self, folder, ext: str = ".png"):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.ext, self.count = ext, 0
        self._csv = open(self.folder / "timestamps.csv", "w")
        self._csv.write("file,t_s\n")

    def write(self, frame: np.ndarray, t: float) -> Path:
        path = self.folder / f"frame_{self.count:06d}{self.ext}"
        if not cv2.imwrite(str(path), frame):
            raise OSError(f"cannot write {path}")
        self._csv.write(f"{path.name},{t:.6f}\n")
        self._csv.flush()
        self.count += 1
        return path

    def close(self):
        self._csv.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class SitlCamera:
    """The SITL's IP camera: feed it the true state with `update(t, pose)`; it serves frames of the
    scene as MJPEG on `host:port` (`url`), and optionally writes every camera frame to a folder.

    `update` only stores the state (cheap, safe from the simulation loop); frames are rendered
    in the server's thread when a client reads, at most once per camera period of sim time, so
    a SITL nobody watches pays nothing. With `record_dir`, `update` renders and writes each new
    camera frame (frame k at t >= k / rate_hz) in the caller's thread.
    """

    def __init__(self, scenario: Scenario, settings: CameraSettings = CameraSettings(),
                 host: str = "127.0.0.1", port: int = 0, record_dir=None):
        self.renderer = OverheadRenderer(scenario, settings)
        self.settings = settings
        self._lock = threading.Lock()
        self._state: Optional[tuple[float, Pose]] = None
        self._cache: Optional[tuple[int, np.ndarray]] = None
        self._writer = FrameWriter(record_dir) if record_dir is not None else None
        self._recorded = -1
        self.server = MjpegServer(self.frame, host, port, settings.rate_hz, settings.jpeg_quality)

    @property
    def url(self) -> str:
        return self.server.url

    def start(self) -> int:
        """Start serving; returns the bound port."""
        return self.server.start()

    def stop(self):
        self.server.stop()
        if self._writer is not None:
            self._writer.close()

    def update(self, t: float, pose: Pose):
        """The simulation's time (s) and the vessel's true pose."""
        with self._lock:
            self._state = (t, pose)
        if self._writer is not None:
            k = int(math.floor(t * self.settings.rate_hz + 1e-9))
            if k > self._recorded:
                self._recorded = k
                self._writer.write(self._render(k, t, pose), t)

    def frame(self) -> Optional[np.ndarray]:
        """The camera frame for the latest state (None before the first update)."""
        with self._lock:
            state = self._state
        if state is None:
            return None
        t, pose = state
        return self._render(int(math.floor(t * self.settings.rate_hz + 1e-9)), t, pose)

    def _render(self, k: int, t: float, pose: Pose) -> np.ndarray:
        cache = self._cache
        if cache is not None and cache[0] == k:
            return cache[1]
        img = self.renderer.render(t, pose, frame_index=k)
        self._cache = (k, img)
        return img
