"""The mission YAML of `usv-companion run`: link, inputs, output profile, safety, logs, and the
Pilot's vessel/planner/controller/estimator sections (as in a scenario). Each section's
dataclass is followed by its schema (`Record`: type, default, unit, range, meaning of every
key); to add a key, add the field and its entry. Examples: docs/daemon.md; key reference:
docs/configuration.md."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from ..config import ConfigError, Section, pilot_from, read_yaml
from ..config.pilot import CONTROLLER, ESTIMATOR, PLANNER, VesselRef, fastest
from ..config.ranges import FAR_M
from ..config.schema import (FLOAT32_MAX, REQUIRED, After, Check, Choice, Differ, Flag, Int, Items, Names,
                             Num, Pair, Raw, Record, Sub, Text, Values, fmt)
from ..config.scenario import OBSTACLES, TARGET, warn_positions
from ..config.errors import warn
from ..core.pilot import PilotConfig
from ..core.types import EllipseObstacle
from ..mavlink.modes import RoverMode, mode_number
from ..identify.excitation import ExcitationConfig
from ..identify.mission_file import excitation_from
from ..scenario import TargetMotion
from ..config.profiles import PROFILES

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


SYSTEM_ID = "[1, 255]"

LINK = Record(LinkConfig, {
    "connect": Text("pymavlink device: `udpin:`/`udp:`/`tcp:` HOST:PORT, or serial `DEV,BAUD`", nonempty=True),
    "system_id": Int(SYSTEM_ID, "our system id (an onboard computer shares the vehicle's)"),
    "component_id": Int(SYSTEM_ID, "our component id (191: MAV_COMP_ID_ONBOARD_COMPUTER)"),
    "target_system": Int(SYSTEM_ID, "the autopilot's system id"),
    "target_component": Int("[0, 255]", "the autopilot's component id (0: any)"),
    "stream_rate_hz": Num("[0.1, 1000]", "Hz", "pose stream rate requested with SET_MESSAGE_INTERVAL"),
    "signing_key_file": Text("MAVLink 2 signing key: 64 hex digits or a passphrase (sha256)", nullable=True,
                             max_len=4096),
    "signing_key_env": Text("environment variable holding the key instead", nonempty=True),
    "allow_unsigned": Flag("with a key: accept unsigned messages too"),
    "reconnect_s": Num("[0.1, 3600]", "s", "retry period after the link fails"),
})


@dataclass(frozen=True)
class Origin:
    lat_deg: float
    lon_deg: float


ORIGIN = Record(Origin, {
    "lat_deg": Num("[-90, 90]", "deg", "latitude of the local NED origin"),
    "lon_deg": Num("[-180, 180]", "deg", "longitude of the local NED origin"),
})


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
    pilot_steer_type: int = 0            # PILOT_STEER_TYPE (Rover's default 0)
    read_parameters: bool = True         # fetch the values above from the autopilot on connect


RC_CHANNEL = "[1, 16]"
PWM = "[800, 2200]"

SKID = Record(SkidProfile, {
    "steering_channel": Int(RC_CHANNEL, "RCMAP_ROLL"),
    "throttle_channel": Int(RC_CHANNEL, "RCMAP_THROTTLE"),
    "rc_min": Int(PWM, "RCn_MIN of both input channels", unit="µs"),
    "rc_trim": Int(PWM, "RCn_TRIM", unit="µs"),
    "rc_max": Int(PWM, "RCn_MAX", unit="µs"),
    "rc_dead_zone": Int("[0, 200]", "RCn_DZ", unit="µs"),
    "thrust_asymmetry": Num("[1, 10]", "", "MOT_THST_ASYM"),
    "thrust_expo": Num("[-1, 1]", "", "MOT_THST_EXPO"),
    "throttle_min_pct": Num("[0, 20]", "%", "MOT_THR_MIN"),
    "pilot_steer_type": Int("[0, 3]", "PILOT_STEER_TYPE: 0 default and 2 reverse the steering while the throttle "
                        "is negative, 1 two paddles, 3 unchanged"),
    "read_parameters": Flag("fetch the values above from the autopilot on connect"),
}, checks=[Differ("steering_channel", "throttle_channel"), After("rc_trim", "rc_min"), After("rc_max", "rc_trim")])


@dataclass(frozen=True)
class PassthroughProfile:
    port_channel: int = 1
    starboard_channel: int = 3
    pwm_min: int = 1000
    pwm_trim: int = 1500
    pwm_max: int = 2000


PASSTHROUGH = Record(PassthroughProfile, {
    "port_channel": Int(RC_CHANNEL, "RC channel of the port propeller (its SERVOn_FUNCTION: RCINn)"),
    "starboard_channel": Int(RC_CHANNEL, "RC channel of the starboard propeller"),
    "pwm_min": Int(PWM, "full reverse", unit="µs"),
    "pwm_trim": Int(PWM, "stop", unit="µs"),
    "pwm_max": Int(PWM, "full forward", unit="µs"),
}, checks=[Differ("port_channel", "starboard_channel"), After("pwm_trim", "pwm_min"), After("pwm_max", "pwm_trim")])


@dataclass(frozen=True)
class OutputConfig:
    profile: str = "ardupilot_skid"
    gcs_system_id: int = 255             # Rover's SYSID_MYGCS: overrides come from this system
    skid: SkidProfile = field(default_factory=SkidProfile)
    passthrough: PassthroughProfile = field(default_factory=PassthroughProfile)
    #: the output stage's rate limit on each propeller's normalised command (-1..1) per second
    #: (None: none); it keeps planner switches from becoming full-scale steps
    max_command_rate_per_s: Optional[float] = None
    #: the output stage's low-pass time constant (s) on the steering part of the commands
    #: (None: none); it keeps a fast loop from alternating the steering every step
    steering_filter_s: Optional[float] = None


OUTPUT = Record(OutputConfig, {
    "profile": Choice(PROFILES, "how thrust reaches the propellers (docs/daemon.md)"),
    "gcs_system_id": Int(SYSTEM_ID, "system id RC overrides are sent with (Rover's SYSID_MYGCS; read from the vehicle)"),
    "skid": Sub(SKID, "Rover's skid-steer input path (`ardupilot_skid`)"),
    "passthrough": Sub(PASSTHROUGH, "one RC channel per propeller (`ardupilot_passthrough`)"),
    "max_command_rate_per_s": Num("[0.5, 1000]", "1/s", "rate limit on each propeller's normalised command "
                                  "(-1..1) per second, in the daemon's output stage (none: unlimited); e.g. 4 "
                                  "takes 0.25 s from stop to full thrust", nullable=True),
    "steering_filter_s": Num("[0.005, 1]", "s", "first-order low-pass on the steering part ((port - starboard) / 2) "
                             "of the normalised commands, in the daemon's output stage (none: unfiltered); e.g. "
                             "0.05 against steering that reverses every control step (docs/ardupilot.md)",
                             nullable=True),
})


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
    max_lag_s: float = 0.25              # a pose older than this when its turn comes: thrust to zero


class _RoverModeName(Text):
    def check(self, raw, file, path, given):
        name = super().check(raw, file, path, given)
        try:
            mode_number(name)
        except KeyError:
            raise ConfigError(file, path, f"unknown Rover mode {name!r}") from None
        return name

    def doc_range(self) -> str:
        return "a Rover mode name (" + ", ".join(m.name for m in RoverMode) + ")"


def _polygon(v: Values):
    fence = v["geofence"]
    if not fence:
        return None
    if len(fence) < 3:
        return "geofence", "a polygon needs at least 3 vertices"
    area = sum(n1 * e2 - n2 * e1 for (n1, e1), (n2, e2) in zip(fence, fence[1:] + fence[:1], strict=True)) / 2.0
    if abs(area) < 1e-6:
        return "geofence", "the polygon encloses no area (its vertices are collinear or repeated)"
    return None


SAFETY = Record(SafetyConfig, {
    "pose_stale_s": Num("[0.01, 60]", "s", "vehicle time without a new pose before thrust goes to zero"),
    "watchdog_s": Num("[0.01, 60]", "s", "wall time without any message before thrust goes to zero"),
    "geofence": Items(Pair(Num(FAR_M, "m"), Num(FAR_M, "m"), ("north_m", "east_m")),
                      "polygon; outside it, thrust to zero", max_len=1000),
    "arm": Flag("arm the vehicle on start (default: a person arms it)"),
    "mode": _RoverModeName("Rover mode to set on start (e.g. MANUAL)", nullable=True, max_len=20),
    "catch_radius_m": Num("[0.001, 1e4]", "m", "\"caught\" (then station keeping on the target)"),
    "max_thrust_fraction": Num("(0, 1]", "", "scales the propeller limits the Pilot may use"),
    "max_speed_mps": Num("(0, 100]", "m/s", "fastest ground speed a pose stream may show (default: twice the "
                         "vessel's top speed + 1 m/s); faster jumps are rejected", nullable=True),
    "max_pose_jump_m": Num("(0, 1000]", "m", "pose noise allowed on top of max_speed_mps, per pose"),
    "max_lag_s": Num("(0, 10]", "s", "a pose that waited longer than this before its turn: thrust to zero"),
}, checks=[Check("{0}: at least 3 vertices enclosing an area", ("geofence",), _polygon)])


@dataclass(frozen=True)
class InputConfig:
    pose: str = "odometry"
    target: str = "follow_target"
    target_system: Optional[int] = None              # for target: system
    target_motion: Optional[TargetMotion] = None     # for target: mission
    obstacles: tuple[str, ...] = ("ellipse",)
    chart: tuple[EllipseObstacle, ...] = ()
    obstacle_expiry_s: float = 3.0
    merge_touching: bool = False      # the safe planner merges its planning ellipses itself
    camera: Optional[dict] = None                    # raw `camera:` section (docs/camera.md)
    attitude_max_age_s: float = 0.2                  # ATTITUDE older than this gives no heading
    target_max_age_s: float = 5.0                    # a target not reported for this long is lost


def _sources(v: Values):
    target = v["target"]
    if target == "system" and v["target_system"] is None:
        return "target_system", "is required when target is 'system'"
    if target == "mission" and v["target_motion"] is None:
        return "target_motion", "is required when target is 'mission'"
    sources = v["obstacles"]
    for i, src in enumerate(sources):
        if src in sources[:i]:
            return "obstacles", f"lists {src!r} twice"
    if "camera" in (v["pose"], target, *sources) and v["camera"] is None:
        return "camera", "is required when a source is 'camera'"
    return None


def _inputs(v: Values) -> "InputConfig":
    fields = {k: v[k] for k in v if k in InputConfig.__dataclass_fields__}
    for i, item in enumerate(v["chart"]):
        if item.course_rate != 0.0:
            raise ConfigError(v.sec.file, f"{v.path('chart')}[{i}].course_rate_deg_s",
                              "is not supported here (scenarios only)")
    fields["chart"] = tuple(item.obstacle for item in v["chart"])
    if v["chart"] and "chart" not in v["obstacles"]:
        fields["obstacles"] = tuple(v["obstacles"]) + ("chart",)
    return InputConfig(**fields)


INPUTS = Record(InputConfig, {
    "pose": Choice(POSE_SOURCES, "`local_position` and `global_position` take ATTITUDE too"),
    "target": Choice(TARGET_SOURCES, "`system`: `target_system`'s GLOBAL_POSITION_INT; `mission`: `target_motion`"),
    "target_system": Int(SYSTEM_ID, "for target `system`", nullable=True),
    "target_motion": Sub(TARGET, "for target `mission`: as a scenario's `target`", optional=True),
    "obstacles": Items(Choice(OBSTACLE_SOURCES), "obstacle sources: any of "
                       + ", ".join(f"`{s}`" for s in OBSTACLE_SOURCES), max_len=len(OBSTACLE_SOURCES)),
    "chart": Items(OBSTACLES.item, "static obstacles, as a scenario's `obstacles`", max_len=1000, unique="id"),
    "obstacle_expiry_s": Num("[0.01, 3600]", "s", "a track not reported for this long is dropped"),
    "merge_touching": Flag("the tracks themselves are merged before the planner: ellipses closer than twice the "
                           "inflation become one enclosing ellipse (Sec. 2.3 literally). Off by default: the safe "
                           "planner merges its planning ellipses (`planner.merge_touching`), and not while the "
                           "vessel or the target is inside the enclosure"),
    "attitude_max_age_s": Num("(0, 10]", "s", "`local_position`, `global_position`: a position takes the heading of an "
                              "ATTITUDE at most this far from it in time"),
    "target_max_age_s": Num("(0, 3600]", "s", "a target (`follow_target`, `system`) not reported for this long is dropped"),
    "camera": Raw("the camera tracker (docs/camera.md); checked when the daemon starts it"),
}, checks=[Check("{0} `system` needs {1}, `mission` needs {2}; a `camera` source needs {3}",
                 ("target", "target_system", "target_motion", "camera"), _sources)], make=_inputs)


@dataclass(frozen=True)
class LogConfig:
    directory: Optional[str] = None
    tlog: bool = True
    decisions: bool = True
    step_every: int = 1                  # write every n-th control step to the JSONL log
    named_values_hz: float = 5.0         # NAMED_VALUE_FLOAT telemetry rate (0: off)


def _logs(v: Values) -> "LogConfig":
    fields = {k: v[k] for k in v}
    directory = fields["directory"]
    if directory is not None and not Path(directory).is_absolute():
        fields["directory"] = str((Path(v.sec.file).parent / directory).resolve())
    return LogConfig(**fields)


LOGS = Record(LogConfig, {
    "directory": Text("where MISSION.tlog and MISSION.jsonl go (relative to this file)", nullable=True,
                      max_len=4096),
    "tlog": Flag("write the telemetry log"),
    "decisions": Flag("write the JSONL decision log"),
    "step_every": Int("[1, 10000]", "JSONL: every n-th control step"),
    "named_values_hz": Num("[0, 100]", "Hz", "NAMED_VALUE_FLOAT telemetry rate (0: off)"),
}, make=_logs)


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


def _param_name(name) -> bool:
    return (isinstance(name, str) and 0 < len(name) <= 16 and name.replace("_", "").isalnum()
            and name.isupper())


MISSION = Record(None, {
    "name": Text("free text", None, default_doc="the file name"),
    "description": Text("free text", "", max_len=20000),
    "vessel": VesselRef("a vessel file (relative to this file) or an inline vessel mapping", REQUIRED),
    "link": Sub(LINK, "the MAVLink connection"),
    "origin": Sub(ORIGIN, "local NED origin for global positions (FOLLOW_TARGET, AIS); default: "
                  "the autopilot's HOME_POSITION", optional=True),
    "inputs": Sub(INPUTS, "pose, target and obstacle sources"),
    "output": Sub(OUTPUT, "the output profile"),
    "safety": Sub(SAFETY, "failsafes"),
    "logs": Sub(LOGS, "logs"),
    "autopilot_params": Names(Num(f"[-{FLOAT32_MAX}, {FLOAT32_MAX}]", "", "PARAM_SET carries a float"), _param_name,
                              "upper-case parameter names of at most 16 characters",
                              "set on connect and confirmed (e.g. `MOT_SLEWRATE: 0`)", (), example="MOT_SLEWRATE"),
    "planner": Sub(PLANNER, "as in a scenario"),
    "controller": Sub(CONTROLLER, "as in a scenario"),
    "estimator": Sub(ESTIMATOR, "as in a scenario"),
    "excitation": Raw("identification manoeuvres flown open-loop inside `safety.geofence` (docs/identify.md); "
                      "checked by `usv_companion.identify.mission_file`", None),
})


def load_mission(path) -> Mission:
    path = Path(path)
    file = str(path)
    sec = Section(read_yaml(path), file)
    sec.unknown(MISSION.allowed())
    name = MISSION.value(sec, "name") or path.stem
    MISSION.value(sec, "description")
    vessel = MISSION.value(sec, "vessel")
    pilot = pilot_from(sec, vessel)
    link = MISSION.value(sec, "link")
    origin = MISSION.value(sec, "origin")
    inputs = MISSION.value(sec, "inputs")
    output = MISSION.value(sec, "output")
    safety = MISSION.value(sec, "safety")
    logs = MISSION.value(sec, "logs")
    params = MISSION.value(sec, "autopilot_params")
    axis, tau = fastest(vessel.model)
    if 1.0 / link.stream_rate_hz > tau:
        raise ConfigError(file, "link.stream_rate_hz", f"must be at least {1.0 / tau:.3g} Hz: the vessel's {axis} "
                                                       f"time constant is {tau:.3g} s and the Pilot's estimator "
                                                       "integrates it from one pose to the next")
    excitation = None
    if sec.has("excitation"):                  # identification manoeuvres: usv_companion.identify reads them
        excitation = excitation_from(sec.section("excitation"), safety.geofence, output.profile)
    _warn_unsafe(file, pilot, inputs)
    return Mission(name=name, source=file, pilot=pilot, link=link, inputs=inputs, output=output, safety=safety,
                   logs=logs, origin=origin, autopilot_params=params, excitation=excitation)


def _warn_unsafe(file: str, pilot: PilotConfig, inputs: InputConfig) -> None:
    half = pilot.vessel.length_m / 2.0
    if pilot.planner.inflation_m < half:
        warn(file, "planner.inflation_m",
             f"{fmt(pilot.planner.inflation_m)} m is less than half the hull length ({fmt(half)} m): the "
             "planner keeps the boat's centre, not its hull, off the obstacles; give hull_margin_m instead")
    if inputs.target_motion is not None:
        tm = inputs.target_motion
        warn_positions(file, inputs.chart, "inputs.chart", pilot.planner.inflation_m,
                       target=(tm.north, tm.east), target_key="inputs.target_motion")
