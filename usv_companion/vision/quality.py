"""Whole-frame checks that decide whether a frame can be trusted: too dark, saturated, blurred."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class QualityConfig:
    min_mean_level: float = 20.0          # mean grey level below this: "dark"
    max_saturated_fraction: float = 0.25  # share of pixels >= 250: above this, "saturated"
    min_sharpness: float = 0.15           # edge sharpness below this: "blurred" (0 disables)
    thumbnail_width_px: int = 320


@dataclass(frozen=True)
class FrameQuality:
    mean_level: float
    saturated_fraction: float
    sharpness: float
    flags: frozenset

    @property
    def usable(self) -> bool:
        return not self.flags


def _percentiles(img_u8: np.ndarray, qs) -> list[float]:
    """Percentiles (0-100) of a uint8 image, from its histogram (much faster than np.percentile)."""
    hist = cv2.calcHist([img_u8], [0], None, [256], [0, 256]).ravel()
    cdf = np.cumsum(hist) / max(hist.sum(), 1.0)
    return [float(np.searchsorted(cdf, q / 100.0)) for q in qs]


def sharpness(gray: np.ndarray) -> float:
    """How steep the strongest edges are relative to the image's contrast (about 0.4 for a crisp
    edge, falling as blur spreads it): the 99.5th percentile of the gradient magnitude over the
    1st-99th percentile grey range."""
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
    mag = cv2.convertScaleAbs(cv2.magnitude(gx, gy), alpha=1.0 / 8.0)
    lo, hi = _percentiles(gray, (1.0, 99.0))
    contrast = hi - lo
    if contrast < 1.0:
        return 0.0
    return _percentiles(mag, (99.5,))[0] / contrast


def assess(image: np.ndarray, cfg: QualityConfig = QualityConfig()) -> FrameQuality:
    """Measure a BGR (or grey) frame on a small thumbnail and flag what is wrong with it."""
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    h, w = gray.shape[:2]
    tw = min(cfg.thumbnail_width_px, w)
    thumb = cv2.resize(gray, (tw, max(1, round(h * tw / w))), interpolation=cv2.INTER_AREA) if tw < w else gray
    mean = float(cv2.mean(thumb)[0])
    sat = float(np.count_nonzero(thumb >= 250)) / thumb.size
    flags = set()
    if mean < cfg.min_mean_level:
        flags.add("dark")
    if sat > cfg.max_saturated_fraction:
        flags.add("saturated")
    sharp = sharpness(thumb) if cfg.min_sharpness > 0 and not flags else float("nan")
    if cfg.min_sharpness > 0 and not flags and sharp < cfg.min_sharpness:
        flags.add("blurred")
    return FrameQuality(mean, sat, sharp, frozenset(flags))
