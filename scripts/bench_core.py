#!/usr/bin/env python3
"""Benchmark of the pure core: Pilot.step latency with many static obstacles, and the offline
simulator's real-time factor on the paper's case 1. Prints figures; asserts nothing.

    python scripts/bench_core.py [--steps N]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from usv_companion.config import load_scenario
from usv_companion.core.obstacles import ObstacleSet
from usv_companion.core.pilot import Pilot, PilotConfig
from usv_companion.core.types import EllipseObstacle, Pose, TargetState
from usv_companion.simulation.offline import simulate
from usv_companion.simulation.plant import plant_for


def obstacle_field(n: int, rng: np.random.Generator) -> list[EllipseObstacle]:
    """n static ellipses scattered over a 200 m square, clear of the vessel's start."""
    out = []
    while len(out) < n:
        north, east = rng.uniform(-100, 100, 2)
        if math.hypot(north, east) < 5.0:
            continue
        a = rng.uniform(0.5, 2.0)
        out.append(EllipseObstacle(len(out) + 1, float(north), float(east), a, a * rng.uniform(0.4, 1.0),
                                   float(rng.uniform(-math.pi, math.pi))))
    return out


def bench_step(n_obstacles: int, steps: int) -> tuple[float, float]:
    rng = np.random.default_rng(n_obstacles)
    obstacles = ObstacleSet(obstacle_field(n_obstacles, rng))   # static: prepared once
    pilot = Pilot(PilotConfig())
    target = TargetState(60.0, 40.0, 0.0, 0.05)
    samples = []
    north = east = 0.0
    for i in range(steps):
        t = i * 0.01
        pose = Pose(north + 0.001 * rng.standard_normal(), east + 0.001 * rng.standard_normal(), 0.6)
        t0 = time.perf_counter_ns()
        pilot.step(t, pose, target, obstacles)
        samples.append((time.perf_counter_ns() - t0) / 1000.0)
        north += 0.005
        east += 0.004
    samples.sort()
    return statistics.median(samples), samples[int(0.99 * (len(samples) - 1))]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--obstacles", type=int, nargs="*", default=[4, 50, 500, 5000])
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    figures = {}
    print("Pilot.step latency (static obstacles, 100 Hz poses)")
    for n in args.obstacles:
        med, p99 = bench_step(n, args.steps if n < 500 else max(args.steps // (20 if n >= 5000 else 4), 100))
        print(f"  {n:5d} obstacles: median {med:8.1f} us   p99 {p99:8.1f} us")
        figures[f"step_{n}_median_us"], figures[f"step_{n}_p99_us"] = med, p99
    scenario = load_scenario(ROOT / "config" / "scenarios" / "paper_sim_case1.yaml")
    plant = plant_for(scenario)
    reps, best = 20000, float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(reps):
            plant.step(0.01, 1.0, 0.8)
        best = min(best, (time.perf_counter() - t0) / reps * 1e6)
    print(f"plant step alone (RK4, 3-DOF): {best:.2f} us")
    figures["plant_step_us"] = best
    simulate(scenario, keep_log=False)                      # warm-up
    m = simulate(scenario, keep_log=False).metrics
    print(f"simulate paper_sim_case1: {m['sim_time_s']:.1f} s simulated in {m['wall_time_s']:.3f} s "
          f"wall = {m['real_time_factor']:.0f}x real time")
    figures["simulate_case1_rtf"] = m["real_time_factor"]
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
