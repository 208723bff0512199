"""Offline closed loop: the Pilot against the simulated plant in one process, no MAVLink.

Fixed-step RK4 plant (its own truth parameters), the Pilot at the scenario's feedback rate,
optional seeded pose noise. Deterministic: the same scenario and seed give the same numbers.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .plant import plant_for
from .truth import hull_hits_ellipse
from ..core.geometry import level, signed_distance
from ..core.pilot import Pilot
from ..core.types import Pose
from ..scenario import Scenario, obstacles_at

LOG_COLUMNS = ("t", "north", "east", "yaw", "vx", "vy", "omega", "est_vx", "est_vy", "est_omega",
               "target_north", "target_east", "mode", "obstacle_id", "desired_vn", "desired_ve",
               "port_n", "starboard_n", "surge_n", "yaw_nm", "s1", "s2", "distance_m", "saturated")


@dataclass
class SimulationResult:
    metrics: dict
    log: list = field(default_factory=list)          # rows of LOG_COLUMNS at each control step
    snapshots: list = field(default_factory=list)    # (t, obstacles) at each switch


def simulate(scenario: Scenario, keep_log: bool = True, seed: Optional[int] = None) -> SimulationResult:
    sim = scenario.simulation
    rng = np.random.default_rng(sim.seed if seed is None else seed)
    plant = plant_for(scenario)
    pilot = Pilot(scenario.pilot)
    vessel = scenario.pilot.vessel
    per_control = int(round(sim.control_period_s / sim.dt_s))
    n_steps = int(round(sim.duration_s / sim.dt_s))
    min_clear = {ob.id: math.inf for ob in scenario.obstacles}
    collided_with: set[int] = set()
    trajectories: list[dict] = []
    result = SimulationResult(metrics={})
    caught_t = None
    peak = 0.0
    sat_steps = control_steps = 0
    path = 0.0
    cmd = None
    nonfinite = False
    prev_pos = plant.pose[:2]
    hull_reach = math.hypot(vessel.length_m, vessel.beam_m) / 2.0 if sim.collision_model == "hull" else 0.0
    wall0 = time.perf_counter()
    t = 0.0
    for i in range(n_steps + 1):
        t = i * sim.dt_s
        n, e, yaw = plant.pose
        obstacles = obstacles_at(scenario.obstacles, t)
        target = scenario.target.state(t)
        for ob in obstacles:
            # outside the ellipse E at normalised radius rho, the distance is at least
            # (rho - 1) b, because E + ball(delta) lies inside (1 + delta/b) E
            ell = level(ob, n, e)
            lower = ob.b * (math.sqrt(ell + 1.0) - 1.0) if ell > 0.0 else -math.inf
            if lower >= min_clear[ob.id] and lower > hull_reach:
                continue
            d = signed_distance(ob, n, e)
            if d < min_clear[ob.id]:
                min_clear[ob.id] = d
            if sim.collision_model == "point":
                if d < 0.0:
                    collided_with.add(ob.id)
            elif d < hull_reach and hull_hits_ellipse(ob, n, e, yaw, vessel.length_m, vessel.beam_m):
                collided_with.add(ob.id)
        dist = math.hypot(target.north - n, target.east - e)
        if caught_t is None and dist < sim.catch_radius_m:
            caught_t = t
        if caught_t is not None and sim.stop_when_caught_s is not None and t - caught_t >= sim.stop_when_caught_s:
            break
        path += math.hypot(n - prev_pos[0], e - prev_pos[1])
        prev_pos = (n, e)
        if i == n_steps:
            break
        if i % per_control == 0:
            pose = Pose(n + sim.position_noise_m * rng.standard_normal() if sim.position_noise_m else n,
                        e + sim.position_noise_m * rng.standard_normal() if sim.position_noise_m else e,
                        yaw + sim.heading_noise_rad * rng.standard_normal() if sim.heading_noise_rad else yaw)
            cmd, status = pilot.step(t, pose, target, obstacles)
            control_steps += 1
            sat_steps += status.saturated
            peak = max(peak, abs(cmd.port_n), abs(cmd.starboard_n))
            if not cmd.is_finite():
                nonfinite = True
            if status.switched:
                trajectories.append({"t_start_s": round(t, 6), "kind": "target" if status.obstacle_id is None else "limit_cycle",
                                     "obstacle_id": status.obstacle_id, "direction": status.direction})
                result.snapshots.append((t, obstacles))
            if keep_log:
                x = plant.state
                est = status.estimate
                result.log.append((t, x[0], x[1], yaw, x[3], x[4], x[5], est[3], est[4], est[5],
                                   target.north, target.east, status.mode,
                                   "" if status.obstacle_id is None else status.obstacle_id,
                                   status.desired_vn, status.desired_ve, cmd.port_n, cmd.starboard_n,
                                   status.surge_force_n, status.yaw_moment_nm, status.s1, status.s2,
                                   dist, int(status.saturated)))
        plant.step(sim.dt_s, cmd.port_n, cmd.starboard_n)
        if not all(math.isfinite(v) for v in plant.state):
            nonfinite = True
            break
    wall = time.perf_counter() - wall0
    result.metrics = {
        "scenario": scenario.name,
        "caught": caught_t is not None,
        "catch_time_s": None if caught_t is None else round(caught_t, 6),
        "trajectories": trajectories,
        "min_clearance_m": {str(k): (None if math.isinf(v) else v) for k, v in min_clear.items()},
        "collided": bool(collided_with),
        "collided_with": sorted(collided_with),
        "collision_model": sim.collision_model,
        "peak_force_n": peak,
        "saturation_fraction": sat_steps / control_steps if control_steps else 0.0,
        "path_length_m": path,
        "final_distance_m": dist,
        "non_finite": nonfinite,
        "sim_time_s": t,
        "wall_time_s": wall,
        "real_time_factor": t / wall if wall > 0 else None,
        "seed": sim.seed if seed is None else seed,
    }
    return result
