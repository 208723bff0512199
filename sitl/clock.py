"""Pacing of simulated time against the wall clock.

- `FreeRunning(speedup)`: simulated time follows speedup x wall time (1 = real time, inf = as
  fast as the machine goes). Falling more than `max_lag_s` behind re-anchors instead of bursting.
- `Lockstep(timeout_s)`: simulated time moves only when told (one control period per thruster
  command), or by one period when `timeout_s` of wall time passed without an advance.
"""

from __future__ import annotations

import math
import time
from typing import Callable


class FreeRunning:
    lockstep = False

    def __init__(self, speedup: float, period_us: int, now: Callable[[], float] = time.monotonic,
                 max_lag_s: float = 0.5):
        if not speedup > 0:
            raise ValueError("speedup must be > 0")
        self.speedup, self.period_us, self.now = speedup, period_us, now
        self.max_lag_s = max_lag_s
        self.wall0 = now()
        self.sim0_us = 0

    def periods_due(self, sim_us: int) -> int:
        """Control periods to run now to catch up with the wall clock."""
        if math.isinf(self.speedup):
            return 1 << 30
        target = self.sim0_us + (self.now() - self.wall0) * self.speedup * 1e6
        behind = (target - sim_us) / self.period_us
        if behind > self.max_lag_s * self.speedup * 1e6 / self.period_us:
            self.wall0, self.sim0_us = self.now(), sim_us        # re-anchor: no catch-up burst
            return 1
        return max(int(behind), 0)

    def wait_s(self, sim_us: int) -> float:
        """Wall seconds until the next period is due."""
        if math.isinf(self.speedup):
            return 0.0
        next_wall = self.wall0 + (sim_us + self.period_us - self.sim0_us) / (self.speedup * 1e6)
        return max(next_wall - self.now(), 0.0)


class Lockstep:
    lockstep = True

    def __init__(self, timeout_s: float, now: Callable[[], float] = time.monotonic):
        self.timeout_s, self.now = timeout_s, now
        self.last = now()

    def advanced(self):
        self.last = self.now()

    def timed_out(self) -> bool:
        return self.timeout_s > 0 and self.now() - self.last >= self.timeout_s

    def wait_s(self) -> float:
        if self.timeout_s <= 0:
            return 1.0
        return max(self.last + self.timeout_s - self.now(), 0.0)
