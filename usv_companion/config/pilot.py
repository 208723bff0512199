"""The vessel file and the Pilot's sections (`planner`, `controller`, `estimator`): schemas over
the core's dataclasses, whose defaults they use. The core carries no configuration metadata."""

from __future__ import annotations

from pathlib import Path

from ..core.controller import ControllerConfig
from ..core.estimator import EstimatorConfig
from ..core.model import ModelParams
from ..core.pilot import PilotConfig
from ..core.planner import PlannerConfig
from ..core.vessel import ThrusterCurve, Vessel
from .errors import ConfigError, shown, warn
from .schema import (REQUIRED, Angle, Below, Check, Differ, Flag, Int, Items, Num, NotBoth, Pair, Record, Spec, Sub,
                     Text, Values, field_default)
from .section import Section
from .yamlio import read_yaml

# --- vessel ---------------------------------------------------------------------------------
_MASS = "[0.01, 1e6]"
_INERTIA = "[1e-4, 1e6]"
_DRAG = "[1e-4, 1e6]"
_EXPONENT = "[1, 3]"        # dspow needs alpha >= 1 (its derivative at 0); 3: beyond any hull

#: (axis, inertia, drag, exponent) of Eq. 26
AXES = (("surge", "m11", "d1", "alpha1"), ("sway", "m22", "d2", "alpha2"), ("yaw", "m33", "d3", "alpha3"))
#: a vessel whose velocities settle faster than this cannot be followed by any control loop (and
#: the estimator's and plant's fixed steps would diverge): almost always a unit mistake
MIN_TIME_CONSTANT_S = 0.01


def time_constants(model: ModelParams) -> dict[str, tuple[float, str]]:
    """axis -> (time constant m / (alpha d) at 1 m/s (1 rad/s), the inertia's key)."""
    return {axis: (getattr(model, m) / (getattr(model, a) * getattr(model, d)), m) for axis, m, d, a in AXES}


def fastest(model: ModelParams) -> tuple[str, float]:
    """(axis, time constant) of the fastest axis."""
    axis, (tau, _) = min(time_constants(model).items(), key=lambda kv: kv[1][0])
    return axis, tau


def _time_constants(v: Values):
    taus = time_constants(ModelParams(**{k: v[k] for k in ModelParams.__dataclass_fields__}))
    for axis, (tau, key) in taus.items():
        if tau < MIN_TIME_CONSTANT_S:
            return key, (f"the {axis} time constant {key}/(alpha d) is {tau:.3g} s, below "
                         f"{MIN_TIME_CONSTANT_S} s: no control loop can follow such a vessel (check the units)")
    return None


MODEL = Record(ModelParams, {
    "m11": Num(_MASS, "kg", "surge inertia with added mass (Eq. 26, Table II)"),
    "m22": Num(_MASS, "kg", "sway inertia with added mass"),
    "m33": Num(_INERTIA, "kg m²", "yaw inertia with added mass"),
    "d1": Num(_DRAG, "N (s/m)^α1", "surge drag coefficient"),
    "d2": Num(_DRAG, "N (s/m)^α2", "sway drag coefficient"),
    "d3": Num(_DRAG, "N m (s/rad)^α3", "yaw drag coefficient"),
    "alpha1": Num(_EXPONENT, "", "surge drag exponent"),
    "alpha2": Num(_EXPONENT, "", "sway drag exponent"),
    "alpha3": Num(_EXPONENT, "", "yaw drag exponent"),
}, checks=[Differ("m11", "m22", "Eq. 26 needs m22 != m11"),
           Check(f"time constants {{0}}/(α1 d1), {{1}}/(α2 d2), {{2}}/(α3 d3) ≥ {MIN_TIME_CONSTANT_S} s",
                 ("m11", "m22", "m33"), _time_constants)])

HULL = Record(None, {
    "length_m": Num("[0.05, 500]", "m", "hull rectangle: `hull_margin_m` and hull collision checks",
                    field_default(Vessel, "length_m")),
    "beam_m": Num("[0.02, 100]", "m", "hull rectangle width", field_default(Vessel, "beam_m")),
    "mass_kg": Num("(0, 1e7]", "kg", "informative (the model's inertias are what counts)", None),
})

CURVE_POINT = Pair(Num("[-1, 1]", "", "normalised command"), Num("[-1e5, 1e5]", "N", "force"),
                   ("command", "force_n"))

THRUSTERS = Record(None, {
    "max_forward_n": Num("(0, 1e5]", "N", "forward force limit of each propeller", REQUIRED),
    "max_reverse_n": Num("[0, 1e5]", "N", "reverse force limit of each propeller; 0 = forward-only "
                         "(warned: such a vessel cannot brake)", REQUIRED),
    "time_constant_s": Num("[0, 60]", "s", "first-order propeller lag (plant default)",
                           field_default(Vessel, "thruster_time_constant_s")),
    "curve": Items(CURVE_POINT, "command -> force from -1 (or 0) to 1, strictly increasing; its ends "
                   "equal the limits. Default: linear", (), max_len=64),
})

LIMITS = Record(None, {
    "max_surge_force_n": Num("(0, 1e6]", "N", "wrench limit applied before the propellers (Sec. 4.2)",
                             field_default(Vessel, "max_surge_force_n"), default_doc="none"),
    "max_yaw_moment_nm": Num("(0, 1e6]", "N m", "wrench limit applied before the propellers",
                             field_default(Vessel, "max_yaw_moment_nm"), default_doc="none"),
})


def _vessel(v: Values) -> Vessel:
    th = v["thrusters"]
    fwd, rev = th["max_forward_n"], th["max_reverse_n"]
    file = v.sec.file
    if th["curve"]:
        try:
            curve = ThrusterCurve(tuple(th["curve"]))
        except ValueError as exc:
            raise th.error("curve", f"expected [[command, force_n], ...] increasing in both, from -1 to 1 ({exc})") from None
        if abs(curve.max_forward_n - fwd) > 1e-9 or abs(curve.max_reverse_n - rev) > 1e-9:
            raise th.error("curve", "its end forces must equal max_forward_n and -max_reverse_n")
    else:
        curve = ThrusterCurve.linear(fwd, rev) if rev > 0 else ThrusterCurve(((0.0, 0.0), (1.0, fwd)))
    if rev == 0:
        warn(file, th.path("max_reverse_n"),
             "0 makes a forward-only vessel: the controller cannot brake or back away, and in the "
             "shipped scenarios such a vessel collides; give the propellers' real reverse force")
    hull, limits = v["hull"], v["limits"]
    return Vessel(name=v["name"], model=v["model"], separation_m=v["propeller_separation_m"],
                  length_m=hull["length_m"], beam_m=hull["beam_m"], thrusters=curve,
                  thruster_time_constant_s=th["time_constant_s"],
                  max_surge_force_n=limits["max_surge_force_n"], max_yaw_moment_nm=limits["max_yaw_moment_nm"],
                  min_turn_speed_mps=v["min_turn_speed_mps"])


VESSEL = Record(None, {
    "name": Text("free text", "vessel"),
    "model": Sub(MODEL, "Eq. 26 coefficients (Table II for the paper's USV)", required=True),
    "propeller_separation_m": Num("[0.005, 100]", "m", "B, distance between the two propellers", REQUIRED),
    "hull": Sub(HULL, "hull rectangle"),
    "thrusters": Sub(THRUSTERS, "propellers", required=True),
    "limits": Sub(LIMITS, "optional wrench limits"),
    "min_turn_speed_mps": Num("[0, 20]", "m/s", "a boat that cannot pivot (it yaws only moving ahead) "
                              "turns at least this fast", field_default(Vessel, "min_turn_speed_mps")),
}, make=_vessel)


def load_vessel(path) -> Vessel:
    path = Path(path)
    return vessel_from(Section(read_yaml(path), str(path)))


def vessel_from(sec: Section) -> Vessel:
    return VESSEL.build(sec)


class VesselRef(Spec):
    """`vessel:` a path to a vessel file, relative to the file that names it, or a vessel mapping."""

    kind = "path or mapping"

    def check(self, raw, file, path, given):
        if isinstance(raw, str) and raw.strip():
            return load_vessel((Path(file).parent / raw).resolve())
        if isinstance(raw, dict):
            return vessel_from(Section(raw, file, path))
        raise ConfigError(file, path, f"expected a path to a vessel file or a vessel mapping, got {shown(raw)}")


def vessel_ref(sec: Section, path: Path) -> Vessel:
    """The `vessel:` key of a scenario or mission."""
    if not sec.has("vessel"):
        raise ConfigError(sec.file, sec._key("vessel"), "is required")
    return VesselRef().read(sec.raw("vessel"), sec.file, sec._key("vessel"), "vessel")


# --- the Pilot's sections (paper Sections 2 and 3) -----------------------------------------
PLANNER = Record(PlannerConfig, {
    "target_gain": Num("(0, 10]", "1/s", "k̄ of the target trajectory (Eq. 4)"),
    "cycle_gain": Num("[0.0001, 10]", "1/s", "k̄ of the limit cycles (Eq. 17)"),
    "cycle_rate": Num("[0.0001, 10]", "rad/s", "Ω̄, magnitude; the sign is chosen at each switch (paper mode, "
                      "or `cycle_speed_fraction` 0); the safe mode keeps the ratio k̄/Ω̄ when it sets the rate"),
    "transition_s": Num("[0.01, 60]", "s", "ramp (Eqs. 5-6, 12-13) and blend (Eqs. 20-22) period"),
    "speed_cap_mps": Num("[0.01, 20]", "m/s", "desired speed cap, direction kept"),
    "inflation_m": Num("[0, 100]", "m", "added to both semi-axes of every ellipse (0 = the paper)"),
    "hull_margin_m": Num("[0, 100]", "m", "alternative to `inflation_m`: inflation = hull length / 2 + this",
                         None),
    "dwell_s": Num("[0, 3600]", "s", "minimum time between switches"),
    "dwell_doublings": Int("[0, 10]", "safe mode: the dwell between the same two limit cycles, and before "
                           "releasing an obstacle released before, doubles with each such switch, this "
                           "many times at most (0: a fixed dwell)"),
    "reengage_shrink": Num("[0.1, 1]", "", "a just-released ellipse re-engages only at this scale"),
    "switch_margin_m": Num("[0, 100]", "m", "a new obstacle must be this much nearer along the line of sight"),
    "urgent_distance_m": Num("[0, 1000]", "m", "a blocking entry nearer than this ignores the dwell"),
    "barrier_rate": Num("[0, 100]", "1/s", "safety filter on the other ellipses; 0 = the paper literally"),
    "barrier_margin_m": Num("[0, 10]", "m", "the filter keeps this far outside the (inflated) ellipses "
                            "(none: in the safe mode half the cap times the hull's sway time m22/d2, 0.11 m for the paper's "
                            "vessel; 0.02 in the paper mode)", None),
    "barrier_range_m": Num("[0, 1000]", "m", "paper mode: ellipses within this distance are filtered "
                           "(at least 1.5 `speed_cap_mps` / `barrier_rate`)"),
    "paper_mode": Flag("the paper's method as it states it (default: the safe mode, docs/planner.md)"),
    "clearance_hull_lengths": Num("[0, 10]", "hull lengths", "safe mode: limit cycles this far beyond the inflation"),
    "cycle_speed_fraction": Num("[0, 1]", "", "safe mode: tangential speed on a cycle / `speed_cap_mps` "
                                "(0: `cycle_rate`)"),
    "cycle_turn_fraction": Num("[0, 1]", "", "safe mode: a cycle turns at most this fraction of the vessel's "
                               "top yaw rate (0: no limit)"),
    "horizon_s": Num("[0, 600]", "s", "safe mode: how far ahead moving obstacles are predicted"),
    "merge_touching": Flag("safe mode: touching inflated ellipses are planned around as one"),
    "stall_s": Num("[0, 600]", "s", "safe mode: a limit cycle the safety filter has held the vessel "
                   "still on this long is reversed (0: never)"),
    "sense_check": Flag("safe mode: the way round a moving obstacle is rolled out and taken the other way "
                        "where it runs into another obstacle (docs/planner.md, rule 15)"),
    "shield": Flag("safe mode: a propeller command predicted to meet a moving obstacle is replaced by "
                   "the clearest escape (docs/planner.md, rule 14)"),
    "shield_check_s": Num("(0, 10]", "s", "safe mode: the shield checks the command held this long "
                          "(at least the vessel's quarter turn at its top yaw rate)"),
    "shield_escape_s": Num("(0, 10]", "s", "safe mode: the shield scores its escapes over this horizon "
                           "(at least twice the vessel's quarter turn)"),
    "shield_margin_m": Num("[0, 10]", "m", "safe mode: the shield keeps this far outside the inflated "
                           "ellipses"),
}, checks=[NotBoth("inflation_m", "hull_margin_m")])

CONTROLLER = Record(ControllerConfig, {
    "lambda1": Num("(0, 100]", "1/s", "surge surface bandwidth (Eq. 28)"),
    "lambda2": Num("(0, 100]", "1/s", "lateral surface bandwidth (Eq. 32)"),
    "eta1": Num("[0, 100]", "m/s²", "surge reaching rate (Eq. 27)"),
    "eta2": Num("[0, 100]", "m/s³", "lateral reaching rate (Eq. 27)"),
    "boundary1": Num("[0.001, 100]", "m/s", "surge boundary layer φ1 (Eq. 30b)"),
    "boundary2": Num("[0.001, 100]", "m/s²", "lateral boundary layer φ2 (Eq. 30b)"),
    "uncertainty": Num("[0, 1]", "", "relative model uncertainty δ in the switching gains"),
    "b_min": Num("[0.001, 1e4]", "1/(kg m)", "floor on the lateral input coefficient |b|"),
    "guard_enter_rad": Angle("(0, 180]", "turn-around guard: engages when the desired velocity is this far off the bow"),
    "guard_exit_rad": Angle("[0, 180)", "turn-around guard: releases when within this"),
    "guard_min_speed_mps": Num("[0, 20]", "m/s", "below this desired speed the guard stays off"),
    "guard_bandwidth_rad_s": Num("[0.01, 100]", "rad/s", "ω_n of the guard's (and the fallback's) critically "
                                 "damped heading response"),
    "lateral_band_mps": Num("[0, 10]", "m/s", "near the lateral law's singular set (v_xd - (m11/m22) vx within "
                            "this) T blends into the heading law; 0: the sliding-mode law everywhere"),
    "heading_blend_start_rad": Angle("[0, 180]", "desired velocity this far off the bow: T starts to blend "
                                     "from the lateral law into the heading law"),
    "heading_blend_end_rad": Angle("[0, 180]", "... and is the heading law's alone from here (equal to the "
                                   "start: no blend)"),
    "surge_reserve": Num("[0, 1]", "", "share of each propeller's limit kept for surge while the boat is slow "
                         "to follow a desired velocity ahead of its bow (0: yaw priority alone)"),
}, checks=[Below("guard_exit_rad", "guard_enter_rad"),
           Below("heading_blend_start_rad", "heading_blend_end_rad", strict=False)])

ESTIMATOR = Record(EstimatorConfig, {
    "position_sigma_m": Num("[1e-5, 100]", "m", "position noise the filter assumes"),
    "heading_sigma_rad": Angle("[1e-4, 90]", "heading noise the filter assumes"),
    "surge_accel_sigma": Num("[0, 100]", "m/s² /√Hz", "model-error acceleration noise, surge"),
    "sway_accel_sigma": Num("[0, 100]", "m/s² /√Hz", "model-error acceleration noise, sway"),
    "yaw_accel_sigma": Num("[0, 1000]", "rad/s² /√Hz", "model-error acceleration noise, yaw"),
    "estimate_current": Flag("add a water-current state pair"),
    "current_sigma": Num("[0, 10]", "m/s /√s", "random walk of the current"),
})


def pilot_from(sec: Section, vessel: Vessel) -> PilotConfig:
    """PilotConfig from a file's `planner`, `controller` and `estimator` sections."""
    p = PLANNER.read(sec.section("planner"))
    fields = {k: v for k, v in p.items() if k != "hull_margin_m"}
    if p["hull_margin_m"] is not None:
        fields["inflation_m"] = vessel.length_m / 2.0 + p["hull_margin_m"]
    planner = PlannerConfig(**fields)
    controller = CONTROLLER.build(sec.section("controller"))
    estimator = ESTIMATOR.build(sec.section("estimator"))
    return PilotConfig(vessel=vessel, planner=planner, controller=controller, estimator=estimator)
