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
from .truth import hull_clearance, hull_hits_ellipse
from ..core.geometry import level, signed_distance
from ..core.pilot import Pilot
from ..core.types import EllipseObstacle, Pose
from ..scenario import Scenario, obstacles_at

LOG_COLUMNS = ("t", "north", "east", "yaw", "vx", "vy", "omega", "est_vx", "est_vy", "est_omega",
               "target_north", "target_east", "mode", "obstacle_id", "desired_vn", "desired_ve",
               "port_n", "starboard_n", "surge_n", "yaw_nm", "s1", "s2", "distance_m", "saturated")


@dataclass
class SimulationResult:
    metrics: dict
    log: list = field(default_factory=list)          # rows of LOG_COLUMNS at each control step
    snapshots: list = field(default_factory=list)    # (t, obstacles) at each switch


class Judge:
    """Ground truth of one run against the real (uninflated) ellipses: the minimum clearance of
    the vessel centre per obstacle, the minimum hull clearance (hull model), and collisions by
    the scenario's model: the centre inside an ellipse ("point") or the hull rectangle meeting it
    ("hull", the exact test of `truth.hull_hits_ellipse`)."""

    def __init__(self, scenario: Scenario):
        vessel = scenario.pilot.vessel
        self.model = scenario.simulation.collision_model
        self.length, self.beam = vessel.length_m, vessel.beam_m
        self.reach = math.hypot(self.length, self.beam) / 2.0 if self.model == "hull" else 0.0
        self.min_clear = {ob.id: math.inf for ob in scenario.obstacles}
        self.min_hull_clear = math.inf
        self.collided_with: set[int] = set()

    def observe(self, obstacles, n: float, e: float, yaw: float):
        for ob in obstacles:
            # outside the ellipse E at normalised radius rho, the distance is at least
            # (rho - 1) b, because E + ball(delta) lies inside (1 + delta/b) E
            ell = level(ob, n, e)
            lower = ob.b * (math.sqrt(ell + 1.0) - 1.0) if ell > 0.0 else -math.inf
            if lower >= self.min_clear[ob.id] and lower - self.reach >= min(self.min_hull_clear, 0.0):
                continue
            d = signed_distance(ob, n, e)
            if d < self.min_clear[ob.id]:
                self.min_clear[ob.id] = d
            if self.model == "point":
                if d < 0.0:
                    self.collided_with.add(ob.id)
            elif d - self.reach < self.min_hull_clear:
                hit = d < self.reach and hull_hits_ellipse(ob, n, e, yaw, self.length, self.beam)
                if hit:
                    self.collided_with.add(ob.id)
                # only min(min_hull_clear, clear) is kept: edges that cannot go below it are skipped
                clear = hull_clearance(ob, n, e, yaw, self.length, self.beam,
                                       skip_above=self.min_hull_clear)
                self.min_hull_clear = min(self.min_hull_clear, min(clear, 0.0) if hit else clear)

    def clearance(self) -> Optional[float]:
        """The run's clearance figure: the hull's (hull model) or the centre's (point model)."""
        if self.model == "hull":
            return None if math.isinf(self.min_hull_clear) else self.min_hull_clear
        return min((v for v in self.min_clear.values()), default=None)


class ObstacleTimeline:
    """`scenario.obstacles_at(t)`, value for value, with the static obstacles built once.

    An obstacle with no velocity, turn rate or course rate is the same at every t >= 0:
    `at(t)` adds 0.0 * t, whose value (and sign of zero) does not depend on t, so `at(0.0)`
    equals `at(t)` in every bit. Only the moving ones are advanced at each step."""

    def __init__(self, scenario: Scenario):
        rates = scenario.course_rates or (0.0,) * len(scenario.obstacles)
        self.moving = [i for i, (ob, w) in enumerate(zip(scenario.obstacles, rates))
                       if not _is_static(ob, w)]
        self.moving_initial = tuple(scenario.obstacles[i] for i in self.moving)
        self.moving_rates = tuple(rates[i] for i in self.moving) if scenario.course_rates else ()
        self.at_rest = obstacles_at(scenario.obstacles, 0.0, scenario.course_rates)

    def at(self, t: float) -> list[EllipseObstacle]:
        """The obstacles at time t (a new list each call, as `Scenario.obstacles_at` gives)."""
        out = list(self.at_rest)
        if self.moving:
            now = obstacles_at(self.moving_initial, t, self.moving_rates)
            for i, ob in zip(self.moving, now):
                out[i] = ob
        return out


def _is_static(ob: EllipseObstacle, course_rate: float) -> bool:
    """True if the obstacle neither moves, turns nor follows an arc."""
    return ob.vn == 0.0 and ob.ve == 0.0 and ob.turn_rate == 0.0 and course_rate == 0.0


def simulate(scenario: Scenario, keep_log: bool = True, seed: Optional[int] = None,
             track_period_s: Optional[float] = None) -> SimulationResult:
    """Run a scenario offline. `track_period_s` adds the decimated true path
    (t, north, east, yaw) to the metrics as `track`."""
    sim = scenario.simulation
    rng = np.random.default_rng(sim.seed if seed is None else seed)
    plant = plant_for(scenario)
    pilot = Pilot(scenario.pilot)
    per_control = int(round(sim.control_period_s / sim.dt_s))
    n_steps = int(round(sim.duration_s / sim.dt_s))
    per_track = max(int(round(track_period_s / sim.dt_s)), 1) if track_period_s else 0
    judge = Judge(scenario)
    timeline = ObstacleTimeline(scenario)
    trajectories: list[dict] = []
    track: list[list[float]] = []
    result = SimulationResult(metrics={})
    caught_t = None
    path_at_catch = None
    peak = peak_speed = peak_desired = 0.0
    sat_steps = control_steps = guard_steps = shield_steps = 0
    path = 0.0
    cmd = None
    nonfinite = False
    prev_pos = plant.pose[:2]
    wall0 = time.perf_counter()
    t = 0.0
    dist = math.inf
    for i in range(n_steps + 1):
        t = i * sim.dt_s
        n, e, yaw = plant.pose
        obstacles = timeline.at(t)
        target = scenario.target.state(t)
        judge.observe(obstacles, n, e, yaw)
        path += math.hypot(n - prev_pos[0], e - prev_pos[1])
        prev_pos = (n, e)
        if per_track and i % per_track == 0:
            track.append([round(t, 3), round(n, 4), round(e, 4), round(yaw, 4)])
        dist = math.hypot(target.north - n, target.east - e)
        if caught_t is None and dist < sim.catch_radius_m:
            caught_t, path_at_catch = t, path
        if caught_t is not None and sim.stop_when_caught_s is not None and t - caught_t >= sim.stop_when_caught_s:
            break
        if i == n_steps:
            break
        if i % per_control == 0:
            pose = Pose(n + sim.position_noise_m * rng.standard_normal() if sim.position_noise_m else n,
                        e + sim.position_noise_m * rng.standard_normal() if sim.position_noise_m else e,
                        yaw + sim.heading_noise_rad * rng.standard_normal() if sim.heading_noise_rad else yaw)
            cmd, status = pilot.step(t, pose, target, obstacles)
            control_steps += 1
            sat_steps += status.saturated
            guard_steps += status.mode == "guard"
            shield_steps += status.mode == "shield"
            peak = max(peak, abs(cmd.port_n), abs(cmd.starboard_n))
            peak_desired = max(peak_desired, math.hypot(status.desired_vn, status.desired_ve))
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
        peak_speed = max(peak_speed, math.hypot(*plant.ground_velocity()))
    wall = time.perf_counter() - wall0
    result.metrics = {
        "scenario": scenario.name,
        "caught": caught_t is not None,
        "catch_time_s": None if caught_t is None else round(caught_t, 6),
        "trajectories": trajectories,
        "min_clearance_m": {str(k): (None if math.isinf(v) else v) for k, v in judge.min_clear.items()},
        "clearance_m": judge.clearance(),
        "collided": bool(judge.collided_with),
        "collided_with": sorted(judge.collided_with),
        "collision_model": sim.collision_model,
        "peak_force_n": peak,
        "peak_speed_mps": peak_speed,
        "peak_desired_speed_mps": peak_desired,
        "saturation_fraction": sat_steps / control_steps if control_steps else 0.0,
        "guard_fraction": guard_steps / control_steps if control_steps else 0.0,
        "shield_fraction": shield_steps / control_steps if control_steps else 0.0,
        "path_length_m": path,
        "path_to_catch_m": path_at_catch,
        "final_distance_m": dist,
        "non_finite": nonfinite,
        "sim_time_s": t,
        "wall_time_s": wall,
        "real_time_factor": t / wall if wall > 0 else None,
        "seed": sim.seed if seed is None else seed,
    }
    if per_track:
        result.metrics["track"] = track
    return result
