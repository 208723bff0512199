"""The vehicle on the wire: an ArduPilot-Rover-like protocol state machine, sans I/O.

`handle(msg, now_us, link)` takes one received message and returns what to send back on that
link: message objects, or message ids for the runner to build from the current snapshot
(REQUEST_MESSAGE), or ("all", message) for every link. `observe(state)` tells it where the boat
is (home follows the boat while disarmed, as Rover's); `actuate(now_us, dt, state)` turns the
accepted inputs (RC overrides and MANUAL_CONTROL, exact thrust, GUIDED targets, the mission) into
propeller force demands once per control period, through the mode (`sitl/navigation.py`).
`take_broadcast()` gives what goes to every link (STATUSTEXT, MISSION_ITEM_REACHED, ids of
messages to build: MISSION_CURRENT, HEARTBEAT). Every bad input is counted in `counters` and
otherwise ignored.
"""

from __future__ import annotations

import logging
import math
import struct
from collections import Counter, deque
from typing import Optional

from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm
from usv_companion.mavlink.modes import RoverMode

from . import targets
from .arming import FORCE_ARM_VALUES, ArmingChecks
from .mission import RUNNING, MissionStore
from .mixer import RoverMixer, esc_command, esc_pwm
from .navigation import Navigator, State
from .params import ParamError, ParamTable

log = logging.getLogger(__name__)

SYSID, COMPID = 1, 1
SUPPORTED_MODES = (RoverMode.MANUAL, RoverMode.ACRO, RoverMode.STEERING, RoverMode.HOLD, RoverMode.LOITER,
                   RoverMode.AUTO, RoverMode.RTL, RoverMode.SMART_RTL, RoverMode.GUIDED)
NOT_ARMABLE = (RoverMode.RTL, RoverMode.SMART_RTL)
#: messages that advance a lockstep SITL by one control period (a companion's control stream)
THRUSTER_COMMANDS = ("RC_CHANNELS_OVERRIDE", "USV_EXACT_THRUST", "SET_POSITION_TARGET_LOCAL_NED",
                     "SET_POSITION_TARGET_GLOBAL_INT")
HOME_MIN_CHANGE_M = 0.5        # Rover's DISTANCE_HOME_MINCHANGE: home follows the boat while disarmed
MANUAL_AXIS_INVALID = 0x7FFF   # MANUAL_CONTROL: INT16_MAX marks an unused axis

#: the commands the vehicle carries out (COMMAND_LONG or COMMAND_INT) -> `Vehicle._cmd_<name>`;
#: every other command is answered MAV_RESULT_UNSUPPORTED
COMMANDS = {
    d.MAV_CMD_COMPONENT_ARM_DISARM: "arm",
    d.MAV_CMD_DO_SET_MODE: "set_mode",
    d.MAV_CMD_SET_MESSAGE_INTERVAL: "set_message_interval",
    d.MAV_CMD_GET_MESSAGE_INTERVAL: "get_message_interval",
    d.MAV_CMD_REQUEST_MESSAGE: "request_message",
    d.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: "capabilities",
    d.MAV_CMD_GET_HOME_POSITION: "home",
    d.MAV_CMD_MISSION_START: "mission_start",
    d.MAV_CMD_NAV_RETURN_TO_LAUNCH: "rtl",
    d.MAV_CMD_DO_REPOSITION: "reposition",
    d.MAV_CMD_DO_CHANGE_SPEED: "change_speed",
    d.MAV_CMD_DO_SET_MISSION_CURRENT: "set_mission_current",
}

# MAVFTP (FILE_TRANSFER_PROTOCOL payload): opcodes and NAK error codes
FTP_NAK = 129
FTP_ERR_FILE_NOT_FOUND = 10
FTP_ERR_UNKNOWN_COMMAND = 7
FTP_OPEN_FILE_RO, FTP_READ_FILE, FTP_CREATE_FILE, FTP_OPEN_FILE_WO, FTP_CALC_FILE_CRC32 = 4, 5, 6, 11, 14
#: the file operations, answered "file not found" (the SITL has no files); any other: unknown command
FTP_FILE_OPCODES = (FTP_OPEN_FILE_RO, FTP_READ_FILE, FTP_CREATE_FILE, FTP_OPEN_FILE_WO, FTP_CALC_FILE_CRC32)
FTP_PAYLOAD_LEN = 251          # FILE_TRANSFER_PROTOCOL.payload
FTP_DATA_OFFSET = 12           # after seq, session, opcode, size, req_opcode, burst, padding, offset


class Vehicle:
    def __init__(self, params: ParamTable, vessel, home_lat: float, home_lon: float,
                 home_alt_m: float = 0.0):
        self.params = params
        self.vessel = vessel
        self.origin = (home_lat, home_lon)          # the local frame's origin (EKF origin)
        self.home_alt_m = home_alt_m
        self.home_ne = (0.0, 0.0)                   # home in the local frame
        self.state = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.armed = False
        self.mode = RoverMode(int(params["INITIAL_MODE"])) if int(params["INITIAL_MODE"]) in \
            [int(m) for m in SUPPORTED_MODES] else RoverMode.MANUAL
        self.mixer = RoverMixer(params.__getitem__, lambda: params.version)
        self.missions = MissionStore(self.home_global, lambda: int(params["SIM_MIS_ITEM0"]))
        self.overrides: dict[int, tuple[int, int]] = {}     # channel -> (pwm, t_us)
        self.last_rc_input_us: Optional[int] = None          # the last override or MANUAL_CONTROL
        self.expired_overrides: deque = deque(maxlen=64)     # (channel, received us) timed out, for the truth file
        self.exact: Optional[tuple[float, float, int]] = None
        self.servo_pwm = [0] * 8
        self.counters: Counter = Counter()
        self.drop_rate = 0.0
        self.statustext: list[tuple[int, str]] = []
        self.outbox: list = []                      # to every link: messages, or ids to build
        self._text_id = 0
        d_ = vessel.model
        f = vessel.max_forward_n
        self.v_max = (2.0 * f / d_.d1) ** (1.0 / d_.alpha1) if f > 0 else 1.0
        self.nav = Navigator(params, self.v_max, self.missions, lambda: self.home_ne, self.origin, d_.alpha1)
        if self.mode not in (RoverMode.MANUAL, RoverMode.HOLD):
            self.nav.enter(self.mode, State.of(self.state), False)
        self.arming = ArmingChecks(params)
        self._update_prearm(0)

    def home_global(self) -> tuple[int, int, float]:
        """Home as (lat degE7, lon degE7, alt m)."""
        lat, lon = mm.local_to_global(self.origin[0], self.origin[1], *self.home_ne)
        return int(round(lat * 1e7)), int(round(lon * 1e7)), self.home_alt_m

    def observe(self, state: tuple):
        """Where the boat is now (north, east, yaw, vn, ve, yaw_rate); home follows it while disarmed."""
        self.state = tuple(state)
        if not self.armed and math.hypot(state[0] - self.home_ne[0], state[1] - self.home_ne[1]) >= \
                HOME_MIN_CHANGE_M:
            self.home_ne = (state[0], state[1])

    # --- helpers ------------------------------------------------------------------------
    def bad(self, kind: str, detail: str = ""):
        self.counters[kind] += 1
        if self.counters[kind] <= 5 or self.counters[kind] % 1000 == 0:
            log.warning("ignored input (%s #%d)%s", kind, self.counters[kind], f": {detail}" if detail else "")

    def text(self, severity: int, s: str) -> list:
        """STATUSTEXT: up to 50 characters in one message, longer texts in chunks sharing an id
        (MAVLink 2 `id` / `chunk_seq`, as ArduPilot sends them)."""
        raw = s.encode()
        if len(raw) <= 50:
            return [d.MAVLink_statustext_message(severity, raw, 0, 0)]
        self._text_id = self._text_id % 65535 + 1
        return [d.MAVLink_statustext_message(severity, raw[i:i + 50], self._text_id, k)
                for k, i in enumerate(range(0, len(raw), 50))]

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
            self.expired_overrides.append((channel, ov[1]))
            return None
        return ov[0]

    def rc_active(self, now_us: int) -> bool:
        return any(self.rc(ch, now_us) is not None for ch in list(self.overrides))

    def is_gcs(self, sysid: int) -> bool:
        """GCS::sysid_is_gcs: may this system id send RC overrides and MANUAL_CONTROL? The one
        parameter is SYSID_MYGCS before Rover 4.7, MAV_GCS_SYSID (up to MAV_GCS_SYSID_HI if
        that is higher) since."""
        rover = self.params.rover
        gcs = int(self.params[rover.gcs_sysid_param])
        if rover.mav_namespace:
            hi = int(self.params["MAV_GCS_SYSID_HI"])
            if hi > gcs:
                return gcs <= sysid <= hi
        return sysid == gcs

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
        """MAV_RESULT of a mode change request (Rover: the same mode is accepted as it is)."""
        if number not in [int(m) for m in SUPPORTED_MODES]:
            return d.MAV_RESULT_FAILED
        new = RoverMode(number)
        if new == self.mode:
            return d.MAV_RESULT_ACCEPTED
        reason = self.nav.enter(new, State.of(self.state), self.armed)
        if reason is not None:
            self.statustext.append((d.MAV_SEVERITY_NOTICE, reason))
            self.statustext.append((d.MAV_SEVERITY_WARNING, "Flight mode change failed"))
            return d.MAV_RESULT_FAILED
        log.info("mode %s -> %s", self.mode.name, new.name)
        self.nav.exit(self.mode)
        self.mode = new
        self.outbox.append(d.MAVLINK_MSG_ID_HEARTBEAT)
        self._take_nav_events()
        return d.MAV_RESULT_ACCEPTED

    def arm(self, arm: bool, force: bool = False, now_us: int = 0) -> int:
        """Arm or disarm as Rover (sitl/arming.py): the checks, unless forced; MAV_RESULT."""
        if not arm:
            if self.armed:
                log.info("disarmed")
                self.statustext.append((d.MAV_SEVERITY_INFO, "Throttle disarmed"))
            self.armed = False
            return d.MAV_RESULT_ACCEPTED
        if self.armed:
            return d.MAV_RESULT_ACCEPTED
        if not force:
            rc = lambda ch: self.rc(ch, now_us)  # noqa: E731
            fails = self.arming.prearm_failures(self.mode not in NOT_ARMABLE, self.nav.default_speed())
            if not fails:
                fails = self.arming.rc_neutral_failures(rc, self.last_rc_input_us, now_us)
            if fails:
                for f in fails:
                    self.statustext.append((d.MAV_SEVERITY_CRITICAL, f if f.startswith("PreArm: ") else f"Arm: {f}"))
                log.info("arming refused: %s", "; ".join(fails))
                return d.MAV_RESULT_FAILED
        log.info("armed%s", " (forced)" if force else "")
        self.armed = True
        self.home_ne = (self.state[0], self.state[1])
        self.nav.armed(State.of(self.state))
        self.statustext.append((d.MAV_SEVERITY_INFO, "Throttle armed"))
        if not force and self.arming.skip_all():
            self.statustext.append((d.MAV_SEVERITY_WARNING, "Warning: Arming Checks Disabled"))
        return d.MAV_RESULT_ACCEPTED

    def _update_prearm(self, now_us: int):
        for f in self.arming.update(now_us, self.armed, self.mode not in NOT_ARMABLE, self.nav.default_speed()):
            self.statustext.append((d.MAV_SEVERITY_CRITICAL, f))

    def prearm_health(self) -> tuple[bool, bool]:
        """SYS_STATUS's PREARM_CHECK bit: (enabled: some checks run, healthy: armed or passing)."""
        enabled = not self.arming.skip_all()
        return enabled, enabled and (self.armed or self.arming.prearm_ok)

    def _on_set_mode(self, msg, now_us, link):
        if not msg.base_mode & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result = d.MAV_RESULT_UNSUPPORTED
        else:
            result = self.set_mode(msg.custom_mode)
        peer = self._peer(msg)
        return [d.MAVLink_command_ack_message(d.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, peer[0], peer[1])]

    # commands
    def _on_command_long(self, msg, now_us, link):
        p = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
        loc = None
        if math.isfinite(msg.param5) and math.isfinite(msg.param6):
            loc = (d.MAV_FRAME_GLOBAL_RELATIVE_ALT, int(round(msg.param5 * 1e7)), int(round(msg.param6 * 1e7)))
        return self._command(msg, msg.command, p, now_us, link, loc)

    def _on_command_int(self, msg, now_us, link):
        return self._command(msg, msg.command, [msg.param1, msg.param2, msg.param3, msg.param4,
                                                float(msg.x), float(msg.y), msg.z], now_us, link,
                             (msg.frame, msg.x, msg.y))

    def _command(self, msg, cmd: int, p: list, now_us: int, link, loc=None) -> list:
        peer = self._peer(msg)
        extra: list = []
        result = d.MAV_RESULT_UNSUPPORTED
        try:
            result, extra = self._run_command(cmd, p, now_us, link, loc)
        except (ValueError, OverflowError) as exc:
            self.bad("invalid_field", f"command {cmd}: {exc}")
            result = d.MAV_RESULT_DENIED
        if result == d.MAV_RESULT_UNSUPPORTED:
            self.counters["unsupported_command"] += 1
            log.info("unsupported command %d", cmd)
        ack = d.MAVLink_command_ack_message(cmd, result, 0, 0, peer[0], peer[1])
        return [ack] + extra

    def _run_command(self, cmd: int, p: list, now_us: int, link, loc=None) -> tuple[int, list]:
        name = COMMANDS.get(cmd)
        if name is None:
            return d.MAV_RESULT_UNSUPPORTED, []
        return getattr(self, "_cmd_" + name)(p, now_us, link, loc)

    def _cmd_arm(self, p, now_us, link, loc):
        self._finite(p[0], p[1])
        if p[0] not in (0.0, 1.0):
            raise ValueError(f"arm param1 {p[0]}")
        return self.arm(p[0] == 1.0, force=p[1] in FORCE_ARM_VALUES, now_us=now_us), []

    def _cmd_set_mode(self, p, now_us, link, loc):
        self._finite(p[0], p[1])
        if not int(p[0]) & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return d.MAV_RESULT_UNSUPPORTED, []
        return self.set_mode(int(p[1])), []

    def _cmd_set_message_interval(self, p, now_us, link, loc):
        self._finite(p[0], p[1])
        ok = link.schedule.set_interval(int(p[0]), int(p[1]), now_us)
        return (d.MAV_RESULT_ACCEPTED if ok else d.MAV_RESULT_DENIED), []

    def _cmd_get_message_interval(self, p, now_us, link, loc):
        self._finite(p[0])
        mid = int(p[0])
        iv = link.schedule.interval_us.get(mid, 0)
        return d.MAV_RESULT_ACCEPTED, [d.MAVLink_message_interval_message(mid, iv)]

    def _cmd_request_message(self, p, now_us, link, loc):
        self._finite(p[0])
        mid = int(p[0])
        if not link.schedule.streamable(mid):
            return d.MAV_RESULT_DENIED, []
        return d.MAV_RESULT_ACCEPTED, [mid]

    def _cmd_capabilities(self, p, now_us, link, loc):
        return d.MAV_RESULT_ACCEPTED, [d.MAVLINK_MSG_ID_AUTOPILOT_VERSION]

    def _cmd_home(self, p, now_us, link, loc):
        return d.MAV_RESULT_ACCEPTED, [d.MAVLINK_MSG_ID_HOME_POSITION]

    def _cmd_mission_start(self, p, now_us, link, loc):
        self._finite(p[0], p[1])
        if p[0] != 0 or p[1] != 0:
            return d.MAV_RESULT_DENIED, []           # first/last item not supported (Rover)
        return self.set_mode(int(RoverMode.AUTO)), []

    def _cmd_rtl(self, p, now_us, link, loc):
        return self.set_mode(int(RoverMode.RTL)), []

    def _cmd_reposition(self, p, now_us, link, loc):
        return self._reposition(p, loc), []

    def _cmd_change_speed(self, p, now_us, link, loc):
        self._finite(p[0], p[1])
        if int(p[0]) in (d.SPEED_TYPE_CLIMB_SPEED, d.SPEED_TYPE_DESCENT_SPEED) or int(p[0]) == 4:
            return d.MAV_RESULT_DENIED, []
        ok = self.nav.set_speed(self.mode, p[1])
        return (d.MAV_RESULT_ACCEPTED if ok else d.MAV_RESULT_FAILED), []

    def _cmd_set_mission_current(self, p, now_us, link, loc):
        return self._set_mission_current_cmd(p), []

    def _reposition(self, p: list, loc) -> int:
        """MAV_CMD_DO_REPOSITION as Rover: GUIDED to a location (param2 bit 0 may change mode;
        param1 > 0 a speed; NaN, as clients send for "unset", is no speed)."""
        self._finite(p[1])
        change_mode = int(p[1]) & d.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        if self.mode != RoverMode.GUIDED and not change_mode:
            return d.MAV_RESULT_DENIED
        if loc is None or (loc[1] == 0 and loc[2] == 0):
            return d.MAV_RESULT_DENIED
        frame, lat, lon = loc
        if frame not in targets.GLOBAL_FRAMES or not targets.valid_latlon(lat, lon):
            return d.MAV_RESULT_DENIED
        if self.mode != RoverMode.GUIDED and self.set_mode(int(RoverMode.GUIDED)) != d.MAV_RESULT_ACCEPTED:
            return d.MAV_RESULT_FAILED
        if p[0] > 0 and not self.nav.set_speed(self.mode, p[0]):
            return d.MAV_RESULT_FAILED
        n, e = mm.global_to_local(self.origin[0], self.origin[1], lat / 1e7, lon / 1e7)
        self.nav.guided_location(n, e)
        return d.MAV_RESULT_ACCEPTED

    def _set_mission_current_cmd(self, p: list) -> int:
        """MAV_CMD_DO_SET_MISSION_CURRENT: param1 item, param2 = 1 resets and restarts."""
        self._finite(p[0], p[1])
        m = self.missions
        seq = int(p[0])
        if not 0 <= seq < m.num_commands():
            return d.MAV_RESULT_DENIED
        was_running = m.state == RUNNING
        reset = p[1] == 1.0
        if reset:
            m.nav_index, m.nav_loaded = None, False
        ok, dos = m.set_current(seq)
        if not ok:
            return d.MAV_RESULT_FAILED
        if reset:
            dos += m.resume()
        if self.mode == RoverMode.AUTO and (was_running or m.state == RUNNING):
            self.nav.auto_jumped(dos, State.of(self.state))
            self._take_nav_events()
        self.outbox.append(d.MAVLINK_MSG_ID_MISSION_CURRENT)
        return d.MAV_RESULT_ACCEPTED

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
        err = FTP_ERR_FILE_NOT_FOUND if opcode in FTP_FILE_OPCODES else FTP_ERR_UNKNOWN_COMMAND
        out = bytearray(FTP_PAYLOAD_LEN)
        struct.pack_into("<HBBBBBBI", out, 0, (seq + 1) & 0xFFFF, session, FTP_NAK, 1, opcode, 0, 0, 0)
        out[FTP_DATA_OFFSET] = err
        peer = self._peer(msg)
        return [d.MAVLink_file_transfer_protocol_message(0, peer[0], peer[1], list(out))]

    # missions
    def _on_mission_request_list(self, msg, now_us, link):
        return self.missions.request_list(self._peer(msg), msg.mission_type)

    def _on_mission_request_int(self, msg, now_us, link):
        return self.missions.request_item(self._peer(msg), msg.seq, msg.mission_type)

    def _on_mission_request(self, msg, now_us, link):
        return self.missions.request_item(self._peer(msg), msg.seq, msg.mission_type, as_int=False)

    def _on_mission_count(self, msg, now_us, link):
        return self.missions.start_upload(self._peer(msg), msg.count, msg.mission_type)

    def _on_mission_item_int(self, msg, now_us, link):
        self._finite(msg.z)
        return self._mission_item(msg, is_int=True)

    def _on_mission_item(self, msg, now_us, link):
        self._finite(msg.x, msg.y, msg.z)
        return self._mission_item(msg, is_int=False)

    def _mission_item(self, msg, is_int: bool) -> list:
        out = self.missions.item(self._peer(msg), msg, is_int=is_int)
        if out and out[0].get_type() == "MISSION_ACK" and out[0].type == d.MAV_MISSION_ACCEPTED:
            if getattr(msg, "mission_type", 0) == 0:
                self.statustext.append((d.MAV_SEVERITY_INFO, "Flight plan received"))
                self.outbox.append(d.MAVLINK_MSG_ID_MISSION_CURRENT)
            for note in self.missions.notes:
                self.statustext.append((d.MAV_SEVERITY_WARNING, note))
            self.missions.notes.clear()
        return out

    def _on_mission_clear_all(self, msg, now_us, link):
        return self.missions.clear(self._peer(msg), msg.mission_type)

    def _on_mission_ack(self, msg, now_us, link):
        return []

    def _on_mission_set_current(self, msg, now_us, link):
        """MISSION_SET_CURRENT: no ack; a MISSION_CURRENT with the requested seq on success (Rover)."""
        m = self.missions
        was_running = m.state == RUNNING
        ok, dos = m.set_current(msg.seq)
        if self.mode == RoverMode.AUTO and was_running:
            self.nav.auto_jumped(dos, State.of(self.state))
            self._take_nav_events()
        if not ok:
            return []
        return [d.MAVLink_mission_current_message(msg.seq, m.total(), m.mavlink_state(),
                                                  int(self.mode == RoverMode.AUTO))]

    # thruster inputs
    def _on_rc_channels_override(self, msg, now_us, link):
        if not self.is_gcs(msg.get_srcSystem()):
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
            self.last_rc_input_us = now_us
        return []

    def _on_usv_exact_thrust(self, msg, now_us, link):
        port, stbd = mm.thrust_from_message(msg)
        if self.mode not in (RoverMode.MANUAL, RoverMode.GUIDED):
            self.counters["exact_thrust_wrong_mode"] += 1
            return []
        self.exact = (port, stbd, now_us)
        return []

    def _on_manual_control(self, msg, now_us, link):
        """MANUAL_CONTROL as Rover: y -> the steering channel, z -> the throttle channel, each an
        RC override of RCn_MIN + (RCn_MAX - RCn_MIN) * (v + 1000) / 2000 (x, r and the buttons are
        not used by Rover; INT16_MAX releases the channel); only from the GCS (`is_gcs`), aimed at us."""
        if not self.is_gcs(msg.get_srcSystem()):
            self.counters["manual_control_wrong_sysid"] += 1
            return []
        if msg.target != SYSID:
            self.counters["not_for_us"] += 1
            return []
        for value in (msg.y, msg.z):
            if value != MANUAL_AXIS_INVALID and not -1000 <= value <= 1000:
                raise ValueError(f"MANUAL_CONTROL axis {value} outside -1000..1000")
        for value, param in ((msg.y, "RCMAP_ROLL"), (msg.z, "RCMAP_THROTTLE")):
            ch = int(self.params[param])
            if value == MANUAL_AXIS_INVALID:
                self.overrides.pop(ch, None)
                continue
            lo, hi = self.params[f"RC{ch}_MIN"], self.params[f"RC{ch}_MAX"]
            self.overrides[ch] = (int(lo + (hi - lo) * (value + 1000) / 2000.0), now_us)
            self.last_rc_input_us = now_us
        return []

    def _on_set_position_target_local_ned(self, msg, now_us, link):
        if self.mode != RoverMode.GUIDED:
            self.counters["position_target_wrong_mode"] += 1
            return []
        if targets.acc_refused(msg.type_mask):
            self.statustext.append((d.MAV_SEVERITY_INFO, "Ignoring SET_POSITION_TARGET_LOCAL_NED; set ACC_IGNORE in mask"))
        action = targets.from_local_ned(msg, now_us, self.state, self.nav.default_speed())
        if action is not None:
            action(self.nav)
        return []

    def _on_set_position_target_global_int(self, msg, now_us, link):
        if self.mode != RoverMode.GUIDED:
            self.counters["position_target_wrong_mode"] += 1
            return []
        if targets.acc_refused(msg.type_mask):
            self.statustext.append((d.MAV_SEVERITY_INFO, "Ignoring SET_POSITION_TARGET_GLOBAL_INT; set ACC_IGNORE in mask"))
        action = targets.from_global_int(msg, now_us, self.origin, self.nav.default_speed())
        if action is not None:
            action(self.nav)
        return []

    # --- outputs ------------------------------------------------------------------------
    def actuate(self, now_us: int, dt: float, state: tuple) -> tuple[float, float]:
        """Propeller force demands (port, starboard N) for the next control period.

        `state` is (north, east, yaw, vn, ve, yaw_rate) of the vessel.
        """
        self.state = tuple(state)
        self._update_prearm(now_us)
        rc = lambda ch: self.rc(ch, now_us)  # noqa: E731
        curve = self.vessel.thrusters
        port_servo = int(self.params["SIM_PORT_SERVO"]) - 1
        stbd_servo = int(self.params["SIM_STBD_SERVO"]) - 1
        exact = self.exact
        limit = self._override_time_us()
        if exact is not None and (limit == 0 or (limit is not None and now_us - exact[2] > limit)):
            exact = self.exact = None
        st = State.of(state)
        self.nav.record(st, self.mode, self.armed)
        steer = thr = 0.0
        if self.mode not in (RoverMode.MANUAL, RoverMode.HOLD):
            steer, thr = self.nav.update(self.mode, now_us, dt, st, self.mixer.pilot_input(rc))
            self._take_nav_events()
        if not self.armed or self.mode == RoverMode.HOLD:
            self.mixer.output(self.armed, 0.0, 0.0, dt)
        elif exact is not None and self.mode in (RoverMode.MANUAL, RoverMode.GUIDED):
            self.mixer.output(True, 0.0, 0.0, dt)
            self.mixer.throttle_prev = 0.0
        elif self.mode == RoverMode.MANUAL:
            st_, th_ = self.mixer.pilot(rc, dt)
            self.mixer.output(True, st_, th_, dt)
        else:
            self.mixer.output(True, steer, thr, dt)
        pwm = self.mixer.servo_outputs(self.armed, rc)
        if exact is not None and self.armed and self.mode in (RoverMode.MANUAL, RoverMode.GUIDED):
            port_n = max(-curve.max_reverse_n, min(curve.max_forward_n, exact[0]))
            stbd_n = max(-curve.max_reverse_n, min(curve.max_forward_n, exact[1]))
            pwm[port_servo] = esc_pwm(curve.command(port_n))
            pwm[stbd_servo] = esc_pwm(curve.command(stbd_n))
            self.servo_pwm = pwm
            return port_n, stbd_n
        self.servo_pwm = pwm
        return curve.force(esc_command(pwm[port_servo])), curve.force(esc_command(pwm[stbd_servo]))

    def _take_nav_events(self):
        for ev in self.nav.events:
            kind = ev[0]
            if kind == "text":
                self.statustext.append((ev[1], ev[2]))
            elif kind == "reached":
                self.outbox.append(d.MAVLink_mission_item_reached_message(ev[1]))
            elif kind == "mission_current":
                if d.MAVLINK_MSG_ID_MISSION_CURRENT not in self.outbox:
                    self.outbox.append(d.MAVLINK_MSG_ID_MISSION_CURRENT)
        modes = [ev[1] for ev in self.nav.events if ev[0] == "mode"]
        self.nav.events.clear()
        for number in modes:
            self.set_mode(number)

    def take_statustext(self) -> list:
        out = [m for sev, s in self.statustext for m in self.text(sev, s)]
        self.statustext.clear()
        return out

    def take_broadcast(self) -> list:
        """What goes to every link now: STATUSTEXT and other messages, and ids to build."""
        out = self.take_statustext() + self.outbox
        self.outbox = []
        return out
