"""Obstacle segmentation: a colour region's contour, in metres, enclosed by an ellipse.

`cv2.fitEllipse` fits the contour points in a least-squares sense, so parts of the shape stick
out of its ellipse. Here the ellipse always ENCLOSES the contour:
- `moments` (default): the ellipse of the region's second moments, scaled until every hull
  point is inside. It is the smallest enclosing ellipse for ellipses and rectangles (and any
  shape symmetric about its axes); for others it encloses but may be a little larger.
- `minimal`: the minimum-area enclosing ellipse (Khachiyan's algorithm on the convex hull).
Fits are made in metres (the contour mapped through the calibration), so perspective and lens
distortion do not bend them. The semi-axes then grow by `edge_px` pixels (a contour runs
through the centres of the boundary pixels, half a pixel inside the edge) and by a margin.
Orientation follows the NED convention: semi-major axis angle from north toward east.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from ..core.enclosing import wrap_half_turn


@dataclass(frozen=True)
class EllipseFit:
    """Centre (m), semi-axes a >= b (m), orientation (rad, from north toward east, in (-pi/2, pi/2])."""

    north: float
    east: float
    a: float
    b: float
    orientation: float

    def grown(self, margin_m: float) -> "EllipseFit":
        return EllipseFit(self.north, self.east, self.a + margin_m, self.b + margin_m, self.orientation)


def _from_shape(cn: float, ce: float, cov: np.ndarray) -> tuple[float, float, float, np.ndarray]:
    """Principal axes of a 2x2 (north, east) matrix: (major var, minor var, orientation, rotation)."""
    w, V = np.linalg.eigh(cov)
    major = V[:, 1]
    theta = wrap_half_turn(math.atan2(major[1], major[0]))
    return float(w[1]), float(w[0]), theta, V


def moments_ellipse(contour_ne: np.ndarray) -> EllipseFit:
    """The second-moment ellipse of a contour's convex hull (N, 2), scaled to enclose every point.

    The hull, not the contour: a bite taken out of the outline (a boat lying over the edge)
    does not shift the centre or tilt the axes."""
    pts = np.asarray(contour_ne, dtype=np.float64).reshape(-1, 2)
    hull = cv2.convexHull(pts.astype(np.float32)).reshape(-1, 2).astype(np.float64) if len(pts) >= 3 else pts
    m = cv2.moments(hull.astype(np.float32).reshape(-1, 1, 2))
    if abs(m["m00"]) > 1e-12:
        cn, ce = m["m10"] / m["m00"], m["m01"] / m["m00"]
        cov = np.array([[m["mu20"], m["mu11"]], [m["mu11"], m["mu02"]]]) / m["m00"]
    else:                                   # a degenerate (sliver) contour: use the points
        cn, ce = pts.mean(axis=0)
        cov = np.cov(pts.T) if len(pts) > 1 else np.eye(2) * 1e-12
    return _scaled_to_enclose(hull if len(hull) else pts, cn, ce, cov)


def _scaled_to_enclose(pts: np.ndarray, cn: float, ce: float, cov: np.ndarray) -> EllipseFit:
    va, vb, theta, _ = _from_shape(cn, ce, cov)
    va, vb = max(va, 1e-12), max(vb, 1e-12)
    c, s = math.cos(theta), math.sin(theta)
    dn, de = pts[:, 0] - cn, pts[:, 1] - ce
    u, v = dn * c + de * s, -dn * s + de * c
    k = math.sqrt(float(np.max(u * u / va + v * v / vb)))
    k = max(k, 1e-9)
    return EllipseFit(float(cn), float(ce), k * math.sqrt(va), k * math.sqrt(vb), theta)


def minimal_ellipse(points_ne: np.ndarray, tol: float = 1e-5, max_iter: int = 1000) -> EllipseFit:
    """The minimum-area ellipse enclosing points (N, 2) (Khachiyan), scaled to enclose exactly."""
    pts = np.asarray(points_ne, dtype=np.float64).reshape(-1, 2)
    if len(pts) >= 3:
        hull = cv2.convexHull(pts.astype(np.float32)).reshape(-1, 2).astype(np.float64)
        if len(hull) >= 3:
            pts_h = hull
        else:
            pts_h = pts
    else:
        pts_h = pts
    if len(pts_h) < 3:
        return moments_ellipse(pts)
    origin = pts_h.mean(axis=0)
    P = (pts_h - origin).T                       # 2 x N
    n = P.shape[1]
    Q = np.vstack([P, np.ones(n)])
    u = np.full(n, 1.0 / n)
    for _ in range(max_iter):
        X = (Q * u) @ Q.T
        M = np.einsum("ij,ji->i", Q.T, np.linalg.solve(X, Q))
        j = int(np.argmax(M))
        step = (M[j] - 3.0) / (3.0 * (M[j] - 1.0))
        if step <= tol:
            break
        u *= 1.0 - step
        u[j] += step
    c = P @ u
    cov = (P * u) @ P.T - np.outer(c, c)         # shape matrix up to the factor d = 2
    return _scaled_to_enclose(pts_h, origin[0] + c[0], origin[1] + c[1], cov)


def enclosing_ellipse(contour_ne: np.ndarray, method: str = "moments") -> EllipseFit:
    """An ellipse enclosing a contour given in metres; `method` is "moments" or "minimal"."""
    if method == "minimal":
        return minimal_ellipse(contour_ne)
    return moments_ellipse(contour_ne)


def largest_contour(mask: np.ndarray, min_area_px: float = 0.0) -> Optional[np.ndarray]:
    """The largest external contour of a mask, as (N, 2) float pixel points, or None."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    c = max(contours, key=cv2.contourArea)
    if cv2.contourArea(c) < min_area_px or len(c) < 3:
        return None
    return c.reshape(-1, 2).astype(np.float64)


def obstacle_fit(contour_px: np.ndarray, calibration, method: str = "moments", edge_px: float = 0.5,
                 margin_m: float = 0.0) -> EllipseFit:
    """The enclosing ellipse, in metres, of a contour given in raw image pixels."""
    ne = calibration.to_metres(contour_px)
    fit = enclosing_ellipse(ne, method)
    if edge_px:
        centre_px = contour_px.mean(axis=0)
        fit = fit.grown(edge_px * calibration.metres_per_pixel(centre_px))
    return fit.grown(margin_m) if margin_m else fit
