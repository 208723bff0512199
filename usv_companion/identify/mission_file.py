"""The excitation program in YAML: the mission's `excitation:` section, read and written.

    excitation:
      start: {north_m: 0.0, east_m: 0.0}     # default: the fence's centroid
      fence_margin_m: 3.1                    # cut a manoeuvre short this close to the fence
      arrive_radius_m: 1.0
      return_thrust: 0.3                     # command used to drive back to the start
      turn_thrust: 0.3
      on_failsafe: stop                      # or next: abandon the manoeuvre, go on
      manoeuvres:
        - {kind: run, thrust: 0.6, duration_s: 4.4, heading_deg: 45}
        - {kind: turn, thrust: 0.3, differential: 0.15, direction: starboard, duration_s: 10.7}
        - {kind: zigzag, thrust: 0.6, differential: 0.3, angle_deg: 10, switches: 6, lead_in_s: 1.2, duration_s: 10.5}
        - {kind: pivot, thrust: 0.0, differential: 0.5, direction: port, duration_s: 6.6}

Commands are normalised propeller commands in [-1, 1]; the geofence is the mission's
`safety.geofence` (required with an excitation section).
"""

from __future__ import annotations

import math
from pathlib import Path

from ..config import ConfigError, Section
from ..config.profiles import PROFILES, PROPELLER_PROFILES, RC_OVERRIDE_PROFILES
from .excitation import DIRECTIONS, KINDS, ExcitationConfig, Manoeuvre


def excitation_from(sec: Section, fence=None, profile=None) -> ExcitationConfig:
    """Parse a mission's `excitation:` section (every key checked). With `fence` (the
    mission's safety.geofence) it must be a polygon holding the start point; with `profile`
    (output.profile) one that commands the propellers (not guided_velocity)."""
    if profile in PROFILES and profile not in PROPELLER_PROFILES:
        raise ConfigError(sec.file, "output.profile", f"{profile} cannot fly an excitation section: the "
                          f"manoeuvres command the propellers (use {', '.join(PROPELLER_PROFILES)})")
    d = ExcitationConfig(manoeuvres=())
    start = None
    if sec.has("start"):
        s = sec.section("start")
        start = (s.number("north_m"), s.number("east_m"))
        s.done()
    ms = []
    for i, item in enumerate(sec.items("manoeuvres")):
        m = Section(item, sec.file, f"{sec.path}.manoeuvres[{i}]")
        kind = m.string("kind", choices=KINDS)
        thrust = m.number("thrust", minimum=-1.0, maximum=1.0)
        diff = m.number("differential", 0.0, minimum=0.0, maximum=1.0)
        if kind in ("turn", "zigzag", "pivot") and diff == 0.0:
            raise ConfigError(sec.file, m._key("differential"), f"a {kind} needs a differential > 0")
        direction = m.string("direction", "starboard", choices=DIRECTIONS)
        duration = m.number("duration_s", positive=True)
        lead = m.number("lead_in_s", 0.0, minimum=0.0)
        angle = m.angle("angle", math.radians(10.0))
        if not 0.0 < angle < math.pi / 2:
            raise ConfigError(sec.file, m._key("angle_deg"), "expected an angle between 0 and 90 degrees")
        switches = m.integer("switches", 6)
        if switches < 1:
            raise ConfigError(sec.file, m._key("switches"), "expected at least 1")
        heading = m.angle("heading", None)
        m.done()
        ms.append(Manoeuvre(kind, thrust, diff, direction, duration, lead, angle, switches, heading))
    if not ms:
        raise ConfigError(sec.file, sec._key("manoeuvres"), "expected a list of at least one manoeuvre")
    cfg = ExcitationConfig(
        manoeuvres=tuple(ms), start=start,
        fence_margin_m=sec.number("fence_margin_m", d.fence_margin_m, minimum=0.0),
        arrive_radius_m=sec.number("arrive_radius_m", d.arrive_radius_m, positive=True),
        return_thrust=sec.number("return_thrust", d.return_thrust, positive=True, maximum=1.0),
        turn_thrust=sec.number("turn_thrust", d.turn_thrust, positive=True, maximum=1.0),
        rest_speed_mps=sec.number("rest_speed_mps", d.rest_speed_mps, positive=True),
        max_coast_s=sec.number("max_coast_s", d.max_coast_s, positive=True),
        max_return_s=sec.number("max_return_s", d.max_return_s, positive=True),
        on_failsafe=sec.string("on_failsafe", d.on_failsafe, choices=("stop", "next")))
    sec.done()
    if fence is not None:
        from .excitation import centroid, inside
        if len(fence) < 3:
            raise ConfigError(sec.file, "safety.geofence", "is required with an excitation section "
                              "(the manoeuvres are flown open-loop inside it)")
        start = cfg.start if cfg.start is not None else centroid(fence)
        if not inside(fence, *start):
            raise ConfigError(sec.file, sec._key("start"), f"{start} is outside safety.geofence")
    return cfg


def _num(x: float) -> str:
    return repr(round(float(x), 4))


def excitation_yaml(cfg: ExcitationConfig, indent: str = "") -> list[str]:
    """The `excitation:` section as YAML lines (the inverse of `excitation_from`)."""
    d = ExcitationConfig(manoeuvres=())
    out = [f"{indent}excitation:"]
    i = indent + "  "
    if cfg.start is not None:
        out.append(f"{i}start: {{north_m: {_num(cfg.start[0])}, east_m: {_num(cfg.start[1])}}}")
    out += [f"{i}fence_margin_m: {_num(cfg.fence_margin_m)}     # a manoeuvre is cut short this close to the fence",
            f"{i}arrive_radius_m: {_num(cfg.arrive_radius_m)}",
            f"{i}return_thrust: {_num(cfg.return_thrust)}      # command while driving back to the start",
            f"{i}turn_thrust: {_num(cfg.turn_thrust)}",
            f"{i}on_failsafe: {cfg.on_failsafe}            # stop: all stop for good after any failsafe; next: go on"]
    if cfg.rest_speed_mps != d.rest_speed_mps:
        out.append(f"{i}rest_speed_mps: {_num(cfg.rest_speed_mps)}")
    out.append(f"{i}manoeuvres:")
    for m in cfg.manoeuvres:
        parts = [f"kind: {m.kind}", f"thrust: {_num(m.thrust)}"]
        if m.kind != "run":
            parts.append(f"differential: {_num(m.differential)}")
        if m.kind in ("turn", "pivot"):
            parts.append(f"direction: {m.direction}")
        parts.append(f"duration_s: {_num(m.duration_s)}")
        if m.kind == "zigzag":
            parts += [f"angle_deg: {_num(math.degrees(m.angle_rad))}", f"switches: {m.switches}",
                      f"lead_in_s: {_num(m.lead_in_s)}", f"direction: {m.direction}"]
        if m.heading_rad is not None:
            parts.append(f"heading_deg: {_num(math.degrees(m.heading_rad))}")
        out.append(f"{i}  - {{{', '.join(parts)}}}   # {m.label}")
    return out


def _rel(target: Path, base_file: Path) -> str:
    """`target` relative to the folder of `base_file` (absolute if on another drive)."""
    import os
    try:
        return os.path.relpath(Path(target).resolve(), Path(base_file).resolve().parent)
    except ValueError:
        return str(Path(target).resolve())


def mission_yaml(plan, vessel, vessel_path: Path, out: Path, args, pv=None) -> str:
    """The mission file of `identify plan`: the daemon's sections plus `excitation:`."""
    sitl = bool(getattr(args, "sitl", False))
    profile = args.profile or ("sitl_exact" if sitl else "ardupilot_skid")
    connect = args.connect or ("udpin:127.0.0.1:14551" if sitl else "/dev/serial0,921600")
    pose = args.pose or ("odometry" if sitl else "local_position")
    log_dir = args.log_dir or "logs"
    cfg = plan.config
    pred = (f" predicted {pv['duration_s'] / 60:.1f} min with the vessel file's model," if pv else "")
    fit_cmd = (f"usv-companion identify fit {log_dir}/{out.stem}.tlog {log_dir}/{out.stem}.jsonl "
               f"--vessel {_rel(vessel_path, out)} --out {vessel.name}_identified.yaml --report identify_report.md")
    lines = [
        f"# Identification flight for {vessel.name}, written by `usv-companion identify plan` (docs/identify.md).",
        f"# {len(cfg.manoeuvres)} manoeuvres,{pred} flown open-loop from the start point; all stop at",
        "# the fence margin, outside the fence and after any failsafe. Before flying: check the fence",
        "# against your water (local NED metres from the autopilot's origin), keep a radio bound (a",
        "# mode change on the radio always takes over) and a person watching.",
        f"#   fly:  usv-companion run --config {out.name}",
        f"#   fit:  {fit_cmd}",
        f"name: {out.stem}",
        f"vessel: {_rel(vessel_path, out)}",
        "link:",
        f"  connect: {connect}",
        f"  stream_rate_hz: {args.rate:g}",
        "inputs:",
        f"  pose: {pose}",
        "  obstacles: []",
        "output:",
        f"  profile: {profile}",
        "safety:",
        f"  arm: {'true' if sitl else 'false'}" + ("" if sitl else "          # a person arms the boat"),
        f"  mode: {'MANUAL' if sitl else 'null'}" + ("" if sitl else "          # and selects MANUAL"),
        "  pose_stale_s: 0.3",
        "  watchdog_s: 1.0",
        "  geofence: [" + ", ".join(f"[{_num(n)}, {_num(e)}]" for n, e in plan.fence) + "]",
    ]
    if profile in RC_OVERRIDE_PROFILES:
        lines += ["autopilot_params:",
                  "  MOT_SLEWRATE: 0       # Rover's throttle slew would filter the commands the fit assumes"]
    lines += ["logs:", f"  directory: {log_dir}", "  step_every: 1         # the fit needs every step's forces"]
    lines += excitation_yaml(cfg)
    return "\n".join(lines) + "\n"


def sitl_scenario_yaml(plan, vessel_path: Path, out: Path, rate_hz: float, duration_s: float) -> str:
    """A usv-sitl scenario to fly the plan against: the vessel at the start point, no
    obstacles, the acceptance conditions of issue 12 (pose noise, propeller lag, a current)."""
    period = 1.0 / rate_hz
    sub = max(1, math.ceil(period / 0.01 - 1e-9))
    n, e = plan.config.start
    from ..config import load_vessel
    tau = load_vessel(vessel_path).thruster_time_constant_s or 0.1
    lines = [
        "# A usv-sitl world for an identification flight (written by `usv-companion identify plan`):",
        "# the vessel at rest at the plan's start, no obstacles, pose noise 3 mm / 0.15 deg, a propeller",
        "# lag and a light current (edit `plant:` to try others).",
        f"#   usv-sitl {out.name} --lockstep --out udp:127.0.0.1:14551 --truth truth.json",
        f"name: {out.stem}",
        f"vessel: {_rel(vessel_path, out)}",
        f"start: {{north_m: {_num(n)}, east_m: {_num(e)}, yaw_deg: 0.0}}",
        f"target: {{north_m: {_num(n)}, east_m: {_num(e)}}}",
        "simulation:",
        f"  duration_s: {math.ceil(1.5 * duration_s + 60)}",
        f"  dt_s: {_num(period / sub)}",
        f"  control_period_s: {_num(period)}",
        "  position_noise_m: 0.003",
        "  heading_noise_deg: 0.15",
        "plant:",
        f"  thruster_time_constant_s: {_num(tau)}",
        "  current: {north_mps: 0.03, east_mps: -0.02}",
        "sitl:",
        "  sensors:",
        "    ellipse: {enabled: false}",
        "    ais: {enabled: false}",
        "    obstacle_distance: {enabled: false}",
        "    follow_target: {enabled: false}",
    ]
    return "\n".join(lines) + "\n"
