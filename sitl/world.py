"""The simulated world: the plant (its own truth), disturbances, moving obstacles, the target,
scheduled propeller failure and the ground-truth recorder. Advanced in whole control periods,
integrated at the plant rate; simulated time is an integer count of microseconds."""

from __future__ import annotations

import math

import numpy as np

from usv_companion.core.types import EllipseObstacle, TargetState
from usv_companion.scenario import Scenario
from usv_companion.simulation.plant import plant_for

from .config import SitlConfig
from .disturbances import Disturbances
from .faults import FaultSchedule
from usv_companion.simulation.truth import TruthRecorder


class World:
    def __init__(self, scenario: Scenario, cfg: SitlConfig, seed: int):
        self.scenario, self.cfg, self.seed = scenario, cfg, seed
        seq = np.random.SeedSequence(seed)
        self.rng_dist, self.rng_sensor, self.rng_range, self.rng_link = (
            np.random.default_rng(s) for s in seq.spawn(4))
        self.plant = plant_for(scenario)
        self.vessel = scenario.pilot.vessel
        self.dt_us = int(round(1e6 / cfg.plant_rate_hz))
        self.period_us = int(round(scenario.simulation.control_period_s * 1e6))
        self.steps_per_period = self.period_us // self.dt_us
        self.t_us = 0
        self.dist = Disturbances(cfg.current, cfg.wind, cfg.waves, self.rng_dist)
        self.schedule = FaultSchedule(cfg.faults)
        self.failed_param = 0            # SIM_PROP_FAIL bits: 1 port, 2 starboard
        self.port_cmd_n = self.stbd_cmd_n = 0.0
        self.truth = TruthRecorder(scenario.name, seed, scenario.obstacles, self.vessel.length_m,
                                   self.vessel.beam_m, scenario.simulation.catch_radius_m,
                                   cfg.truth_decimation_s)
        self._failure_logged = False
        # static obstacles (no velocity, turn rate or arc) are the same at every time: built once
        static = not scenario.course_rates or not any(scenario.course_rates)
        static = static and all(ob.vn == 0.0 and ob.ve == 0.0 and ob.turn_rate == 0.0
                                for ob in scenario.obstacles)
        self._static_obstacles = list(scenario.obstacles_at(0.0)) if static else None
        tm = scenario.target
        self._fixed_target = (tm.north, tm.east) if not tm.waypoints and tm.vn == 0.0 and tm.ve == 0.0 \
            else None
        self._observe()

    @property
    def t(self) -> float:
        return self.t_us * 1e-6

    def obstacles(self) -> list[EllipseObstacle]:
        if self._static_obstacles is not None:
            return list(self._static_obstacles)
        return self.scenario.obstacles_at(self.t)

    def target(self) -> TargetState:
        return self.scenario.target.state(self.t)

    def ground_velocity(self) -> tuple[float, float]:
        return self.plant.ground_velocity()

    def _apply_failures(self):
        sched = self.schedule.failed_propeller(self.t)
        port = bool(self.failed_param & 1) or sched == "port"
        stbd = bool(self.failed_param & 2) or sched == "starboard"
        if (port or stbd) and not self._failure_logged:
            self._failure_logged = True
            self.truth.event(self.t_us, "propeller_failed", port=port, starboard=stbd)
        self.plant.port_failed, self.plant.starboard_failed = port, stbd

    def advance(self, port_cmd_n: float, stbd_cmd_n: float) -> None:
        """One control period with the given propeller force demands held constant."""
        self.port_cmd_n, self.stbd_cmd_n = port_cmd_n, stbd_cmd_n
        dt = self.dt_us * 1e-6
        plant, dist, isfinite = self.plant, self.dist, math.isfinite
        last = self.steps_per_period - 1
        scheduled_failure = self.schedule.f.propeller_failure is not None
        for k in range(self.steps_per_period):
            if scheduled_failure or self.failed_param:
                self._apply_failures()
            else:
                plant.port_failed = plant.starboard_failed = False
            dist.step(dt)
            force = dist.body_force(plant.state[2])
            plant.step(dt, port_cmd_n, stbd_cmd_n, force, dist.current())
            self.t_us += self.dt_us
            x = plant.state
            if not (isfinite(x[0]) and isfinite(x[1]) and isfinite(x[2]) and isfinite(x[3])
                    and isfinite(x[4]) and isfinite(x[5])):
                raise FloatingPointError(f"plant state became non-finite at t={self.t:.3f}s")
            self._observe(clearance=k == last)

    def _observe(self, clearance: bool = True):
        if self._fixed_target is not None:
            target = self._fixed_target
        else:
            tg = self.target()
            target = (tg.north, tg.east)
        obstacles = self._static_obstacles if self._static_obstacles is not None else self.obstacles()
        self.truth.observe(self.t_us, self.plant.state, self.plant.port_n, self.plant.starboard_n,
                           obstacles, target, clearance)
