"""The `sitl:` section of a scenario YAML, validated like the rest of the scenario.

Every key is checked: unknown keys and wrong types are `ConfigError`s naming the file, the key
path and what was expected. Defaults that have a counterpart elsewhere in the scenario (the
plant's current, the simulation's pose noise) come from there. Schema: docs/sitl.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

from usv_companion.config import ConfigError, Section
from usv_companion.scenario import Scenario

from .version import DEFAULT as DEFAULT_ROVER, RoverVersion

CONTROL = "control"          # a stream rate equal to the scenario's feedback rate


@dataclass(frozen=True)
class Home:
    lat_deg: float = -35.363261      # ArduPilot SITL's default home (CMAC)
    lon_deg: float = 149.165230
    alt_m: float = 584.0


@dataclass(frozen=True)
class Streams:
    """Default rates (Hz) of the telemetry streams; 0 switches a stream off."""

    heartbeat_hz: float = 1.0
    sys_status_hz: float = 1.0
    system_time_hz: float = 1.0
    pose_hz: Optional[float] = None          # None: 1 / simulation.control_period_s
    gps_raw_int_hz: float = 5.0
    servo_output_raw_hz: float = 10.0
    vfr_hud_hz: float = 2.0


@dataclass(frozen=True)
class Sensor:
    enabled: bool = True
    rate_hz: float = 5.0


@dataclass(frozen=True)
class RangeSensor:
    enabled: bool = True
    rate_hz: float = 10.0
    max_range_m: float = 20.0
    min_range_m: float = 0.2
    noise_m: float = 0.0


@dataclass(frozen=True)
class Ais:
    enabled: bool = True
    rate_hz: float = 1.0
    min_length_m: float = 2.0        # obstacles at least this long (2a) are reported as vessels
    mmsi_base: int = 990000000


@dataclass(frozen=True)
class Current:
    north_mps: float = 0.0
    east_mps: float = 0.0
    variation_mps: float = 0.0       # std of the slowly varying part (each axis)
    time_constant_s: float = 60.0


@dataclass(frozen=True)
class Wind:
    force_n: float = 0.0             # mean force on the hull
    from_rad: float = 0.0            # direction the wind comes from (clockwise from north)
    gust_n: float = 0.0              # std of the gust force
    gust_time_constant_s: float = 2.0
    yaw_arm_m: float = 0.0           # centre of pressure ahead (+) of the centre: yaw moment


@dataclass(frozen=True)
class Waves:
    drift_force_n: float = 0.0       # mean second-order drift force
    toward_rad: float = 0.0          # direction the waves travel (clockwise from north)
    variation_n: float = 0.0         # amplitude of the irregular part
    period_min_s: float = 4.0
    period_max_s: float = 30.0
    components: int = 8


@dataclass(frozen=True)
class Noise:
    position_m: float = 0.0
    heading_rad: float = 0.0
    velocity_mps: float = 0.0
    yaw_rate_rad_s: float = 0.0


@dataclass(frozen=True)
class Window:
    start_s: float
    end_s: float


@dataclass(frozen=True)
class GpsJump:
    at_s: float
    north_m: float
    east_m: float
    duration_s: Optional[float] = None    # None: the offset stays


@dataclass(frozen=True)
class PropellerFailure:
    at_s: float
    propeller: str                        # "port" | "starboard"


@dataclass(frozen=True)
class Faults:
    packet_loss: float = 0.0              # fraction of packets dropped, each direction
    latency_s: float = 0.0                # simulated seconds, each direction
    jitter_s: float = 0.0                 # uniform extra delay in [0, jitter_s]
    pose_dropouts: tuple[Window, ...] = ()
    gps_jump: Optional[GpsJump] = None
    propeller_failure: Optional[PropellerFailure] = None


@dataclass(frozen=True)
class SitlConfig:
    plant_rate_hz: float = 200.0
    control_period_s: float = 0.01
    home: Home = field(default_factory=Home)
    epoch_unix_s: float = 1735689600.0    # SYSTEM_TIME at t = 0 (2025-01-01)
    streams: Streams = field(default_factory=Streams)
    ellipse: Sensor = field(default_factory=lambda: Sensor(True, 5.0))
    follow_target: Sensor = field(default_factory=lambda: Sensor(True, 5.0))
    ais: Ais = field(default_factory=Ais)
    obstacle_distance: RangeSensor = field(default_factory=RangeSensor)
    current: Current = field(default_factory=Current)
    wind: Wind = field(default_factory=Wind)
    waves: Waves = field(default_factory=Waves)
    noise: Noise = field(default_factory=Noise)
    faults: Faults = field(default_factory=Faults)
    params: dict = field(default_factory=dict)        # initial vehicle parameter values
    truth_decimation_s: float = 0.1
    camera: Optional[object] = None                   # sitl.camera.CameraSettings, for --camera
    rover_version: RoverVersion = DEFAULT_ROVER       # parameter names, arming, AUTOPILOT_VERSION

    @property
    def pose_hz(self) -> float:
        return self.streams.pose_hz if self.streams.pose_hz is not None else 1.0 / self.control_period_s


def sitl_config(scenario: Scenario) -> SitlConfig:
    """Validate `scenario.sitl` (the raw mapping) into a SitlConfig."""
    sec = Section(scenario.sitl or {}, scenario.source, "sitl")
    sim = scenario.simulation
    rate = sec.number("plant_rate_hz", 200.0, minimum=200.0)
    steps = sim.control_period_s * rate
    if abs(steps - round(steps)) > 1e-6:
        raise ConfigError(sec.file, sec._key("plant_rate_hz"),
                          f"must give a whole number of plant steps per control period ({sim.control_period_s} s)")
    home = _home(sec.section("home"))
    epoch = sec.number("epoch_unix_s", 1735689600.0, minimum=0.0)
    streams = _streams(sec.section("streams"))
    sensors = sec.section("sensors")
    ellipse = _sensor(sensors.section("ellipse"), 5.0)
    follow = _sensor(sensors.section("follow_target"), 5.0)
    ais = _ais(sensors.section("ais"))
    rng = _range(sensors.section("obstacle_distance"))
    sensors.done()
    dist = sec.section("disturbances")
    current = _current(dist.section("current"), scenario)
    wind = _wind(dist.section("wind"))
    waves = _waves(dist.section("waves"))
    dist.done()
    noise = _noise(sec.section("noise"), scenario)
    faults = _faults(sec.section("faults"))
    params = _params(sec.section("params"))
    decim = sec.number("truth_decimation_s", 0.1, positive=True)
    rover = _rover_version(sec)
    camera = None
    if sec.has("camera"):
        from .camera import camera_settings_from      # OpenCV only when a camera is configured
        camera = camera_settings_from(sec.section("camera"))
    sec.done()
    return SitlConfig(rate, sim.control_period_s, home, epoch, streams, ellipse, follow, ais, rng,
                      current, wind, waves, noise, faults, params, decim, camera, rover)


def _rover_version(s: Section) -> RoverVersion:
    """`rover_version`: "4.8" (default), "4.6.2", "4.8.0-dev"; a YAML number such as 4.6 too."""
    raw = s.raw("rover_version", None)
    if raw is None:
        return DEFAULT_ROVER
    if isinstance(raw, bool) or not isinstance(raw, (str, int, float)):
        raise ConfigError(s.file, s._key("rover_version"), f"expected a version such as \"4.8\", got {raw!r}")
    try:
        return RoverVersion.parse(str(raw))
    except ValueError as exc:
        raise ConfigError(s.file, s._key("rover_version"), str(exc)) from None


def _home(s: Section) -> Home:
    h = Home(s.number("lat_deg", Home.lat_deg, minimum=-89.0, maximum=89.0),
             s.number("lon_deg", Home.lon_deg, minimum=-180.0, maximum=180.0),
             s.number("alt_m", Home.alt_m))
    s.done()
    return h


def _rate(s: Section, key: str, default: float) -> float:
    return s.number(key, default, minimum=0.0, maximum=1000.0)


def _streams(s: Section) -> Streams:
    pose = None
    if s.has("pose_hz"):
        if s.data["pose_hz"] == CONTROL:
            s.raw("pose_hz")
        else:
            pose = _rate(s, "pose_hz", 0.0)
    d = Streams()
    out = Streams(_rate(s, "heartbeat_hz", d.heartbeat_hz), _rate(s, "sys_status_hz", d.sys_status_hz),
                  _rate(s, "system_time_hz", d.system_time_hz), pose,
                  _rate(s, "gps_raw_int_hz", d.gps_raw_int_hz),
                  _rate(s, "servo_output_raw_hz", d.servo_output_raw_hz), _rate(s, "vfr_hud_hz", d.vfr_hud_hz))
    s.done()
    return out


def _sensor(s: Section, rate: float) -> Sensor:
    out = Sensor(s.boolean("enabled", True), _rate(s, "rate_hz", rate))
    s.done()
    return out


def _ais(s: Section) -> Ais:
    d = Ais()
    out = Ais(s.boolean("enabled", True), _rate(s, "rate_hz", d.rate_hz),
              s.number("min_length_m", d.min_length_m, minimum=0.0),
              s.integer("mmsi_base", d.mmsi_base))
    if not 0 < out.mmsi_base < 4_294_000_000:
        raise ConfigError(s.file, s._key("mmsi_base"), "expected an integer in 1..4294000000")
    s.done()
    return out


def _range(s: Section) -> RangeSensor:
    d = RangeSensor()
    out = RangeSensor(s.boolean("enabled", True), _rate(s, "rate_hz", d.rate_hz),
                      s.number("max_range_m", d.max_range_m, positive=True, maximum=600.0),
                      s.number("min_range_m", d.min_range_m, minimum=0.0),
                      s.number("noise_m", d.noise_m, minimum=0.0))
    if out.min_range_m >= out.max_range_m:
        raise ConfigError(s.file, s._key("min_range_m"), f"must be below max_range_m ({out.max_range_m})")
    s.done()
    return out


def _current(s: Section, scenario: Scenario) -> Current:
    t = scenario.truth
    out = Current(s.number("north_mps", t.current_n), s.number("east_mps", t.current_e),
                  s.number("variation_mps", 0.0, minimum=0.0),
                  s.number("time_constant_s", 60.0, positive=True))
    s.done()
    return out


def _wind(s: Section) -> Wind:
    out = Wind(s.number("force_n", 0.0, minimum=0.0), s.angle("from", 0.0),
               s.number("gust_n", 0.0, minimum=0.0), s.number("gust_time_constant_s", 2.0, positive=True),
               s.number("yaw_arm_m", 0.0))
    s.done()
    return out


def _waves(s: Section) -> Waves:
    out = Waves(s.number("drift_force_n", 0.0, minimum=0.0), s.angle("toward", 0.0),
                s.number("variation_n", 0.0, minimum=0.0), s.number("period_min_s", 4.0, positive=True),
                s.number("period_max_s", 30.0, positive=True), s.integer("components", 8))
    if out.period_max_s < out.period_min_s:
        raise ConfigError(s.file, s._key("period_max_s"), f"must be >= period_min_s ({out.period_min_s})")
    if not 1 <= out.components <= 64:
        raise ConfigError(s.file, s._key("components"), "expected an integer in 1..64")
    s.done()
    return out


def _noise(s: Section, scenario: Scenario) -> Noise:
    sim = scenario.simulation
    heading = s.angle("heading", sim.heading_noise_rad)
    if heading < 0:
        raise ConfigError(s.file, s._key("heading_deg"), "expected a number >= 0")
    out = Noise(s.number("position_m", sim.position_noise_m, minimum=0.0), heading,
                s.number("velocity_mps", 0.0, minimum=0.0), s.number("yaw_rate_rad_s", 0.0, minimum=0.0))
    s.done()
    return out


def _faults(s: Section) -> Faults:
    loss = s.number("packet_loss", 0.0, minimum=0.0, maximum=1.0)
    latency = s.number("latency_s", 0.0, minimum=0.0, maximum=60.0)
    jitter = s.number("jitter_s", 0.0, minimum=0.0, maximum=60.0)
    windows = []
    for i, item in enumerate(s.items("pose_dropouts")):
        w = Section(item, s.file, f"{s.path}.pose_dropouts[{i}]")
        start, end = w.number("start_s", minimum=0.0), w.number("end_s", minimum=0.0)
        if end <= start:
            raise ConfigError(s.file, w._key("end_s"), f"must be after start_s ({start})")
        w.done()
        windows.append(Window(start, end))
    jump = None
    if s.has("gps_jump"):
        j = s.section("gps_jump")
        jump = GpsJump(j.number("at_s", minimum=0.0), j.number("north_m", 0.0), j.number("east_m", 0.0),
                       j.number("duration_s", None, positive=True) if j.has("duration_s") else None)
        j.done()
    prop = None
    if s.has("propeller_failure"):
        p = s.section("propeller_failure")
        prop = PropellerFailure(p.number("at_s", minimum=0.0), p.string("propeller", choices=("port", "starboard")))
        p.done()
    s.done()
    return Faults(loss, latency, jitter, tuple(windows), jump, prop)


def _params(s: Section) -> dict:
    out = {}
    for name in list(s.data):
        v = s.raw(name)
        if not isinstance(name, str) or not 0 < len(name) <= 16:
            raise ConfigError(s.file, s._key(str(name)), "parameter names are strings of 1..16 characters")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(s.file, s._key(name), f"expected a finite number, got {v!r}")
        out[name] = float(v)
    s.done()
    return out
