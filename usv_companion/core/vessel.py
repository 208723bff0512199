"""A vessel as the core sees it: model coefficients, geometry and propellers."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Sequence

from .model import ModelParams, PAPER_MODEL


@dataclass(frozen=True)
class ThrusterCurve:
    """Monotone piecewise-linear map between normalised command in [-1, 1] and force (N).

    `points` are (command, force) pairs sorted by command, strictly increasing in both.
    """

    points: tuple[tuple[float, float], ...]

    def __post_init__(self):
        cmds = [c for c, _ in self.points]
        forces = [f for _, f in self.points]
        if len(self.points) < 2:
            raise ValueError("a thruster curve needs at least two points")
        if any(b <= a for a, b in zip(cmds, cmds[1:])) or any(b <= a for a, b in zip(forces, forces[1:])):
            raise ValueError("thruster curve points must increase strictly in command and force")
        if cmds[0] < -1.0 or cmds[-1] > 1.0:
            raise ValueError("thruster curve commands must lie in [-1, 1]")

    @cached_property
    def _cmds(self) -> tuple[float, ...]:
        return tuple(c for c, _ in self.points)

    @cached_property
    def _forces(self) -> tuple[float, ...]:
        return tuple(f for _, f in self.points)

    @staticmethod
    def linear(max_forward_n: float, max_reverse_n: float) -> "ThrusterCurve":
        return ThrusterCurve(((-1.0, -max_reverse_n), (0.0, 0.0), (1.0, max_forward_n)))

    @property
    def max_forward_n(self) -> float:
        return self.points[-1][1]

    @property
    def max_reverse_n(self) -> float:
        return -self.points[0][1]

    def force(self, command: float) -> float:
        """Force (N) produced by a normalised command (clipped to the curve's range)."""
        return _interp(command, self._cmds, self._forces)

    def command(self, force_n: float) -> float:
        """Normalised command that produces `force_n` (clipped to the curve's range)."""
        return _interp(force_n, self._forces, self._cmds)


def _interp(x: float, xs: Sequence[float], ys: Sequence[float]) -> float:
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect.bisect_right(xs, x) - 1
    u = (x - xs[i]) / (xs[i + 1] - xs[i])
    return ys[i] + u * (ys[i + 1] - ys[i])


@dataclass(frozen=True)
class Vessel:
    """Everything the controller and the plant need to know about a boat."""

    name: str = "paper_usv"
    model: ModelParams = PAPER_MODEL
    separation_m: float = 0.07          # B, distance between the propellers
    length_m: float = 0.45
    beam_m: float = 0.20
    thrusters: ThrusterCurve = field(default_factory=lambda: ThrusterCurve.linear(2.2, 2.2))
    thruster_time_constant_s: float = 0.0
    max_surge_force_n: float = math.inf     # optional wrench limits (paper Sec. 4.2)
    max_yaw_moment_nm: float = math.inf
    min_turn_speed_mps: float = 0.0         # a boat that cannot pivot turns at least this fast

    @property
    def max_forward_n(self) -> float:
        return self.thrusters.max_forward_n

    @property
    def max_reverse_n(self) -> float:
        return self.thrusters.max_reverse_n
