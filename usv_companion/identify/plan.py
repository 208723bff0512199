"""Design of an identification flight for a vessel and a geofence.

The manoeuvres and what each one excites (Eq. 26):

| manoeuvre | propellers | excites |
|---|---|---|
| acceleration run + stop, both ways, 3 levels | equal, then zero | surge: m11 (acceleration), d1, alpha1 (speeds, coast-down) and the current |
| reverse run | equal, negative | surge at negative speed (the signed power) |
| turning circle, both ways, 2 levels | outer > inner | yaw: m33, d3, alpha3; sway: m22, d2, alpha2 (drift in the turn) |
| 10/10 zig-zag | differential flipped on heading | everything at once; held out to validate |
| pivot turn, both ways | opposite | yaw at zero speed: d3, alpha3 without the Munk moment |

Durations come from the prior vessel file (the user's first guess): a run lasts until the
speed has settled, limited by the free water ahead; a turning circle about 1.5 turns. The
prior only sizes the flight; the fit does not depend on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from ..core.vessel import Vessel
from .excitation import (ExcitationConfig, ExcitationProgram, Manoeuvre, best_heading, centroid,
                         free_run, inside)
from .flight import Conditions, fly


@dataclass(frozen=True)
class PlanRequest:
    fence: tuple[tuple[float, float], ...]
    start: Optional[tuple[float, float]] = None
    levels: tuple[float, ...] = (0.3, 0.6, 1.0)
    max_command: float = 1.0          # cap on every propeller command


@dataclass
class Plan:
    config: ExcitationConfig
    fence: tuple
    notes: list
    preview: Optional[dict] = None    # predicted with the prior: duration, clearance, cut manoeuvres


def _settle_time(vessel: Vessel, command: float, limit_s: float = 120.0) -> tuple[float, float, float]:
    """(time to 95 % of the steady speed, steady speed, coast distance from it) for both
    propellers at `command`, predicted with the vessel's own model."""
    from ..simulation.plant import Plant, PlantParams
    v = vessel
    p = Plant(PlantParams(v.model, v.separation_m, v.max_forward_n, v.max_reverse_n,
                          v.thruster_time_constant_s))
    f = v.thrusters.force(command)
    dt = 0.02
    speeds = []
    for _ in range(int(limit_s / dt)):
        p.step(dt, f, f)
        speeds.append(abs(p.state[3]))
    vss = speeds[-1]
    t95 = next((k * dt for k, s in enumerate(speeds) if s >= 0.95 * vss), limit_s)
    dist = 0.0
    for _ in range(int(limit_s / dt)):
        p.step(dt, 0.0, 0.0)
        dist += abs(p.state[3]) * dt
        if abs(p.state[3]) < 0.01 * max(vss, 1e-6):
            break
    return t95, vss, dist


def _yaw_rate(vessel: Vessel, port: float, stbd: float, limit_s: float = 60.0) -> tuple[float, float]:
    """(steady yaw rate, time to 95 % of it) for fixed propeller commands."""
    from ..simulation.plant import Plant, PlantParams
    v = vessel
    p = Plant(PlantParams(v.model, v.separation_m, v.max_forward_n, v.max_reverse_n,
                          v.thruster_time_constant_s))
    fp, fs = v.thrusters.force(port), v.thrusters.force(stbd)
    dt = 0.02
    rates = []
    for _ in range(int(limit_s / dt)):
        p.step(dt, fp, fs)
        rates.append(abs(p.state[5]))
    r = rates[-1]
    return r, next((k * dt for k, x in enumerate(rates) if x >= 0.95 * r), limit_s)


def _zigzag_checks(vessel: Vessel, m: Manoeuvre) -> bool:
    """Does the prior model complete the zig-zag without overshooting (predicted)?"""
    cfg = ExcitationConfig(manoeuvres=(m,), start=(0.0, 0.0), fence_margin_m=0.0)
    big = 1e4
    program = ExcitationProgram(cfg, vessel, ((-big, -big), (big, -big), (big, big), (-big, big)))
    fly(program, vessel, (0.0, 0.0, m.heading_rad or 0.0), Conditions(control_period_s=0.05, plant_dt_s=0.01),
        m.duration_s + 60.0)
    return not any(what.startswith("zig-zag overshoot") for _, _, _, what in program.events) \
        and program.stopped == "complete"


def design(vessel: Vessel, request: PlanRequest) -> Plan:
    """The manoeuvres for `vessel` inside `request.fence` (see the module docstring)."""
    fence = tuple((float(n), float(e)) for n, e in request.fence)
    if len(fence) < 3:
        raise ValueError("the geofence needs at least 3 vertices")
    start = request.start if request.start is not None else centroid(fence)
    if not inside(fence, *start):
        raise ValueError(f"the start point {start} is outside the geofence")
    notes = []
    cap = request.max_command
    levels = tuple(sorted({min(abs(x), cap) for x in request.levels if x != 0}))
    if len(levels) < 2:
        notes.append("fewer than two thrust levels: alpha1 and d1 rest on the coast-downs alone")
    top = levels[-1]
    t95_top, v_top, coast_top = _settle_time(vessel, top)
    length = vessel.length_m
    arrive = max(1.0, 2.0 * length)
    heading = best_heading(fence, *start)
    room = min(free_run(fence, *start, heading), free_run(fence, *start, heading + math.pi))
    margin = 1.5 * coast_top + length
    if margin > 0.35 * room:
        notes.append(f"the vessel file predicts {coast_top:.1f} m to stop from full speed, which would need a "
                     f"{margin:.1f} m fence margin; it is capped at {0.35 * room:.1f} m (35 % of the free run): "
                     "watch the first runs, and stop the boat by radio if it coasts on")
        margin = 0.35 * room
    usable = room - margin
    if usable < 2.0 * length:
        raise ValueError(f"the fence is too small for this vessel: {room:.1f} m of free run from the "
                         f"start, of which {margin:.1f} m is kept as stopping margin")
    ms: list[Manoeuvre] = []
    for L in levels:
        t95, vss, _ = _settle_time(vessel, L)
        need = 2.0 * t95 + 1.0
        # a run of duration D covers about vss (D - t95 / 2)
        fits = usable / max(vss, 1e-6) + 0.5 * t95
        dur = max(min(need, fits), 1.0)
        if fits < need:
            notes.append(f"runs at {100 * L:.0f} % end before the speed settles (the fence allows "
                         f"{usable:.0f} m); a longer fence gives better d1 and alpha1")
        for h in (heading, heading + math.pi):
            ms.append(Manoeuvre("run", L, duration_s=round(dur, 2), heading_rad=_deg(h)))
    reverse = vessel.max_reverse_n > 0.0
    if reverse:
        L = min(0.6, cap)
        t95, vss, _ = _settle_time(vessel, -L)
        dur = max(min(2.0 * t95 + 1.0, usable / max(vss, 1e-6) + 0.5 * t95), 1.0)
        ms.append(Manoeuvre("run", -L, duration_s=round(dur, 2), heading_rad=_deg(heading)))
    turn_levels = levels[:-1] if len(levels) > 1 else levels
    for L in turn_levels[-2:]:
        diff = 0.5 * L
        r, t95 = _yaw_rate(vessel, L + diff, L - diff)
        dur = min(max(1.5 * 2.0 * math.pi / max(r, 1e-3) + t95, 5.0), 60.0)
        if dur >= 60.0:
            notes.append(f"the vessel file's model turns slowly at {100 * L:.0f} % ({r:.3f} rad/s predicted): "
                         "its turning circles are capped at 60 s")
        for d in ("starboard", "port"):
            ms.append(Manoeuvre("turn", L, differential=diff, direction=d, duration_s=round(dur, 2)))
    zigzag = None
    # the least differential that checks the yaw (a directionally unstable hull needs the inner
    # propeller reversed), at the middle thrust level, else at the lowest
    for zz in dict.fromkeys((levels[len(levels) // 2], levels[0])):
        t95, vss, _ = _settle_time(vessel, zz)
        zz_dur = min(max(0.8 * usable / max(vss, 1e-6), 4.0 * t95), 120.0)
        diffs = sorted({round(min(x, cap), 3) for x in (0.5 * zz, zz, 2.0 * zz, 1.0)})
        for diff in diffs if reverse else [x for x in diffs if x <= zz]:
            cand = Manoeuvre("zigzag", zz, differential=diff, lead_in_s=round(min(t95, 0.3 * zz_dur), 2),
                             duration_s=round(zz_dur, 2), angle_rad=math.radians(10.0), switches=6,
                             heading_rad=_deg(heading))
            if _zigzag_checks(vessel, cand):
                zigzag = cand
                break
        if zigzag is not None:
            break
    if zigzag is None:
        notes.append("the vessel file's model does not answer a 10/10 zig-zag (the differential does not "
                     "check its yaw within 40 degrees): the zig-zag is left out")
    else:
        ms.append(zigzag)
    if reverse:
        diff = min(0.5, cap)
        r, t95 = _yaw_rate(vessel, diff, -diff)
        dur = min(max(2.0 * math.pi / max(r, 1e-3) + t95, 4.0), 60.0)
        for d in ("starboard", "port"):
            ms.append(Manoeuvre("pivot", 0.0, differential=diff, direction=d, duration_s=round(dur, 2)))
    else:
        notes.append("no reverse thrust: no pivot turns; d3 and alpha3 come from the turning circles")
    cfg = ExcitationConfig(manoeuvres=tuple(ms), start=(round(start[0], 3), round(start[1], 3)),
                           fence_margin_m=round(margin, 2), arrive_radius_m=round(arrive, 2),
                           return_thrust=min(0.3, cap), turn_thrust=min(0.3, cap))
    return Plan(cfg, fence, notes)


def preview(plan: Plan, vessel: Vessel, max_duration_s: float = 7200.0,
            control_period_s: float = 0.05) -> dict:
    """Fly the plan with the prior model (no noise): duration, closest approach to the fence,
    manoeuvres cut short. A prediction only: the real boat differs from its prior."""
    from .excitation import distance_to_edges
    cond = Conditions(control_period_s=control_period_s, plant_dt_s=min(0.01, control_period_s))
    program = ExcitationProgram(plan.config, vessel, plan.fence)
    start = program.start
    log, _ = fly(program, vessel, (start[0], start[1], 0.0), cond, max_duration_s)
    clearance = min(distance_to_edges(plan.fence, n, e) for n, e in zip(log.north[::5], log.east[::5]))
    cut = sorted({lb for _, _, lb, what in program.events if what.startswith("cut short")})
    out = {"duration_s": float(log.duration_s), "min_fence_clearance_m": float(clearance),
           "cut_short": cut, "completed": program.stopped == "complete", "stopped": program.stopped}
    plan.preview = out
    return out


def rectangle(north_m: float, east_m: float, centre: tuple[float, float] = (0.0, 0.0)) -> tuple:
    """A north-aligned rectangular fence of the given size around `centre`."""
    n0, e0 = centre
    return ((n0 - north_m / 2, e0 - east_m / 2), (n0 + north_m / 2, e0 - east_m / 2),
            (n0 + north_m / 2, e0 + east_m / 2), (n0 - north_m / 2, e0 + east_m / 2))


def default_fence(vessel: Vessel) -> tuple:
    """A square sized to the vessel: room for full-speed runs with their stopping margin."""
    t95, vss, coast = _settle_time(vessel, 1.0)
    side = max(2.0 * (vss * (2.0 * t95 + 1.0) + 1.5 * coast + vessel.length_m) + 4.0 * vessel.length_m, 10.0)
    side = math.ceil(side / 5.0) * 5.0
    return rectangle(side, side)


def _deg(heading: float) -> float:
    """A heading rounded to 0.1 degree (so that the mission file reads cleanly)."""
    return math.radians(round(math.degrees(heading) % 360.0, 1))
