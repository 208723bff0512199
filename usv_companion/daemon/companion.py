"""The companion's protocol state machine, free of sockets and clocks.

    companion = Companion(mission)
    out = companion.on_message(msg, wall_s)      # every decoded message from the link
    out += companion.on_tick(wall_s)             # often (>= 20 Hz): heartbeats, watchdog, setup
    out = companion.on_stop(wall_s)              # SIGINT/SIGTERM: zero thrust, release

Each call returns `Outgoing` messages for the runner to send. `Companion` routes messages to
parts with one job each (all sans I/O, each unit-tested on its own):

- `autopilot.AutopilotState`: the autopilot's heartbeat, arming, mode, clock and restarts;
- `handshake.Handshake`: stream requests, the origin, the autopilot's parameters;
- `engagement.Engagement`: failsafes, mode and arming;
- `inputs.PoseInput` / `picture.Picture`: the pose; the origin, target and obstacles;
- `control.ControlStep`: the Pilot, once per new pose on vehicle time, inside the geofence;
- `reporting.Reporter`: STATUSTEXT, NAMED_VALUE_FLOAT and the decision log;
- `outputs.Profile`: the command as the messages the autopilot acts on.

Failsafes (docs/daemon.md): a stale pose (vehicle time) or a silent link (wall time) stops the
propellers and says so in a STATUSTEXT; a pose outside the geofence holds; a message whose
fields cannot be used (`BadMessage`) is dropped and counted; nothing non-finite is ever
commanded. Any other exception is a bug and propagates.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from typing import Optional

from ..core.types import Status, ThrustCommand
from ..mavlink import dialect as d
from ..mavlink.messages import BadMessage, local_to_global, param_name, statustext
from ..mavlink.modes import mode_name
from .autopilot import AutopilotState
from .control import ControlStep
from .engagement import Engagement
from .handshake import Handshake
from .inputs import BadInput, PoseInput, pose_message_ids
from .mission import Mission, Origin
from .outputs import Outgoing, make_profile
from .picture import Picture
from .records import DecisionLog, Periodic
from .reporting import Reporter

log = logging.getLogger(__name__)

HEARTBEAT_S = 1.0
SILENT_STOP_S = 0.1            # while the link is silent, zero thrust this often


class Companion:
    def __init__(self, mission: Mission, camera=None):
        self.m = mission
        link, safety = mission.link, mission.safety
        self.counters: Counter = Counter()
        self.log = DecisionLog(mission.logs.decisions)
        self.profile = make_profile(mission.output, mission.pilot.vessel, link.target_system, link.target_component)
        self.autopilot = AutopilotState(link.target_system, link.target_component)
        self.pose_in = PoseInput(mission.inputs.pose)
        self.picture = Picture(mission, self.log, camera)
        self.camera = camera
        self.handshake = Handshake(link.target_system, link.target_component,
                                   pose_message_ids(mission.inputs.pose), link.stream_rate_hz,
                                   dict(mission.autopilot_params), self.profile.autopilot_parameters(),
                                   self.log, lambda: self.picture.origin is not None)
        self.engagement = Engagement(safety.mode, safety.arm, link.target_system, link.target_component,
                                     self.log, self.counters)
        self.control = ControlStep(mission, self.counters)
        self.reporter = Reporter(self.log, safety.catch_radius_m, mission.pilot.planner.inflation_m,
                                 mission.logs.step_every, mission.logs.named_values_hz)
        self.timer = Periodic()
        self.last_status: Optional[Status] = None
        self.last_cmd: ThrustCommand = ThrustCommand.zero()
        self.last_pose_msg = None
        self._last_pose_t: Optional[float] = None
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

    def obstacles(self, t: float):
        return self.picture.obstacles(t)

    # --- public ---------------------------------------------------------------------------
    def on_message(self, msg, wall: float) -> list[Outgoing]:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.counters["bad_data"] += 1
            return []
        try:
            return self._route(msg, kind, wall)
        except BadMessage as exc:
            self.counters[f"dropped_{kind}"] += 1
            log.debug("dropped %s: %s", kind, exc)
        return []

    def _route(self, msg, kind: str, wall: float) -> list[Outgoing]:
        from_autopilot = self.autopilot.is_autopilot(msg)
        if from_autopilot:                       # the watchdog listens to the autopilot only
            changes = self.autopilot.observe(msg, wall)
            if changes.restarted:
                self._on_autopilot_restart()
            if kind == "HEARTBEAT":
                return self._on_heartbeat(msg, changes, wall)
            if kind == "PARAM_VALUE":
                self._on_param(msg)
                return []
            if kind == "HOME_POSITION" and self.picture.origin is None:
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
        st = self.last_status
        self.picture.feed(msg, self.clock.now, None if st is None else tuple(st.estimate[:3]))
        if not from_autopilot:
            return []
        if kind in self.pose_in.wanted:
            self.handshake.on_stream(msg.get_msgId())
        got = self.pose_in.feed(msg)
        if got is not None:
            self.last_pose_msg = msg
            return self._control(*got)
        return self._check_stale()

    def on_tick(self, wall: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        if self.timer.due("heartbeat", wall, HEARTBEAT_S):
            out.append(Outgoing(d.MAVLink_heartbeat_message(d.MAV_TYPE_ONBOARD_CONTROLLER, d.MAV_AUTOPILOT_INVALID,
                                                            0, 0, d.MAV_STATE_ACTIVE, 3)))
        if not self.autopilot.found:
            return out
        if self.autopilot.silent(wall, self.m.safety.watchdog_s):
            out += self.engagement.enter_failsafe("link silent", self.clock.now)
            if self.timer.due("silent_stop", wall, SILENT_STOP_S):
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
            self.picture.target.state, self.picture.target.t = obs.target, t
        if self.m.inputs.pose != "camera":
            return []
        if obs.pose is None:
            self.counters["camera_no_pose"] += 1
            return self._check_stale()
        return self._control(t, obs.pose)

    def on_stop(self, wall: float) -> list[Outgoing]:
        """Zero thrust, then hand control back (called on SIGINT/SIGTERM and at exit)."""
        self.log.add("event", event="stop")
        out = self.profile.stop(self._t_ms()) + self.profile.stop(self._t_ms())
        out.append(Outgoing(statustext(d.MAV_SEVERITY_NOTICE, "USV companion stopping: thrust zero")))
        return out + self.profile.release()

    # --- inputs ---------------------------------------------------------------------------
    def _set_origin(self, origin: Origin, source: str):
        if self.picture.set_origin(origin, source):
            self.pose_in.origin = origin

    # --- the control step -----------------------------------------------------------------
    def _control(self, t: float, pose) -> list[Outgoing]:
        out: list[Outgoing] = []
        if self.engagement.failsafe is not None:
            out += self.engagement.leave_failsafe(t)
            self.control.resume()
        self._last_pose_t = t
        if self.control.outside_geofence(pose):
            out += self.engagement.enter_failsafe("outside geofence", self.clock.now)
            return out + self.profile.stop(self._t_ms())
        target = self.picture.target.at(t)
        obstacles = self.picture.obstacles(t)
        res = self.control.step(t, pose, target, obstacles)
        if res.command is None:
            return out + self.profile.stop(self._t_ms())
        self.last_cmd, self.last_status = res.command, res.status
        self.steps += 1
        out += self.profile.command(res.command, res.status, int(t * 1000))
        try:                                     # a report must never cost the command above
            out += self.reporter.after_step(t, pose, res.status, res.command, target, obstacles, self.steps)
        except Exception:                        # noqa: BLE001 - logged with its traceback, counted
            self.counters["report_error"] += 1
            log.exception("reporting failed at t=%.3f", t)
        return out

    def _check_stale(self) -> list[Outgoing]:
        now, last = self.clock.now, self._last_pose_t
        if now is None or last is None or now - last <= self.m.safety.pose_stale_s:
            return []
        out = self.engagement.enter_failsafe("pose stale", self.clock.now)
        return out + self.profile.stop(self._t_ms())

    def _on_autopilot_restart(self):
        """The vehicle's clock jumped back: it rebooted (or a new simulator started). Start
        the estimate, pose ordering and obstacle tracks afresh and redo the handshake."""
        log.warning("autopilot clock went back to %.3f s: restarting", self.clock.now)
        self.log.add("event", t=self.clock.now, event="autopilot_restart")
        self.control.resume()
        self.pose_in.last_t = None
        self._last_pose_t = None
        self.picture.restart()
        self.handshake.restart()
        self.engagement.restart()
        self.timer.reset()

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
        if changes.found:
            log.info("autopilot %d/%d found", msg.get_srcSystem(), msg.get_srcComponent())
            out += self._setup(wall)
        return out

    def _setup(self, wall: float) -> list[Outgoing]:
        """Stream requests, home, parameters, mode and arming, retried until they take."""
        out = self.handshake.tick(wall)
        return out + self.engagement.tick(wall, self.autopilot, self.handshake.params_pending)

    def _on_param(self, msg):
        name = param_name(msg.param_id)
        if not math.isfinite(msg.param_value):
            raise BadInput(f"param {name} is not finite")
        values = self.handshake.on_param_value(name, msg.param_value)
        if values is not None:
            for warning in self.profile.calibrate(values):
                self.log.add("event", event="skid_params", warning=warning)
            self.log.add("event", event="skid_params", values=dict(values))

    # --- helpers --------------------------------------------------------------------------
    def _t_ms(self) -> int:
        return int((self.clock.now or 0.0) * 1000)
