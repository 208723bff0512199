"""Fly an excitation program against the simulated plant in one process, no MAVLink.

The log it returns is what the daemon would have recorded (measured poses with seeded noise,
the forces commanded, the manoeuvre labels), and the truth beside it. Used by the tests, by
`identify plan --preview` and for the docs' example.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..core.types import Pose
from ..core.vessel import Vessel
from ..simulation.plant import Plant, PlantParams
from .excitation import ExcitationProgram
from .flightlog import FlightLog, label_from_mode


@dataclass(frozen=True)
class Conditions:
    """How the simulated water and sensors differ from a perfect world."""

    position_noise_m: float = 0.0
    heading_noise_rad: float = 0.0
    thruster_time_constant_s: float = 0.0
    current_n: float = 0.0
    current_e: float = 0.0
    control_period_s: float = 0.01
    plant_dt_s: float = 0.005
    seed: int = 0


def fly(program, vessel: Vessel, start: tuple[float, float, float], conditions: Conditions = Conditions(),
        max_duration_s: float = 3600.0, truth_model=None) -> tuple[FlightLog, dict]:
    """Run `program` (an ExcitationProgram or anything with its `step`) until it is done.

    `truth_model` (ModelParams) is the plant's model; default: the vessel's own. Returns the log
    and the truth: {"t", "state" (N x 6), "port_n", "starboard_n" (actual, after the lag)}.
    """
    c = conditions
    rng = np.random.default_rng(c.seed)
    params = PlantParams(truth_model or vessel.model, vessel.separation_m, vessel.max_forward_n,
                         vessel.max_reverse_n, c.thruster_time_constant_s, c.current_n, c.current_e)
    plant = Plant(params, *start)
    sub = max(1, int(round(c.control_period_s / c.plant_dt_s)))
    dt = c.control_period_s / sub
    rows, truth = [], []
    t = 0.0
    k = 0
    while t <= max_duration_s:
        n, e, yaw = plant.pose
        pose = Pose(n + c.position_noise_m * rng.standard_normal(),
                    e + c.position_noise_m * rng.standard_normal(),
                    math.remainder(yaw + c.heading_noise_rad * rng.standard_normal(), 2 * math.pi))
        cmd, status = program.step(t, pose, None, ())
        rows.append((t, pose.north, pose.east, pose.yaw, cmd.port_n, cmd.starboard_n, label_from_mode(status.mode)))
        truth.append((t, *plant.state, plant.port_n, plant.starboard_n))
        if getattr(program, "done", False):
            break
        for _ in range(sub):
            plant.step(dt, cmd.port_n, cmd.starboard_n)
        k += 1
        t = k * c.control_period_s
    cols = list(zip(*rows))
    log = FlightLog(*(np.array(cols[i], dtype=float) for i in range(6)), np.array(cols[6], dtype=object),
                    source="in-process plant")
    tr = np.array(truth)
    return log, {"t": tr[:, 0], "state": tr[:, 1:7], "port_n": tr[:, 7], "starboard_n": tr[:, 8]}


def fly_plan(config, vessel: Vessel, fence, conditions: Conditions = Conditions(),
             start_yaw: float = 0.0, truth_model=None, max_duration_s: float = 3600.0,
             max_command: float = 1.0) -> tuple[FlightLog, dict, ExcitationProgram]:
    """An ExcitationProgram built from `config`, flown from its start point at rest."""
    program = ExcitationProgram(config, vessel, fence, max_command)
    log, truth = fly(program, vessel, (program.start[0], program.start[1], start_yaw), conditions,
                     max_duration_s, truth_model)
    return log, truth, program


def straight_run(vessel: Vessel, command: float, duration_s: float, conditions: Conditions = Conditions(),
                 truth_model=None) -> tuple[FlightLog, dict]:
    """Both propellers at one command, then all stop: the log of too little excitation."""

    class _Straight:
        done = False

        def step(self, t, pose, target, obstacles):
            from ..core.types import Status, ThrustCommand
            u = command if t < duration_s else 0.0
            f = vessel.thrusters.force(u)
            self.done = t >= 2.0 * duration_s
            return ThrustCommand(f, f, u, u), Status(t, f"identify:0:run:{'execute' if u else 'coast'}",
                                                     None, None, 0.0, 0.0, 2 * f, 0.0, 0.0, 0.0, False, math.nan)

    return fly(_Straight(), vessel, (0.0, 0.0, 0.0), conditions, 2.0 * duration_s + 1.0, truth_model)


def default_conditions(seed: Optional[int] = 0) -> Conditions:
    """The issue's acceptance conditions: 3 mm / 0.15 degree pose noise, a propeller lag and
    a light current."""
    return Conditions(position_noise_m=0.003, heading_noise_rad=math.radians(0.15),
                      thruster_time_constant_s=0.1, current_n=0.03, current_e=-0.02, seed=seed or 0)
