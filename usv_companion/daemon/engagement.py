"""Engagement and failsafes: when the daemon may command thrust. The operator always wins.

Sans I/O. Three states:

- `STARTING`: after start (and after an autopilot restart while engaged). The daemon sends no
  thrust and touches no override. With `safety.mode` / `safety.arm` it sets the mode and
  arms, retried once a second once the handshake has nothing pending (the command timeout is
  set first). As soon as the vehicle is armed in one of the profile's modes: `ENGAGED`.
- `ENGAGED`: the daemon commands thrust (zero thrust while a failsafe holds).
- `HELD`: the operator has the vehicle. Entered when the vehicle is disarmed, leaves the
  profile's modes, or the RC sticks take over (the autopilot's RC_CHANNELS stop showing the
  overrides the daemon sends), or on MAV_CMD_USER_1 with param1 = 0. The daemon sends zero
  thrust and releases the overrides once, then nothing: no thrust, no mode, no arming. It
  re-engages only when the operator asks: by setting the profile's mode and arming (the vehicle
  becomes armed in that mode, from a state in which it was not), or with MAV_CMD_USER_1
  param1 = 1 to the companion (acknowledged; refused unless the vehicle is armed in the mode).
  After MAV_CMD_USER_1 param1 = 0 only MAV_CMD_USER_1 param1 = 1 re-engages. Each change is a
  STATUSTEXT and a decision-log event.

A failsafe (stale or implausible pose, silent link, outside the geofence, falling behind)
stops the propellers while engaged until a fresh pose clears it; each entry and exit is a
STATUSTEXT and a decision-log event.
"""

from __future__ import annotations

import enum
import logging
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Optional

from ..mavlink import dialect as d
from ..mavlink.messages import command_long, statustext
from ..mavlink.modes import mode_name, mode_number
from .autopilot import AutopilotState, Changes
from .outputs import Outgoing
from .records import DecisionLog, Periodic

log = logging.getLogger(__name__)

MODE_ARM_RETRY_S = 1.0
#: a hold for a disarm or mode change this soon (wall s) before a restart is detected was the
#: restart itself (a rebooted vehicle comes back disarmed before its clock shows the reboot)
RESTART_GRACE_S = 3.0
#: MAV_CMD_USER_1 to the companion: param1 = 1 engage, 0 release (acknowledged)
ENGAGE_COMMAND = d.MAV_CMD_USER_1
#: RC takeover: this many RC_CHANNELS reports in a row unlike the overrides sent within
#: `RC_HISTORY_S`, by more than `RC_TOLERANCE_US`
RC_TAKEOVER_REPORTS = 3
RC_HISTORY_S = 1.0
RC_TOLERANCE_US = 10
#: RC_CHANNELS values that carry no input
RC_NO_VALUE = (0, 0xFFFF)


class State(enum.Enum):
    STARTING = "starting"
    ENGAGED = "engaged"
    HELD = "held"


@dataclass
class Update:
    """What one input changed: messages to send, and whether to release the outputs now."""

    out: list = field(default_factory=list)
    release: bool = False
    engaged: bool = False

    def __iadd__(self, other: "Update") -> "Update":
        self.out += other.out
        self.release |= other.release
        self.engaged |= other.engaged
        return self


def text(severity: int, s: str) -> Outgoing:
    return Outgoing(statustext(severity, s))


class Engagement:
    def __init__(self, modes: tuple[str, ...], start_mode: Optional[str], start_arm: bool,
                 target_system: int, target_component: int, own_system: int, own_component: int,
                 records: DecisionLog, counters: Counter):
        self.modes = tuple(modes)
        self.start_mode = None if start_mode is None else mode_number(start_mode)
        self.start_arm = start_arm
        self.ts, self.tc = target_system, target_component or 1
        self.own = (own_system, own_component)
        self.records, self.counters = records, counters
        self.state = State.STARTING
        self.held_reason: Optional[str] = None
        self.held_wall = -float("inf")
        self.now = 0.0                       # wall time of the input being handled (the caller's)
        self.latched = False                 # held by MAV_CMD_USER_1 0: only USER_1 1 re-engages
        self.failsafe: Optional[str] = None
        self.timer = Periodic()
        self._ready_before = False           # armed in a profile mode at the last heartbeat
        self._seen_armed = self._seen_in_mode = False
        self._rc_sent: deque = deque()       # (wall, {channel: pwm}) of recent overrides
        self._rc_unlike = 0
        self._said_no_pose = False           # "arming when a pose arrives" said once

    # --- what the companion asks -----------------------------------------------------------
    @property
    def commanding(self) -> bool:
        """Thrust commands (or zero thrust in a failsafe) go out."""
        return self.state == State.ENGAGED

    def _ready(self, ap: AutopilotState) -> bool:
        return ap.armed and ap.mode is not None and mode_name(ap.mode) in self.modes

    # --- heartbeats ------------------------------------------------------------------------
    def on_heartbeat(self, ap: AutopilotState, changes: Changes, t: Optional[float]) -> Update:
        ready = self._ready(ap)
        in_mode = ap.mode is not None and mode_name(ap.mode) in self.modes
        up = Update()
        if self.state == State.STARTING:
            if ready:
                up += self._engage(t, "vehicle armed in " + mode_name(ap.mode))
            elif self._seen_armed and not ap.armed:
                up += self._hold(t, "disarmed")
            elif self._seen_in_mode and not in_mode:
                up += self._hold(t, f"mode {mode_name(ap.mode) if ap.mode is not None else 'unknown'}")
        elif self.state == State.ENGAGED:
            if not ap.armed:
                up += self._hold(t, "disarmed")
            elif not in_mode:
                up += self._hold(t, f"mode {mode_name(ap.mode) if ap.mode is not None else 'unknown'}")
        elif ready and not self._ready_before and not self.latched:
            up += self._engage(t, f"operator set {mode_name(ap.mode)} and armed")
        self._seen_armed |= ap.armed
        self._seen_in_mode |= in_mode
        self._ready_before = ready
        return up

    # --- RC takeover -----------------------------------------------------------------------
    def sent_overrides(self, wall: float, channels: dict[int, int]) -> None:
        """The RC override values just sent (for the takeover check)."""
        self._rc_sent.append((wall, dict(channels)))
        while self._rc_sent and wall - self._rc_sent[0][0] > RC_HISTORY_S:
            self._rc_sent.popleft()

    def on_rc_channels(self, msg, wall: float, t: Optional[float]) -> Update:
        """The autopilot's RC inputs: with overrides in force they are ours; anything else on
        our channels means the sticks (or another station) have the vehicle."""
        if self.state != State.ENGAGED or not self._rc_sent:
            return Update()
        recent = [ch for w, ch in self._rc_sent if wall - w <= RC_HISTORY_S]
        if not recent:                  # nothing sent lately (a held step): nothing to compare
            return Update()
        unlike = False
        for channel in recent[-1]:
            reported = getattr(msg, f"chan{channel}_raw", None)
            if reported is None or reported in RC_NO_VALUE:
                continue
            sent = [ch[channel] for ch in recent if channel in ch]
            if reported < min(sent) - RC_TOLERANCE_US or reported > max(sent) + RC_TOLERANCE_US:
                unlike = True
        self._rc_unlike = self._rc_unlike + 1 if unlike else 0
        if self._rc_unlike >= RC_TAKEOVER_REPORTS:
            self._rc_unlike = 0
            return self._hold(t, "RC takeover")
        return Update()

    # --- the operator's command ------------------------------------------------------------
    def for_me(self, msg) -> bool:
        return msg.get_type() == "COMMAND_LONG" and msg.command == ENGAGE_COMMAND and \
            (msg.target_system, msg.target_component) == self.own

    def on_command(self, msg, ap: AutopilotState, t: Optional[float]) -> Update:
        """MAV_CMD_USER_1 to the companion: param1 = 1 engage, 0 release."""
        ok = d.MAV_RESULT_ACCEPTED
        up = Update()
        if msg.param1 == 1:
            if not self._ready(ap):
                ok = d.MAV_RESULT_DENIED
                up.out.append(text(d.MAV_SEVERITY_WARNING, f"USV: engage refused: arm in {'/'.join(self.modes)}"))
            elif self.state != State.ENGAGED:
                self.latched = False
                up += self._engage(t, "operator command")
        elif msg.param1 == 0:
            if self.state != State.HELD:
                up += self._hold(t, "operator command")
            self.latched = True
        else:
            ok = d.MAV_RESULT_DENIED
        up.out.append(Outgoing(d.MAVLink_command_ack_message(ENGAGE_COMMAND, ok, 0, 0, msg.get_srcSystem(),
                                                             msg.get_srcComponent())))
        return up

    # --- transitions -----------------------------------------------------------------------
    def _engage(self, t: Optional[float], why: str) -> Update:
        self.state, self.held_reason = State.ENGAGED, None
        self.counters["engaged"] += 1
        self._rc_sent.clear()
        self._rc_unlike = 0
        self.records.add("event", t=t, event="engaged", reason=why)
        log.warning("engaged: %s", why)
        return Update([text(d.MAV_SEVERITY_NOTICE, f"USV engaged: {why}")], engaged=True)

    def _hold(self, t: Optional[float], why: str) -> Update:
        was = self.state
        self.state, self.held_reason, self.held_wall = State.HELD, why, self.now
        self.counters[f"held_{why.split()[0].lower()}"] += 1
        self.records.add("event", t=t, event="held", reason=why)
        log.warning("operator has the vehicle (%s): companion released", why)
        out = [text(d.MAV_SEVERITY_WARNING, f"USV released: {why}"),
               text(d.MAV_SEVERITY_INFO, f"USV: re-engage: {'/'.join(self.modes)} + arm, or USER_1 1")]
        return Update(out, release=was != State.HELD)

    def restart(self, wall: float) -> None:
        """The autopilot restarted: a vehicle the operator holds stays held; otherwise (or if
        the hold was the restart's own disarm) start again."""
        self.timer.reset()
        self._seen_armed = self._seen_in_mode = self._ready_before = False
        self._rc_sent.clear()
        restart_hold = self.held_reason is not None and not self.latched and \
            self.held_reason.split()[0] in ("disarmed", "mode") and wall - self.held_wall <= RESTART_GRACE_S
        if self.state != State.HELD or restart_hold:
            if restart_hold:
                self.records.add("event", event="hold_was_restart", reason=self.held_reason)
            self.state, self.held_reason = State.STARTING, None

    def on_ack(self, msg) -> list[Outgoing]:
        """The autopilot accepted our mode change or arming: ask for its heartbeat now, so
        that the next step (or engagement) need not wait for the next one."""
        if self.state != State.STARTING or msg.result != d.MAV_RESULT_ACCEPTED or \
                msg.command not in (d.MAV_CMD_DO_SET_MODE, d.MAV_CMD_COMPONENT_ARM_DISARM):
            return []
        self.timer.reset()
        return [Outgoing(command_long(self.ts, self.tc, d.MAV_CMD_REQUEST_MESSAGE, d.MAVLINK_MSG_ID_HEARTBEAT))]

    # --- mode and arming at start ----------------------------------------------------------
    def tick(self, wall: float, ap: AutopilotState, handshake_pending: bool,
             pose_ready: bool = True) -> list[Outgoing]:
        """Only while starting, and only what the mission asks for. The daemon's own arming
        and the mode it sets wait for a pose (`pose_ready`): Rover arms in MANUAL before its EKF
        has a position, and a boat armed and engaged without one would only wait (on Rover's
        SITL 18 s between arming and the first LOCAL_POSITION_NED); GUIDED set that early fell
        back to MANUAL, which the daemon must take for the operator."""
        if self.state != State.STARTING or handshake_pending or \
                not self.timer.due("mode_arm", wall, MODE_ARM_RETRY_S):
            return []
        wants_mode = self.start_mode is not None and ap.mode != self.start_mode
        if (wants_mode or (self.start_arm and not ap.armed)) and not pose_ready:
            # (GUIDED set before Rover's EKF has a position fell back to MANUAL at once)
            if not self._said_no_pose:
                self._said_no_pose = True
                log.warning("not setting the mode or arming yet: no pose from the autopilot")
                return [text(d.MAV_SEVERITY_INFO, "USV: mode and arming when a pose arrives")]
            return []
        if wants_mode:
            return [Outgoing(command_long(self.ts, self.tc, d.MAV_CMD_DO_SET_MODE,
                                          d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, self.start_mode))]
        if self.start_arm and not ap.armed:
            return [Outgoing(command_long(self.ts, self.tc, d.MAV_CMD_COMPONENT_ARM_DISARM, 1))]
        return []

    # --- failsafes -------------------------------------------------------------------------
    def enter_failsafe(self, why: str, t: Optional[float]) -> list[Outgoing]:
        if self.failsafe == why:
            return []
        self.failsafe = why
        self.counters[f"failsafe_{why.replace(' ', '_')}"] += 1
        self.records.add("event", t=t, event="failsafe", reason=why)
        log.warning("failsafe: %s: propellers to zero", why)
        return [text(d.MAV_SEVERITY_CRITICAL, f"USV failsafe: {why}: thrust zero")]

    def leave_failsafe(self, t: float) -> list[Outgoing]:
        """A fresh pose: clear the failsafe (the caller restarts the Pilot's estimate)."""
        why, self.failsafe = self.failsafe, None
        self.records.add("event", t=t, event="resumed", after=why)
        return [text(d.MAV_SEVERITY_NOTICE, f"USV resumed after {why}")]
