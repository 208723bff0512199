"""A custom obstacle source: your own detector's ellipses, tracked, for the Pilot.

A pretend detector reports the ellipses it sees within range, with noise and without ids (as a
camera or a lidar segmenter would). The daemon's `ObstacleTracks` gives them stable ids,
velocities and turn rates from one detection to the next, and merges touching ones (Section
2.3); the Pilot plans around what the tracks hold.

    python examples/custom_obstacle_source.py --seconds 20
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from usv_companion.config import load_scenario
from usv_companion.core.geometry import signed_distance
from usv_companion.core.pilot import Pilot
from usv_companion.core.types import EllipseObstacle, Pose
from usv_companion.daemon.tracks import ObstacleTracks
from usv_companion.paths import data_dir
from usv_companion.simulation.plant import plant_for


class Detector:
    """Your sensor: the scene's ellipses within `range_m`, centres noisy, no ids, no velocities."""

    def __init__(self, scene, range_m: float = 12.0, noise_m: float = 0.02, seed: int = 0):
        self.scene, self.range_m, self.noise_m = scene, range_m, noise_m
        self.rng = np.random.default_rng(seed)

    def detect(self, t: float, north: float, east: float) -> list[EllipseObstacle]:
        out = []
        for ob in self.scene.obstacles_at(t):
            if math.hypot(ob.north - north, ob.east - east) - ob.a <= self.range_m:
                dn, de = self.rng.normal(0.0, self.noise_m, 2)
                out.append(EllipseObstacle(0, ob.north + dn, ob.east + de, ob.a, ob.b, ob.orientation))
        return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(data_dir() / "scenarios" / "paper_sim_case1.yaml"))
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--detect-hz", type=float, default=10.0, help="detections per second (default 10)")
    a = ap.parse_args(argv)

    scene = load_scenario(a.scenario)
    pilot, boat = Pilot(scene.pilot), plant_for(scene)
    detector, tracks = Detector(scene), ObstacleTracks(expire_after_s=1.0, gate_m=0.5)
    rate = 1.0 / scene.simulation.control_period_s
    every = max(int(round(rate / a.detect_hz)), 1)
    dt = 1.0 / rate
    closest = math.inf
    for k in range(int(a.seconds * rate)):
        t = k * dt
        north, east, yaw = boat.pose
        if k % every == 0:                                      # a new detection
            tracks.update_unkeyed("my_detector", detector.detect(t, north, east), t)
        seen = tracks.active(t)                                 # ids, velocities, turn rates
        cmd, status = pilot.step(t, Pose(north, east, yaw), scene.target.state(t), seen)
        boat.step(dt, cmd.port_n, cmd.starboard_n)
        if status.switched:
            print(f"t={t:6.2f} s  {len(seen)} tracks; planner:",
                  "target" if status.obstacle_id is None else f"track {status.obstacle_id} ({status.direction})")
        closest = min([closest] + [signed_distance(ob, north, east) for ob in scene.obstacles_at(t)])
    print(f"tracks created: {tracks.counters['created']}; closest to a true ellipse: {closest:.2f} m; "
          f"to the target: {status.distance_to_target_m:.2f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
