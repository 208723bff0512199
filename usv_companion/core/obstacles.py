"""`ObstacleSet`: obstacles prepared once as arrays, so that thousands of them cost the planner
a few vectorised operations per step instead of a Python loop."""

from __future__ import annotations

from typing import Iterator, Sequence

import numpy as np

from .types import EllipseObstacle


class ObstacleSet:
    """An immutable collection of ellipses with struct-of-arrays views (uninflated)."""

    __slots__ = ("items", "index", "north", "east", "a", "b", "cos", "sin", "moving", "_static")

    def __init__(self, obstacles: Sequence[EllipseObstacle]):
        self.items = tuple(obstacles)
        self.index = {ob.id: i for i, ob in enumerate(self.items)}
        arr = np.array([(o.north, o.east, o.a, o.b, o.orientation) for o in self.items],
                       dtype=float).reshape(-1, 5)
        self.north, self.east, self.a, self.b = arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3]
        self.cos, self.sin = np.cos(arr[:, 4]), np.sin(arr[:, 4])
        self.moving = tuple(o for o in self.items if o.vn or o.ve or o.turn_rate)
        self._static = np.array([not (o.vn or o.ve or o.turn_rate) for o in self.items], dtype=bool)

    @staticmethod
    def of(obstacles) -> "ObstacleSet":
        return obstacles if isinstance(obstacles, ObstacleSet) else ObstacleSet(obstacles)

    def static_near(self, north: float, east: float, reach_m: float) -> list[EllipseObstacle]:
        """The static ellipses whose boundary may lie within `reach_m` of (north, east): centre
        distance less the larger semi-axis under `reach_m`."""
        close = np.hypot(self.north - north, self.east - east) - np.maximum(self.a, self.b) < reach_m
        return [self.items[i] for i in np.flatnonzero(close & self._static).tolist()]

    def __len__(self) -> int:
        return len(self.items)

    def __iter__(self) -> Iterator[EllipseObstacle]:
        return iter(self.items)

    def __getitem__(self, i: int) -> EllipseObstacle:
        return self.items[i]
