"""Failsafes and engagement: when the daemon may command thrust, and what it asks of the
autopilot's mode and arming.

Sans I/O. A failsafe (stale pose, silent link, outside the geofence) stops the propellers until
a fresh pose clears it; each entry and exit is a STATUSTEXT and a decision-log event. With
`safety.mode` / `safety.arm` the daemon sets the mode and arms, retried once a second while
the vehicle is not in that state and the handshake has nothing pending.
"""

from __future__ import annotations

import logging
from collections import Counter
from typing import Optional

from ..mavlink import dialect as d
from ..mavlink.messages import command_long, statustext
from ..mavlink.modes import mode_number
from .autopilot import AutopilotState
from .outputs import Outgoing
from .records import DecisionLog, Periodic

log = logging.getLogger(__name__)

MODE_ARM_RETRY_S = 1.0


class Engagement:
    def __init__(self, mode: Optional[str], arm: bool, target_system: int, target_component: int,
                 records: DecisionLog, counters: Counter):
        self.mode_wanted = None if mode is None else mode_number(mode)
        self.arm_wanted = arm
        self.ts, self.tc = target_system, target_component or 1
        self.records, self.counters = records, counters
        self.failsafe: Optional[str] = None
        self.timer = Periodic()

    # --- failsafes -------------------------------------------------------------------------
    def enter_failsafe(self, why: str, t: Optional[float]) -> list[Outgoing]:
        if self.failsafe == why:
            return []
        self.failsafe = why
        self.counters[f"failsafe_{why.replace(' ', '_')}"] += 1
        self.records.add("event", t=t, event="failsafe", reason=why)
        log.warning("failsafe: %s: propellers to zero", why)
        return [Outgoing(statustext(d.MAV_SEVERITY_CRITICAL, f"USV failsafe: {why}: thrust zero"))]

    def leave_failsafe(self, t: float) -> list[Outgoing]:
        """A fresh pose: clear the failsafe (the caller restarts the Pilot's estimate)."""
        why, self.failsafe = self.failsafe, None
        self.records.add("event", t=t, event="resumed", after=why)
        return [Outgoing(statustext(d.MAV_SEVERITY_NOTICE, f"USV resumed after {why}"))]

    # --- mode and arming -------------------------------------------------------------------
    def restart(self) -> None:
        self.timer.reset()

    def tick(self, wall: float, autopilot: AutopilotState, handshake_pending: bool) -> list[Outgoing]:
        if not self.timer.due("mode_arm", wall, MODE_ARM_RETRY_S) or handshake_pending:
            return []
        if self.mode_wanted is not None and autopilot.mode != self.mode_wanted:
            return [Outgoing(command_long(self.ts, self.tc, d.MAV_CMD_DO_SET_MODE,
                                          d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, self.mode_wanted))]
        if self.arm_wanted and not autopilot.armed:
            return [Outgoing(command_long(self.ts, self.tc, d.MAV_CMD_COMPONENT_ARM_DISARM, 1))]
        return []
