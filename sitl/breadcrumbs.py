"""The path SMART_RTL retraces (Rover's AP_SmartRTL, simplified).

While armed, a point is kept each time the boat has moved SRTL_ACCURACY metres from the last
one, starting where it was armed. When SRTL_POINTS are used up the path is thinned (every second
point dropped, the first kept), where Rover would simplify and prune loops; with SRTL_POINTS 0
SMART_RTL is unavailable. SMART_RTL takes the points back from the newest to the first.
"""

from __future__ import annotations

import math
from typing import Optional


class Breadcrumbs:
    def __init__(self):
        self.points: list[tuple[float, float]] = []
        self.active = False

    def reset(self, north: float, east: float, capacity: int):
        """Start a new path at the arming position."""
        self.points = [(north, east)] if capacity > 0 else []
        self.active = capacity > 0

    def update(self, north: float, east: float, accuracy_m: float, capacity: int) -> bool:
        """Record the position if it is far enough from the last point; True if recorded."""
        if not self.active or capacity <= 0:
            return False
        if not self.points:                      # used up by SMART_RTL: start again here
            self.points.append((north, east))
            return True
        last = self.points[-1]
        if math.hypot(north - last[0], east - last[1]) < max(accuracy_m, 1e-3):
            return False
        if len(self.points) >= capacity:
            self.points = self.points[:1] + self.points[2::2]
            if len(self.points) >= capacity:
                return False                     # no room even after thinning
        self.points.append((north, east))
        return True

    def pop(self) -> Optional[tuple[float, float]]:
        """The next point back toward the start (None when the path is used up)."""
        return self.points.pop() if self.points else None
