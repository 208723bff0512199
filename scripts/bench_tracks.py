#!/usr/bin/env python3
"""Benchmark of the daemon's obstacle tracks with `merge_touching` (the real-boat mission's
default): the time of `ObstacleTracks.active(t)` per 50 Hz control step at 10, 50 and 200
tracks, and of the touching groups in it alone (`core.enclosing.TouchingGroups`, as `active`
keeps one, timed on the same extrapolated tracks with its own memory, on the steps where
`active` asks it: the tracks moved); the rest is mostly the enclosing ellipses of groups with
a moving member, computed
anew (warm-started) whenever carrying the last one along would grow it by more than
merge_tolerance_m (`core.group_enclosures.GroupEnclosures`). Prints figures; asserts nothing.

The scene is a harbour: 70 % of the tracks are moored boats in rows of 2-4 touching hulls
(static, re-reported every 0.5 s as a chart or range sensor would), 30 % vessels under way at
0.3-1.5 m/s (reported at 5 Hz with their velocity, as AIS or the dialect would).

    python scripts/bench_tracks.py [--seconds 4] [--tracks 10 50 200]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from usv_companion.core.enclosing import TouchingGroups  # noqa: E402
from usv_companion.core.types import EllipseObstacle  # noqa: E402
from usv_companion.daemon.tracks import ObstacleTracks  # noqa: E402


def harbour(n: int, seed: int = 0, moving_fraction: float = 0.3):
    """(static ellipses, moving ellipses) of a harbour with n obstacles."""
    rng = np.random.default_rng(seed)
    side = 15.0 * math.sqrt(n)
    static, moving = [], []
    n_static = int(round((1.0 - moving_fraction) * n))
    k = 1
    while len(static) < n_static:
        row = int(rng.integers(2, 5))
        n0, e0 = rng.uniform(-side / 2, side / 2, 2)
        phi = float(rng.uniform(-math.pi / 2, math.pi / 2))
        a, b = float(rng.uniform(2.0, 4.0)), float(rng.uniform(0.8, 1.5))
        for j in range(min(row, n_static - len(static))):     # side by side, touching
            off = j * 2.0 * b * 0.98
            static.append(EllipseObstacle(k, float(n0 - off * math.sin(phi)), float(e0 + off * math.cos(phi)),
                                          a, b, phi))
            k += 1
    while len(static) + len(moving) < n:
        n0, e0 = rng.uniform(-side / 2, side / 2, 2)
        speed, course = rng.uniform(0.3, 1.5), rng.uniform(-math.pi, math.pi)
        a = float(rng.uniform(2.0, 8.0))
        moving.append(EllipseObstacle(k, float(n0), float(e0), a, a * float(rng.uniform(0.3, 0.5)), float(course),
                                      float(speed * math.cos(course)), float(speed * math.sin(course))))
        k += 1
    return static, moving


def bench(n: int, seconds: float, margin: float = 0.2,
          moving_fraction: float = 0.3) -> tuple[float, float, float, float, int]:
    """(median, p99, mean) ms of one control step's `active(t)` with n tracks, and the median
    ms of its touching groups alone with the number of steps that ask them."""
    static, moving = harbour(n, moving_fraction=moving_fraction)
    tracks = ObstacleTracks(expire_after_s=3.0, merge_margin_m=margin)
    grouped = TouchingGroups(margin)
    dt = 0.02
    samples, grouping = [], []
    last = None
    for step in range(int(round(seconds / dt))):
        t = step * dt
        if step % 25 == 0:
            for ob in static:
                tracks.update("ellipse", ob.id, ob, t, True)
        if step % 10 == 0:
            for ob in moving:
                tracks.update("ais", ob.id, ob.at(t), t, True, True)
        t0 = time.perf_counter()
        tracks.active(t)
        samples.append((time.perf_counter() - t0) * 1e3)
        obs = tracks.extrapolated(t)
        if obs != last:
            t0 = time.perf_counter()
            grouped(obs)
            grouping.append((time.perf_counter() - t0) * 1e3)
            last = obs
    samples.sort()
    return (statistics.median(samples), samples[int(0.99 * (len(samples) - 1))], statistics.fmean(samples),
            statistics.median(grouping), len(grouping))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=4.0, help="simulated seconds of 50 Hz steps")
    ap.add_argument("--tracks", type=int, nargs="*", default=[10, 50, 200])
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)
    out = {}
    for label, key, frac in (("harbour, 30 % under way", "merge", 0.3), ("all static (moored rows, clusters)", "merge_static", 0.0)):
        print(f"obstacle tracks with merge_touching, active(t) per 50 Hz step: {label}")
        for n in args.tracks:
            med, p99, mean, groups, calls = bench(n, args.seconds if n < 200 else max(args.seconds / 2, 1.0),
                                                  moving_fraction=frac)
            print(f"  {n:4d} tracks: median {med:8.3f} ms   p99 {p99:8.3f} ms   mean {mean:8.3f} ms"
                  f"   (touching groups alone: median {groups:6.3f} ms on {calls} steps)")
            out[f"{key}_{n}_ms"] = mean
            out[f"{key}_{n}_median_ms"] = med
            out[f"{key}_{n}_groups_median_ms"] = groups
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
