"""The Pilot in your own loop: pose in, propeller forces out, at your rate.

Here a simulated boat (the project's plant) stands in for yours; replace `boat.pose` and
`boat.step` by your own sensors and thrusters. With `--log`, the run is written as the daemon's
decision log (JSONL: switch, event and step records), which `read_decision_log.py` reads.

    python examples/pilot_loop.py --seconds 30 --log run.jsonl
"""

from __future__ import annotations

import argparse
import json

from usv_companion.config import load_scenario
from usv_companion.core.pilot import Pilot
from usv_companion.core.types import Pose
from usv_companion.daemon.records import DecisionLog
from usv_companion.daemon.reporting import Reporter
from usv_companion.paths import data_dir
from usv_companion.simulation.plant import plant_for


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(data_dir() / "scenarios" / "paper_sim_case1.yaml"),
                    help="the scene: vessel, target, obstacles (default: the paper's case 1)")
    ap.add_argument("--seconds", type=float, default=90.0, help="how long to fly (default 90)")
    ap.add_argument("--rate", type=float, default=100.0, help="control rate in Hz (default 100)")
    ap.add_argument("--log", help="write the run as a decision log (JSONL) here")
    a = ap.parse_args(argv)

    scene = load_scenario(a.scenario)
    pilot = Pilot(scene.pilot)            # vessel, planner, controller and estimator settings
    boat = plant_for(scene)               # your boat
    records = DecisionLog()
    reporter = Reporter(records, catch_radius_m=0.1, inflation_m=scene.pilot.planner.inflation_m,
                        step_every=10, named_values_hz=0.0)
    dt = 1.0 / a.rate
    caught = None
    for k in range(int(a.seconds * a.rate)):
        t = k * dt
        north, east, yaw = boat.pose                  # your pose source (local NED, rad)
        target = scene.target.state(t)                # your target: position and velocity
        obstacles = scene.obstacles_at(t)             # your obstacles: ellipses with ids
        cmd, status = pilot.step(t, Pose(north, east, yaw), target, obstacles)
        boat.step(dt, cmd.port_n, cmd.starboard_n)    # your thrusters: newtons per propeller
        reporter.after_step(t, Pose(north, east, yaw), status, cmd, target, obstacles, k)
        if status.switched:
            what = "target" if status.obstacle_id is None else f"obstacle {status.obstacle_id} ({status.direction})"
            print(f"t={t:6.2f} s  planner: {what}")
        if caught is None and status.distance_to_target_m < 0.1:
            caught = t
            print(f"t={t:6.2f} s  target caught")
    if a.log:
        with open(a.log, "w") as fh:
            fh.write(json.dumps({"type": "config", "mission": scene.name, "profile": "example"}) + "\n")
            for rec in records.pending:
                fh.write(json.dumps(rec) + "\n")
    print("caught" if caught is not None else "not caught", f"after {a.seconds:g} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
