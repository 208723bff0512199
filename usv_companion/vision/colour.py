"""Colour classes as HSV ranges (OpenCV scale: H 0-179, S and V 0-255) and their masks."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class HsvRange:
    """An HSV box; a hue range with `h_lo > h_hi` wraps through 0 (reds)."""

    h_lo: int
    h_hi: int
    s_lo: int = 0
    s_hi: int = 255
    v_lo: int = 0
    v_hi: int = 255

    def mask(self, hsv: np.ndarray) -> np.ndarray:
        """255 where a pixel of the HSV image lies in the range, else 0."""
        if self.h_lo <= self.h_hi:
            return cv2.inRange(hsv, (self.h_lo, self.s_lo, self.v_lo), (self.h_hi, self.s_hi, self.v_hi))
        lo = cv2.inRange(hsv, (0, self.s_lo, self.v_lo), (self.h_hi, self.s_hi, self.v_hi))
        hi = cv2.inRange(hsv, (self.h_lo, self.s_lo, self.v_lo), (179, self.s_hi, self.v_hi))
        return cv2.bitwise_or(lo, hi)


#: Default colour classes, matched to the bundled SITL camera's palette. LEDs are bright and
#: saturated; obstacle paints are reflective, so their ranges are wide in brightness.
DEFAULT_COLOURS: dict[str, HsvRange] = {
    "red": HsvRange(170, 8, 130, 255, 150, 255),
    "orange": HsvRange(10, 20, 150, 255, 150, 255),
    "green": HsvRange(50, 72, 130, 255, 150, 255),
    "cyan": HsvRange(82, 98, 130, 255, 170, 255),
    "magenta": HsvRange(140, 162, 130, 255, 150, 255),
    "yellow": HsvRange(22, 34, 140, 255, 100, 255),
    "white": HsvRange(0, 179, 0, 55, 150, 255),
}
