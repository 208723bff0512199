"""Image <-> local metres: a homography of the water plane, with optional lens distortion.

Pixels given to and returned by `Calibration` are raw image pixels. With a camera matrix and
distortion coefficients (OpenCV's model), pixels are undistorted first (`cv2.undistortPoints`)
and the homography maps undistorted pixels to (north, east) metres.

YAML (see docs/camera.md):
    points:                     # >= 4 correspondences, raw pixels -> metres
      - {u_px: 45.5, v_px: 68.0, north_m: 0.0, east_m: 0.0}
    camera_matrix: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]   # optional
    dist_coeffs: [k1, k2, p1, p2, k3]                       # optional, needs camera_matrix
    homography: [[...], [...], [...]]   # optional; computed from the points when absent
    image_size: [640, 480]              # optional
    camera_north_m / camera_east_m / camera_height_m   # optional, for parallax correction
    max_residual_m: 0.03                # fit residual above this is an error
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import cv2
import numpy as np
import yaml

from ..config import ConfigError, Section, read_yaml
from .colour import HsvRange
from .markers import find_blobs

log = logging.getLogger(__name__)

_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 40, 1e-8)


@dataclass
class Calibration:
    """Maps raw image pixels (u right, v down) to water-plane (north, east) metres and back."""

    homography: np.ndarray                          # undistorted pixel -> (north, east, 1)
    camera_matrix: Optional[np.ndarray] = None
    dist_coeffs: Optional[np.ndarray] = None
    image_size: Optional[tuple[int, int]] = None
    camera_position: Optional[tuple[float, float, float]] = None   # north, east, height (m)
    residual_m: float = float("nan")                # RMS fit residual of the points
    points: tuple = ()                              # ((u, v), (north, east)) pairs used

    def __post_init__(self):
        self.homography = np.asarray(self.homography, dtype=float).reshape(3, 3)
        self._inverse = np.linalg.inv(self.homography)
        if self.camera_matrix is not None:
            self.camera_matrix = np.asarray(self.camera_matrix, dtype=float).reshape(3, 3)
            self.dist_coeffs = np.zeros(5) if self.dist_coeffs is None else np.asarray(self.dist_coeffs, float).ravel()

    # --- construction -------------------------------------------------------------------
    @classmethod
    def fit(cls, pixels: Sequence, metres: Sequence, camera_matrix=None, dist_coeffs=None,
            image_size=None, camera_position=None, max_residual_m: float = 0.03,
            file: str = "<calibration>", key: str = "points") -> "Calibration":
        """Least-squares homography from >= 4 pixel <-> (north, east) pairs; ConfigError if unusable."""
        try:
            px = np.asarray(pixels, dtype=float).reshape(-1, 2)
            ne = np.asarray(metres, dtype=float).reshape(-1, 2)
        except (TypeError, ValueError):
            raise ConfigError(file, key, "expected pairs of numbers (u, v) and (north, east)") from None
        if len(px) != len(ne):
            raise ConfigError(file, key, f"got {len(px)} pixel points but {len(ne)} metre points")
        if len(px) < 4:
            raise ConfigError(file, key, f"expected at least 4 points, got {len(px)}")
        if not (np.all(np.isfinite(px)) and np.all(np.isfinite(ne))):
            raise ConfigError(file, key, "expected finite numbers")
        for name, pts in (("metre", ne), ("pixel", px)):
            if _degenerate(pts):
                raise ConfigError(file, key, f"the {name} points are degenerate (coincident or collinear); "
                                             "give at least 4 points spread over the plane, no 3 of them on a line")
        cal = cls(np.eye(3), camera_matrix, dist_coeffs, image_size, camera_position)
        und = cal.undistort(px)
        H, _ = cv2.findHomography(und, ne, 0)
        if H is None or not np.all(np.isfinite(H)) or abs(np.linalg.det(H)) < 1e-18:
            raise ConfigError(file, key, "no homography fits these points")
        cal = cls(H, cal.camera_matrix, cal.dist_coeffs, image_size, camera_position)
        err = cal.to_metres(px) - ne
        cal.residual_m = float(math.sqrt(np.mean(np.sum(err * err, axis=1))))
        cal.points = tuple((tuple(p), tuple(m)) for p, m in zip(px.tolist(), ne.tolist()))
        worst = int(np.argmax(np.hypot(err[:, 0], err[:, 1])))
        if cal.residual_m > max_residual_m:
            raise ConfigError(file, key, f"points do not fit one plane: RMS residual {cal.residual_m:.3f} m "
                                         f"> {max_residual_m} m (worst: point {worst}); check their order and values")
        log.info("calibration from %d points: RMS residual %.4f m", len(px), cal.residual_m)
        return cal

    # --- mapping ------------------------------------------------------------------------
    def undistort(self, px: np.ndarray) -> np.ndarray:
        """Raw pixels (N, 2) to undistorted pixels (identity without a camera matrix)."""
        px = np.asarray(px, dtype=np.float64).reshape(-1, 2)
        if self.camera_matrix is None or not np.any(self.dist_coeffs):
            return px
        out = cv2.undistortPoints(px.reshape(-1, 1, 2), self.camera_matrix, self.dist_coeffs,
                                  P=self.camera_matrix, criteria=_CRITERIA)
        return out.reshape(-1, 2)

    def distort(self, und: np.ndarray) -> np.ndarray:
        """Undistorted pixels (N, 2) to raw pixels."""
        und = np.asarray(und, dtype=np.float64).reshape(-1, 2)
        if self.camera_matrix is None or not np.any(self.dist_coeffs):
            return und
        K = self.camera_matrix
        xn = np.column_stack([(und[:, 0] - K[0, 2]) / K[0, 0], (und[:, 1] - K[1, 2]) / K[1, 1], np.ones(len(und))])
        out, _ = cv2.projectPoints(xn, np.zeros(3), np.zeros(3), K, self.dist_coeffs)
        return out.reshape(-1, 2)

    def to_metres(self, px: np.ndarray) -> np.ndarray:
        """Raw pixels (N, 2) to (north, east) metres on the water plane (N, 2)."""
        und = self.undistort(px)
        return cv2.perspectiveTransform(und.reshape(-1, 1, 2), self.homography).reshape(-1, 2)

    def to_pixels(self, ne: np.ndarray) -> np.ndarray:
        """(north, east) metres (N, 2) to raw pixels (N, 2)."""
        ne = np.asarray(ne, dtype=np.float64).reshape(-1, 1, 2)
        return self.distort(cv2.perspectiveTransform(ne, self._inverse).reshape(-1, 2))

    def metres_per_pixel(self, px) -> float:
        """Local scale (m per pixel, geometric mean of the two directions) at raw pixel `px`."""
        u, v = float(px[0]), float(px[1])
        p = np.array([[u, v], [u + 1.0, v], [u, v + 1.0]])
        m = self.to_metres(p)
        du, dv = m[1] - m[0], m[2] - m[0]
        return math.sqrt(abs(du[0] * dv[1] - du[1] * dv[0]))

    def correct_parallax(self, ne: np.ndarray, height_m: float) -> np.ndarray:
        """Points seen at `height_m` above the water, moved to where they are (needs camera_position)."""
        if self.camera_position is None or height_m == 0.0:
            return np.asarray(ne, dtype=float)
        cn, ce, ch = self.camera_position
        k = 1.0 - height_m / ch
        ne = np.asarray(ne, dtype=float).reshape(-1, 2)
        return np.column_stack([cn + (ne[:, 0] - cn) * k, ce + (ne[:, 1] - ce) * k])

    # --- YAML ---------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d: dict = {"homography": [[float(x) for x in row] for row in self.homography]}
        if self.points:
            d["points"] = [{"u_px": float(p[0]), "v_px": float(p[1]), "north_m": float(m[0]), "east_m": float(m[1])}
                           for p, m in self.points]
        if self.camera_matrix is not None:
            d["camera_matrix"] = [[float(x) for x in row] for row in self.camera_matrix]
            d["dist_coeffs"] = [float(x) for x in self.dist_coeffs]
        if self.image_size is not None:
            d["image_size"] = [int(self.image_size[0]), int(self.image_size[1])]
        if self.camera_position is not None:
            d["camera_north_m"], d["camera_east_m"], d["camera_height_m"] = (float(x) for x in self.camera_position)
        return d

    def save(self, path):
        """Write this calibration as YAML (loadable by `Calibration.load`)."""
        text = "# image <-> local metres calibration (usv_companion.vision); see docs/camera.md\n"
        text += yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None)
        Path(path).write_text(text)

    @classmethod
    def load(cls, path) -> "Calibration":
        path = Path(path)
        return cls.from_section(Section(read_yaml(path), str(path)))

    @classmethod
    def from_section(cls, sec: Section) -> "Calibration":
        """A calibration from a YAML mapping (schema in the module docstring)."""
        K = _matrix(sec, "camera_matrix", 3, 3) if sec.has("camera_matrix") else None
        dist = None
        if sec.has("dist_coeffs"):
            if K is None:
                raise ConfigError(sec.file, sec._key("dist_coeffs"), "needs camera_matrix as well")
            dist = _numbers(sec, "dist_coeffs")
            if len(dist) not in (4, 5, 8, 12, 14):
                raise ConfigError(sec.file, sec._key("dist_coeffs"), f"expected 4, 5, 8, 12 or 14 numbers, got {len(dist)}")
        size = None
        if sec.has("image_size"):
            size = _numbers(sec, "image_size")
            if len(size) != 2 or min(size) <= 0:
                raise ConfigError(sec.file, sec._key("image_size"), "expected [width_px, height_px]")
            size = (int(size[0]), int(size[1]))
        cam = None
        if any(sec.has(k) for k in ("camera_north_m", "camera_east_m", "camera_height_m")):
            cam = (sec.number("camera_north_m"), sec.number("camera_east_m"), sec.number("camera_height_m", positive=True))
        max_res = sec.number("max_residual_m", 0.03, positive=True)
        px, ne = [], []
        for i, item in enumerate(sec.items("points")):
            p = Section(item, sec.file, f"{sec._key('points')}[{i}]")
            px.append((p.number("u_px"), p.number("v_px")))
            ne.append((p.number("north_m"), p.number("east_m")))
            p.done()
        H = _matrix(sec, "homography", 3, 3) if sec.has("homography") else None
        sec.done()
        if H is None:
            if not px:
                raise ConfigError(sec.file, sec._key("points"), "is required (at least 4 points) when no homography is given")
            return cls.fit(px, ne, K, dist, size, cam, max_res, sec.file, sec._key("points"))
        if abs(np.linalg.det(H)) < 1e-18:
            raise ConfigError(sec.file, sec._key("homography"), "is singular")
        cal = cls(H, K, dist, size, cam)
        if px:
            err = cal.to_metres(np.array(px)) - np.array(ne)
            cal.residual_m = float(math.sqrt(np.mean(np.sum(err * err, axis=1))))
            cal.points = tuple((tuple(p), tuple(m)) for p, m in zip(px, ne))
            if cal.residual_m > max_res:
                raise ConfigError(sec.file, sec._key("homography"),
                                  f"disagrees with the points: RMS residual {cal.residual_m:.3f} m > {max_res} m")
        return cal


def calibrate_from_leds(image: np.ndarray, known_ne: Sequence, colour: HsvRange, camera_matrix=None,
                        dist_coeffs=None, min_area_px: float = 3.0, max_residual_m: float = 0.03) -> Calibration:
    """Find calibration LEDs of one colour in `image` and match them to known (north, east) points.

    The LEDs must be in convex position (e.g. pool corners and side midpoints). A camera looking
    down does not mirror the plane, so LEDs and points sorted by angle around their centroids
    agree up to a rotation of the order; the rotation with the least residual wins.
    Raises ConfigError naming what went wrong.
    """
    known = np.asarray(known_ne, dtype=float).reshape(-1, 2)
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    blobs = find_blobs(colour.mask(hsv), min_area_px=min_area_px)
    if len(blobs) != len(known):
        raise ConfigError("<calibration image>", "calibration_leds",
                          f"found {len(blobs)} LEDs of the calibration colour, expected {len(known)}")
    px = np.array([(b.u, b.v) for b in blobs])
    # image v points down: angles measured in (u, -v) so both sets turn the same way
    pa = np.argsort(np.arctan2(-(px[:, 1] - px[:, 1].mean()), px[:, 0] - px[:, 0].mean()))
    # (east, north) is the same handedness as (u, -v) for an overhead camera
    ka = np.argsort(np.arctan2(known[:, 0] - known[:, 0].mean(), known[:, 1] - known[:, 1].mean()))
    fits = []
    for shift in range(len(known)):
        order = np.roll(ka, shift)
        try:
            fits.append(Calibration.fit(px[pa], known[order], camera_matrix, dist_coeffs,
                                        (image.shape[1], image.shape[0]), max_residual_m=float("inf")))
        except ConfigError:
            continue
    fits.sort(key=lambda c: c.residual_m)
    if not fits or fits[0].residual_m > max_residual_m:
        res = f"{fits[0].residual_m:.3f} m" if fits else "none"
        raise ConfigError("<calibration image>", "calibration_leds",
                          f"the LEDs do not match the known points (best RMS residual {res})")
    if len(fits) > 1 and fits[1].residual_m <= max_residual_m:
        raise ConfigError("<calibration image>", "calibration_leds",
                          "the LED layout is symmetric, so the match is ambiguous; move one LED "
                          "so that no rotation maps the layout onto itself")
    return fits[0]


@dataclass(frozen=True)
class LedCalibration:
    """Calibrate from the first frame that shows LEDs of `colour` at the known `points`
    (north, east): the paper's procedure. `calibrate(image)` raises ConfigError until it works."""

    points: tuple
    colour: HsvRange
    camera_matrix: Optional[np.ndarray] = None
    dist_coeffs: Optional[np.ndarray] = None
    max_residual_m: float = 0.03

    def calibrate(self, image: np.ndarray) -> Calibration:
        return calibrate_from_leds(image, self.points, self.colour, self.camera_matrix, self.dist_coeffs,
                                   max_residual_m=self.max_residual_m)

    @classmethod
    def from_section(cls, sec: Section, colours: dict) -> "LedCalibration":
        """`leds: {colour: cyan, points: [{north_m, east_m}, ...]}` plus optional camera_matrix,
        dist_coeffs and max_residual_m beside it."""
        K = _matrix(sec, "camera_matrix", 3, 3) if sec.has("camera_matrix") else None
        dist = None
        if sec.has("dist_coeffs"):
            if K is None:
                raise ConfigError(sec.file, sec._key("dist_coeffs"), "needs camera_matrix as well")
            dist = np.array(_numbers(sec, "dist_coeffs"))
        max_res = sec.number("max_residual_m", 0.03, positive=True)
        leds = sec.section("leds", required=True)
        name = leds.string("colour", "cyan")
        if name not in colours:
            raise ConfigError(sec.file, leds._key("colour"), f"unknown colour {name!r}; known: {', '.join(sorted(colours))}")
        pts = []
        for i, item in enumerate(leds.items("points")):
            p = Section(item, sec.file, f"{leds._key('points')}[{i}]")
            pts.append((p.number("north_m"), p.number("east_m")))
            p.done()
        leds.done()
        sec.done()
        if len(pts) < 4:
            raise ConfigError(sec.file, leds._key("points"), f"expected at least 4 LED positions, got {len(pts)}")
        if _degenerate(np.array(pts)):
            raise ConfigError(sec.file, leds._key("points"), "the LED positions are degenerate (collinear)")
        return cls(tuple(pts), colours[name], K, dist, max_res)


def _degenerate(pts: np.ndarray) -> bool:
    c = pts - pts.mean(axis=0)
    sv = np.linalg.svd(c, compute_uv=False)
    if sv[0] <= 1e-12 or sv[1] / sv[0] < 1e-3:
        return True
    # no homography from 4 points with 3 on a line
    if len(pts) == 4:
        scale = sv[0] ** 2
        for i in range(4):
            q = np.delete(pts, i, axis=0)
            d1, d2 = q[1] - q[0], q[2] - q[0]
            area = abs(d1[0] * d2[1] - d1[1] * d2[0])
            if area < 1e-6 * scale:
                return True
    return False


def _numbers(sec: Section, key: str) -> list:
    v = sec.items(key)
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v):
        raise ConfigError(sec.file, sec._key(key), "expected a list of finite numbers")
    return [float(x) for x in v]


def _matrix(sec: Section, key: str, rows: int, cols: int) -> np.ndarray:
    v = sec.items(key)
    ok = len(v) == rows and all(isinstance(r, list) and len(r) == cols and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in r) for r in v)
    if not ok:
        raise ConfigError(sec.file, sec._key(key), f"expected a {rows}x{cols} matrix of finite numbers")
    return np.array(v, dtype=float)
