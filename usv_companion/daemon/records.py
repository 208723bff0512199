"""The decision log's records and the small timing helper the daemon's parts share."""

from __future__ import annotations

from collections import Counter, deque


class DecisionLog:
    """JSONL records (`type` plus fields) waiting for the runner to write them.

    With `enabled` False (logs.decisions: false) nothing is kept.
    """

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self.pending: deque = deque()

    def add(self, record_type: str, **fields) -> None:
        if self.enabled:
            self.pending.append({"type": record_type, **fields})


class Periodic:
    """Deadlines of periodic jobs on one clock: `due(job, now, period)` is True at most once a
    period (and at once for a job never run, or after `reset`)."""

    def __init__(self):
        self._next: Counter = Counter()

    def due(self, job: str, now: float, period: float) -> bool:
        if now >= self._next[job]:
            self._next[job] = now + period
            return True
        return False

    def reset(self) -> None:
        self._next.clear()
