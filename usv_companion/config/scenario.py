"""The scenario file: start, target, obstacles, the Pilot's sections, the simulated plant, the
offline simulation and the MAVLink simulator's `sitl:` section. `usv-companion simulate` and
`usv-sitl` read the same file, and both reject any bad section of it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

from ..core.geometry import level
from ..core.types import EllipseObstacle
from ..scenario import PlantTruth, Scenario, SimulationSettings, TargetMotion
from .errors import ConfigError, warn
from .pilot import (AXES, CONTROLLER, ESTIMATOR, MIN_TIME_CONSTANT_S, PLANNER, VesselRef, fastest,
                    pilot_from, time_constants)
from .ranges import DURATION_S, FAR_M, HEADING_DEG, SPEED_MPS
from .schema import (REQUIRED, Angle, Below, Check, Choice, Int, Items, Num, Record, Sub, Text, Values,
                     field_default, fmt)
from .section import Section
from .simulator import SITL, sitl_settings
from .yamlio import read_yaml

VELOCITY = Record(None, {
    "north_mps": Num(SPEED_MPS, "m/s", "north component", 0.0),
    "east_mps": Num(SPEED_MPS, "m/s", "east component", 0.0),
})

START = Record(None, {
    "north_m": Num(FAR_M, "m", "vessel position at t = 0", REQUIRED),
    "east_m": Num(FAR_M, "m", "vessel position at t = 0", REQUIRED),
    "yaw_rad": Angle(HEADING_DEG, "vessel heading at t = 0, clockwise from north", REQUIRED),
})

WAYPOINT = Record(None, {
    "north_m": Num(FAR_M, "m", "waypoint", REQUIRED),
    "east_m": Num(FAR_M, "m", "waypoint", REQUIRED),
})


def _one_motion(v: Values):
    forms = [n for n in ("velocity", "course_rad", "waypoints") if n in v.given]
    if len(forms) > 1:
        return forms[1], "give one of velocity, speed_mps + course_deg, or waypoints"
    form = forms[0] if forms else None
    if form in ("course_rad", "waypoints") and v["speed_mps"] is None:
        return "speed_mps", f"is required with {v.key_of(form)}"
    if "speed_mps" in v.given and form not in ("course_rad", "waypoints"):
        return "speed_mps", "goes with course_deg or waypoints (velocity: gives the speed itself)"
    if form == "waypoints" and v["speed_mps"] == 0:
        return "speed_mps", "expected a number > 0 along waypoints"
    return None


def _target(v: Values) -> TargetMotion:
    vel = v["velocity"]
    vn, ve = (vel["north_mps"], vel["east_mps"]) if vel is not None else (0.0, 0.0)
    speed = v["speed_mps"] or 0.0
    if v["course_rad"] is not None:
        vn, ve = speed * math.cos(v["course_rad"]), speed * math.sin(v["course_rad"])
    waypoints = tuple((w["north_m"], w["east_m"]) for w in v["waypoints"])
    return TargetMotion(north=v["north_m"], east=v["east_m"], hold_s=v["hold_s"], vn=vn, ve=ve,
                        waypoints=waypoints, speed_mps=speed)


TARGET = Record(None, {
    "north_m": Num(FAR_M, "m", "start position", REQUIRED),
    "east_m": Num(FAR_M, "m", "start position", REQUIRED),
    "hold_s": Num(DURATION_S, "s", "stays at its start this long", field_default(TargetMotion, "hold_s")),
    "velocity": Sub(VELOCITY, "then moves at this velocity, or", optional=True),
    "course_rad": Angle(HEADING_DEG, "at `speed_mps` along this course, or", None),
    "waypoints": Items(WAYPOINT, "at `speed_mps` along these points", (), min_len=1, max_len=1000),
    "speed_mps": Num("[0, 20]", "m/s", "speed along `course_deg` or `waypoints`", None),
}, checks=[Check("one of {0}, {1} + {3}, {2} + {3}", ("velocity", "course_rad", "waypoints", "speed_mps"),
                 _one_motion)], make=_target)


class ObstacleItem(NamedTuple):
    """An item of an obstacles list: the ellipse and the rate its velocity turns (rad/s)."""

    obstacle: EllipseObstacle
    course_rate: float


def _obstacle(v: Values) -> ObstacleItem:
    vel = v["velocity"]
    return ObstacleItem(EllipseObstacle(id=v["id"], north=v["north_m"], east=v["east_m"], a=v["semi_major_m"],
                           b=v["semi_minor_m"], orientation=v["orientation_rad"], vn=vel["north_mps"],
                           ve=vel["east_mps"], turn_rate=v["turn_rate_rad_s"]), v["course_rate_rad_s"])


OBSTACLE = Record(None, {
    "id": Int("[0, 65535]", "unique; USV_ELLIPSE_OBSTACLE carries it as a uint16 (AIS: MMSI base + id)",
              REQUIRED),
    "north_m": Num(FAR_M, "m", "centre", REQUIRED),
    "east_m": Num(FAR_M, "m", "centre", REQUIRED),
    "semi_major_m": Num("[0.01, 1e4]", "m", "a (Eq. 9)", REQUIRED),
    "semi_minor_m": Num("[0.01, 1e4]", "m", "b", REQUIRED),
    "orientation_rad": Angle(HEADING_DEG, "of the semi-major axis, from north toward east",
                             EllipseObstacle._field_defaults["orientation"]),
    "velocity": Sub(VELOCITY, "of the centre"),
    "turn_rate_rad_s": Angle("[-90, 90]", "rate of change of the orientation",
                             EllipseObstacle._field_defaults["turn_rate"]),
    "course_rate_rad_s": Angle("[-90, 90]", "scenarios only: the velocity turns at this rate (a vessel "
                               "on a circle), clockwise on a north-up map", 0.0),
}, checks=[Below("semi_minor_m", "semi_major_m", strict=False)], make=_obstacle)

OBSTACLES = Items(OBSTACLE, "the ellipses (Table I)", (), max_len=1000, unique="id")

_SCALABLE = ("m11", "m22", "m33", "d1", "d2", "d3", "alpha1", "alpha2", "alpha3")

SCALE = Record(None, {k: Num("(0, 10]", "", f"factor on the model's {k}", None, default_doc="1")
                      for k in _SCALABLE})

SPEED_DEPENDENT_YAW = Record(None, {
    "reference_speed_mps": Num("[0.1, 20]", "m/s", "the propellers' yaw moment is scaled by forward speed / "
                               "this (below 0.1 m/s the moment at cruise would be tens of times the propellers')",
                               REQUIRED),
})


def _plant(v: Values) -> PlantTruth:
    sdy = v["speed_dependent_yaw"]
    return PlantTruth(scale={k: x for k, x in v["scale"].items() if x is not None},
                      thruster_time_constant_s=v["thruster_time_constant_s"],
                      current_n=v["current"]["north_mps"], current_e=v["current"]["east_mps"],
                      yaw_reference_speed_mps=(sdy["reference_speed_mps"] if sdy is not None
                                               else field_default(PlantTruth, "yaw_reference_speed_mps")))


PLANT = Record(None, {
    "scale": Sub(SCALE, "the simulated vessel's coefficients = the model's times these"),
    "thruster_time_constant_s": Num("[0, 60]", "s", "the simulated propellers' first-order lag",
                                    field_default(PlantTruth, "thruster_time_constant_s")),
    "current": Sub(VELOCITY, "water current"),
    "speed_dependent_yaw": Sub(SPEED_DEPENDENT_YAW, "no yaw moment at rest, reversed astern, as ArduPilot's "
                               "motorboat SITL model (default: off)", optional=True),
}, make=_plant)


def _whole_steps(v: Values):
    dt, period = v["dt_s"], v["control_period_s"]
    if period < dt - 1e-12:
        return "control_period_s", f"must be >= dt_s ({fmt(dt)})"
    ratio = period / dt
    if abs(ratio - round(ratio)) > 1e-6:
        return "control_period_s", f"must be a whole multiple of dt_s ({fmt(dt)})"
    return None


SIMULATION = Record(SimulationSettings, {
    "duration_s": Num("(0, 86400]", "s", "simulated time"),
    "dt_s": Num("[1e-4, 1]", "s", "plant integration step"),
    "control_period_s": Num("[1e-4, 10]", "s", "feedback period of the Pilot"),
    "seed": Int("[0, 4294967295]", "seed of the pose noise"),
    "position_noise_m": Num("[0, 100]", "m", "pose noise (standard deviation)"),
    "heading_noise_rad": Angle("[0, 180]", "heading noise (standard deviation)"),
    "catch_radius_m": Num("[0.001, 1e4]", "m", "the target counts as caught within this"),
    "collision_model": Choice(("point", "hull"), "`point`: the paper's; `hull`: the hull rectangle"),
    "stop_when_caught_s": Num(DURATION_S, "s", "end the run this long after the catch",
                              key="stop_after_catch_s", default_doc="never"),
}, checks=[Check("{2} a whole multiple of {1}", ("duration_s", "dt_s", "control_period_s"), _whole_steps)])

SCENARIO = Record(None, {
    "name": Text("free text", None, default_doc="the file name"),
    "description": Text("free text", "", max_len=20000),
    "vessel": VesselRef("a vessel file (relative to this file) or an inline vessel mapping", REQUIRED),
    "start": Sub(START, "the vessel at t = 0", required=True),
    "target": Sub(TARGET, "the target's motion", required=True),
    "obstacles": OBSTACLES,
    "planner": Sub(PLANNER, "paper Section 2"),
    "controller": Sub(CONTROLLER, "paper Section 3"),
    "estimator": Sub(ESTIMATOR, "the EKF"),
    "plant": Sub(PLANT, "the simulated vessel's own truth"),
    "simulation": Sub(SIMULATION, "the offline run"),
    "sitl": Sub(SITL, "the MAVLink simulator (docs/sitl.md)"),
})


def load_scenario(path) -> Scenario:
    path = Path(path)
    file = str(path)
    sec = Section(read_yaml(path), file)
    sec.unknown(SCENARIO.allowed())
    vessel = SCENARIO.value(sec, "vessel")
    start = SCENARIO.value(sec, "start")
    target = SCENARIO.value(sec, "target")
    items = SCENARIO.value(sec, "obstacles")
    obstacles = tuple(item.obstacle for item in items)
    course_rates = tuple(item.course_rate for item in items)
    pilot = pilot_from(sec, vessel)
    sim = SCENARIO.value(sec, "simulation")
    truth = SCENARIO.value(sec, "plant")
    raw_sitl = sec.data.get("sitl", {})
    if not isinstance(raw_sitl, dict):
        raise ConfigError(file, "sitl", f"expected a mapping, got {type(raw_sitl).__name__}")
    _check_steps(file, sec, vessel.model, sim, truth)
    sitl_settings(raw_sitl, file, sim, truth)
    name = SCENARIO.value(sec, "name") or path.stem
    description = SCENARIO.value(sec, "description")
    warn_positions(file, obstacles, "obstacles", pilot.planner.inflation_m,
                   target=(target.north, target.east), start=(start["north_m"], start["east_m"]))
    return Scenario(name=name, source=file, pilot=pilot, start_north=start["north_m"],
                    start_east=start["east_m"], start_yaw=start["yaw_rad"], target=target,
                    obstacles=obstacles, simulation=sim, truth=truth, description=description,
                    sitl=raw_sitl, course_rates=course_rates if any(course_rates) else ())


def _check_steps(file: str, sec: Section, model, sim: SimulationSettings, truth: PlantTruth) -> None:
    """The simulated vessel must be a valid vessel too, and both fixed steps short enough for it:
    the plant's RK4 step against its own time constants, the Pilot's period against the model's."""
    scaled = model.scaled(**truth.scale)
    for _, _, _, a in AXES:
        alpha = getattr(scaled, a)
        if not 1.0 <= alpha <= 3.0:
            raise ConfigError(file, f"plant.scale.{a}", f"makes the simulated {a} {fmt(alpha)}, outside [1, 3]")
    for axis, (tau, key) in time_constants(scaled).items():
        if tau < MIN_TIME_CONSTANT_S:
            given = next((k for k in (key, f"d{key[-1]}", f"alpha{key[-1]}") if k in truth.scale), key)
            raise ConfigError(file, f"plant.scale.{given}", f"makes the simulated {axis} time constant {tau:.3g} s, "
                                                            f"below {MIN_TIME_CONSTANT_S} s")
    axis, tau = fastest(scaled)
    if sim.dt_s > tau:
        raise ConfigError(file, "simulation.dt_s", f"must not exceed the simulated vessel's {axis} time constant "
                                                   f"({tau:.3g} s), or the plant's fixed step is unstable")
    axis, tau = fastest(model)
    if sim.control_period_s > tau:
        raise ConfigError(file, "simulation.control_period_s", f"must not exceed the vessel's {axis} time constant "
                                                               f"({tau:.3g} s): the Pilot's estimator steps over it")


def warn_positions(file: str, obstacles, obstacles_key: str, inflation_m: float, *, target=None,
                   start=None, target_key: str = "target", start_key: str = "start") -> None:
    """Warn when the target or the start lies inside an obstacle (as it is at t = 0)."""
    for key, point, what in ((target_key, target, "the vessel cannot catch it without a collision"),
                             (start_key, start, "the vessel starts in a collision")):
        if point is None:
            continue
        for i, ob in enumerate(obstacles):
            ref = f"obstacle {ob.id} ({obstacles_key}[{i}])"
            if level(ob, *point) < 0.0:
                warn(file, key, f"is inside {ref}: {what}")
            elif key == target_key and inflation_m > 0 and level(ob.inflated(inflation_m), *point) < 0.0:
                warn(file, key, f"is inside {ref} inflated by {fmt(inflation_m)} m: the planner keeps "
                                "the vessel out, so it cannot be caught")
