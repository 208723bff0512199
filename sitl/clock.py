"""Pacing of simulated time against the wall clock.

- `FreeRunning(speedup)`: simulated time follows speedup x wall time (1 = real time, inf = as
  fast as the machine goes). Falling more than `max_lag_s` behind re-anchors instead of bursting.
- `Lockstep(timeout_s, idle_speedup)`: simulated time moves one control period per thruster
  command. Once `timeout_s` of wall time passed without one, nobody is stepping the world (a
  ground station alone, a companion that stopped): it then runs at `idle_speedup` x wall time
  until the next command, or with `idle_speedup` 0 advances one period per `timeout_s`.
  `timeout_s` 0: never on its own (byte-identical repeatable runs).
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

    def __init__(self, timeout_s: float, now: Callable[[], float] = time.monotonic,
                 idle_speedup: float = 0.0, period_us: int = 10_000, max_lag_s: float = 0.5):
        if idle_speedup < 0 or math.isnan(idle_speedup):
            raise ValueError("idle_speedup must be >= 0")
        self.timeout_s, self.now = timeout_s, now
        self.idle_speedup, self.period_us, self.max_lag_s = idle_speedup, period_us, max_lag_s
        self.last = now()                  # wall time of the last advance
        self.last_command = self.last      # wall time of the last thruster command
        self._idle_anchor: float | None = None
        self._idle_periods = 0

    def commanded(self):
        """A thruster command arrived (it advances the world itself): not idle any more."""
        self.last_command = self.now()
        self._idle_anchor = None

    def advanced(self):
        self.last = self.now()
        if self._idle_anchor is not None:
            self._idle_periods += 1

    def idle(self) -> bool:
        return self.timeout_s > 0 and self.now() - self.last_command >= self.timeout_s

    def periods_due(self) -> int:
        """Periods to run now on the clock's own account (0 while a companion steps it)."""
        if not self.idle():
            return 0
        now = self.now()
        if self.idle_speedup <= 0:
            return 1 if now - self.last >= self.timeout_s else 0
        if math.isinf(self.idle_speedup):
            return 1 << 30
        if self._idle_anchor is None:
            self._idle_anchor, self._idle_periods = self.last_command + self.timeout_s, 0
        target = int((now - self._idle_anchor) * self.idle_speedup * 1e6 / self.period_us + 1e-6) + 1
        if (target - self._idle_periods) * self.period_us > self.max_lag_s * self.idle_speedup * 1e6:
            self._idle_anchor, self._idle_periods = now, 0          # re-anchor: no catch-up burst
            return 1
        return max(target - self._idle_periods, 0)

    def wait_s(self) -> float:
        """Wall seconds until the clock itself may advance (or 1 s when it never does)."""
        if self.timeout_s <= 0:
            return 1.0
        now = self.now()
        if not self.idle():
            return max(self.last_command + self.timeout_s - now, 0.0)
        if self.idle_speedup <= 0:
            return max(self.last + self.timeout_s - now, 0.0)
        if math.isinf(self.idle_speedup) or self._idle_anchor is None:
            return 0.0
        next_wall = self._idle_anchor + self._idle_periods * self.period_us / (self.idle_speedup * 1e6)
        return max(next_wall - now, 0.0)
