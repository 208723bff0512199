"""Rover's driving modes for a boat, sans I/O: what each mode makes of the pilot's sticks, the
GUIDED targets and the mission, as (steering, throttle) in [-1, 1] for the mixer.

Semantics follow ArduPilot Rover (Rover/mode_*.cpp) in outline, with the SITL's small
controllers (`sitl/guided.py`) in place of AR_AttitudeControl and AR_WPNav:

- ACRO: throttle stick -> desired speed (full stick = SPEED_MAX, or CRUISE_SPEED / CRUISE_THROTTLE),
  steering stick -> turn rate (full stick = ACRO_TURN_RATE).
- STEERING: the same speed; steering stick -> lateral acceleration (speed² / TURN_RADIUS at full
  stick, limited by ATC_TURN_MAX_G), a pivot turn at ACRO_TURN_RATE when the desired speed is 0.
- LOITER: hold the stopping point: drift inside LOIT_RADIUS, outside it drive back at
  LOIT_SPEED_GAIN per metre (forward or astern by LOIT_TYPE), at most WP_SPEED.
- GUIDED: a location (SET_POSITION_TARGET_*, DO_REPOSITION), reached within WP_RADIUS, then loiter;
  heading and speed, or turn rate and speed, dropped after 3 s without an update, then loiter.
- AUTO: the mission (AP_Mission rules in `sitl/mission.py`): NAV_WAYPOINT (param1 hold time),
  NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED; other commands are
  skipped. At the end MIS_DONE_BEHAVE: hold (stop) or loiter in AUTO, or switch to ACRO/MANUAL.
- RTL: to home at RTL_SPEED, "Reached destination", then loiter.
- SMART_RTL: back along the recorded path (`sitl/breadcrumbs.py`) to where it was armed, then
  loiter.

Everything a mode wants said goes to `events`: ("text", severity, text), ("reached", seq),
("mission_current",) and ("mode", number) for a mode change it asks for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

from usv_companion.core.model import wrap_angle
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm
from usv_companion.mavlink.modes import RoverMode

from . import guided
from .breadcrumbs import Breadcrumbs
from .mission import COMPLETE, RUNNING, MissionStore

TARGET_TIMEOUT_US = 3_000_000             # GUIDED heading/rate targets, as Rover
SPEED_MIN = 0.05                          # AR_WPNav's lowest settable speed (m/s)
STEER_SPEED_MIN = 1.0                     # AR_AttitudeControl's floor for lateral-acceleration steering
GRAVITY = 9.80665
INFO, WARNING, NOTICE = d.MAV_SEVERITY_INFO, d.MAV_SEVERITY_WARNING, d.MAV_SEVERITY_NOTICE


@dataclass
class State:
    """The vessel as the modes see it (local NED, m, rad, m/s, rad/s)."""

    north: float
    east: float
    yaw: float
    vn: float
    ve: float
    yaw_rate: float

    @property
    def forward(self) -> float:
        return guided.forward_speed(self.yaw, self.vn, self.ve)

    @classmethod
    def of(cls, t: tuple) -> "State":
        return cls(*t)


@dataclass
class Loiter:
    north: float
    east: float
    speed: float                              # desired speed, slewed
    yaw: float                                # desired heading


class Navigator:
    def __init__(self, params, v_max: float, missions: MissionStore,
                 home: Callable[[], tuple[float, float]], origin: tuple[float, float], alpha: float = 1.0):
        self.p = params
        self.v_max = v_max
        self.alpha = alpha                    # the hull's surge drag exponent (speed feed-forward)
        self.missions = missions
        self.home = home                      # home in local NED (north, east)
        self.origin = origin                  # lat, lon of the local origin
        self.path = Breadcrumbs()
        self.events: list[tuple] = []
        self.speed_max = 0.0                  # AR_WPNav's speed for the current mode
        self.sub = "stop"                     # the current mode's sub-mode
        self.loiter: Optional[Loiter] = None
        self.dest: Optional[tuple[float, float]] = None
        self.reached = False                  # AR_WPNav's latched reached_destination
        self.notify = False
        self.target: dict = {}                # GUIDED heading/rate target
        self.pilot_speed = 0.0                # ACRO/STEERING desired speed (slewed)
        self.rate_i = 0.0                     # turn-rate loop integrator
        self.auto_waiting = False
        self.auto_version = -1
        self.hold_s = 0.0                     # AUTO: hold time of the current waypoint
        self.hold_start_us: Optional[int] = None
        self.announced = False

    # --- helpers ------------------------------------------------------------------------
    def text(self, severity: int, s: str):
        self.events.append(("text", severity, s))

    def default_speed(self) -> float:
        wp = self.p["WP_SPEED"]
        return wp if wp > 0 else self.p["CRUISE_SPEED"]

    def rtl_speed(self) -> float:
        r = self.p["RTL_SPEED"]
        return r if r > 0 else self.default_speed()

    def pilot_speed_max(self) -> float:
        """Mode::calc_speed_max: the speed at full throttle stick."""
        cruise, thr = self.p["CRUISE_SPEED"], self.p["CRUISE_THROTTLE"] / 100.0
        if thr > 1.0 or thr < 0.05:
            top = cruise
        elif self.p["SPEED_MAX"] > 0:
            top = self.p["SPEED_MAX"]
        else:
            top = cruise / thr
        return max(0.0, min(top, 100.0))

    def local(self, lat_e7: int, lon_e7: int) -> tuple[float, float]:
        return mm.global_to_local(self.origin[0], self.origin[1], lat_e7 / 1e7, lon_e7 / 1e7)

    def _slew(self, current: float, want: float, dt: float) -> float:
        a = self.p["ATC_ACCEL_MAX"]
        if a <= 0:
            return want
        step = a * dt
        return min(max(want, current - step), current + step)

    def _drive(self, heading: float, speed: float, st: State, turn_first: bool = True):
        return guided.heading_speed(heading, speed, st.yaw, st.vn, st.ve, st.yaw_rate, self.v_max,
                                    self.p["ATC_STR_RAT_P"], self.p["ATC_SPEED_P"], turn_first, self.alpha)

    def _rate(self, rate: float, speed: float, st: State, dt: float = 0.0):
        """Turn rate and speed; with `dt` the rate loop integrates its error (ATC_STR_RAT_I),
        which a hull that keeps turning by itself (the Munk moment) needs to hold a rate."""
        steer, thr = guided.rate_speed(rate, speed, st.yaw, st.vn, st.ve, st.yaw_rate, self.v_max,
                                       self.p["ATC_STR_RAT_P"], self.p["ATC_SPEED_P"], self.alpha)
        if dt > 0:
            imax = self.p["ATC_STR_RAT_IMAX"]
            self.rate_i = min(max(self.rate_i + self.p["ATC_STR_RAT_I"] * (rate - st.yaw_rate) * dt, -imax), imax)
            steer = min(max(steer + self.rate_i, -1.0), 1.0)
        return steer, thr

    def _stop(self, st: State):
        return self._rate(0.0, 0.0, st)

    def _navigate(self, st: State) -> tuple[float, float]:
        """To `dest` at speed_max; latches `reached` within WP_RADIUS."""
        tn, te = self.dest
        bearing, speed, dist = guided.to_point(st.north, st.east, tn, te, self.speed_max, self.p["WP_RADIUS"])
        if dist <= self.p["WP_RADIUS"]:
            self.reached = True
        return self._drive(bearing, speed, st)

    def set_destination(self, north: float, east: float):
        self.dest, self.reached = (north, east), False

    # --- loiter -------------------------------------------------------------------------
    def start_loiter(self, st: State, at: Optional[tuple[float, float]] = None):
        """ModeLoiter::_enter: hold the stopping point (or `at`), heading and speed as now."""
        if at is None:
            fwd, a = st.forward, self.p["ATC_ACCEL_MAX"]
            stop = fwd * abs(fwd) / (2.0 * a) if a > 0 else 0.0
            at = (st.north + stop * math.cos(st.yaw), st.east + stop * math.sin(st.yaw))
        self.loiter = Loiter(at[0], at[1], st.forward, st.yaw)

    def _loiter(self, dt: float, st: State) -> tuple[float, float]:
        lo = self.loiter
        radius = self.p["LOIT_RADIUS"]
        dn, de = lo.north - st.north, lo.east - st.east
        dist = math.hypot(dn, de)
        if dist <= radius:
            lo.speed = self._slew(lo.speed, 0.0, dt)          # drift, heading held
        else:
            speed = min((dist - radius) * self.p["LOIT_SPEED_GAIN"], self.default_speed())
            heading = math.atan2(de, dn)
            err = wrap_angle(heading - st.yaw)
            kind = int(self.p["LOIT_TYPE"])
            if (abs(err) > math.pi / 2 and kind == 0) or kind == 2:
                heading, speed = wrap_angle(heading + math.pi), -speed     # astern toward it
                err = wrap_angle(heading - st.yaw)
            lo.speed = speed * (1.0 - 0.5 * min(abs(err) / (math.pi / 2), 1.0))
            lo.yaw = heading
        return self._drive(lo.yaw, lo.speed, st, turn_first=False)

    # --- modes --------------------------------------------------------------------------
    def enter(self, mode: RoverMode, st: State, armed: bool) -> Optional[str]:
        """Prepare a mode; None, or the reason it cannot be entered."""
        if mode == RoverMode.AUTO and not self.missions.present():
            return "No Mission. Can't set AUTO."
        if mode == RoverMode.SMART_RTL and not (self.path.active and self.path.points):
            return "SmartRTL unavailable"
        self.target, self.dest, self.reached, self.loiter = {}, None, False, None
        self.speed_max = self.default_speed()
        self.rate_i = 0.0
        if mode == RoverMode.LOITER:
            self.start_loiter(st)
        elif mode == RoverMode.GUIDED:
            self.sub = "loiter"
            self.start_loiter(st)
        elif mode == RoverMode.AUTO:
            self.sub = "loiter"
            self.start_loiter(st)
            self.auto_waiting = True
        elif mode == RoverMode.RTL:
            self.speed_max = self.rtl_speed()
            self.set_destination(*self.home())
            self.sub, self.notify = "rtl", True
        elif mode == RoverMode.SMART_RTL:
            self.speed_max = self.rtl_speed()
            self.sub, self.notify = "path", True
            self.dest = None
        elif mode in (RoverMode.ACRO, RoverMode.STEERING):
            self.pilot_speed = st.forward
        return None

    def exit(self, mode: RoverMode):
        if mode == RoverMode.AUTO:
            self.missions.stop()
            self.events.append(("mission_current",))

    def record(self, st: State, mode: RoverMode, armed: bool):
        """Per control period: the SMART_RTL path (while armed, not while retracing it)."""
        if not armed or mode == RoverMode.SMART_RTL:
            return
        self.path.update(st.north, st.east, self.p["SRTL_ACCURACY"], int(self.p["SRTL_POINTS"]))

    def armed(self, st: State):
        self.path.reset(st.north, st.east, int(self.p["SRTL_POINTS"]))

    def update(self, mode: RoverMode, now_us: int, dt: float, st: State,
               pilot: tuple[float, float]) -> tuple[float, float]:
        """(steering, throttle) of a mode other than MANUAL and HOLD."""
        if mode == RoverMode.ACRO:
            return self._acro(dt, st, pilot)
        if mode == RoverMode.STEERING:
            return self._steering(dt, st, pilot)
        if mode == RoverMode.LOITER:
            return self._loiter(dt, st)
        if mode == RoverMode.GUIDED:
            return self._guided(now_us, dt, st)
        if mode == RoverMode.AUTO:
            return self._auto(now_us, dt, st)
        if mode == RoverMode.RTL:
            return self._rtl(dt, st)
        if mode == RoverMode.SMART_RTL:
            return self._smart_rtl(dt, st)
        return 0.0, 0.0

    # pilot-assisted
    def _pilot_speed(self, dt: float, pilot: tuple[float, float]) -> tuple[float, float]:
        """Mode::get_pilot_desired_steering_and_speed: (steering, slewed desired speed)."""
        steer, thr = pilot
        want = thr * self.pilot_speed_max()
        limited = self._slew(self.pilot_speed, want, dt)
        if (want < 0) != (limited < 0) and int(self.p["PILOT_STEER_TYPE"]) in (0, 2):
            steer = -steer
        self.pilot_speed = limited
        return steer, limited

    def _acro(self, dt: float, st: State, pilot) -> tuple[float, float]:
        steer, speed = self._pilot_speed(dt, pilot)
        return self._rate(steer * math.radians(self.p["ACRO_TURN_RATE"]), speed, st, dt)

    def _steering(self, dt: float, st: State, pilot) -> tuple[float, float]:
        steer, speed = self._pilot_speed(dt, pilot)
        if speed == 0.0:                                       # skid steering: pivot
            return self._rate(steer * math.radians(self.p["ACRO_TURN_RATE"]), 0.0, st, dt)
        fwd = st.forward
        max_lat = fwd * fwd / max(self.p["TURN_RADIUS"], 0.1)
        max_lat = min(max(max_lat, 0.1), self.p["ATC_TURN_MAX_G"] * GRAVITY)
        lat = max_lat * steer * (-1.0 if speed < 0 else 1.0)
        v = fwd if abs(fwd) >= STEER_SPEED_MIN else math.copysign(STEER_SPEED_MIN, fwd if fwd != 0 else 1.0)
        return self._rate(lat / v, speed, st, dt)

    # GUIDED
    def guided_location(self, north: float, east: float) -> bool:
        self.set_destination(north, east)
        self.sub, self.target = "wp", {}
        return True

    def guided_heading_speed(self, heading: float, speed: float, now_us: int):
        self.sub, self.target = "heading", {"heading": heading, "speed": speed, "t_us": now_us}

    def guided_rate_speed(self, rate: float, speed: float, now_us: int):
        if self.sub != "rate":
            self.rate_i = 0.0
        self.sub, self.target = "rate", {"rate": rate, "speed": speed, "t_us": now_us}

    def _guided(self, now_us: int, dt: float, st: State) -> tuple[float, float]:
        if self.sub in ("heading", "rate") and now_us - self.target["t_us"] > TARGET_TIMEOUT_US:
            self.text(WARNING, "target not received last 3secs, stopping")
            self.sub, self.target = "loiter", {}
            self.start_loiter(st)
        if self.sub == "wp":
            if not self.reached:
                out = self._navigate(st)
                if not self.reached:
                    return out
            self.events.append(("reached", 0))                 # as Rover: item 0, then loiter
            self.sub = "loiter"
            self.start_loiter(st)
        if self.sub == "heading":              # ModeGuided: steer to the heading at the speed, no turn first
            return self._drive(self.target["heading"], self.target["speed"], st, turn_first=False)
        if self.sub == "rate":
            return self._rate(self.target["rate"], self.target["speed"], st, dt)
        if self.sub == "loiter" and self.loiter is not None:
            return self._loiter(dt, st)
        return self._stop(st)

    def set_speed(self, mode: RoverMode, speed: float) -> bool:
        """Mode::set_desired_speed (DO_CHANGE_SPEED): False where the mode has no such speed."""
        wp_speed = (mode == RoverMode.AUTO and self.sub in ("wp", "stop", "rtl")) or \
            (mode == RoverMode.GUIDED and self.sub == "wp") or mode in (RoverMode.RTL, RoverMode.SMART_RTL)
        if not wp_speed or not speed >= SPEED_MIN:
            return False
        self.speed_max = float(speed)
        return True

    # RTL and SMART_RTL
    def _arrived_then_loiter(self, dt: float, st: State) -> tuple[float, float]:
        if self.notify:
            self.notify = False
            self.text(INFO, "Reached destination")
            self.start_loiter(st)
        return self._loiter(dt, st)

    def _rtl(self, dt: float, st: State) -> tuple[float, float]:
        if not self.reached:
            out = self._navigate(st)
            if not self.reached:
                return out
        return self._arrived_then_loiter(dt, st)

    def _smart_rtl(self, dt: float, st: State) -> tuple[float, float]:
        while self.sub == "path":
            if self.dest is not None and not self.reached:
                out = self._navigate(st)
                if not self.reached:
                    return out
            point = self.path.pop()
            if point is None:
                self.sub = "home"
                break
            self.set_destination(*point)
        return self._arrived_then_loiter(dt, st)

    # AUTO
    def _auto(self, now_us: int, dt: float, st: State) -> tuple[float, float]:
        m = self.missions
        if self.auto_waiting:
            self.auto_waiting = False
            self.auto_version = m.version
            self._auto_loaded(m.start_or_resume(int(self.p["MIS_RESTART"]) == 1), st)
        elif m.version != self.auto_version:
            self.auto_version = m.version
            if m.state == RUNNING and self.sub == "wp":
                ok, dos = m.set_current(m.nav_index)
                self.text(d.MAV_SEVERITY_CRITICAL, "Auto mission changed, restarted command" if ok
                          else "Auto mission changed but failed to restart command")
                self._auto_loaded(dos, st)
        if m.state == RUNNING:
            if not m.nav_loaded:
                self._auto_loaded(m.advance(), st)
            elif self._auto_verify(now_us, st):
                self.events.append(("reached", m.nav_index))
                m.nav_done()
                self._auto_loaded(m.advance(), st)
        return self._auto_output(dt, st)

    def auto_jumped(self, dos: list, st: State):
        """The current item was changed while the mission runs (MISSION_SET_CURRENT)."""
        self._auto_loaded(dos, st)

    def _auto_loaded(self, dos: list, st: State):
        """Run the do-commands passed, then start the new navigation command (or end)."""
        m = self.missions
        for it in dos:
            if it["command"] == d.MAV_CMD_DO_CHANGE_SPEED and self.set_speed(RoverMode.AUTO, it["params"][1]):
                self.text(INFO, f"speed: {it['params'][1]:.1f} m/s")
        self.events.append(("mission_current",))
        if m.state == COMPLETE:
            self._exit_mission(st)
            return
        it = m.nav_item()
        if it is None:
            return
        cmd = it["command"]
        self.announced, self.hold_start_us, self.hold_s = False, None, 0.0
        if cmd in (d.MAV_CMD_NAV_WAYPOINT, d.MAV_CMD_NAV_LOITER_UNLIM, d.MAV_CMD_NAV_LOITER_TIME):
            if (it["x"], it["y"]) == (0, 0):
                tn, te = st.north, st.east                     # Location::sanitize
            elif it["frame"] == d.MAV_FRAME_LOCAL_NED:
                tn, te = it["x"] / 1e4, it["y"] / 1e4
            else:
                tn, te = self.local(it["x"], it["y"])
            self.set_destination(tn, te)
            hold = float(it["params"][0])                 # whole seconds, as Rover's uint16 p1
            self.hold_s = float(int(hold)) if cmd != d.MAV_CMD_NAV_LOITER_UNLIM and math.isfinite(hold) \
                and hold >= 1 else 0.0
            self.sub, self.loiter = "wp", None
        elif cmd == d.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.set_destination(*self.home())
            self.sub = "rtl"
        else:
            m.nav_done()                                   # not a Rover command: skipped
            self._auto_loaded(m.advance(), st)

    def _auto_verify(self, now_us: int, st: State) -> bool:
        m = self.missions
        it = m.nav_item()
        cmd = it["command"]
        if self.sub == "rtl":
            return self.reached
        if not self.reached:
            return False
        if not self.announced:
            self.announced = True
            self.hold_start_us = now_us
            if self.hold_s > 0:
                self.text(INFO, f"Reached waypoint #{m.nav_index}. Loiter for {int(self.hold_s)} seconds")
            else:
                self.text(INFO, f"Reached waypoint #{m.nav_index}")
        if cmd == d.MAV_CMD_NAV_LOITER_UNLIM:
            return False
        done = (now_us - self.hold_start_us) * 1e-6 >= int(self.hold_s)
        if done and cmd == d.MAV_CMD_NAV_LOITER_TIME:
            self.text(WARNING, "Finished active loiter")
        return done

    def _exit_mission(self, st: State):
        self.text(NOTICE, "Mission Complete")
        behave = int(self.p["MIS_DONE_BEHAVE"])
        if behave == 1:
            self.sub = "loiter"
            self.start_loiter(st)
        elif behave in (2, 3):
            self.sub = "stop"
            self.events.append(("mode", int(RoverMode.ACRO if behave == 2 else RoverMode.MANUAL)))
        else:
            self.sub, self.loiter = "stop", None

    def _auto_output(self, dt: float, st: State) -> tuple[float, float]:
        if self.sub in ("wp", "rtl") and self.dest is not None:
            if not self.reached:
                return self._navigate(st)
            if self.loiter is None:                            # boats loiter at the point
                self.start_loiter(st, self.dest if self.sub == "wp" else None)
            return self._loiter(dt, st)
        if self.sub == "loiter" and self.loiter is not None:
            return self._loiter(dt, st)
        return self._stop(st)
