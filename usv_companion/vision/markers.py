"""Colour-LED markers: blobs in a mask, and a body's pose from its bow and stern LEDs."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import cv2
import numpy as np

from ..core.model import wrap_angle
from ..core.types import Pose


@dataclass(frozen=True)
class Blob:
    """A connected region of a mask: centroid (u, v) in pixels and area in pixels."""

    u: float
    v: float
    area: float


def find_blobs(mask: np.ndarray, min_area_px: float = 1.0, max_area_px: float = math.inf,
               offset: tuple[float, float] = (0.0, 0.0)) -> list[Blob]:
    """Blobs of a binary mask, largest first; `offset` is added to the centroids (ROI origin)."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = []
    for c in contours:
        x, y, w, h = cv2.boundingRect(c)
        own = np.zeros((h, w), np.uint8)
        cv2.drawContours(own, [c], -1, 255, -1, offset=(-x, -y))
        m = cv2.moments(cv2.bitwise_and(own, mask[y:y + h, x:x + w]), binaryImage=True)
        m["m10"] += x * m["m00"]
        m["m01"] += y * m["m00"]
        area = m["m00"]
        if area < min_area_px or area > max_area_px or area <= 0:
            continue
        out.append(Blob(m["m10"] / area + offset[0], m["m01"] / area + offset[1], area))
    out.sort(key=lambda b: -b.area)
    return out


def refine_blob(hsv: np.ndarray, colour, u: float, v: float, half: int,
                min_area_px: float = 1.0, max_area_px: float = math.inf) -> Optional[Blob]:
    """The blob of `colour` nearest (u, v) in a (2 half + 1)-pixel window of a full-size HSV image."""
    h, w = hsv.shape[:2]
    x0, y0 = max(int(u) - half, 0), max(int(v) - half, 0)
    x1, y1 = min(int(u) + half + 1, w), min(int(v) + half + 1, h)
    if x1 <= x0 or y1 <= y0:
        return None
    blobs = find_blobs(colour.mask(hsv[y0:y1, x0:x1]), min_area_px, max_area_px, (x0, y0))
    if not blobs:
        return None
    return min(blobs, key=lambda b: (b.u - u) ** 2 + (b.v - v) ** 2)


@dataclass(frozen=True)
class BodyFix:
    """A body located from its markers: pose (yaw is nan for a single marker) and marker points."""

    pose: Pose
    bow_ne: tuple[float, float]
    stern_ne: Optional[tuple[float, float]]


def body_pose(bow_ne: Sequence[float], stern_ne: Sequence[float], offset_forward_m: float = 0.0,
              offset_starboard_m: float = 0.0, heading_offset_rad: float = 0.0) -> Pose:
    """Pose from bow and stern marker positions (metres): the midpoint plus a body-frame offset,
    heading along stern -> bow plus `heading_offset_rad`."""
    dn, de = bow_ne[0] - stern_ne[0], bow_ne[1] - stern_ne[1]
    yaw = math.atan2(de, dn)
    n = 0.5 * (bow_ne[0] + stern_ne[0])
    e = 0.5 * (bow_ne[1] + stern_ne[1])
    c, s = math.cos(yaw), math.sin(yaw)
    n += offset_forward_m * c - offset_starboard_m * s
    e += offset_forward_m * s + offset_starboard_m * c
    yaw = wrap_angle(yaw + heading_offset_rad)
    return Pose(n, e, yaw)


def pair_markers(bows: np.ndarray, sterns: np.ndarray, baseline_m: Optional[float], tolerance_m: float,
                 prior: Optional[tuple[float, float]] = None) -> Optional[tuple[int, int]]:
    """Indices of the (bow, stern) pair, in metres (N, 2) and (M, 2), whose separation best fits
    `baseline_m` (within `tolerance_m`), ties broken by closeness to `prior`; None if none fits."""
    best, best_score = None, math.inf
    for i, b in enumerate(bows):
        for j, s in enumerate(sterns):
            d = math.hypot(b[0] - s[0], b[1] - s[1])
            if baseline_m is not None and abs(d - baseline_m) > tolerance_m:
                continue
            if d <= 1e-6:
                continue
            score = abs(d - baseline_m) if baseline_m is not None else 0.0
            if prior is not None:
                score += 0.1 * math.hypot(0.5 * (b[0] + s[0]) - prior[0], 0.5 * (b[1] + s[1]) - prior[1])
            if score < best_score:
                best, best_score = (i, j), score
    return best
