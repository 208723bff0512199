"""How far behind the daemon runs: the wait of each pose from its arrival to its turn.

Pure. `observe(seconds)` takes one measurement; `summary()` gives the count, mean, max and the
share beyond a few thresholds (for the exit line, the soak script and the benchmarks).
"""

from __future__ import annotations

from bisect import bisect_right

#: upper edges (s) of the histogram's bins; the last bin holds everything above
LAG_BINS_S = (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)


class LagMeter:
    def __init__(self):
        self.n = 0
        self.total_s = 0.0
        self.max_s = 0.0
        self.last_s = 0.0
        self.bins = [0] * (len(LAG_BINS_S) + 1)

    def observe(self, lag_s: float) -> None:
        lag_s = max(lag_s, 0.0)
        self.n += 1
        self.total_s += lag_s
        self.last_s = lag_s
        self.max_s = max(self.max_s, lag_s)
        self.bins[bisect_right(LAG_BINS_S, lag_s)] += 1

    def quantile(self, q: float) -> float:
        """Upper bin edge below which a share q of the measurements lie (inf: the last bin)."""
        if self.n == 0:
            return 0.0
        need, acc = q * self.n, 0
        for i, c in enumerate(self.bins):
            acc += c
            if acc >= need:
                return LAG_BINS_S[i] if i < len(LAG_BINS_S) else float("inf")
        return float("inf")

    def summary(self) -> dict:
        return {"poses": self.n, "mean_s": self.total_s / self.n if self.n else 0.0, "max_s": self.max_s,
                "p99_below_s": self.quantile(0.99)}
