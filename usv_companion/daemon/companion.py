"""The companion's protocol state machine, free of sockets and clocks.

    companion = Companion(mission)
    out = companion.on_messages([(msg, rx_time), ...], wall_s)   # what the link delivered
    out = companion.on_message(msg, wall_s)                     # ... one message
    out += companion.on_tick(wall_s)             # often (>= 20 Hz): heartbeats, watchdog, setup
    out = companion.on_stop(wall_s)              # SIGINT/SIGTERM: zero thrust, release

Each call returns `Outgoing` messages for the runner to send. `Companion` routes messages to
parts with one job each (all sans I/O, each unit-tested on its own):

- `autopilot.AutopilotState`: the autopilot's heartbeat, arming, mode, clock and restarts;
- `handshake.Handshake`: stream requests, the origin, the autopilot's parameters;
- `engagement.Engagement`: when the daemon may command (the operator always wins), failsafes,
  mode and arming at start;
- `inputs.PoseInput`, `plausibility.PoseGate` / `picture.Picture`: the pose and its
  plausibility; the origin, target and obstacles;
- `control.ControlStep`: the Pilot, once per new pose on vehicle time, inside the geofence;
- `reporting.Reporter`: STATUSTEXT, NAMED_VALUE_FLOAT and the decision log;
- `outputs.Profile`: the command as the messages the autopilot acts on.

Under load the runner hands over everything that has arrived at once: the Pilot steps on the
newest pose only (older ones are counted as stale backlog), and a pose that waited longer than
`safety.max_lag_s` (its arrival time `rx_time` against `wall`) stops the propellers.

Failsafes (docs/daemon.md): a stale pose (vehicle time), an implausible pose stream, a silent
link (wall time), falling behind: propellers to zero and a STATUSTEXT; a pose outside the
geofence holds; a message whose fields cannot be used (`BadMessage`) or cannot be true
(plausibility) is dropped and counted; nothing non-finite is ever commanded. Any other
exception is a bug and propagates.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from typing import Iterable, Optional

from ..core.types import Status, ThrustCommand
from ..mavlink import dialect as d
from ..mavlink.messages import BadMessage, global_to_local, local_to_global, param_name, pose_message_ids, statustext
from ..mavlink.modes import mode_name
from .autopilot import AutopilotState
from .control import MIN_THRUST_SCALE, ControlStep
from .engagement import Engagement, Update
from .handshake import Handshake
from .inputs import PoseInput
from .lag import LagMeter
from .mission import Mission, Origin
from .outputs import Outgoing, make_profile
from .picture import Picture
from .plausibility import PoseGate, check_origin, check_param, plausible_speed_mps
from .records import DecisionLog, Periodic
from .reporting import Reporter

log = logging.getLogger(__name__)

HEARTBEAT_S = 1.0
SILENT_STOP_S = 0.1            # while the link is silent, zero thrust this often
RC_CHANNELS_HZ = 5.0           # the autopilot's RC inputs, for the takeover check
THRUST_SCALE_TEXT_S = 10.0     # a lower thrust limit is said at most this often (wall s)
#: the command timeout the daemon sets where it owns the overrides (Rover's RC_OVERRIDE_TIME)
COMMAND_TIMEOUT_S = 0.5
#: an origin from GPS_GLOBAL_ORIGIN may correct one from HOME_POSITION; beyond this it may
#: move only after an autopilot restart
ORIGIN_MOVE_M = 1.0

#: counters of input the daemon did not act on (the exit line sums them)
DROP_COUNTERS = ("bad_data", "bad_signature", "stale_backlog", "late_pose", "pilot_refused",
                 "non_finite_command", "estimate_ran_away", "param_out_of_range", "origin_refused",
                 "camera_no_pose", "report_error")
DROP_PREFIXES = ("dropped_", "pose_rejected_")


class Companion:
    def __init__(self, mission: Mission, camera=None):
        self.m = mission
        link, safety = mission.link, mission.safety
        self.counters: Counter = Counter()
        self.log = DecisionLog(mission.logs.decisions)
        self.profile = make_profile(mission.output, mission.pilot.vessel, link.target_system, link.target_component,
                                    speed_cap_mps=mission.pilot.planner.speed_cap_mps)
        self.autopilot = AutopilotState(link.target_system, link.target_component)
        self.pose_in = PoseInput(mission.inputs.pose, mission.inputs.attitude_max_age_s)
        self.gate = PoseGate(safety.max_speed_mps or plausible_speed_mps(mission.pilot.vessel),
                             safety.max_pose_jump_m)
        self.picture = Picture(mission, self.log, camera, clock=self.autopilot.clock)
        self.camera = camera
        streams = {mid: link.stream_rate_hz for mid in pose_message_ids(mission.inputs.pose)}
        if self.profile.uses_rc_overrides:
            streams[d.MAVLINK_MSG_ID_RC_CHANNELS] = RC_CHANNELS_HZ
        params = dict(mission.autopilot_params)
        if self.profile.command_timeout_param is not None:
            params.setdefault(self.profile.command_timeout_param, COMMAND_TIMEOUT_S)
        for name, value in getattr(self.profile, "speed_parameters", dict)().items():
            params.setdefault(name, value)       # (the mission's autopilot_params win)
        self.handshake = Handshake(link.target_system, link.target_component, streams, params,
                                   self.profile.autopilot_parameters(), self.log,
                                   lambda: self.picture.origin is not None,
                                   fallback=self.profile.configured_parameters())
        self.engagement = Engagement(self.profile.modes, safety.mode, safety.arm, link.target_system,
                                     link.target_component, link.system_id, link.component_id,
                                     self.log, self.counters)
        self.control = ControlStep(mission, self.counters, self.gate.max_speed, self.gate.max_yaw_rate)
        self.reporter = Reporter(self.log, safety.catch_radius_m, mission.pilot.planner.inflation_m,
                                 mission.logs.step_every, mission.logs.named_values_hz)
        self.lag = LagMeter()
        self.timer = Periodic()
        self.last_status: Optional[Status] = None
        self.last_cmd: ThrustCommand = ThrustCommand.zero()
        self.last_pose_msg = None
        self._last_pose_t: Optional[float] = None
        self._warned_params: set[str] = set()
        self._now = 0.0                          # wall time of the call being handled
        self.steps = 0
        if mission.origin is not None:
            self._set_origin(mission.origin, "mission")
        self.log.add("config", mission=mission.name, profile=mission.output.profile,
                     inflation_m=mission.pilot.planner.inflation_m, pose=mission.inputs.pose)

    # --- what the runner and tools read ----------------------------------------------------
    @property
    def records(self):
        """Decision-log records waiting to be written (a deque the runner empties)."""
        return self.log.pending

    @property
    def clock(self):
        return self.autopilot.clock

    @property
    def failsafe(self) -> Optional[str]:
        return self.engagement.failsafe

    @property
    def caught_t(self) -> Optional[float]:
        return self.reporter.caught_t

    @property
    def tracks(self):
        return self.picture.tracks

    @property
    def target_in(self):
        return self.picture.target

    @property
    def pilot(self):
        """What flies: the Pilot, or the excitation program of an identification mission."""
        return self.control.pilot

    def obstacles(self, t: float):
        return self.picture.obstacles(t)

    def dropped(self) -> dict[str, int]:
        """Every counter of input the daemon did not act on, by kind (non-zero ones)."""
        out = {k: v for k, v in self.counters.items()
               if v and (k in DROP_COUNTERS or k.startswith(DROP_PREFIXES))}
        if self.clock.jumps_refused:
            out["clock_jump_refused"] = self.clock.jumps_refused
        return out

    # --- input ------------------------------------------------------------------------------
    def on_message(self, msg, wall: float, rx_time: Optional[float] = None) -> list[Outgoing]:
        return self.on_messages([(msg, rx_time)], wall)

    def on_messages(self, batch: Iterable[tuple[object, Optional[float]]], wall: float) -> list[Outgoing]:
        """Messages in arrival order with their arrival times (None: now); the Pilot steps on
        the newest pose among them."""
        self._now = self.engagement.now = wall
        out: list[Outgoing] = []
        newest = None
        heard = False
        for msg, rx_time in batch:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                self.counters["bad_signature" if "signature" in str(getattr(msg, "reason", "")) else "bad_data"] += 1
                continue
            try:
                got = self._route(msg, kind, wall, out)
            except BadMessage as exc:
                self.counters[f"dropped_{kind}"] += 1
                log.debug("dropped %s: %s", kind, exc)
                continue
            heard |= self.autopilot.is_autopilot(msg)
            if got is not None:
                if newest is not None:
                    self.counters["stale_backlog"] += 1
                newest = (got, msg, wall if rx_time is None else rx_time)
        if newest is not None:
            out += self._on_pose(*newest, wall)
        elif heard:
            out += self._check_stale()
        return out

    def _route(self, msg, kind: str, wall: float, out: list) -> Optional[tuple]:
        """Hand a message to its part; returns an assembled (t, pose) if it completed one."""
        if not self.autopilot.is_autopilot(msg):
            if self.engagement.for_me(msg):
                out += self._apply(self.engagement.on_command(msg, self.autopilot, self.clock.now))
                return None
            self.picture.feed(msg, self.clock.now, self._estimate(), from_autopilot=False)
            return None
        changes = self.autopilot.observe(msg, wall)      # the watchdog listens to the autopilot only
        if changes.restarted:
            self._on_autopilot_restart()
        if kind == "HEARTBEAT":
            out += self._on_heartbeat(msg, changes, wall)
        elif kind == "PARAM_VALUE":
            out += self._on_param(msg)
        elif kind == "HOME_POSITION":
            self._on_home(msg)
        elif kind == "GPS_GLOBAL_ORIGIN":
            lat, lon = msg.latitude / 1e7, msg.longitude / 1e7
            check_origin(lat, lon)
            self._set_origin(Origin(lat, lon), "GPS_GLOBAL_ORIGIN")
        elif kind == "COMMAND_ACK":
            self.counters[f"ack_{msg.command}_{msg.result}"] += 1
            out += self.engagement.on_ack(msg)
            if msg.command == d.MAV_CMD_SET_MESSAGE_INTERVAL:
                out += self.handshake.on_interval_ack(msg.result, self.counters)
        elif kind == "MESSAGE_INTERVAL":
            out += self.handshake.on_message_interval(msg.message_id, msg.interval_us)
        elif kind == "RC_CHANNELS":
            out += self._apply(self.engagement.on_rc_channels(msg, wall, self.clock.now))
        else:
            self.picture.feed(msg, self.clock.now, self._estimate())
            if kind in self.pose_in.wanted:
                self.handshake.on_stream(msg.get_msgId())
            return self.pose_in.feed(msg)
        return None

    def _estimate(self) -> Optional[tuple[float, float, float]]:
        st = self.last_status
        return None if st is None else tuple(st.estimate[:3])

    def on_tick(self, wall: float) -> list[Outgoing]:
        self._now = self.engagement.now = wall
        out: list[Outgoing] = []
        if self.timer.due("heartbeat", wall, HEARTBEAT_S):
            out.append(Outgoing(d.MAVLink_heartbeat_message(d.MAV_TYPE_ONBOARD_CONTROLLER, d.MAV_AUTOPILOT_INVALID,
                                                            0, 0, d.MAV_STATE_ACTIVE, 3)))
        if not self.autopilot.found:
            return out
        if self.autopilot.silent(wall, self.m.safety.watchdog_s):
            out += self._failsafe("link silent")
            if self.timer.due("silent_stop", wall, SILENT_STOP_S):
                out += self._stop()
        out += self._setup(wall)
        return out

    def on_relocked(self) -> None:
        """The link now hears the vehicle at a new address (it restarted, or whoever held the
        lock before was not it): forget what the old address said of arming and mode, start
        the engagement afresh (an operator's hold stays) and ask for everything again."""
        self.log.add("event", t=self.clock.now, event="relocked")
        self.clock.expect_new_timeline()
        self.autopilot.forget_state()
        self.handshake.restart()
        self.engagement.restart(self._now)

    def on_camera(self, obs, wall: float) -> list[Outgoing]:
        """A new camera Observation: target and pose as configured; a pose steps the Pilot.

        It is stamped with the vehicle time of its arrival (strictly after the last pose)."""
        self._now = self.engagement.now = wall
        now = self.clock.now
        if now is None:
            self.counters["camera_before_clock"] += 1
            return []
        t = now if self._last_pose_t is None else max(now, self._last_pose_t + 1e-3)
        if self.m.inputs.target == "camera" and obs.target is not None:
            self.picture.target.state, self.picture.target.t = obs.target, t
        if self.m.inputs.pose != "camera":
            return []
        if obs.pose is None:
            self.counters["camera_no_pose"] += 1
            return self._check_stale()
        return self._on_pose((t, obs.pose), None, wall, wall)

    def on_stop(self, wall: float) -> list[Outgoing]:
        """Zero thrust (if the daemon was the one commanding), then hand control back (called
        on SIGINT/SIGTERM and at exit)."""
        self.log.add("event", event="stop")
        out = self._stop() + self._stop()
        out.append(Outgoing(statustext(d.MAV_SEVERITY_NOTICE, "USV companion stopping: thrust zero")))
        return out + self.profile.release()

    # --- origin -----------------------------------------------------------------------------
    def _on_home(self, msg):
        lat, lon = msg.latitude / 1e7, msg.longitude / 1e7
        check_origin(lat, lon)
        if not (math.isfinite(msg.x) and math.isfinite(msg.y)) or max(abs(msg.x), abs(msg.y)) > 1e5:
            raise BadMessage("HOME_POSITION local position out of range")
        if self.picture.origin is None:
            # home sits at (x, y) in the local frame: the origin is that far back
            self._set_origin(Origin(*local_to_global(lat, lon, -msg.x, -msg.y)), "HOME_POSITION")

    def _set_origin(self, origin: Origin, source: str):
        old, old_source = self.picture.origin, self.picture.origin_source
        if source == "GPS_GLOBAL_ORIGIN" and old is not None and old_source in ("mission", "GPS_GLOBAL_ORIGIN"):
            if math.hypot(*global_to_local(old.lat_deg, old.lon_deg, origin.lat_deg, origin.lon_deg)) > ORIGIN_MOVE_M:
                self.counters["origin_refused"] += 1
                raise BadMessage("GPS_GLOBAL_ORIGIN would move the origin (only after a restart)")
            return
        if self.picture.set_origin(origin, source):
            self.pose_in.origin = origin

    # --- poses ------------------------------------------------------------------------------
    def _on_pose(self, got: tuple, msg, rx_time: float, wall: float) -> list[Outgoing]:
        t, pose = got
        verdict = self.gate.check(t, pose, self.clock.now)
        if not verdict.ok:
            self.counters[f"pose_rejected_{verdict.reason}"] += 1
            out = []
            if self.gate.implausible:
                out += self._failsafe("pose implausible") + self._stop()
            return out + self._check_stale()
        self.pose_in.used(t)
        if verdict.reanchored:
            self.log.add("event", t=t, event="pose_reanchored", north=pose.north, east=pose.east)
            self.control.resume()
        lag = wall - rx_time
        self.lag.observe(lag)
        if lag > self.m.safety.max_lag_s:
            self.counters["late_pose"] += 1
            return self._failsafe("lagging") + self._stop()
        self.last_pose_msg = msg
        return self._control(t, pose)

    # --- the control step -----------------------------------------------------------------
    def _control(self, t: float, pose) -> list[Outgoing]:
        self._last_pose_t = t
        eng = self.engagement
        if not eng.commanding:
            if eng.failsafe is not None:
                eng.leave_failsafe(t)
            return self._stop()
        out: list[Outgoing] = []
        if self.control.outside_geofence(pose):
            return self._failsafe("outside geofence") + self._stop()
        if eng.failsafe is not None:
            out += eng.leave_failsafe(t)
            self.control.resume()
        target = self.picture.target.at(t, self.m.inputs.target_max_age_s)
        obstacles = self.picture.obstacles(t)
        res = self.control.step(t, pose, target, obstacles)
        scale = self.control.adapt()
        if scale is not None:
            hz = 1.0 / self.control.interval_s
            self.log.add("event", t=t, event="thrust_scale", scale=scale, control_hz=hz)
            log.info("control at %.0f Hz: thrust limited to %.0f %%", hz, 100 * scale)
            if self.timer.due("thrust_scale_text", self._now, THRUST_SCALE_TEXT_S) or scale in (1.0, MIN_THRUST_SCALE):
                out.append(Outgoing(statustext(d.MAV_SEVERITY_WARNING if scale < 1 else d.MAV_SEVERITY_NOTICE,
                                               f"USV: control {hz:.0f} Hz: thrust {100 * scale:.0f} %")))
        if res.command is None:
            return out + self._stop()
        self.last_cmd, self.last_status = res.command, res.status
        self.steps += 1
        out += self._said()
        out += self._commanded(self.profile.command(res.command, res.status, int(t * 1000)))
        try:                                     # a report must never cost the command above
            out += self.reporter.after_step(t, pose, res.status, res.command, target, obstacles, self.steps)
        except Exception:                        # noqa: BLE001 - logged with its traceback, counted
            self.counters["report_error"] += 1
            log.exception("reporting failed at t=%.3f", t)
        return out

    def _commanded(self, out: list[Outgoing]) -> list[Outgoing]:
        if self.profile.sent_channels:
            self.engagement.sent_overrides(self._now, self.profile.sent_channels)
        return out

    def _stop(self) -> list[Outgoing]:
        """Zero thrust, if the daemon is the one commanding (never while the operator holds)."""
        if not self.engagement.commanding:
            return []
        return self._commanded(self.profile.stop(self._t_ms()))

    def _failsafe(self, why: str) -> list[Outgoing]:
        if not self.engagement.commanding:
            return []
        return self.engagement.enter_failsafe(why, self.clock.now)

    def _said(self) -> list[Outgoing]:
        return [Outgoing(statustext(d.MAV_SEVERITY_INFO, s)) for s in self.control.announcements()]

    def _apply(self, up: Update) -> list[Outgoing]:
        out = list(up.out)
        if up.release:
            if self.control.program and self.control.pilot.started:
                self.control.resume("takeover")  # the operator took over: the program ends
                out += self._said()
            out += self.profile.stop(self._t_ms()) + self.profile.release()
        if up.engaged:
            if not self.control.program:         # (a program ended by the takeover stays ended)
                self.control.resume()
            self._last_pose_t = None
        return out

    def _check_stale(self) -> list[Outgoing]:
        now, last = self.clock.now, self._last_pose_t
        if now is None or last is None or now - last <= self.m.safety.pose_stale_s:
            return []
        why = "pose implausible" if self.gate.implausible else "pose stale"
        return self._failsafe(why) + self._stop()

    def _on_autopilot_restart(self):
        """The vehicle's clock jumped back: it rebooted (or a new simulator started). Start
        the estimate, pose ordering and obstacle tracks afresh and redo the handshake."""
        log.warning("autopilot clock went back to %.3f s: restarting", self.clock.now)
        self.log.add("event", t=self.clock.now, event="autopilot_restart")
        self.control.resume()
        self.pose_in.last_t = None
        self.gate.reset()
        self._last_pose_t = None
        self.picture.restart()
        self.handshake.restart()
        self.engagement.restart(self._now)
        self.reporter.restart()
        self.timer.reset()
        if self.picture.origin_source == "GPS_GLOBAL_ORIGIN":
            self.picture.origin_source = "GPS_GLOBAL_ORIGIN before a restart"   # may move now

    # --- autopilot handshake --------------------------------------------------------------
    def _on_heartbeat(self, msg, changes, wall: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        mode = self.autopilot.mode
        if changes.mode_changed:
            self.log.add("event", t=self.clock.now, event="mode", mode=None if mode is None else mode_name(mode))
            needs = self.profile.modes
            if mode is not None and mode_name(mode) not in needs:
                out.append(Outgoing(statustext(d.MAV_SEVERITY_WARNING,
                                               f"USV: vehicle in {mode_name(mode)}; {self.profile.name} needs {'/'.join(needs)}")))
        out += self._apply(self.engagement.on_heartbeat(self.autopilot, changes, self.clock.now))
        if changes.found:
            log.info("autopilot %d/%d found", msg.get_srcSystem(), msg.get_srcComponent())
            out += self._setup(wall)
        return out

    def _setup(self, wall: float) -> list[Outgoing]:
        """Stream requests, home, parameters, and the mode and arming the mission asks for at
        start, retried until they take; none while the vehicle reports INITIALISING (Rover
        sets its RC dead zones' defaults late in its start: read before, RC1_DZ and RC3_DZ said
        0 and the daemon's overrides fell inside the 30 µs Rover then used)."""
        mode = self.autopilot.mode
        if mode is not None and mode_name(mode) == "INITIALISING":
            return []
        out = self.handshake.tick(wall)
        fallback = self.handshake.take_fallback()
        if fallback is not None:                 # the autopilot did not answer for some: the mission's values
            out += self._calibrate(fallback)
        return out + self.engagement.tick(wall, self.autopilot, self.handshake.params_pending,
                                          pose_ready=self.pose_in.last_t is not None)

    def _on_param(self, msg) -> list[Outgoing]:
        name = param_name(msg.param_id)
        value = msg.param_value
        out: list[Outgoing] = []
        try:
            check_param(name, value)
        except BadMessage as exc:
            if not math.isfinite(value) or name not in self.handshake.read_names:
                raise
            # the autopilot says something that cannot be: fly on the mission's own value
            self.counters["param_out_of_range"] += 1
            value = self.profile.configured_parameters()[self.handshake.read_names[name]]
            if name not in self._warned_params:
                self._warned_params.add(name)
                log.warning("%s; using the mission's %g", exc, value)
                self.log.add("event", event="param_out_of_range", name=name, value=msg.param_value, used=value)
                out.append(Outgoing(statustext(d.MAV_SEVERITY_WARNING, f"USV: {name} out of range; using {value:g}")))
        values = self.handshake.on_param_value(name, value)
        if values is not None:
            out += self._calibrate(values)
        return out

    def _calibrate(self, values) -> list[Outgoing]:
        out = []
        for warning in self.profile.calibrate(values):
            self.log.add("event", event="skid_params", warning=warning)
            out.append(Outgoing(statustext(d.MAV_SEVERITY_WARNING, f"USV: {warning}")))
        self.log.add("event", event="skid_params", values=dict(values))
        return out

    # --- helpers --------------------------------------------------------------------------
    def _t_ms(self) -> int:
        return int((self.clock.now or 0.0) * 1000)
