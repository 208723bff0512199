"""The vehicle on the wire: an ArduPilot-Rover-like protocol state machine, sans I/O.

`handle(msg, now_us, link)` takes one received message and returns what to send back on that
link: message objects, or message ids for the runner to build from the current snapshot
(REQUEST_MESSAGE). `actuate(now_us, dt, state)` turns the accepted inputs (RC overrides, exact
thrust, GUIDED targets, the mission) into propeller force demands once per control period.
Every bad input is counted in `counters` and otherwise ignored.
"""

from __future__ import annotations

import logging
import math
import struct
from collections import Counter
from typing import Optional

from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm
from usv_companion.mavlink.modes import RoverMode, mode_name

from . import guided
from .mission import MissionStore
from .mixer import RoverMixer, esc_command
from .params import ParamError, ParamTable

log = logging.getLogger(__name__)

SYSID, COMPID = 1, 1
SUPPORTED_MODES = (RoverMode.MANUAL, RoverMode.HOLD, RoverMode.AUTO, RoverMode.GUIDED)
THRUSTER_COMMANDS = ("RC_CHANNELS_OVERRIDE", "USV_EXACT_THRUST", "SET_POSITION_TARGET_LOCAL_NED")
GUIDED_TIMEOUT_US = 3_000_000
FORCE_ARM_MAGIC = 21196

# MAVFTP (FILE_TRANSFER_PROTOCOL payload): opcodes and NAK error codes
FTP_NAK = 129
FTP_ERR_FILE_NOT_FOUND = 10
FTP_ERR_UNKNOWN_COMMAND = 7


class Vehicle:
    def __init__(self, params: ParamTable, vessel, home_lat: float, home_lon: float):
        self.params = params
        self.vessel = vessel
        self.home = (home_lat, home_lon)
        self.armed = False
        self.mode = RoverMode(int(params["INITIAL_MODE"])) if int(params["INITIAL_MODE"]) in \
            [int(m) for m in SUPPORTED_MODES] else RoverMode.MANUAL
        self.mixer = RoverMixer(params.__getitem__, lambda: params.version)
        self.missions = MissionStore()
        self.overrides: dict[int, tuple[int, int]] = {}     # channel -> (pwm, t_us)
        self.exact: Optional[tuple[float, float, int]] = None
        self.guided_target: Optional[guided.Target] = None
        self.servo_pwm = [0] * 8
        self.counters: Counter = Counter()
        self.drop_rate = 0.0
        self.statustext: list[tuple[int, str]] = []
        d_ = vessel.model
        f = vessel.max_forward_n
        self.v_max = (2.0 * f / d_.d1) ** (1.0 / d_.alpha1) if f > 0 else 1.0

    # --- helpers ------------------------------------------------------------------------
    def bad(self, kind: str, detail: str = ""):
        self.counters[kind] += 1
        if self.counters[kind] <= 5 or self.counters[kind] % 1000 == 0:
            log.warning("ignored input (%s #%d)%s", kind, self.counters[kind], f": {detail}" if detail else "")

    def text(self, severity: int, s: str) -> d.MAVLink_statustext_message:
        return d.MAVLink_statustext_message(severity, s[:50].encode(), 0, 0)

    def _override_time_us(self) -> Optional[int]:
        t = self.params["RC_OVERRIDE_TIME"]
        if t < 0:
            return None             # never times out
        return int(t * 1e6)

    def rc(self, channel: int, now_us: int) -> Optional[int]:
        """The RC input of a channel (an override still in force), or None."""
        ov = self.overrides.get(channel)
        if ov is None:
            return None
        limit = self._override_time_us()
        if limit == 0:
            return None
        if limit is not None and now_us - ov[1] > limit:
            del self.overrides[channel]
            return None
        return ov[0]

    def rc_active(self, now_us: int) -> bool:
        return any(self.rc(ch, now_us) is not None for ch in list(self.overrides))

    def _for_us(self, msg) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, SYSID) and tc in (0, COMPID)

    # --- receive ------------------------------------------------------------------------
    def handle(self, msg, now_us: int, link) -> list:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            reason = str(getattr(msg, "reason", ""))
            self.bad("bad_signature" if "signature" in reason else "malformed", reason)
            return []
        if mtype.startswith("UNKNOWN_"):
            self.bad("unknown_message", mtype)
            return []
        fn = getattr(self, "_on_" + mtype.lower(), None)
        if fn is None:
            self.counters["ignored_messages"] += 1
            return []
        if not self._for_us(msg):
            self.counters["not_for_us"] += 1
            return []
        try:
            return fn(msg, now_us, link) or []
        except (ValueError, OverflowError, TypeError, struct.error) as exc:
            self.bad("invalid_field", f"{mtype}: {exc}")
            return []

    def _peer(self, msg) -> tuple[int, int]:
        return msg.get_srcSystem(), msg.get_srcComponent()

    @staticmethod
    def _finite(*vals):
        for v in vals:
            if not math.isfinite(v):
                raise ValueError("non-finite field")

    def _on_heartbeat(self, msg, now_us, link):
        return []

    def _on_system_time(self, msg, now_us, link):
        return []

    # parameters
    def _param_value(self, p) -> d.MAVLink_param_value_message:
        return d.MAVLink_param_value_message(p.name.encode(), p.value, p.ptype, len(self.params),
                                             self.params.index(p.name))

    def _on_param_request_list(self, msg, now_us, link):
        return [self._param_value(self.params.at(i)) for i in range(len(self.params))]

    def _param_name(self, raw) -> str:
        name = raw.decode("ascii", "replace") if isinstance(raw, bytes) else str(raw)
        return name.split("\0", 1)[0]

    def _on_param_request_read(self, msg, now_us, link):
        if msg.param_index >= 0:
            if msg.param_index >= len(self.params):
                self.bad("invalid_field", f"param index {msg.param_index}")
                return []
            return [self._param_value(self.params.at(msg.param_index))]
        name = self._param_name(msg.param_id)
        if name not in self.params:
            self.counters["unknown_param"] += 1
            return []
        return [self._param_value(self.params.get(name))]

    def _on_param_set(self, msg, now_us, link):
        name = self._param_name(msg.param_id)
        if name not in self.params:
            self.counters["unknown_param"] += 1
            log.info("PARAM_SET of unknown parameter %r", name)
            return []
        try:
            p = self.params.set(name, msg.param_value)
            log.info("param %s = %g", name, p.value)
        except ParamError as exc:
            self.bad("param_refused", str(exc))
            p = self.params.get(name)
        return [("all", self._param_value(p))]

    # modes and arming
    def set_mode(self, number: int) -> int:
        """MAV_RESULT of a mode change request."""
        if number not in [int(m) for m in SUPPORTED_MODES]:
            return d.MAV_RESULT_FAILED
        new = RoverMode(number)
        if new == RoverMode.AUTO and not self.missions.waypoints():
            self.statustext.append((d.MAV_SEVERITY_WARNING, "No Mission. Can't set AUTO."))
            return d.MAV_RESULT_FAILED
        if new != self.mode:
            log.info("mode %s -> %s", self.mode.name, new.name)
        self.mode = new
        self.guided_target = None
        if new == RoverMode.AUTO:
            self.missions.current = 1                        # item 0 is home
        return d.MAV_RESULT_ACCEPTED

    def arm(self, arm: bool) -> int:
        if not arm:
            if self.armed:
                log.info("disarmed")
                self.statustext.append((d.MAV_SEVERITY_INFO, "Disarming motors"))
            self.armed = False
            return d.MAV_RESULT_ACCEPTED
        fns = [int(self.params[f"SERVO{n}_FUNCTION"]) for n in range(1, 9)]
        if (73 in fns) != (74 in fns):
            self.statustext.append((d.MAV_SEVERITY_CRITICAL, "PreArm: check skid steering config"))
            return d.MAV_RESULT_FAILED
        if not self.armed:
            log.info("armed")
            self.statustext.append((d.MAV_SEVERITY_INFO, "Arming motors"))
        self.armed = True
        return d.MAV_RESULT_ACCEPTED

    def _on_set_mode(self, msg, now_us, link):
        if not msg.base_mode & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result = d.MAV_RESULT_UNSUPPORTED
        else:
            result = self.set_mode(msg.custom_mode)
        peer = self._peer(msg)
        return [d.MAVLink_command_ack_message(d.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, peer[0], peer[1])]

    # commands
    def _on_command_long(self, msg, now_us, link):
        return self._command(msg, msg.command, [msg.param1, msg.param2, msg.param3, msg.param4,
                                                msg.param5, msg.param6, msg.param7], now_us, link)

    def _on_command_int(self, msg, now_us, link):
        return self._command(msg, msg.command, [msg.param1, msg.param2, msg.param3, msg.param4,
                                                float(msg.x), float(msg.y), msg.z], now_us, link)

    def _command(self, msg, cmd: int, p: list, now_us: int, link) -> list:
        peer = self._peer(msg)
        extra: list = []
        result = d.MAV_RESULT_UNSUPPORTED
        try:
            result, extra = self._run_command(cmd, p, now_us, link)
        except (ValueError, OverflowError) as exc:
            self.bad("invalid_field", f"command {cmd}: {exc}")
            result = d.MAV_RESULT_DENIED
        if result == d.MAV_RESULT_UNSUPPORTED:
            self.counters["unsupported_command"] += 1
            log.info("unsupported command %d", cmd)
        ack = d.MAVLink_command_ack_message(cmd, result, 0, 0, peer[0], peer[1])
        return [ack] + extra

    def _run_command(self, cmd: int, p: list, now_us: int, link) -> tuple[int, list]:
        if cmd == d.MAV_CMD_COMPONENT_ARM_DISARM:
            self._finite(p[0], p[1])
            if p[0] not in (0.0, 1.0):
                raise ValueError(f"arm param1 {p[0]}")
            return self.arm(p[0] == 1.0), []
        if cmd == d.MAV_CMD_DO_SET_MODE:
            self._finite(p[0], p[1])
            if not int(p[0]) & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return d.MAV_RESULT_UNSUPPORTED, []
            return self.set_mode(int(p[1])), []
        if cmd == d.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._finite(p[0], p[1])
            ok = link.schedule.set_interval(int(p[0]), int(p[1]), now_us)
            return (d.MAV_RESULT_ACCEPTED if ok else d.MAV_RESULT_DENIED), []
        if cmd == d.MAV_CMD_GET_MESSAGE_INTERVAL:
            self._finite(p[0])
            mid = int(p[0])
            iv = link.schedule.interval_us.get(mid, 0)
            return d.MAV_RESULT_ACCEPTED, [d.MAVLink_message_interval_message(mid, iv)]
        if cmd == d.MAV_CMD_REQUEST_MESSAGE:
            self._finite(p[0])
            mid = int(p[0])
            if not link.schedule.streamable(mid):
                return d.MAV_RESULT_DENIED, []
            return d.MAV_RESULT_ACCEPTED, [mid]
        if cmd == d.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return d.MAV_RESULT_ACCEPTED, [d.MAVLINK_MSG_ID_AUTOPILOT_VERSION]
        if cmd == d.MAV_CMD_GET_HOME_POSITION:
            return d.MAV_RESULT_ACCEPTED, [d.MAVLINK_MSG_ID_HOME_POSITION]
        if cmd == d.MAV_CMD_MISSION_START:
            return self.set_mode(int(RoverMode.AUTO)), []
        return d.MAV_RESULT_UNSUPPORTED, []

    def _on_request_data_stream(self, msg, now_us, link):
        hz = msg.req_message_rate if msg.start_stop else 0
        link.schedule.set_group(msg.req_stream_id, float(hz), now_us)
        return []

    # time sync and FTP
    def _on_timesync(self, msg, now_us, link):
        if msg.tc1 != 0:
            return []
        return [d.MAVLink_timesync_message(now_us * 1000, msg.ts1)]

    def _on_file_transfer_protocol(self, msg, now_us, link):
        if msg.target_system not in (0, SYSID):
            return []
        req = bytes(msg.payload)
        seq = struct.unpack_from("<H", req, 0)[0]
        session, opcode = req[2], req[3]
        err = FTP_ERR_FILE_NOT_FOUND if opcode in (4, 5, 6, 11, 14) else FTP_ERR_UNKNOWN_COMMAND
        out = bytearray(251)
        struct.pack_into("<HBBBBBBI", out, 0, (seq + 1) & 0xFFFF, session, FTP_NAK, 1, opcode, 0, 0, 0)
        out[12] = err
        peer = self._peer(msg)
        return [d.MAVLink_file_transfer_protocol_message(0, peer[0], peer[1], list(out))]

    # missions
    def _on_mission_request_list(self, msg, now_us, link):
        return self.missions.request_list(self._peer(msg), msg.mission_type)

    def _on_mission_request_int(self, msg, now_us, link):
        return self.missions.request_item(self._peer(msg), msg.seq, msg.mission_type)

    def _on_mission_request(self, msg, now_us, link):
        return self.missions.request_item(self._peer(msg), msg.seq, msg.mission_type)

    def _on_mission_count(self, msg, now_us, link):
        return self.missions.start_upload(self._peer(msg), msg.count, msg.mission_type)

    def _on_mission_item_int(self, msg, now_us, link):
        self._finite(msg.z)
        return self.missions.item(self._peer(msg), msg, is_int=True)

    def _on_mission_item(self, msg, now_us, link):
        self._finite(msg.x, msg.y, msg.z)
        return self.missions.item(self._peer(msg), msg, is_int=False)

    def _on_mission_clear_all(self, msg, now_us, link):
        return self.missions.clear(self._peer(msg), msg.mission_type)

    def _on_mission_ack(self, msg, now_us, link):
        return []

    def _on_mission_set_current(self, msg, now_us, link):
        if 0 <= msg.seq < len(self.missions.items(0)):
            self.missions.current = msg.seq
        return [d.MAVLINK_MSG_ID_MISSION_CURRENT]

    # thruster inputs
    def _on_rc_channels_override(self, msg, now_us, link):
        if msg.get_srcSystem() != int(self.params["SYSID_MYGCS"]):
            self.counters["rc_override_wrong_sysid"] += 1
            return []
        values = [getattr(msg, f"chan{i}_raw") for i in range(1, 19)]
        for i, v in enumerate(values, start=1):
            if i <= 8:
                if v == 0xFFFF:
                    continue                     # ignore this field
                if v == 0:
                    self.overrides.pop(i, None)  # release back to the radio
                    continue
            else:
                if v in (0, 0xFFFF):
                    continue
                if v == 0xFFFE:
                    self.overrides.pop(i, None)
                    continue
            if not 800 <= v <= 2200:
                self.bad("invalid_field", f"RC override ch{i} = {v}")
                continue
            self.overrides[i] = (v, now_us)
        return []

    def _on_usv_exact_thrust(self, msg, now_us, link):
        port, stbd = mm.thrust_from_message(msg)
        if self.mode not in (RoverMode.MANUAL, RoverMode.GUIDED):
            self.counters["exact_thrust_wrong_mode"] += 1
            return []
        self.exact = (port, stbd, now_us)
        return []

    def _on_set_position_target_local_ned(self, msg, now_us, link):
        if self.mode != RoverMode.GUIDED:
            self.counters["position_target_wrong_mode"] += 1
            return []
        m = msg.type_mask
        use_pos = not m & 0b111
        use_vel = not m & 0b111000
        t = guided.Target(t_us=now_us)
        frame = msg.coordinate_frame
        if frame not in (d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_BODY_NED, d.MAV_FRAME_LOCAL_OFFSET_NED,
                         d.MAV_FRAME_BODY_OFFSET_NED):
            raise ValueError(f"unsupported frame {frame}")
        body = frame in (d.MAV_FRAME_BODY_NED, d.MAV_FRAME_BODY_OFFSET_NED)
        if use_vel:
            self._finite(msg.vx, msg.vy)
            if math.hypot(msg.vx, msg.vy) > 50.0:
                raise ValueError("velocity beyond 50 m/s")
            t.vn, t.ve, t.body = msg.vx, msg.vy, body
        elif use_pos:
            self._finite(msg.x, msg.y)
            t.north, t.east, t.offset = msg.x, msg.y, frame != d.MAV_FRAME_LOCAL_NED
        else:
            t.vn, t.ve = 0.0, 0.0
        if not m & d.POSITION_TARGET_TYPEMASK_YAW_IGNORE:
            self._finite(msg.yaw)
            t.yaw = msg.yaw
        elif not m & d.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE:
            self._finite(msg.yaw_rate)
            t.yaw_rate = msg.yaw_rate
        self.guided_target = t
        return []

    # --- outputs ------------------------------------------------------------------------
    def actuate(self, now_us: int, dt: float, state: tuple) -> tuple[float, float]:
        """Propeller force demands (port, starboard N) for the next control period.

        `state` is (north, east, yaw, vn, ve, yaw_rate) of the vessel.
        """
        rc = lambda ch: self.rc(ch, now_us)  # noqa: E731
        curve = self.vessel.thrusters
        port_servo = int(self.params["SIM_PORT_SERVO"]) - 1
        stbd_servo = int(self.params["SIM_STBD_SERVO"]) - 1
        exact = self.exact
        limit = self._override_time_us()
        if exact is not None and (limit == 0 or (limit is not None and now_us - exact[2] > limit)):
            exact = self.exact = None
        if not self.armed or self.mode == RoverMode.HOLD:
            self.mixer.output(self.armed, 0.0, 0.0, dt)
        elif exact is not None and self.mode in (RoverMode.MANUAL, RoverMode.GUIDED):
            self.mixer.output(True, 0.0, 0.0, dt)
            self.mixer.throttle_prev = 0.0
        elif self.mode == RoverMode.MANUAL:
            st, th = self.mixer.pilot(rc, dt)
            self.mixer.output(True, st, th, dt)
        else:
            st, th = self._auto_steer(now_us, state)
            self.mixer.output(True, st, th, dt)
        pwm = self.mixer.servo_outputs(self.armed, rc)
        if exact is not None and self.armed and self.mode in (RoverMode.MANUAL, RoverMode.GUIDED):
            port_n = max(-curve.max_reverse_n, min(curve.max_forward_n, exact[0]))
            stbd_n = max(-curve.max_reverse_n, min(curve.max_forward_n, exact[1]))
            pwm[port_servo] = int(round(1500 + 500 * curve.command(port_n)))
            pwm[stbd_servo] = int(round(1500 + 500 * curve.command(stbd_n)))
            self.servo_pwm = pwm
            return port_n, stbd_n
        self.servo_pwm = pwm
        return curve.force(esc_command(pwm[port_servo])), curve.force(esc_command(pwm[stbd_servo]))

    def _auto_steer(self, now_us: int, state: tuple) -> tuple[float, float]:
        north, east, yaw, vn, ve, r = state
        p = self.params
        cruise, radius = p["CRUISE_SPEED"], p["WP_RADIUS"]
        if self.mode == RoverMode.GUIDED:
            t = self.guided_target
            if t is None or now_us - t.t_us > GUIDED_TIMEOUT_US:
                return 0.0, 0.0
            tgt = guided.Target(t.vn, t.ve, yaw=t.yaw, yaw_rate=t.yaw_rate, t_us=t.t_us)
            if t.vn is not None and t.body:
                c, s = math.cos(yaw), math.sin(yaw)
                tgt.vn, tgt.ve = t.vn * c - t.ve * s, t.vn * s + t.ve * c
            elif t.vn is None and t.north is not None:
                if t.offset:                                 # fix the point on first use
                    t.north, t.east, t.offset = north + t.north, east + t.east, False
                tgt.vn, tgt.ve, _ = guided.velocity_to_point(north, east, t.north, t.east, cruise, radius)
        else:                                                # AUTO: fly the waypoints
            items = self.missions.items(0)
            while self.missions.current < len(items) and \
                    items[self.missions.current]["command"] != d.MAV_CMD_NAV_WAYPOINT:
                self.missions.current += 1                   # only NAV_WAYPOINT is flown
            i = self.missions.current
            if i >= len(items):
                self.statustext.append((d.MAV_SEVERITY_INFO, "Mission complete"))
                self.set_mode(int(RoverMode.HOLD))
                return 0.0, 0.0
            wp = items[i]
            if wp["frame"] in (d.MAV_FRAME_LOCAL_NED,):
                tn, te = wp["x"] / 1e4, wp["y"] / 1e4
            else:
                tn, te = mm.global_to_local(self.home[0], self.home[1], wp["x"] / 1e7, wp["y"] / 1e7)
            tvn, tve, arrived = guided.velocity_to_point(north, east, tn, te, cruise, radius)
            if arrived:
                self.missions.current += 1
                self.statustext.append((d.MAV_SEVERITY_INFO, f"Reached waypoint #{i}"))
            tgt = guided.Target(tvn, tve)
        return guided.steer_throttle(tgt, yaw, vn, ve, r, self.v_max, p["ATC_STR_RAT_P"], p["ATC_SPEED_P"])

    def take_statustext(self) -> list:
        out = [self.text(sev, s) for sev, s in self.statustext]
        self.statustext.clear()
        return out

    def describe(self) -> str:
        return f"{mode_name(int(self.mode))} {'ARMED' if self.armed else 'disarmed'}"
