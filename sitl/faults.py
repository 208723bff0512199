"""Seeded faults: scheduled ones (pose dropouts, a GPS jump, a failed propeller) and link
impairments (packet loss, latency and jitter, on simulated time so lockstep stays repeatable)."""

from __future__ import annotations

import heapq
from typing import Any

import numpy as np

from .config import Faults


class FaultSchedule:
    """What the schedule says at simulated time t (seconds)."""

    def __init__(self, faults: Faults):
        self.f = faults

    def pose_dropped(self, t: float) -> bool:
        return any(w.start_s <= t < w.end_s for w in self.f.pose_dropouts)

    def gps_offset(self, t: float) -> tuple[float, float]:
        j = self.f.gps_jump
        if j is None or t < j.at_s or (j.duration_s is not None and t >= j.at_s + j.duration_s):
            return 0.0, 0.0
        return j.north_m, j.east_m

    def failed_propeller(self, t: float) -> str | None:
        p = self.f.propeller_failure
        return p.propeller if p is not None and t >= p.at_s else None


class Impairment:
    """One direction of a link: drops packets with probability `loss` and delays the rest by
    latency + U(0, jitter) simulated seconds. `offer` queues, `due` releases in time order."""

    def __init__(self, rng: np.random.Generator, loss: float = 0.0, latency_s: float = 0.0,
                 jitter_s: float = 0.0):
        self.rng, self.loss, self.latency_s, self.jitter_s = rng, loss, latency_s, jitter_s
        self._queue: list[tuple[int, int, Any]] = []
        self._seq = 0
        self.dropped = 0

    @property
    def active(self) -> bool:
        return self.loss > 0.0 or self.latency_s > 0.0 or self.jitter_s > 0.0 or bool(self._queue)

    def offer(self, item: Any, now_us: int) -> bool:
        """Queue an item sent at now_us; False if it was lost."""
        if self.loss > 0.0 and self.rng.random() < self.loss:
            self.dropped += 1
            return False
        delay = self.latency_s
        if self.jitter_s > 0.0:
            delay += self.rng.random() * self.jitter_s
        self._seq += 1
        heapq.heappush(self._queue, (now_us + int(round(delay * 1e6)), self._seq, item))
        return True

    def due(self, now_us: int) -> list:
        out = []
        while self._queue and self._queue[0][0] <= now_us:
            out.append(heapq.heappop(self._queue)[2])
        return out
