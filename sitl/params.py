"""The vehicle's parameter table: Rover-like names and defaults plus live SIM_* parameters.

The system ids and the arming checks are named as in the Rover version the SITL plays
(`sitl.rover_version`, sitl/version.py): MAV_SYSID, MAV_GCS_SYSID(_HI) and ARMING_SKIPCHK from
4.7, SYSID_THISMAV, SYSID_MYGCS and ARMING_CHECK before.

Values are floats on the wire (PARAM_VALUE carries a float and a MAV_PARAM_TYPE); integer
parameters are rounded on set. Setting an unknown name, a read-only parameter, a non-finite or an
out-of-range value is refused: the value stays as it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

from usv_companion.mavlink import dialect as d

from .mixer import THROTTLE_LEFT, THROTTLE_RIGHT
from .version import DEFAULT, RoverVersion

REAL = d.MAV_PARAM_TYPE_REAL32
INT8 = d.MAV_PARAM_TYPE_INT8
INT16 = d.MAV_PARAM_TYPE_INT16
INT32 = d.MAV_PARAM_TYPE_INT32


@dataclass
class Param:
    name: str
    value: float
    ptype: int = REAL
    minimum: float = -math.inf
    maximum: float = math.inf
    readonly: bool = False
    doc: str = ""


class ParamError(ValueError):
    pass


def _servo_params() -> list[Param]:
    out = []
    functions = {1: THROTTLE_LEFT, 3: THROTTLE_RIGHT}          # skid steer: SERVO1 port, SERVO3 starboard
    for n in range(1, 9):
        out += [Param(f"SERVO{n}_FUNCTION", functions.get(n, 0), INT16, -1, 200,
                      doc="0 disabled, 73 ThrottleLeft, 74 ThrottleRight, 51..66 RCIN1..16 pass-through"),
                Param(f"SERVO{n}_MIN", 1000, INT16, 800, 2200),
                Param(f"SERVO{n}_MAX", 2000, INT16, 800, 2200),
                Param(f"SERVO{n}_TRIM", 1500, INT16, 800, 2200),
                Param(f"SERVO{n}_REVERSED", 0, INT8, 0, 1)]
    return out


#: Rover::init_rc_in gives the steering, throttle and lateral inputs (RCMAP_ROLL, _THROTTLE,
#: _YAW: RC1, RC3, RC4) a default dead zone of 30 us; the other channels have none
RC_DEAD_ZONES = {1: 30, 3: 30, 4: 30}


def _rc_params() -> list[Param]:
    out = []
    for n in range(1, 9):
        out += [Param(f"RC{n}_MIN", 1000, INT16, 800, 2200),
                Param(f"RC{n}_MAX", 2000, INT16, 800, 2200),
                Param(f"RC{n}_TRIM", 1500, INT16, 800, 2200),
                Param(f"RC{n}_DZ", RC_DEAD_ZONES.get(n, 0), INT16, 0, 200,
                      doc="us around trim read as neutral"),
                Param(f"RC{n}_REVERSED", 0, INT8, 0, 1)]
    return out


def _identity_params(v: RoverVersion) -> list[Param]:
    """The system ids and the arming checks, under the names of Rover `v` (sitl/version.py)."""
    out = [Param(v.sysid_param, 1, INT16, 1, 255, readonly=True, doc="vehicle system id (fixed in the SITL)"),
           Param(v.gcs_sysid_param, 255, INT16, 1, 255,
                 doc="RC overrides and MANUAL_CONTROL are accepted only from this system id")]
    if v.mav_namespace:
        out += [Param("MAV_GCS_SYSID_HI", 0, INT16, 0, 255,
                      doc=">= MAV_GCS_SYSID: the ids MAV_GCS_SYSID..MAV_GCS_SYSID_HI are all ground stations")]
    out += [Param("RC_OVERRIDE_TIME", 3.0, REAL, -1, 120, doc="s; an override older than this is dropped (-1 never)"),
            Param("FRAME_CLASS", 2, INT8, 0, 10, readonly=True, doc="2 = boat"),
            Param("INITIAL_MODE", 0, INT8, 0, 16)]
    if v.mav_namespace:
        out += [Param("ARMING_SKIPCHK", 0, INT32, -2**31, 2**31 - 1,
                      doc="bitmask of arming checks to skip (0 none, -1 all; 64 the RC checks)")]
    else:
        out += [Param("ARMING_CHECK", 1, INT32, -2**31, 2**31 - 1,
                      doc="bitmask of arming checks to run (1 all, 0 none; 64 the RC checks)")]
    return out


def default_params(version: RoverVersion = DEFAULT) -> list[Param]:
    """The table of Rover `version` in the order PARAM_REQUEST_LIST reports it."""
    return [
        *_identity_params(version),
        Param("RC_OPTIONS", 32, INT32, 0, 2**31 - 1,
              doc="bit 5 (32): arming needs a neutral throttle; bit 6 (64): skip the roll/pitch/yaw neutral check"),
        Param("PILOT_STEER_TYPE", 0, INT8, 0, 3,
              doc="0 default and 2: steering reversed when backing up; 1 two paddles (RC1 left, RC3 right); "
                  "3 direction unchanged when backing up"),
        Param("RCMAP_ROLL", 1, INT8, 1, 16, doc="steering input channel"),
        Param("RCMAP_PITCH", 2, INT8, 1, 16, doc="pitch input channel (unused by a boat; checked for arming)"),
        Param("RCMAP_YAW", 4, INT8, 1, 16, doc="lateral input channel (unused by a skid-steer boat; checked for arming)"),
        Param("RCMAP_THROTTLE", 3, INT8, 1, 16, doc="throttle input channel"),
        Param("MOT_THR_MIN", 0, INT16, 0, 20),
        Param("MOT_THR_MAX", 100, INT16, 5, 100),
        Param("MOT_SLEWRATE", 100, INT16, 0, 1000, doc="%/s throttle slew limit (0 off)"),
        Param("MOT_STR_THR_MIX", 0.5, REAL, 0.2, 1.0),
        Param("MOT_THST_ASYM", 1.0, REAL, 1.0, 10.0),
        Param("MOT_THST_EXPO", 0.0, REAL, -1.0, 1.0),
        Param("MOT_SAFE_DISARM", 0, INT8, 0, 1),
        Param("MOT_PWM_TYPE", 0, INT8, 0, 8, readonly=True),
        Param("CRUISE_SPEED", 0.5, REAL, 0.0, 10.0, doc="m/s, GUIDED/AUTO default speed"),
        Param("CRUISE_THROTTLE", 50, INT8, 0, 100, doc="% throttle at CRUISE_SPEED (sets ACRO/STEERING top speed)"),
        Param("SPEED_MAX", 0.0, REAL, 0.0, 30.0, doc="m/s at full stick in ACRO/STEERING (0: from CRUISE_*)"),
        Param("WP_SPEED", 0.0, REAL, 0.0, 10.0, doc="m/s AUTO/GUIDED/RTL speed (0: CRUISE_SPEED)"),
        Param("RTL_SPEED", 0.0, REAL, 0.0, 10.0, doc="m/s RTL/SMART_RTL speed (0: WP_SPEED)"),
        Param("WP_RADIUS", 0.5, REAL, 0.05, 100.0, doc="m"),
        Param("LOIT_RADIUS", 0.5, REAL, 0.0, 20.0, doc="m; the boat drifts inside it (LOITER, and when a mode ends)"),
        Param("LOIT_TYPE", 0, INT8, 0, 2, doc="0 forward or reverse to the point, 1 bow toward it, 2 stern toward it"),
        Param("LOIT_SPEED_GAIN", 0.5, REAL, 0.0, 5.0, doc="m/s per m outside LOIT_RADIUS"),
        Param("ACRO_TURN_RATE", 180.0, REAL, 0.0, 360.0, doc="deg/s at full steering stick (ACRO, STEERING pivot)"),
        Param("TURN_RADIUS", 0.9, REAL, 0.0, 10.0, doc="m; STEERING lateral acceleration at full stick is speed^2/TURN_RADIUS"),
        Param("ATC_TURN_MAX_G", 0.6, REAL, 0.1, 10.0, doc="g; lateral acceleration limit"),
        Param("ATC_ACCEL_MAX", 1.0, REAL, 0.0, 10.0, doc="m/s/s; desired-speed slew in ACRO/STEERING/LOITER (0 off)"),
        Param("MIS_RESTART", 0, INT8, 0, 1, doc="0 entering AUTO resumes at the current item, 1 restarts at item 1"),
        Param("MIS_DONE_BEHAVE", 0, INT8, 0, 3, doc="after the mission: 0 hold in AUTO, 1 loiter in AUTO, 2 ACRO, 3 MANUAL"),
        Param("SRTL_ACCURACY", 0.5, REAL, 0.0, 10.0, doc="m between the points SMART_RTL retraces"),
        Param("SRTL_POINTS", 300, INT16, 0, 500, doc="points SMART_RTL can store (0 disables SMART_RTL)"),
        Param("ATC_STR_RAT_P", 0.6, REAL, 0.0, 10.0, doc="GUIDED/AUTO turn-rate gain (per rad/s)"),
        Param("ATC_STR_RAT_I", 2.0, REAL, 0.0, 10.0, doc="turn-rate loop integral gain (ACRO, STEERING, rate targets)"),
        Param("ATC_STR_RAT_IMAX", 0.5, REAL, 0.0, 1.0, doc="turn-rate loop integrator limit"),
        Param("ATC_SPEED_P", 1.0, REAL, 0.0, 10.0, doc="GUIDED/AUTO speed gain (per m/s)"),
        Param("PRX1_TYPE", 0, INT8, 0, 20),
        *_rc_params(),
        *_servo_params(),
        Param("SIM_PORT_SERVO", 1, INT8, 1, 8, doc="servo output wired to the port propeller"),
        Param("SIM_STBD_SERVO", 3, INT8, 1, 8, doc="servo output wired to the starboard propeller"),
        Param("SIM_CUR_N", 0.0, REAL, -10, 10, doc="m/s mean current, north"),
        Param("SIM_CUR_E", 0.0, REAL, -10, 10, doc="m/s mean current, east"),
        Param("SIM_CUR_VAR", 0.0, REAL, 0, 10, doc="m/s std of the slowly varying current"),
        Param("SIM_WIND_F", 0.0, REAL, 0, 100, doc="N mean wind force"),
        Param("SIM_WIND_DIR", 0.0, REAL, -360, 360, doc="deg, direction the wind comes from"),
        Param("SIM_WIND_GUST", 0.0, REAL, 0, 100, doc="N std of gusts"),
        Param("SIM_WAVE_F", 0.0, REAL, 0, 100, doc="N mean wave drift force"),
        Param("SIM_WAVE_DIR", 0.0, REAL, -360, 360, doc="deg, direction the waves travel"),
        Param("SIM_WAVE_VAR", 0.0, REAL, 0, 100, doc="N amplitude of the irregular wave drift"),
        Param("SIM_POS_NOISE", 0.0, REAL, 0, 100, doc="m std of position noise"),
        Param("SIM_HDG_NOISE", 0.0, REAL, 0, 180, doc="deg std of heading noise"),
        Param("SIM_VEL_NOISE", 0.0, REAL, 0, 10, doc="m/s std of velocity noise"),
        Param("SIM_RATE_NOISE", 0.0, REAL, 0, 10, doc="rad/s std of yaw-rate noise"),
        Param("SIM_PKT_LOSS", 0.0, REAL, 0, 1, doc="fraction of packets lost each way"),
        Param("SIM_LATENCY", 0.0, REAL, 0, 60, doc="s link latency (simulated time)"),
        Param("SIM_JITTER", 0.0, REAL, 0, 60, doc="s uniform extra latency"),
        Param("SIM_PROP_FAIL", 0, INT8, 0, 3, doc="1 port, 2 starboard, 3 both propellers failed"),
        Param("SIM_MIS_ITEM0", 0, INT8, 0, 1,
              doc="0 item 0 is home (Rover); 1 item 0 is the first waypoint (MAVSDK Mission plugin, PX4)"),
    ]


class ParamTable:
    """Named parameters with change callbacks (`on_change(name, value)`), of Rover `rover`."""

    def __init__(self, params: Optional[list[Param]] = None, rover: RoverVersion = DEFAULT):
        self.rover = rover
        self._list = params if params is not None else default_params(rover)
        self._by_name = {p.name: p for p in self._list}
        self.listeners: list[Callable[[str, float], None]] = []
        self.version = 0                 # incremented on every change (for caches)

    def __len__(self) -> int:
        return len(self._list)

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> float:
        return self._by_name[name].value

    def get(self, name: str) -> Param:
        return self._by_name[name]

    def index(self, name: str) -> int:
        return self._list.index(self._by_name[name])

    def at(self, index: int) -> Param:
        return self._list[index]

    def set(self, name: str, value: float, force: bool = False) -> Param:
        """Set a value (rounded for integer types); ParamError if refused."""
        p = self._by_name.get(name)
        if p is None:
            raise ParamError(f"unknown parameter {name!r}")
        if p.readonly and not force:
            raise ParamError(f"{name} is read-only")
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParamError(f"{name}: non-finite value")
        if p.ptype != REAL:
            value = float(round(value))
        if not p.minimum <= value <= p.maximum:
            raise ParamError(f"{name}: {value} outside {p.minimum}..{p.maximum}")
        p.value = float(value)
        self.version += 1
        for fn in self.listeners:
            fn(name, p.value)
        return p
