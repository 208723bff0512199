"""YAML to typed configuration, every key checked.

Errors are `ConfigError`s naming the file, the key path and what was expected; unknown keys are
errors, so a typo never passes silently. Angles are radians in the code; YAML may give any
`*_rad` setting as `*_deg` instead. The schema is documented in docs/configuration.md.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Optional

import yaml

from .core.controller import ControllerConfig
from .core.estimator import EstimatorConfig
from .core.model import ModelParams
from .core.pilot import PilotConfig
from .core.planner import PlannerConfig
from .core.types import EllipseObstacle
from .core.vessel import ThrusterCurve, Vessel
from .scenario import PlantTruth, Scenario, SimulationSettings, TargetMotion


class ConfigError(ValueError):
    """A configuration problem: `file`, `key` path and what was expected."""

    def __init__(self, file: str, key: str, expected: str):
        self.file, self.key, self.expected = file, key, expected
        super().__init__(f"{file}: {key or '<top level>'}: {expected}")


class Section:
    """A YAML mapping being read: values are taken by key, leftovers are errors in `done()`."""

    def __init__(self, data: Any, file: str, path: str = ""):
        if not isinstance(data, dict):
            raise ConfigError(file, path, f"expected a mapping, got {_kind(data)}")
        self.data, self.file, self.path = dict(data), file, path
        self._used: set[str] = set()

    def _key(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        if key not in self.data:
            if default is ...:
                raise ConfigError(self.file, self._key(key), "is required")
            return default
        self._used.add(key)
        return self.data[key]

    def number(self, key: str, default: Any = ..., minimum: Optional[float] = None,
               maximum: Optional[float] = None, positive: bool = False) -> float:
        v = self.raw(key, default)
        if v is default and default is not ...:
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(self.file, self._key(key), f"expected a finite number, got {v!r}")
        if positive and v <= 0:
            raise ConfigError(self.file, self._key(key), f"expected a number > 0, got {v!r}")
        if minimum is not None and v < minimum:
            raise ConfigError(self.file, self._key(key), f"expected a number >= {minimum}, got {v!r}")
        if maximum is not None and v > maximum:
            raise ConfigError(self.file, self._key(key), f"expected a number <= {maximum}, got {v!r}")
        return float(v)

    def angle(self, name: str, default: Any = ...) -> float:
        """`name_deg` or `name_rad` (not both), returned in radians."""
        deg, rad = f"{name}_deg", f"{name}_rad"
        if deg in self.data and rad in self.data:
            raise ConfigError(self.file, self._key(deg), f"give {deg} or {rad}, not both")
        if deg in self.data:
            return math.radians(self.number(deg))
        if rad in self.data:
            return self.number(rad)
        if default is ...:
            raise ConfigError(self.file, self._key(deg), f"is required (or {rad})")
        return default

    def integer(self, key: str, default: Any = ...) -> int:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise ConfigError(self.file, self._key(key), f"expected an integer, got {v!r}")
        return v

    def string(self, key: str, default: Any = ..., choices: Optional[tuple] = None) -> str:
        v = self.raw(key, default)
        if not isinstance(v, str):
            raise ConfigError(self.file, self._key(key), f"expected a string, got {v!r}")
        if choices and v not in choices:
            raise ConfigError(self.file, self._key(key), f"expected one of {', '.join(choices)}, got {v!r}")
        return v

    def boolean(self, key: str, default: Any = ...) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            raise ConfigError(self.file, self._key(key), f"expected true or false, got {v!r}")
        return v

    def section(self, key: str, required: bool = False) -> "Section":
        if key not in self.data:
            if required:
                raise ConfigError(self.file, self._key(key), "is required")
            return Section({}, self.file, self._key(key))
        return Section(self.raw(key), self.file, self._key(key))

    def items(self, key: str) -> list:
        v = self.raw(key, [])
        if not isinstance(v, list):
            raise ConfigError(self.file, self._key(key), f"expected a list, got {_kind(v)}")
        return v

    def done(self):
        unknown = sorted(set(self.data) - self._used)
        if unknown:
            raise ConfigError(self.file, self._key(unknown[0]), "unknown key (check the spelling; see docs/configuration.md)")


def _kind(v: Any) -> str:
    return {dict: "a mapping", list: "a list", str: "a string"}.get(type(v), repr(v))


def read_yaml(path: Path) -> Any:
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot be read ({exc.strerror})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(str(path), "", f"is not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None


def dataclass_from(section: Section, cls, **overrides):
    """Fill dataclass `cls` from a section: floats, bools, and `*_rad` fields from `*_deg`."""
    kwargs = dict(overrides)
    for f in dataclasses.fields(cls):
        if f.name in kwargs:
            continue
        default = f.default
        if f.name.endswith("_rad"):
            if section.has(f.name) or section.has(f.name[:-4] + "_deg"):
                kwargs[f.name] = section.angle(f.name[:-4])
        elif isinstance(default, bool):
            if section.has(f.name):
                kwargs[f.name] = section.boolean(f.name)
        elif section.has(f.name):
            kwargs[f.name] = section.number(f.name, minimum=0.0)
    section.done()
    return cls(**kwargs)


# --- vessel ---------------------------------------------------------------------------------
def load_vessel(path) -> Vessel:
    path = Path(path)
    return vessel_from(Section(read_yaml(path), str(path)))


def vessel_from(sec: Section) -> Vessel:
    name = sec.string("name", "vessel")
    m = sec.section("model", required=True)
    model = ModelParams(**{k: m.number(k, positive=True) for k in
                           ("m11", "m22", "m33", "d1", "d2", "d3", "alpha1", "alpha2", "alpha3")})
    m.done()
    if model.m11 == model.m22:
        raise ConfigError(sec.file, m.path + ".m22", "must differ from m11 (Eq. 26 needs m22 != m11)")
    hull = sec.section("hull")
    length = hull.number("length_m", 0.45, positive=True)
    beam = hull.number("beam_m", 0.2, positive=True)
    hull.raw("mass_kg", None)
    hull.done()
    th = sec.section("thrusters", required=True)
    fwd = th.number("max_forward_n", positive=True)
    rev = th.number("max_reverse_n", minimum=0.0)
    tau = th.number("time_constant_s", 0.0, minimum=0.0)
    curve_pts = th.items("curve")
    th.done()
    if curve_pts:
        try:
            pts = tuple((float(c), float(f)) for c, f in curve_pts)
            curve = ThrusterCurve(pts)
        except (TypeError, ValueError) as exc:
            raise ConfigError(sec.file, th.path + ".curve", f"expected [[command, force_n], ...] increasing in both, from -1 to 1 ({exc})") from None
        if abs(curve.max_forward_n - fwd) > 1e-9 or abs(curve.max_reverse_n - rev) > 1e-9:
            raise ConfigError(sec.file, th.path + ".curve", "its end forces must equal max_forward_n and -max_reverse_n")
    else:
        curve = ThrusterCurve.linear(fwd, rev) if rev > 0 else ThrusterCurve(((0.0, 0.0), (1.0, fwd)))
    limits = sec.section("limits")
    max_f = limits.number("max_surge_force_n", math.inf, positive=True)
    max_T = limits.number("max_yaw_moment_nm", math.inf, positive=True)
    limits.done()
    sep = sec.number("propeller_separation_m", positive=True)
    min_turn = sec.number("min_turn_speed_mps", 0.0, minimum=0.0)
    sec.done()
    return Vessel(name=name, model=model, separation_m=sep, length_m=length, beam_m=beam,
                  thrusters=curve, thruster_time_constant_s=tau, max_surge_force_n=max_f,
                  max_yaw_moment_nm=max_T, min_turn_speed_mps=min_turn)


# --- scenario -------------------------------------------------------------------------------
def load_scenario(path) -> Scenario:
    path = Path(path)
    sec = Section(read_yaml(path), str(path))
    name = sec.string("name", path.stem)
    description = sec.string("description", "")
    vessel = vessel_ref(sec, path)

    start = sec.section("start", required=True)
    sn, se, syaw = start.number("north_m"), start.number("east_m"), start.angle("yaw")
    start.done()

    target = target_motion_from(sec.section("target", required=True))
    course_rates: list[float] = []
    obstacles = obstacles_from(sec, course_rates)

    pilot = pilot_from(sec, vessel)

    sim = _simulation(sec.section("simulation"))
    truth = _truth(sec.section("plant"))
    sitl_raw = sec.raw("sitl", {})
    if not isinstance(sitl_raw, dict):
        raise ConfigError(str(path), "sitl", f"expected a mapping, got {_kind(sitl_raw)}")
    sec.done()
    ids = [o.id for o in obstacles]
    if len(set(ids)) != len(ids):
        raise ConfigError(str(path), "obstacles", f"obstacle ids must be unique, got {ids}")
    return Scenario(name=name, source=str(path), pilot=pilot, start_north=sn, start_east=se,
                    start_yaw=syaw, target=target, obstacles=tuple(obstacles), simulation=sim,
                    truth=truth, description=description, sitl=sitl_raw,
                    course_rates=tuple(course_rates) if any(course_rates) else ())


def vessel_ref(sec: Section, path: Path) -> Vessel:
    """The `vessel:` key: a path relative to the file, or an inline vessel mapping."""
    vref = sec.raw("vessel")
    if isinstance(vref, str):
        return load_vessel((path.parent / vref).resolve())
    return vessel_from(Section(vref, str(path), "vessel"))


def pilot_from(sec: Section, vessel: Vessel) -> PilotConfig:
    """PilotConfig from a file's `planner`, `controller` and `estimator` sections."""
    planner_sec = sec.section("planner")
    overrides = {}
    if planner_sec.has("hull_margin_m"):
        hull_margin = planner_sec.number("hull_margin_m", minimum=0.0)
        if planner_sec.has("inflation_m"):
            raise ConfigError(sec.file, planner_sec.path + ".hull_margin_m", "give inflation_m or hull_margin_m, not both")
        overrides["inflation_m"] = vessel.length_m / 2.0 + hull_margin
    planner = dataclass_from(planner_sec, PlannerConfig, **overrides)
    controller = dataclass_from(sec.section("controller"), ControllerConfig)
    estimator = dataclass_from(sec.section("estimator"), EstimatorConfig)
    return PilotConfig(vessel=vessel, planner=planner, controller=controller, estimator=estimator)


def _velocity(sec: Section, key: str) -> tuple[float, float]:
    if not sec.has(key):
        return 0.0, 0.0
    v = sec.section(key)
    out = v.number("north_mps", 0.0), v.number("east_mps", 0.0)
    v.done()
    return out


def target_motion_from(t: Section) -> TargetMotion:
    n, e = t.number("north_m"), t.number("east_m")
    hold = t.number("hold_s", 0.0, minimum=0.0)
    forms = [k for k in ("velocity", "course", "waypoints") if t.has(k) or t.has(k + "_deg") or t.has(k + "_rad")]
    if len(forms) > 1:
        raise ConfigError(t.file, t._key(forms[1]), "give one of velocity, speed_mps + course_deg, or waypoints")
    vn, ve = _velocity(t, "velocity")
    waypoints: tuple = ()
    speed = 0.0
    if t.has("course_deg") or t.has("course_rad"):
        course = t.angle("course")
        speed = t.number("speed_mps", minimum=0.0)
        vn, ve = speed * math.cos(course), speed * math.sin(course)
    elif t.has("waypoints"):
        speed = t.number("speed_mps", positive=True)
        pts = []
        for i, wp in enumerate(t.items("waypoints")):
            w = Section(wp, t.file, f"{t.path}.waypoints[{i}]")
            pts.append((w.number("north_m"), w.number("east_m")))
            w.done()
        waypoints = tuple(pts)
    t.done()
    return TargetMotion(n, e, hold, vn, ve, waypoints, speed)


def obstacles_from(sec: Section, course_rates: Optional[list] = None) -> list[EllipseObstacle]:
    """The `obstacles:` list of a section; each item's `course_rate` (how fast its velocity
    turns, for a vessel on a circular path) is appended to `course_rates` when given."""
    out = []
    for i, item in enumerate(sec.items("obstacles")):
        o = Section(item, sec.file, f"obstacles[{i}]")
        oid = o.integer("id")
        a = o.number("semi_major_m", positive=True)
        b = o.number("semi_minor_m", positive=True)
        if b > a:
            raise ConfigError(sec.file, o._key("semi_minor_m"), f"must not exceed semi_major_m ({a})")
        vn, ve = _velocity(o, "velocity")
        ob = EllipseObstacle(oid, o.number("north_m"), o.number("east_m"), a, b,
                             o.angle("orientation", 0.0), vn, ve,
                             _rate(o, "turn_rate"))
        course_rate = _rate(o, "course_rate")
        if course_rate != 0.0 and course_rates is None:
            raise ConfigError(sec.file, o._key("course_rate_deg_s"), "is not supported here (scenarios only)")
        if course_rates is not None:
            course_rates.append(course_rate)
        o.done()
        out.append(ob)
    return out


def _rate(o: Section, name: str) -> float:
    deg, rad = f"{name}_deg_s", f"{name}_rad_s"
    if o.has(deg) and o.has(rad):
        raise ConfigError(o.file, o._key(deg), f"give {deg} or {rad}, not both")
    if o.has(deg):
        return math.radians(o.number(deg))
    return o.number(rad, 0.0)


def _simulation(s: Section) -> SimulationSettings:
    out = SimulationSettings(
        duration_s=s.number("duration_s", 90.0, positive=True),
        dt_s=s.number("dt_s", 0.01, positive=True),
        control_period_s=s.number("control_period_s", 0.01, positive=True),
        seed=s.integer("seed", 0),
        position_noise_m=s.number("position_noise_m", 0.0, minimum=0.0),
        heading_noise_rad=s.angle("heading_noise", 0.0),
        catch_radius_m=s.number("catch_radius_m", 0.1, positive=True),
        collision_model=s.string("collision_model", "point", choices=("point", "hull")),
        stop_when_caught_s=s.number("stop_after_catch_s", None, minimum=0.0) if s.has("stop_after_catch_s") else None,
    )
    s.done()
    if out.control_period_s < out.dt_s - 1e-12:
        raise ConfigError(s.file, s._key("control_period_s"), f"must be >= dt_s ({out.dt_s})")
    ratio = out.control_period_s / out.dt_s
    if abs(ratio - round(ratio)) > 1e-6:
        raise ConfigError(s.file, s._key("control_period_s"), f"must be a whole multiple of dt_s ({out.dt_s})")
    return out


_SCALABLE = ("m11", "m22", "m33", "d1", "d2", "d3", "alpha1", "alpha2", "alpha3")


def _truth(p: Section) -> PlantTruth:
    sc = p.section("scale")
    scale = {k: sc.number(k, positive=True) for k in _SCALABLE if sc.has(k)}
    sc.done()
    cn, ce = _velocity(p, "current")
    tau = p.number("thruster_time_constant_s", 0.0, minimum=0.0)
    yaw_ref = 0.0
    if p.has("speed_dependent_yaw"):               # ArduPilot's motorboat: no yaw without speed
        sdy = p.section("speed_dependent_yaw")
        yaw_ref = sdy.number("reference_speed_mps", positive=True)
        sdy.done()
    p.done()
    return PlantTruth(scale=scale, thruster_time_constant_s=tau, current_n=cn, current_e=ce,
                      yaw_reference_speed_mps=yaw_ref)
