"""The companion's protocol state machine, free of sockets and clocks.

    companion = Companion(mission)
    out = companion.on_message(msg, wall_s)      # every decoded message from the link
    out += companion.on_tick(wall_s)             # often (>= 20 Hz): heartbeats, watchdog, setup
    out = companion.on_stop(wall_s)              # SIGINT/SIGTERM: zero thrust, release

Each call returns `Outgoing` messages for the runner to send. The Pilot steps once per new pose,
on vehicle time. Failsafes (NOTES.md, issue 4): a stale pose (vehicle time) or a silent link
(wall time) stops the propellers and says so in a STATUSTEXT; a pose outside the geofence holds;
a garbled or non-finite field is dropped and counted; nothing non-finite is ever commanded.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections import Counter, deque
from typing import Optional

from ..core.geometry import level
from ..core.obstacles import ObstacleSet
from ..core.pilot import Pilot
from ..core.types import EllipseObstacle, Status, ThrustCommand
from ..core.vessel import ThrusterCurve
from ..identify.excitation import ExcitationProgram
from ..mavlink import dialect as d
from ..mavlink.messages import ellipse_from_message, local_to_global
from ..mavlink.modes import mode_name, mode_number
from .inputs import BadInput, PoseInput, TargetInput, VehicleClock, message_time_s
from .mission import Mission, Origin
from .obstacle_sources import (BadField, ais_has_turn_rate, ais_has_velocity, ellipse_from_ais,
                               ellipses_from_obstacle_distance)
from .outputs import Outgoing, SkidSteerProfile, make_profile
from .tracks import ObstacleTracks

log = logging.getLogger(__name__)

POSE_MESSAGES = {"camera": (d.MAVLINK_MSG_ID_ATTITUDE,),     # the autopilot's clock, for stamping
                 "odometry": (d.MAVLINK_MSG_ID_ODOMETRY,),
                 "local_position": (d.MAVLINK_MSG_ID_LOCAL_POSITION_NED, d.MAVLINK_MSG_ID_ATTITUDE),
                 "global_position": (d.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, d.MAVLINK_MSG_ID_ATTITUDE)}
#: the Rover modes in which each output profile moves the boat
REQUIRED_MODES = {"ardupilot_skid": ("MANUAL",), "ardupilot_passthrough": ("MANUAL",),
                  "sitl_exact": ("MANUAL", "GUIDED"), "guided_velocity": ("GUIDED",)}
PARAM_TIMEOUT_S = 10.0                     # give up on confirming autopilot_params after this
SKID_PARAMS = ("RCMAP_ROLL", "RCMAP_THROTTLE", "MOT_THST_ASYM", "MOT_THST_EXPO", "MOT_THR_MIN", "SYSID_MYGCS")


def point_in_polygon(n: float, e: float, poly) -> bool:
    inside = False
    for (n1, e1), (n2, e2) in zip(poly, poly[1:] + poly[:1]):
        if (e1 > e) != (e2 > e) and n < n1 + (e - e1) * (n2 - n1) / (e2 - e1):
            inside = not inside
    return inside


def _vessel_limited(mission: Mission):
    """The Pilot's vessel with propeller limits scaled by safety.max_thrust_fraction."""
    frac = mission.safety.max_thrust_fraction
    pilot = mission.pilot
    if frac >= 1.0:
        return pilot
    v = pilot.vessel
    pts = tuple((c, f * frac) for c, f in v.thrusters.points)
    return dataclasses.replace(pilot, vessel=dataclasses.replace(v, thrusters=ThrusterCurve(pts)))


class Companion:
    def __init__(self, mission: Mission, camera=None):
        self.m = mission
        self.pilot = Pilot(_vessel_limited(mission)) if mission.excitation is None else ExcitationProgram(
            mission.excitation, mission.pilot.vessel, mission.safety.geofence, mission.safety.max_thrust_fraction)
        link = mission.link
        self.profile = make_profile(mission.output, mission.pilot.vessel, link.target_system, link.target_component)
        self.clock = VehicleClock()
        self.pose_in = PoseInput(mission.inputs.pose)
        self.target_in = TargetInput(mission.inputs.target, mission.inputs.target_system, mission.inputs.target_motion)
        self.tracks = ObstacleTracks(expire_after_s=mission.inputs.obstacle_expiry_s,
                                     merge_margin_m=mission.pilot.planner.inflation_m)
        self.camera = camera
        self.counters: Counter = Counter()
        self.records: deque = deque()            # JSONL records for the runner to write
        if mission.origin is not None:           # after `records`: it records the event
            self._set_origin(mission.origin, "mission")
        self.last_status: Optional[Status] = None
        self.last_cmd: ThrustCommand = ThrustCommand.zero()
        self.failsafe: Optional[str] = None
        self.caught_t: Optional[float] = None
        self.autopilot_seen_wall: Optional[float] = None
        self.last_rx_wall: Optional[float] = None
        self.armed = False
        self.mode: Optional[int] = None
        self._next = Counter()                   # wall deadlines of periodic jobs
        self._streams_ok: set[int] = set()
        self._params_pending = dict(mission.autopilot_params)
        self._params_deadline: Optional[float] = None
        self._skid_params: dict[str, float] = {}
        self._skid_wanted = self._skid_param_names() if isinstance(self.profile, SkidSteerProfile) \
            and mission.output.skid.read_parameters else ()
        self._last_pose_t: Optional[float] = None
        self.last_pose_msg = None
        self._last_named_t = -math.inf
        self.steps = 0
        self._inside: set[int] = set()
        self._record("config", mission=mission.name, profile=mission.output.profile,
                     inflation_m=mission.pilot.planner.inflation_m, pose=mission.inputs.pose)

    # --- public ---------------------------------------------------------------------------
    def on_message(self, msg, wall: float) -> list[Outgoing]:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.counters["bad_data"] += 1
            return []
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        link = self.m.link
        from_autopilot = src[0] == link.target_system and (link.target_component in (0, src[1]))
        try:
            if from_autopilot:
                self.last_rx_wall = wall         # the watchdog listens to the autopilot only
                reboots = self.clock.reboots
                self.clock.observe(msg)
                if self.clock.reboots != reboots:
                    self._on_autopilot_restart()
                if kind == "HEARTBEAT":
                    return self._on_heartbeat(msg, wall)
                if kind == "PARAM_VALUE":
                    self._on_param(msg)
                    return []
                if kind == "HOME_POSITION" and self.pose_in.origin is None:
                    # home sits at (x, y) in the local frame: the origin is that far back
                    lat, lon = local_to_global(msg.latitude / 1e7, msg.longitude / 1e7, -msg.x, -msg.y)
                    self._set_origin(Origin(lat, lon), "HOME_POSITION")
                    return []
                if kind == "GPS_GLOBAL_ORIGIN":
                    self._set_origin(Origin(msg.latitude / 1e7, msg.longitude / 1e7), "GPS_GLOBAL_ORIGIN")
                    return []
                if kind == "COMMAND_ACK":
                    self.counters[f"ack_{msg.command}_{msg.result}"] += 1
                    return []
            self._obstacle_or_target(msg, kind)
            if from_autopilot:
                if kind in self.pose_in.wanted:
                    self._streams_ok.add(msg.get_msgId())
                got = self.pose_in.feed(msg)
                if got is not None:
                    self.last_pose_msg = msg
                    return self._control(*got)
                return self._check_stale()
        except (BadInput, BadField) as exc:
            self.counters[f"dropped_{kind}"] += 1
            log.debug("dropped %s: %s", kind, exc)
        except (ValueError, AttributeError, TypeError, IndexError) as exc:
            self.counters[f"dropped_{kind}"] += 1
            log.debug("dropped %s: %s", kind, exc)
        return []

    def on_tick(self, wall: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        if self._due("heartbeat", wall, 1.0):
            out.append(Outgoing(d.MAVLink_heartbeat_message(d.MAV_TYPE_ONBOARD_CONTROLLER, d.MAV_AUTOPILOT_INVALID,
                                                            0, 0, d.MAV_STATE_ACTIVE, 3)))
        if self.autopilot_seen_wall is None:
            return out
        silent = self.last_rx_wall is not None and wall - self.last_rx_wall > self.m.safety.watchdog_s
        if silent:
            out += self._enter_failsafe("link silent")
            if self._due("silent_stop", wall, 0.1):
                out += self.profile.stop(self._t_ms())
        out += self._setup(wall)
        return out

    def on_camera(self, obs, wall: float) -> list[Outgoing]:
        """A new camera Observation: target and pose as configured; a pose steps the Pilot.

        It is stamped with the vehicle time of its arrival (strictly after the last pose)."""
        now = self.clock.now
        if now is None:
            self.counters["camera_before_clock"] += 1
            return []
        t = now if self._last_pose_t is None else max(now, self._last_pose_t + 1e-3)
        if self.m.inputs.target == "camera" and obs.target is not None:
            self.target_in.state, self.target_in.t = obs.target, t
        if self.m.inputs.pose != "camera":
            return []
        if obs.pose is None:
            self.counters["camera_no_pose"] += 1
            return self._check_stale()
        return self._control(t, obs.pose)

    def on_stop(self, wall: float) -> list[Outgoing]:
        """Zero thrust, then hand control back (called on SIGINT/SIGTERM and at exit)."""
        self._record("event", event="stop")
        out = self.profile.stop(self._t_ms()) + self.profile.stop(self._t_ms())
        out.append(self._text(d.MAV_SEVERITY_NOTICE, "USV companion stopping: thrust zero"))
        return out + self.profile.release()

    # --- inputs ---------------------------------------------------------------------------
    def _obstacle_or_target(self, msg, kind: str):
        t = self.clock.now
        if kind == "USV_ELLIPSE_OBSTACLE" and "ellipse" in self.m.inputs.obstacles:
            if msg.flags & d.USV_ELLIPSE_FLAGS_REMOVED:
                self.tracks.remove("ellipse", msg.id)
            else:
                ob = ellipse_from_message(msg)
                has_vel = bool(msg.flags & (d.USV_ELLIPSE_FLAGS_VELOCITY_VALID | d.USV_ELLIPSE_FLAGS_STATIC))
                self.tracks.update("ellipse", msg.id, ob, message_or(t, msg), has_vel)
        elif kind == "AIS_VESSEL" and "ais" in self.m.inputs.obstacles and self.pose_in.origin is not None:
            mmsi, ob = ellipse_from_ais(msg, self.pose_in.origin.lat_deg, self.pose_in.origin.lon_deg)
            self.tracks.update("ais", mmsi, ob, t if t is not None else 0.0, ais_has_velocity(msg),
                               ais_has_turn_rate(msg))
        elif kind == "OBSTACLE_DISTANCE" and "obstacle_distance" in self.m.inputs.obstacles:
            st = self.last_status
            if st is not None:                   # placed with the latest estimated pose
                n, e, yaw = st.estimate[:3]
                self.tracks.update_unkeyed("range", ellipses_from_obstacle_distance(msg, n, e, yaw),
                                           message_or(t, msg))
        else:
            self.target_in.feed(msg)

    def _obstacles(self, t: float) -> list[EllipseObstacle]:
        obs = list(self.tracks.active(t) if self.m.inputs.merge_touching else self.tracks.extrapolated(t))
        if "chart" in self.m.inputs.obstacles:
            obs += list(self.m.inputs.chart)
        if self.camera is not None and "camera" in self.m.inputs.obstacles:
            obs += self.camera.obstacles_at(t)
        return obs

    def _set_origin(self, origin: Origin, source: str):
        if self.pose_in.origin is not None and source == "HOME_POSITION":
            return
        self.pose_in.origin = origin
        self.target_in.origin = origin
        self._record("event", event="origin", source=source, lat=origin.lat_deg, lon=origin.lon_deg)

    # --- the control step -----------------------------------------------------------------
    def _control(self, t: float, pose) -> list[Outgoing]:
        out: list[Outgoing] = []
        if self.failsafe is not None:
            out += self._leave_failsafe(t)
        self._last_pose_t = t
        fence = self.m.safety.geofence
        if fence and not point_in_polygon(pose.north, pose.east, list(fence)):
            out += self._enter_failsafe("outside geofence")
            return out + self.profile.stop(self._t_ms())
        if self.m.excitation is not None and (held := self._excitation_held()) is not None:
            return out + held
        target = self.target_in.at(t)
        obstacles = self._obstacles(t)
        try:
            cmd, status = self.pilot.step(t, pose, target, ObstacleSet(obstacles) if len(obstacles) > 16 else obstacles)
        except (ValueError, ArithmeticError) as exc:
            self.counters["pilot_refused"] += 1
            log.warning("pilot refused a step at t=%.3f: %s", t, exc)
            return out + self.profile.stop(self._t_ms())
        if not cmd.is_finite():                  # belt and braces: never command non-finite
            self.counters["non_finite_command"] += 1
            return out + self.profile.stop(self._t_ms())
        self.last_cmd, self.last_status = cmd, status
        self.steps += 1
        out += [self._text(d.MAV_SEVERITY_INFO, s) for s in getattr(self.pilot, "announcements", list)()]
        out += self.profile.command(cmd, status, int(t * 1000))
        try:                                     # reporting must never cost a command
            out += self._report(t, pose, status, target, obstacles)
        except Exception:                        # noqa: BLE001
            self.counters["report_error"] += 1
            log.exception("reporting failed at t=%.3f", t)
        return out

    def _report(self, t, pose, status: Status, target, obstacles) -> list[Outgoing]:
        out = []
        if status.switched:
            what = ("target" if status.obstacle_id is None else
                    f"limit cycle around obstacle {status.obstacle_id} ({status.direction})")
            out.append(self._text(d.MAV_SEVERITY_INFO, f"USV planner: {what}"))
            self._record("switch", t=t, trajectory="target" if status.obstacle_id is None else "limit_cycle",
                         obstacle_id=status.obstacle_id, direction=status.direction,
                         obstacles=[list(o) for o in obstacles])
        if target is not None and status.distance_to_target_m < self.m.safety.catch_radius_m and self.caught_t is None:
            self.caught_t = t
            out.append(self._text(d.MAV_SEVERITY_NOTICE, f"USV target caught at t={t:.2f} s: keeping station"))
            self._record("event", t=t, event="caught")
        inflation = self.m.pilot.planner.inflation_m
        inside = {o.id for o in obstacles if level(o.inflated(inflation), pose.north, pose.east) < 0.0}
        for oid in inside - self._inside:
            out.append(self._text(d.MAV_SEVERITY_WARNING, f"USV inside obstacle {oid}: steering out"))
            self._record("event", t=t, event="inside", obstacle_id=oid)
        self._inside = inside
        if self.steps % self.m.logs.step_every == 0:
            c = self.last_cmd
            self._record("step", t=t, north=pose.north, east=pose.east, yaw=pose.yaw,
                         vx=status.estimate[3], vy=status.estimate[4], omega=status.estimate[5],
                         target_north=None if target is None else target.north,
                         target_east=None if target is None else target.east, mode=status.mode,
                         obstacle_id=status.obstacle_id, desired_vn=status.desired_vn,
                         desired_ve=status.desired_ve, port_n=c.port_n, starboard_n=c.starboard_n,
                         s1=status.s1, s2=status.s2, distance_m=status.distance_to_target_m,
                         saturated=status.saturated)
        hz = self.m.logs.named_values_hz
        if hz > 0 and t - self._last_named_t >= 1.0 / hz:
            self._last_named_t = t
            ms = int(t * 1000) & 0xFFFFFFFF
            dist = status.distance_to_target_m if math.isfinite(status.distance_to_target_m) else -1.0
            for name, value in (("usv_dist", dist), ("usv_vdes", math.hypot(status.desired_vn, status.desired_ve)),
                                ("usv_s1", status.s1), ("usv_s2", status.s2),
                                ("usv_obst", -1.0 if status.obstacle_id is None else float(status.obstacle_id)),
                                ("usv_fport", self.last_cmd.port_n), ("usv_fstbd", self.last_cmd.starboard_n)):
                out.append(Outgoing(d.MAVLink_named_value_float_message(ms, name.encode(), float(value))))
        return out

    def _excitation_held(self) -> Optional[list[Outgoing]]:
        """The identification flight runs only armed in the profile's mode (None: go on); once
        begun, a disarm or mode change (the operator taking over) ends it (docs/identify.md)."""
        if self.armed and self.mode is not None and mode_name(self.mode) in REQUIRED_MODES[self.m.output.profile]:
            return None
        if self.pilot.started:
            self.pilot.resume("takeover")
        return [self._text(d.MAV_SEVERITY_INFO, s) for s in self.pilot.announcements()] + self.profile.stop(self._t_ms())

    def _check_stale(self) -> list[Outgoing]:
        now, last = self.clock.now, self._last_pose_t
        if now is None or last is None or now - last <= self.m.safety.pose_stale_s:
            return []
        out = self._enter_failsafe("pose stale")
        return out + self.profile.stop(self._t_ms())

    def _enter_failsafe(self, why: str) -> list[Outgoing]:
        if self.failsafe == why:
            return []
        self.failsafe = why
        self.counters[f"failsafe_{why.replace(' ', '_')}"] += 1
        self._record("event", t=self.clock.now, event="failsafe", reason=why)
        log.warning("failsafe: %s: propellers to zero", why)
        return [self._text(d.MAV_SEVERITY_CRITICAL, f"USV failsafe: {why}: thrust zero")]

    def _leave_failsafe(self, t: float) -> list[Outgoing]:
        why, self.failsafe = self.failsafe, None
        self.pilot.resume()
        self._record("event", t=t, event="resumed", after=why)
        return [self._text(d.MAV_SEVERITY_NOTICE, f"USV resumed after {why}")]

    def _on_autopilot_restart(self):
        """The vehicle's clock jumped back: it rebooted (or a new simulator started). Start
        the estimate, pose ordering and obstacle tracks afresh and redo the handshake."""
        log.warning("autopilot clock went back to %.3f s: restarting", self.clock.now)
        self._record("event", t=self.clock.now, event="autopilot_restart")
        self.pilot.resume()
        self.pose_in.last_t = None
        self._last_pose_t = None
        self.tracks = ObstacleTracks(expire_after_s=self.m.inputs.obstacle_expiry_s,
                                     merge_margin_m=self.m.pilot.planner.inflation_m)
        self._streams_ok.clear()
        self._params_pending = dict(self.m.autopilot_params)
        self._params_deadline = None
        self._next.clear()

    # --- autopilot handshake --------------------------------------------------------------
    def _on_heartbeat(self, msg, wall: float) -> list[Outgoing]:
        first = self.autopilot_seen_wall is None
        self.autopilot_seen_wall = wall
        self.armed = bool(msg.base_mode & d.MAV_MODE_FLAG_SAFETY_ARMED)
        mode = msg.custom_mode if msg.base_mode & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else None
        out: list[Outgoing] = []
        if mode != self.mode:
            self._record("event", t=self.clock.now, event="mode", mode=None if mode is None else mode_name(mode))
            needs = REQUIRED_MODES[self.m.output.profile]
            if mode is not None and mode_name(mode) not in needs:
                out.append(self._text(d.MAV_SEVERITY_WARNING,
                                      f"USV: vehicle in {mode_name(mode)}; {self.m.output.profile} needs {'/'.join(needs)}"))
        self.mode = mode
        if first:
            log.info("autopilot %d/%d found", msg.get_srcSystem(), msg.get_srcComponent())
            out += self._setup(wall)
        return out

    def _setup(self, wall: float) -> list[Outgoing]:
        """Stream requests, home, parameters, mode and arming, retried until they take."""
        out: list[Outgoing] = []
        link = self.m.link
        ts, tc = link.target_system, link.target_component or 1
        wanted = POSE_MESSAGES.get(self.m.inputs.pose, ())
        if self._due("streams", wall, 2.0):
            interval = int(1e6 / link.stream_rate_hz)
            for mid in wanted:
                if mid not in self._streams_ok:
                    out.append(self._command(d.MAV_CMD_SET_MESSAGE_INTERVAL, mid, interval))
            if self.pose_in.origin is None:
                out.append(self._command(d.MAV_CMD_REQUEST_MESSAGE, d.MAVLINK_MSG_ID_HOME_POSITION))
                out.append(self._command(d.MAV_CMD_REQUEST_MESSAGE, d.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN))
        if self._due("params", wall, 1.0):
            for name, value in self._params_pending.items():
                out.append(Outgoing(d.MAVLink_param_set_message(ts, tc, name.encode(), float(value),
                                                                d.MAV_PARAM_TYPE_REAL32)))
            for name in self._skid_wanted:
                if name not in self._skid_params:
                    out.append(Outgoing(d.MAVLink_param_request_read_message(ts, tc, name.encode(), -1)))
        if self._params_pending:
            if self._params_deadline is None:
                self._params_deadline = wall + PARAM_TIMEOUT_S
            elif wall > self._params_deadline:
                names = ", ".join(sorted(self._params_pending))
                log.warning("autopilot did not confirm %s; going on without", names)
                self._record("event", event="param_timeout", names=sorted(self._params_pending))
                out.append(self._text(d.MAV_SEVERITY_WARNING, f"USV: params not confirmed: {names}"))
                self._params_pending.clear()
        s = self.m.safety
        if self._due("mode_arm", wall, 1.0) and not self._params_pending:
            if s.mode is not None and self.mode != mode_number(s.mode):
                out.append(self._command(d.MAV_CMD_DO_SET_MODE, d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                         mode_number(s.mode)))
            elif s.arm and not self.armed:
                out.append(self._command(d.MAV_CMD_COMPONENT_ARM_DISARM, 1))
        return out

    def _skid_param_names(self) -> tuple[str, ...]:
        k = self.m.output.skid
        names = list(SKID_PARAMS)
        for ch in (k.steering_channel, k.throttle_channel):
            names += [f"RC{ch}_MIN", f"RC{ch}_TRIM", f"RC{ch}_MAX", f"RC{ch}_DZ"]
        return tuple(names)

    def _on_param(self, msg):
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id.decode().rstrip("\x00")
        if not math.isfinite(msg.param_value):
            raise BadInput(f"param {name} is not finite")
        if name in self._params_pending and abs(self._params_pending[name] - msg.param_value) <= 1e-6 * max(1.0, abs(msg.param_value)):
            del self._params_pending[name]
            self._record("event", event="param_set", name=name, value=msg.param_value)
        if name in self._skid_wanted and name not in self._skid_params:
            self._skid_params[name] = msg.param_value
            if len(self._skid_params) == len(self._skid_wanted):
                self._apply_skid_params()

    def _apply_skid_params(self):
        p, k = self._skid_params, self.m.output.skid
        st, th = int(p["RCMAP_ROLL"]), int(p["RCMAP_THROTTLE"])
        if (st, th) != (k.steering_channel, k.throttle_channel):
            self._record("event", event="skid_params", warning=f"autopilot maps steering/throttle to {st}/{th}")
        self.profile.skid = dataclasses.replace(k, steering_channel=st, throttle_channel=th,
                                                thrust_asymmetry=max(p["MOT_THST_ASYM"], 1.0),
                                                thrust_expo=p["MOT_THST_EXPO"], throttle_min_pct=p["MOT_THR_MIN"])
        for ch in (k.steering_channel, k.throttle_channel):
            self.profile.calibration[ch] = (int(p[f"RC{ch}_MIN"]), int(p[f"RC{ch}_TRIM"]),
                                            int(p[f"RC{ch}_MAX"]), int(p[f"RC{ch}_DZ"]))
        gcs = int(p["SYSID_MYGCS"])
        if gcs != self.m.output.gcs_system_id:
            self.profile.cfg = dataclasses.replace(self.profile.cfg, gcs_system_id=gcs)
        self._record("event", event="skid_params", values=dict(p))

    # --- helpers --------------------------------------------------------------------------
    def _command(self, command: int, *params: float) -> Outgoing:
        p = list(params) + [0.0] * (7 - len(params))
        link = self.m.link
        return Outgoing(d.MAVLink_command_long_message(link.target_system, link.target_component or 1,
                                                       command, 0, *p))

    def _text(self, severity: int, text: str) -> Outgoing:
        return Outgoing(d.MAVLink_statustext_message(severity, text[:50].encode()))

    def _t_ms(self) -> int:
        return int((self.clock.now or 0.0) * 1000)

    def _due(self, job: str, wall: float, period: float) -> bool:
        if wall >= self._next[job]:
            self._next[job] = wall + period
            return True
        return False

    def _record(self, record_type: str, **fields):
        if self.m.logs.decisions:
            self.records.append({"type": record_type, **fields})


def message_or(t: Optional[float], msg) -> float:
    """The message's own vehicle time if it has one, else the clock's."""
    mt = message_time_s(msg)
    return mt if mt is not None else (t if t is not None else 0.0)
