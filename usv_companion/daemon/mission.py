"""The mission YAML of `usv-companion run`: link, inputs, output profile, safety, logs, and the
Pilot's vessel/planner/controller/estimator sections (as in a scenario). Schema and examples:
docs/daemon.md. Every key is validated like the rest of the configuration."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from ..config import (ConfigError, Section, obstacles_from, pilot_from, read_yaml,
                      target_motion_from, vessel_ref)
from ..core.pilot import PilotConfig
from ..core.types import EllipseObstacle
from ..identify.excitation import ExcitationConfig
from ..identify.mission_file import excitation_from
from ..scenario import TargetMotion
from .profile_names import PROFILES

POSE_SOURCES = ("odometry", "local_position", "global_position", "camera")
TARGET_SOURCES = ("follow_target", "system", "mission", "camera")
OBSTACLE_SOURCES = ("ellipse", "ais", "obstacle_distance", "chart", "camera")


@dataclass(frozen=True)
class LinkConfig:
    connect: str = "udpin:0.0.0.0:14550"
    system_id: int = 1                   # the vehicle's system: an onboard computer shares it
    component_id: int = 191              # MAV_COMP_ID_ONBOARD_COMPUTER
    target_system: int = 1
    target_component: int = 1
    stream_rate_hz: float = 50.0         # pose streams requested with SET_MESSAGE_INTERVAL
    signing_key_file: Optional[str] = None
    signing_key_env: str = "USV_SIGNING_KEY"
    allow_unsigned: bool = False
    reconnect_s: float = 2.0


@dataclass(frozen=True)
class Origin:
    lat_deg: float
    lon_deg: float


@dataclass(frozen=True)
class SkidProfile:
    """ArduPilot Rover's skid-steer input path, inverted (values are the vehicle's parameters)."""
    steering_channel: int = 1            # RCMAP_ROLL
    throttle_channel: int = 3            # RCMAP_THROTTLE
    rc_min: int = 1000                   # RCn_MIN / TRIM / MAX / DZ of both input channels
    rc_trim: int = 1500
    rc_max: int = 2000
    rc_dead_zone: int = 0
    thrust_asymmetry: float = 1.0        # MOT_THST_ASYM
    thrust_expo: float = 0.0             # MOT_THST_EXPO
    throttle_min_pct: float = 0.0        # MOT_THR_MIN
    read_parameters: bool = True         # fetch the values above from the autopilot on connect


@dataclass(frozen=True)
class PassthroughProfile:
    port_channel: int = 1
    starboard_channel: int = 3
    pwm_min: int = 1000
    pwm_trim: int = 1500
    pwm_max: int = 2000


@dataclass(frozen=True)
class OutputConfig:
    profile: str = "ardupilot_skid"
    gcs_system_id: int = 255             # Rover's SYSID_MYGCS: overrides come from this system
    skid: SkidProfile = field(default_factory=SkidProfile)
    passthrough: PassthroughProfile = field(default_factory=PassthroughProfile)
    guided_autopilot: str = "ardupilot"  # or "px4" (OFFBOARD)


@dataclass(frozen=True)
class SafetyConfig:
    pose_stale_s: float = 0.3            # vehicle time without a new pose: thrust to zero
    watchdog_s: float = 1.0              # wall time without any message: thrust to zero
    geofence: tuple[tuple[float, float], ...] = ()
    arm: bool = False                    # arm the vehicle on start (default: a person arms it)
    mode: Optional[str] = None           # Rover mode to set on start (e.g. MANUAL), or None
    catch_radius_m: float = 0.1
    max_thrust_fraction: float = 1.0     # scale on the propeller limits the Pilot may use
    max_speed_mps: Optional[float] = None  # fastest plausible pose stream (None: from the vessel)
    max_pose_jump_m: float = 0.5         # pose noise allowed on top of that speed, per pose
    max_lag_s: float = 0.25              # a pose older than this when its turn comes: thrust zero


@dataclass(frozen=True)
class InputConfig:
    pose: str = "odometry"
    target: str = "follow_target"
    target_system: Optional[int] = None              # for target: system
    target_motion: Optional[TargetMotion] = None     # for target: mission
    obstacles: tuple[str, ...] = ("ellipse",)
    chart: tuple[EllipseObstacle, ...] = ()
    obstacle_expiry_s: float = 3.0
    merge_touching: bool = True
    camera: Optional[dict] = None                    # raw `camera:` section (docs/camera.md)


@dataclass(frozen=True)
class LogConfig:
    directory: Optional[str] = None
    tlog: bool = True
    decisions: bool = True
    step_every: int = 1                  # write every n-th control step to the JSONL log
    named_values_hz: float = 5.0         # NAMED_VALUE_FLOAT telemetry rate (0: off)


@dataclass(frozen=True)
class Mission:
    name: str
    source: str
    pilot: PilotConfig
    link: LinkConfig
    inputs: InputConfig
    output: OutputConfig
    safety: SafetyConfig
    logs: LogConfig
    origin: Optional[Origin] = None
    autopilot_params: tuple[tuple[str, float], ...] = ()
    excitation: Optional[ExcitationConfig] = None    # fly identification manoeuvres (docs/identify.md)


def load_mission(path) -> Mission:
    path = Path(path)
    sec = Section(read_yaml(path), str(path))
    name = sec.string("name", path.stem)
    sec.string("description", "")
    vessel = vessel_ref(sec, path)
    pilot = pilot_from(sec, vessel)
    link = _link(sec.section("link"))
    origin = None
    if sec.has("origin"):
        o = sec.section("origin")
        origin = Origin(o.number("lat_deg", minimum=-90, maximum=90), o.number("lon_deg", minimum=-180, maximum=180))
        o.done()
    inputs = _inputs(sec.section("inputs"), path)
    output = _output(sec.section("output"))
    safety = _safety(sec.section("safety"))
    logs = _logs(sec.section("logs"), path)
    params = _params(sec.section("autopilot_params"))
    excitation = excitation_from(sec.section("excitation"), safety.geofence, output.profile) if sec.has("excitation") else None
    sec.done()
    return Mission(name, str(path), pilot, link, inputs, output, safety, logs, origin, params, excitation)


def _int(sec: Section, key: str, default: int, lo: int, hi: int) -> int:
    v = sec.integer(key, default)
    if not lo <= v <= hi:
        raise ConfigError(sec.file, sec._key(key), f"expected an integer in [{lo}, {hi}], got {v}")
    return v


def _link(s: Section) -> LinkConfig:
    d = LinkConfig()
    out = LinkConfig(
        connect=s.string("connect", d.connect), system_id=_int(s, "system_id", d.system_id, 1, 255),
        component_id=_int(s, "component_id", d.component_id, 1, 255),
        target_system=_int(s, "target_system", d.target_system, 1, 255),
        target_component=_int(s, "target_component", d.target_component, 0, 255),
        stream_rate_hz=s.number("stream_rate_hz", d.stream_rate_hz, positive=True),
        signing_key_file=s.string("signing_key_file", None) if s.has("signing_key_file") else None,
        signing_key_env=s.string("signing_key_env", d.signing_key_env),
        allow_unsigned=s.boolean("allow_unsigned", d.allow_unsigned),
        reconnect_s=s.number("reconnect_s", d.reconnect_s, positive=True))
    s.done()
    return out


def _inputs(s: Section, path: Path) -> InputConfig:
    pose = s.string("pose", "odometry", choices=POSE_SOURCES)
    target = s.string("target", "follow_target", choices=TARGET_SOURCES)
    target_system = _int(s, "target_system", 0, 1, 255) if s.has("target_system") else None
    if target == "system" and target_system is None:
        raise ConfigError(s.file, s._key("target_system"), "is required when target is 'system'")
    motion = None
    if s.has("target_motion"):
        motion = target_motion_from(s.section("target_motion"))
    if target == "mission" and motion is None:
        raise ConfigError(s.file, s._key("target_motion"), "is required when target is 'mission'")
    sources = s.items("obstacles") if s.has("obstacles") else ["ellipse"]
    for i, src in enumerate(sources):
        if src not in OBSTACLE_SOURCES:
            raise ConfigError(s.file, f"{s._key('obstacles')}[{i}]", f"expected one of {', '.join(OBSTACLE_SOURCES)}, got {src!r}")
    chart = tuple(obstacles_from(Section({"obstacles": s.raw("chart", [])}, s.file, s.path))) if s.has("chart") else ()
    if chart and "chart" not in sources:
        sources = list(sources) + ["chart"]
    camera = s.raw("camera", None)
    if camera is not None and not isinstance(camera, dict):
        raise ConfigError(s.file, s._key("camera"), "expected a mapping")
    uses_camera = pose == "camera" or target == "camera" or "camera" in sources
    if uses_camera and camera is None:
        raise ConfigError(s.file, s._key("camera"), "is required when a source is 'camera'")
    out = InputConfig(pose, target, target_system, motion, tuple(sources), chart,
                      s.number("obstacle_expiry_s", 3.0, positive=True),
                      s.boolean("merge_touching", True), camera)
    s.done()
    return out


def _output(s: Section) -> OutputConfig:
    profile = s.string("profile", "ardupilot_skid", choices=PROFILES)
    gcs = _int(s, "gcs_system_id", 255, 1, 255)
    k = s.section("skid")
    dk = SkidProfile()
    skid = SkidProfile(
        _int(k, "steering_channel", dk.steering_channel, 1, 16), _int(k, "throttle_channel", dk.throttle_channel, 1, 16),
        _int(k, "rc_min", dk.rc_min, 800, 2200), _int(k, "rc_trim", dk.rc_trim, 800, 2200),
        _int(k, "rc_max", dk.rc_max, 800, 2200), _int(k, "rc_dead_zone", dk.rc_dead_zone, 0, 200),
        k.number("thrust_asymmetry", dk.thrust_asymmetry, minimum=1.0, maximum=10.0),
        k.number("thrust_expo", dk.thrust_expo, minimum=-1.0, maximum=1.0),
        k.number("throttle_min_pct", dk.throttle_min_pct, minimum=0.0, maximum=20.0),
        k.boolean("read_parameters", dk.read_parameters))
    k.done()
    if not skid.rc_min < skid.rc_trim < skid.rc_max:
        raise ConfigError(s.file, k.path, "expected rc_min < rc_trim < rc_max")
    p = s.section("passthrough")
    dp = PassthroughProfile()
    passthrough = PassthroughProfile(
        _int(p, "port_channel", dp.port_channel, 1, 16), _int(p, "starboard_channel", dp.starboard_channel, 1, 16),
        _int(p, "pwm_min", dp.pwm_min, 800, 2200), _int(p, "pwm_trim", dp.pwm_trim, 800, 2200),
        _int(p, "pwm_max", dp.pwm_max, 800, 2200))
    p.done()
    if passthrough.port_channel == passthrough.starboard_channel:
        raise ConfigError(s.file, p._key("starboard_channel"), "must differ from port_channel")
    guided = s.string("guided_autopilot", "ardupilot", choices=("ardupilot", "px4"))
    s.done()
    return OutputConfig(profile, gcs, skid, passthrough, guided)


def _safety(s: Section) -> SafetyConfig:
    d = SafetyConfig()
    fence = []
    for i, pt in enumerate(s.items("geofence")):
        if not (isinstance(pt, list) and len(pt) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in pt)):
            raise ConfigError(s.file, f"{s._key('geofence')}[{i}]", "expected [north_m, east_m]")
        fence.append((float(pt[0]), float(pt[1])))
    if fence and len(fence) < 3:
        raise ConfigError(s.file, s._key("geofence"), "a polygon needs at least 3 vertices")
    mode = s.string("mode") if s.has("mode") and s.data["mode"] is not None else None
    s.raw("mode", None)
    if mode is not None:
        from ..mavlink.modes import mode_number
        try:
            mode_number(mode)
        except KeyError:
            raise ConfigError(s.file, s._key("mode"), f"unknown Rover mode {mode!r}") from None
    out = SafetyConfig(s.number("pose_stale_s", d.pose_stale_s, positive=True),
                       s.number("watchdog_s", d.watchdog_s, positive=True), tuple(fence),
                       s.boolean("arm", d.arm), mode, s.number("catch_radius_m", d.catch_radius_m, positive=True),
                       s.number("max_thrust_fraction", d.max_thrust_fraction, positive=True, maximum=1.0),
                       s.number("max_speed_mps", positive=True, maximum=100.0) if s.has("max_speed_mps") else None,
                       s.number("max_pose_jump_m", d.max_pose_jump_m, positive=True, maximum=1000.0),
                       s.number("max_lag_s", d.max_lag_s, positive=True, maximum=10.0))
    s.done()
    return out


def _logs(s: Section, path: Path) -> LogConfig:
    directory = s.string("directory", None) if s.has("directory") else None
    if directory is not None and not Path(directory).is_absolute():
        directory = str((path.parent / directory).resolve())
    out = LogConfig(directory, s.boolean("tlog", True), s.boolean("decisions", True),
                    _int(s, "step_every", 1, 1, 10000), s.number("named_values_hz", 5.0, minimum=0.0))
    s.done()
    return out


def _params(s: Section) -> tuple[tuple[str, float], ...]:
    out = []
    for name in list(s.data):
        if not (isinstance(name, str) and 0 < len(name) <= 16 and name.replace("_", "").isalnum() and name.isupper()):
            raise ConfigError(s.file, s._key(str(name)), "expected an upper-case parameter name of at most 16 characters")
        out.append((name, s.number(name)))
    s.done()
    return tuple(out)
