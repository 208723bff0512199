"""Plausibility gates: inputs that are finite but cannot be true are rejected and counted.

A field can be finite and absurd (x = 1e38 m, a time stamp 30 years ahead, a latitude of
214.7°, SYSID_MYGCS = 300): the readers check that values are numbers; these gates check that
they can be true of this vessel, against its limits and the last accepted estimate.

- `PoseGate`: a pose must lie within `MAX_RANGE_M` of the origin, carry a time that agrees with
  the vehicle clock, and be reachable from the last accepted pose at the vessel's top speed and
  turn rate (plus a jump allowance for sensor noise). A rejected pose is dropped; a run of them
  makes the stream implausible (the daemon's failsafe); if the rejected poses agree among
  themselves for `REANCHOR_AFTER` poses (a real jump of the position source, e.g. a GPS
  re-acquisition), the gate re-anchors on them.
- `check_origin`, `check_obstacle`, `check_target`: ranges of the other inputs.
- `AUTOPILOT_PARAM_RANGES` / `check_param`: the autopilot parameters the daemon reads.

Pure: no I/O, no clocks.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass
from typing import Optional

from ..core.model import wrap_angle
from ..core.types import EllipseObstacle, Pose, TargetState
from ..core.vessel import Vessel
from ..mavlink.messages import BadMessage

#: no position of the boat, an obstacle or a target lies further than this from the origin
MAX_RANGE_M = 100_000.0
#: the fastest any reported obstacle or target moves, and the largest obstacle semi-axis
MAX_OBJECT_SPEED_MPS = 50.0
MAX_SEMI_AXIS_M = 10_000.0
MIN_SEMI_AXIS_M = 0.01
MAX_TURN_RATE_RAD_S = 10.0
#: a message's own time stamp may differ from the vehicle clock by this much
TIME_TOLERANCE_S = 2.0
#: turn-rate allowance of the vessel (rad/s) and the heading noise allowed per pose (rad)
MAX_YAW_RATE_RAD_S = 2.0 * math.pi
YAW_JUMP_RAD = 0.3
#: this many rejected poses in a row make the pose stream implausible (failsafe)
IMPLAUSIBLE_AFTER = 3
#: this many rejected poses in a row that agree among themselves re-anchor the gate
REANCHOR_AFTER = 10


def top_speed_mps(vessel: Vessel) -> float:
    """Steady surge speed at full forward thrust: d1 v^alpha1 = f (paper Eq. 2)."""
    p = vessel.model
    f = min(2.0 * vessel.max_forward_n, vessel.max_surge_force_n)
    return (f / p.d1) ** (1.0 / p.alpha1) if f > 0.0 else 0.0


def plausible_speed_mps(vessel: Vessel) -> float:
    """The ground speed a pose stream may show: twice the top speed plus 1 m/s of current."""
    return 2.0 * top_speed_mps(vessel) + 1.0


@dataclass(frozen=True)
class Verdict:
    ok: bool
    reason: str = ""
    reanchored: bool = False


class PoseGate:
    def __init__(self, max_speed_mps: float, jump_m: float, max_yaw_rate: float = MAX_YAW_RATE_RAD_S,
                 yaw_jump: float = YAW_JUMP_RAD, max_range_m: float = MAX_RANGE_M,
                 time_tolerance_s: float = TIME_TOLERANCE_S, reanchor_after: int = REANCHOR_AFTER):
        self.max_speed, self.jump_m = max_speed_mps, jump_m
        self.max_yaw_rate, self.yaw_jump = max_yaw_rate, yaw_jump
        self.max_range_m, self.time_tolerance_s = max_range_m, time_tolerance_s
        self.reanchor_after = reanchor_after
        self.last: Optional[tuple[float, Pose]] = None
        self.rejected_in_a_row = 0
        self._run: list[tuple[float, Pose]] = []     # consecutive rejected jumps, self-consistent
        self.counters: Counter = Counter()

    def reset(self) -> None:
        self.last, self.rejected_in_a_row, self._run = None, 0, []

    def _reachable(self, a: tuple[float, Pose], b: tuple[float, Pose]) -> bool:
        (t0, p0), (t1, p1) = a, b
        dt = abs(t1 - t0)
        dist = math.hypot(p1.north - p0.north, p1.east - p0.east)
        turn = abs(wrap_angle(p1.yaw - p0.yaw))
        return dist <= self.max_speed * dt + self.jump_m and turn <= self.max_yaw_rate * dt + self.yaw_jump

    def check(self, t: float, pose: Pose, clock_now: Optional[float]) -> Verdict:
        """Accept or reject a pose at vehicle time t (the clock's newest time `clock_now`)."""
        if abs(pose.north) > self.max_range_m or abs(pose.east) > self.max_range_m:
            return self._reject("out_of_range")
        if clock_now is not None and abs(t - clock_now) > self.time_tolerance_s:
            return self._reject("time")
        if self.last is None or self._reachable(self.last, (t, pose)):
            return self._accept(t, pose)
        if self._run and not self._reachable(self._run[-1], (t, pose)):
            self._run = []
        self._run.append((t, pose))
        if len(self._run) >= self.reanchor_after:
            self.counters["reanchored"] += 1
            return self._accept(t, pose, reanchored=True)
        return self._reject("jump", keep_run=True)

    def _accept(self, t: float, pose: Pose, reanchored: bool = False) -> Verdict:
        self.last, self.rejected_in_a_row, self._run = (t, pose), 0, []
        return Verdict(True, reanchored=reanchored)

    def _reject(self, reason: str, keep_run: bool = False) -> Verdict:
        self.counters[reason] += 1
        self.rejected_in_a_row += 1
        if not keep_run:
            self._run = []
        return Verdict(False, reason)

    @property
    def implausible(self) -> bool:
        """The stream has gone implausible: several poses in a row rejected."""
        return self.rejected_in_a_row >= IMPLAUSIBLE_AFTER


# --- the other inputs ------------------------------------------------------------------------
def check_origin(lat_deg: float, lon_deg: float) -> None:
    """BadMessage unless (lat, lon) is a place on Earth (and not the 0/0 of 'no fix')."""
    if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
        raise BadMessage("origin is not finite")
    if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
        raise BadMessage(f"origin ({lat_deg:.4f}, {lon_deg:.4f}) is not on Earth")
    if lat_deg == 0.0 and lon_deg == 0.0:
        raise BadMessage("origin 0/0: no position fix")


def check_position(north: float, east: float, what: str) -> None:
    if not (math.isfinite(north) and math.isfinite(east)) or max(abs(north), abs(east)) > MAX_RANGE_M:
        raise BadMessage(f"{what} position ({north:.6g}, {east:.6g}) out of range")


def check_obstacle(ob: EllipseObstacle) -> None:
    """BadMessage unless an obstacle ellipse is in range, of a size and speed that can be."""
    check_position(ob.north, ob.east, "obstacle")
    if not (MIN_SEMI_AXIS_M <= ob.b <= ob.a <= MAX_SEMI_AXIS_M):
        raise BadMessage(f"obstacle semi-axes {ob.a:.6g}/{ob.b:.6g} outside [{MIN_SEMI_AXIS_M}, {MAX_SEMI_AXIS_M}] m")
    if math.hypot(ob.vn, ob.ve) > MAX_OBJECT_SPEED_MPS:
        raise BadMessage(f"obstacle faster than {MAX_OBJECT_SPEED_MPS:g} m/s")
    if abs(ob.turn_rate) > MAX_TURN_RATE_RAD_S:
        raise BadMessage(f"obstacle turn rate beyond {MAX_TURN_RATE_RAD_S:g} rad/s")


def check_target(state: TargetState) -> None:
    check_position(state.north, state.east, "target")
    if math.hypot(state.vn, state.ve) > MAX_OBJECT_SPEED_MPS:
        raise BadMessage(f"target faster than {MAX_OBJECT_SPEED_MPS:g} m/s")


def check_time(t: float, clock_now: Optional[float], what: str) -> None:
    if clock_now is not None and abs(t - clock_now) > TIME_TOLERANCE_S:
        raise BadMessage(f"{what} time {t:.6g} s far from the vehicle clock {clock_now:.3f} s")


# --- autopilot parameters --------------------------------------------------------------------
@dataclass(frozen=True)
class ParamRange:
    lo: float
    hi: float
    integer: bool = False


#: ranges of the autopilot parameters the daemon reads (ArduPilot's documented ranges)
AUTOPILOT_PARAM_RANGES: dict[str, ParamRange] = {
    r"RCMAP_(ROLL|THROTTLE|PITCH|YAW)": ParamRange(1, 16, True),
    r"RC\d{1,2}_(MIN|TRIM|MAX)": ParamRange(800, 2200, True),
    r"RC\d{1,2}_DZ": ParamRange(0, 200, True),
    r"MOT_THST_ASYM": ParamRange(1.0, 10.0),
    r"MOT_THST_EXPO": ParamRange(-1.0, 1.0),
    r"MOT_THR_MIN": ParamRange(0.0, 20.0),
    r"SYSID_MYGCS|MAV_GCS_SYSID": ParamRange(1, 255, True),
    r"PILOT_STEER_TYPE": ParamRange(0, 3, True),
    r"RC_OVERRIDE_TIME": ParamRange(-1.0, 120.0),
}


def param_range(name: str) -> Optional[ParamRange]:
    for pattern, rng in AUTOPILOT_PARAM_RANGES.items():
        if re.fullmatch(pattern, name):
            return rng
    return None


def check_param(name: str, value: float) -> None:
    """BadMessage unless a parameter value the daemon reads is in its range (and whole if an
    integer). Parameters without a range only need to be finite."""
    if not math.isfinite(value):
        raise BadMessage(f"param {name} is not finite")
    rng = param_range(name)
    if rng is None:
        return
    if not rng.lo <= value <= rng.hi or (rng.integer and value != int(value)):
        kind = "an integer" if rng.integer else "a number"
        raise BadMessage(f"param {name} = {value:g}: expected {kind} in [{rng.lo:g}, {rng.hi:g}]")
