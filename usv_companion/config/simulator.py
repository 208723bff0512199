"""The `sitl:` section of a scenario: the MAVLink simulator's settings (types and schema).

They live here, beside the rest of the scenario's schema, because one file is read by two
programs: `usv-companion simulate` must reject a bad `sitl:` section as `usv-sitl` does, and
nothing in `usv_companion` may import `sitl` (docs/architecture.md). `sitl.config` re-exports
these types and adds what needs the simulator itself (the camera, the parameter table).

Every key is optional; defaults that have a counterpart elsewhere in the scenario (the plant's
current, the simulation's pose noise) come from there. Schema: docs/configuration.md.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Optional

from ..scenario import PlantTruth, SimulationSettings
from .errors import ConfigError, shown
from .ranges import DURATION_S, HEADING_DEG, RATE_HZ
from .schema import (FLOAT32_MAX, After, Angle, Below, Choice, Flag, Int, Items, Names, Num, Raw, Record, Spec,
                     Sub, field_default, fmt)
from .section import Section

CONTROL = "control"          # a stream rate equal to the scenario's feedback rate


@dataclass(frozen=True)
class Home:
    lat_deg: float = -35.363261      # ArduPilot SITL's default home (CMAC)
    lon_deg: float = 149.165230
    alt_m: float = 584.0


HOME = Record(Home, {
    "lat_deg": Num("[-80, 80]", "deg", "home latitude; within 80° so that 100 km east still encodes as degE7"),
    "lon_deg": Num("[-180, 180]", "deg", "home longitude"),
    "alt_m": Num("[-500, 9000]", "m", "home altitude (HOME_POSITION, GLOBAL_POSITION_INT in int32 mm)"),
})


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


STREAMS = Record(Streams, {
    "heartbeat_hz": Num(RATE_HZ, "Hz", "HEARTBEAT"),
    "sys_status_hz": Num(RATE_HZ, "Hz", "SYS_STATUS"),
    "system_time_hz": Num(RATE_HZ, "Hz", "SYSTEM_TIME"),
    "pose_hz": Num(RATE_HZ, "Hz", "ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ODOMETRY; "
                   "`control`: once per control period", special={CONTROL: None}, default_doc="`control`"),
    "gps_raw_int_hz": Num(RATE_HZ, "Hz", "GPS_RAW_INT"),
    "servo_output_raw_hz": Num(RATE_HZ, "Hz", "SERVO_OUTPUT_RAW"),
    "vfr_hud_hz": Num(RATE_HZ, "Hz", "VFR_HUD"),
})


@dataclass(frozen=True)
class Sensor:
    enabled: bool = True
    rate_hz: float = 5.0


SENSOR = Record(Sensor, {
    "enabled": Flag("publish it"),
    "rate_hz": Num(RATE_HZ, "Hz", "rate"),
})


@dataclass(frozen=True)
class RangeSensor:
    enabled: bool = True
    rate_hz: float = 10.0
    max_range_m: float = 20.0
    min_range_m: float = 0.2
    noise_m: float = 0.0


RANGE = Record(RangeSensor, {
    "enabled": Flag("publish OBSTACLE_DISTANCE"),
    "rate_hz": Num(RATE_HZ, "Hz", "rate"),
    "max_range_m": Num("[0.1, 600]", "m", "farthest range (the message's distances are uint16 cm)"),
    "min_range_m": Num("[0, 600]", "m", "nearest range"),
    "noise_m": Num("[0, 100]", "m", "range noise (standard deviation)"),
}, checks=[Below("min_range_m", "max_range_m")])


@dataclass(frozen=True)
class Ais:
    enabled: bool = True
    rate_hz: float = 1.0
    min_length_m: float = 2.0        # obstacles at least this long (2a) are reported as vessels
    mmsi_base: int = 990000000


AIS = Record(Ais, {
    "enabled": Flag("publish AIS_VESSEL"),
    "rate_hz": Num(RATE_HZ, "Hz", "rate"),
    "min_length_m": Num("[0, 1e4]", "m", "obstacles at least this long (2a) are reported as vessels"),
    "mmsi_base": Int("[1, 4294000000]", "MMSI of an obstacle = this + its id (uint32 on the wire)"),
})


@dataclass(frozen=True)
class Current:
    north_mps: float = 0.0
    east_mps: float = 0.0
    variation_mps: float = 0.0       # std of the slowly varying part (each axis)
    time_constant_s: float = 60.0


CURRENT = Record(Current, {
    "north_mps": Num("[-10, 10]", "m/s", "mean current", default_doc="`plant.current`"),
    "east_mps": Num("[-10, 10]", "m/s", "mean current", default_doc="`plant.current`"),
    "variation_mps": Num("[0, 10]", "m/s", "std of the slowly varying part (Gauss-Markov, each axis)"),
    "time_constant_s": Num("[0.01, 1e5]", "s", "its time constant"),
})


@dataclass(frozen=True)
class Wind:
    force_n: float = 0.0             # mean force on the hull
    from_rad: float = 0.0            # direction the wind comes from (clockwise from north)
    gust_n: float = 0.0              # std of the gust force
    gust_time_constant_s: float = 2.0
    yaw_arm_m: float = 0.0           # centre of pressure ahead (+) of the centre: yaw moment


WIND = Record(Wind, {
    "force_n": Num("[0, 100]", "N", "mean force on the hull (SIM_WIND_F)"),
    "from_rad": Angle(HEADING_DEG, "direction the wind comes from, clockwise from north"),
    "gust_n": Num("[0, 100]", "N", "std of the gust force, Gauss-Markov (SIM_WIND_GUST)"),
    "gust_time_constant_s": Num("[0.01, 1e5]", "s", "its time constant"),
    "yaw_arm_m": Num("[-100, 100]", "m", "centre of pressure ahead (+) of the centre: a yaw moment"),
})


@dataclass(frozen=True)
class Waves:
    drift_force_n: float = 0.0       # mean second-order drift force
    toward_rad: float = 0.0          # direction the waves travel (clockwise from north)
    variation_n: float = 0.0         # amplitude of the irregular part
    period_min_s: float = 4.0
    period_max_s: float = 30.0
    components: int = 8


WAVES = Record(Waves, {
    "drift_force_n": Num("[0, 100]", "N", "mean second-order drift force (SIM_WAVE_F)"),
    "toward_rad": Angle(HEADING_DEG, "direction the waves travel, clockwise from north"),
    "variation_n": Num("[0, 100]", "N", "amplitude of the irregular part (SIM_WAVE_VAR)"),
    "period_min_s": Num("[0.1, 3600]", "s", "shortest component period"),
    "period_max_s": Num("[0.1, 3600]", "s", "longest component period"),
    "components": Int("[1, 64]", "cosines in the irregular part"),
}, checks=[Below("period_min_s", "period_max_s", strict=False)])


@dataclass(frozen=True)
class Noise:
    position_m: float = 0.0
    heading_rad: float = 0.0
    velocity_mps: float = 0.0
    yaw_rate_rad_s: float = 0.0


NOISE = Record(Noise, {
    "position_m": Num("[0, 100]", "m", "pose position noise (std)", default_doc="`simulation.position_noise_m`"),
    "heading_rad": Angle("[0, 180]", "heading noise (std)", default_doc="`simulation.heading_noise_deg`"),
    "velocity_mps": Num("[0, 10]", "m/s", "velocity noise (std)"),
    "yaw_rate_rad_s": Angle("[0, 360]", "yaw-rate noise (std)"),
})


@dataclass(frozen=True)
class Window:
    start_s: float
    end_s: float


WINDOW = Record(Window, {
    "start_s": Num(DURATION_S, "s", "no pose messages from"),
    "end_s": Num(DURATION_S, "s", "until"),
}, checks=[After("end_s", "start_s", "after")])


@dataclass(frozen=True)
class GpsJump:
    at_s: float
    north_m: float = 0.0
    east_m: float = 0.0
    duration_s: Optional[float] = None    # None: the offset stays


GPS_JUMP = Record(GpsJump, {
    "at_s": Num(DURATION_S, "s", "when the reported position jumps"),
    "north_m": Num("[-1e4, 1e4]", "m", "by this offset"),
    "east_m": Num("[-1e4, 1e4]", "m", "by this offset"),
    "duration_s": Num("(0, 86400]", "s", "for this long", default_doc="it stays"),
})


@dataclass(frozen=True)
class PropellerFailure:
    at_s: float
    propeller: str                        # "port" | "starboard"


PROPELLER_FAILURE = Record(PropellerFailure, {
    "at_s": Num(DURATION_S, "s", "when"),
    "propeller": Choice(("port", "starboard"), "which propeller stops"),
})


@dataclass(frozen=True)
class Faults:
    packet_loss: float = 0.0              # fraction of packets dropped, each direction
    latency_s: float = 0.0                # simulated seconds, each direction
    jitter_s: float = 0.0                 # uniform extra delay in [0, jitter_s]
    pose_dropouts: tuple[Window, ...] = ()
    gps_jump: Optional[GpsJump] = None
    propeller_failure: Optional[PropellerFailure] = None


FAULTS = Record(Faults, {
    "packet_loss": Num("[0, 1]", "", "fraction of packets lost, each direction"),
    "latency_s": Num("[0, 60]", "s", "simulated delay, each direction"),
    "jitter_s": Num("[0, 60]", "s", "plus a uniform delay in [0, jitter_s] (may reorder packets)"),
    "pose_dropouts": Items(WINDOW, "no pose messages, GPS unhealthy", max_len=1000,
                           example={"start_s": 1.0, "end_s": 2.0}),
    "gps_jump": Sub(GPS_JUMP, "the reported position jumps", optional=True),
    "propeller_failure": Sub(PROPELLER_FAILURE, "a propeller stops", optional=True),
})


class RoverVersionText(Spec):
    """A Rover version: "4.8", "4.6.2", "4.8.0-dev" (a YAML number such as 4.6 too), 4.0 or later.
    `sitl.version.RoverVersion` turns it into what the simulator models."""

    kind = "version"
    _RX = re.compile(r"^(\d+)\.(\d+)(?:\.(\d+))?(?:-(dev|alpha|beta|rc))?$")

    def check(self, raw, file, path, given):
        text = str(raw).strip() if isinstance(raw, (str, int, float)) and not isinstance(raw, bool) else None
        m = self._RX.match(text) if text is not None and len(text) < 40 else None
        if m is None:
            raise ConfigError(file, path, f"expected a Rover version such as \"4.8\" or \"4.6.2\", got {shown(raw)}")
        if (int(m.group(1)), int(m.group(2))) < (4, 0):
            raise ConfigError(file, path, f"Rover versions before 4.0 are not modelled, got {shown(raw)}")
        return text

    def doc_range(self) -> str:
        return "`4.x`, `4.x.y`, optionally `-dev`, `-alpha`, `-beta`, `-rc`"


def _param_name(name) -> bool:
    return isinstance(name, str) and 0 < len(name) <= 16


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
    rover_version: Optional[object] = None            # sitl.version.RoverVersion (set by sitl.config)

    @property
    def pose_hz(self) -> float:
        return self.streams.pose_hz if self.streams.pose_hz is not None else 1.0 / self.control_period_s


SENSORS = Record(None, {
    "ellipse": Sub(SENSOR, "USV_ELLIPSE_OBSTACLE of every obstacle"),
    "follow_target": Sub(SENSOR, "FOLLOW_TARGET of the target"),
    "ais": Sub(AIS, "AIS_VESSEL of the obstacles long enough to be vessels"),
    "obstacle_distance": Sub(RANGE, "OBSTACLE_DISTANCE, 72 sectors"),
})

DISTURBANCES = Record(None, {
    "current": Sub(CURRENT, "water current"),
    "wind": Sub(WIND, "wind force"),
    "waves": Sub(WAVES, "wave drift"),
})

SITL = Record(None, {
    "plant_rate_hz": Num("[200, 10000]", "Hz", "plant integration rate: a whole number of steps per "
                         "control period", field_default(SitlConfig, "plant_rate_hz")),
    "home": Sub(HOME, "where the local origin is"),
    "epoch_unix_s": Num("[0, 4102444800]", "s", "SYSTEM_TIME at t = 0 (up to 2100)",
                        field_default(SitlConfig, "epoch_unix_s")),
    "truth_decimation_s": Num("[0.001, 3600]", "s", "trajectory rows in the truth file",
                              field_default(SitlConfig, "truth_decimation_s")),
    "streams": Sub(STREAMS, "default stream rates; 0 switches a stream off"),
    "sensors": Sub(SENSORS, "simulated obstacle and target sensors"),
    "disturbances": Sub(DISTURBANCES, "seeded disturbance models (docs/sitl.md)"),
    "noise": Sub(NOISE, "white noise on every pose message"),
    "faults": Sub(FAULTS, "link and sensor faults"),
    "params": Names(Num(f"[-{FLOAT32_MAX}, {FLOAT32_MAX}]", "", "PARAM_VALUE is a float"), _param_name,
                    "parameter names of 1 to 16 characters", "initial vehicle parameters (checked "
                    "against the simulator's table by usv-sitl)", (), example="MOT_SLEWRATE"),
    "camera": Raw("overhead camera for `--camera` (docs/sitl.md); checked by usv-sitl", None),
    "rover_version": RoverVersionText("the ArduPilot Rover the SITL behaves as: parameter names, arming "
                                      "checks, AUTOPILOT_VERSION (sitl/version.py)", None, default_doc="4.8"),
})


def sitl_settings(raw: dict, file: str, simulation: SimulationSettings, truth: PlantTruth) -> SitlConfig:
    """The `sitl:` mapping of a scenario, validated (camera: left to `sitl.config`)."""
    sec = Section(raw, file, "sitl")
    v = SITL.read(sec, defaults={
        "disturbances.current.north_mps": truth.current_n, "disturbances.current.east_mps": truth.current_e,
        "noise.position_m": simulation.position_noise_m, "noise.heading_rad": simulation.heading_noise_rad})
    rate, period = v["plant_rate_hz"], simulation.control_period_s
    steps = period * rate
    if abs(steps - round(steps)) > 1e-6:
        raise ConfigError(file, v.path("plant_rate_hz"),
                          f"must give a whole number of plant steps per control period ({fmt(period)} s)")
    sensors, dist = v["sensors"], v["disturbances"]
    return SitlConfig(plant_rate_hz=rate, control_period_s=period, home=v["home"],
                      epoch_unix_s=v["epoch_unix_s"], streams=v["streams"], ellipse=sensors["ellipse"],
                      follow_target=sensors["follow_target"], ais=sensors["ais"],
                      obstacle_distance=sensors["obstacle_distance"], current=dist["current"],
                      wind=dist["wind"], waves=dist["waves"], noise=v["noise"], faults=v["faults"],
                      params=dict(v["params"]), truth_decimation_s=v["truth_decimation_s"],
                      rover_version=v["rover_version"])
