"""`ObstacleSet`: obstacles prepared once as arrays, so that thousands of them cost the planner
a few vectorised operations per step instead of a Python loop."""

from __future__ import annotations

from typing import Iterator, Sequence

import numpy as np

from .types import EllipseObstacle


class ObstacleSet:
    """An immutable collection of ellipses with struct-of-arrays views (uninflated)."""

    __slots__ = ("items", "index", "north", "east", "a", "b", "cos", "sin")

    def __init__(self, obstacles: Sequence[EllipseObstacle]):
        self.items = tuple(obstacles)
        self.index = {ob.id: i for i, ob in enumerate(self.items)}
        arr = np.array([(o.north, o.east, o.a, o.b, o.orientation) for o in self.items],
                       dtype=float).reshape(-1, 5)
        self.north, self.east, self.a, self.b = arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3]
        self.cos, self.sin = np.cos(arr[:, 4]), np.sin(arr[:, 4])

    @staticmethod
    def of(obstacles) -> "ObstacleSet":
        return obstacles if isinstance(obstacles, ObstacleSet) else ObstacleSet(obstacles)

    def __len__(self) -> int:
        return len(self.items)

    def __iter__(self) -> Iterator[EllipseObstacle]:
        return iter(self.items)

    def __getitem__(self, i: int) -> EllipseObstacle:
        return self.items[i]
