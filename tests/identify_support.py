"""Shared pieces of the identification tests: flights in-process, and daemon-like logs of them.

`daemon_logs(log, stem)` writes what the daemon records of such a flight: a `.tlog` (ODOMETRY
from the autopilot, USV_EXACT_THRUST from the companion, both stamped with vehicle time, by the
daemon's own TlogWriter) and a `.jsonl` decision log with one step record per pose.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from pathlib import Path

from helpers import VESSELS
from usv_companion.config import load_vessel
from usv_companion.daemon.logs import TlogWriter
from usv_companion.identify.flight import default_conditions, fly_plan
from usv_companion.identify.plan import PlanRequest, default_fence, design
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink.messages import yaw_quaternion

COEFFICIENTS = ("m11", "m22", "m33", "d1", "d2", "d3", "alpha1", "alpha2", "alpha3")
#: a user's first guess: masses near the dry mass (no added mass), damping from a guessed top
#: speed, quadratic drag (alpha = 2 for all three: the factors below give about that)
GUESS = dict(m11=0.92, m22=0.83, m33=1.5, d1=0.7, d2=0.6, d3=1.5, alpha1=1.32, alpha2=1.145, alpha3=1.256)


def vessel(name: str):
    return load_vessel(VESSELS / f"{name}.yaml")


def guessed(v):
    """The vessel file a user would start from: geometry and thrusters right, model guessed."""
    return dataclasses.replace(v, model=v.model.scaled(**GUESS))


@functools.lru_cache(maxsize=None)
def standard_flight(name: str, control_period_s: float = 0.02, seed: int = 1):
    """The planned identification flight of a shipped vessel under the issue's conditions
    (pose noise 3 mm / 0.15 deg, propeller lag, light current); cached per session."""
    v = vessel(name)
    plan = design(guessed(v), PlanRequest(default_fence(guessed(v))))
    cond = dataclasses.replace(default_conditions(seed), control_period_s=control_period_s,
                               plant_dt_s=min(0.01, control_period_s),
                               thruster_time_constant_s=v.thruster_time_constant_s or 0.1)
    log, truth, program = fly_plan(plan.config, v, plan.fence, cond)
    return v, plan, log, truth, program


def relative_errors(result, truth_model) -> dict:
    """Per coefficient: relative error for m and d, absolute for alpha."""
    out = {}
    for n in COEFFICIENTS:
        tv, ev = getattr(truth_model, n), result.estimates[n].value
        out[n] = ev - tv if n.startswith("alpha") else (ev - tv) / tv
    return out


def daemon_logs(log, stem: Path, autopilot=(1, 1), companion=(1, 191), thrust: str = "exact",
                state=None) -> tuple[Path, Path]:
    """The flight as the daemon would have logged it (step_every 1): thrust as
    USV_EXACT_THRUST (the sitl_exact profile) or as RC overrides (ardupilot_skid); with
    `state(t) -> (armed, rover_mode)`, the autopilot's HEARTBEAT once a second."""
    stem = Path(stem)
    ap = d.MAVLink(None, srcSystem=autopilot[0], srcComponent=autopilot[1])
    me = d.MAVLink(None, srcSystem=companion[0], srcComponent=companion[1])
    tl = TlogWriter(stem.with_suffix(".tlog"))
    nan21 = [math.nan] * 21
    with open(stem.with_suffix(".jsonl"), "w") as js:
        js.write(json.dumps({"type": "config", "mission": stem.name, "profile": "sitl_exact"}) + "\n")
        next_hb = -1.0
        for k in range(len(log)):
            t = float(log.t[k])
            us = int(round(t * 1e6))
            if state is not None and t >= next_hb:
                armed, mode = state(t)
                base = d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (d.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
                hb = d.MAVLink_heartbeat_message(d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, 4, 3)
                tl.packet(us, hb.pack(ap))
                next_hb = t + 1.0
            odo = d.MAVLink_odometry_message(us, d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_BODY_FRD,
                                             float(log.north[k]), float(log.east[k]), 0.0,
                                             yaw_quaternion(float(log.yaw[k])), 0, 0, 0, 0, 0, 0,
                                             nan21, nan21)
            tl.packet(us, odo.pack(ap))
            if thrust == "exact":
                thr = d.MAVLink_usv_exact_thrust_message(us, 1, 1, 0, float(log.port_n[k]), float(log.starboard_n[k]))
            else:
                thr = d.MAVLink_rc_channels_override_message(1, 1, 1500, 65535, 1600, *([65535] * 5), *([0] * 10))
            tl.packet(us, thr.pack(me))
            js.write(json.dumps({"type": "step", "t": t, "north": float(log.north[k]), "east": float(log.east[k]),
                                 "yaw": float(log.yaw[k]), "port_n": float(log.port_n[k]),
                                 "starboard_n": float(log.starboard_n[k]),
                                 "mode": "identify:" + log.label[k] if log.label[k] else "idle"}) + "\n")
    tl.close()
    return stem.with_suffix(".tlog"), stem.with_suffix(".jsonl")


@functools.lru_cache(maxsize=None)
def small_flight(seed: int = 4):
    """A short flight of the paper vessel (runs, turns, a zig-zag, a pivot; 20 Hz) under the
    issue's conditions: for the tests that need a labelled log but not the full plan."""
    from usv_companion.identify.excitation import ExcitationConfig, Manoeuvre
    v = vessel("paper_usv")
    ms = (Manoeuvre("run", 0.5, duration_s=3.0, heading_rad=0.0), Manoeuvre("run", 1.0, duration_s=2.5, heading_rad=math.pi),
          Manoeuvre("turn", 0.4, 0.2, "starboard", 6.0), Manoeuvre("turn", 0.6, 0.3, "port", 5.0),
          Manoeuvre("pivot", 0.0, 0.5, "starboard", 4.0),
          Manoeuvre("zigzag", 0.3, 1.0, "starboard", 12.0, 1.5, math.radians(10.0), 4, 0.0))
    fence = ((-12.0, -12.0), (12.0, -12.0), (12.0, 12.0), (-12.0, 12.0))
    cond = dataclasses.replace(default_conditions(seed), control_period_s=0.05, plant_dt_s=0.01)
    cfg = ExcitationConfig(ms, start=(0.0, 0.0), fence_margin_m=3.0)
    log, truth, program = fly_plan(cfg, v, fence, cond)
    return v, log, truth, program
