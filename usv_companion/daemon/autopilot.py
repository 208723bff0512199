"""What the daemon knows of its autopilot: whether it was found, armed and mode, the vehicle
clock, restarts, and when it last spoke (for the wall-clock watchdog).

Sans I/O: `observe(msg, wall)` takes every message from the autopilot and returns what changed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from ..mavlink import dialect as d
from .inputs import VehicleClock


@dataclass
class Changes:
    """What one autopilot message changed."""

    found: bool = False                 # the first heartbeat
    restarted: bool = False             # the vehicle clock went back: a reboot or a new simulator
    mode_changed: bool = False
    armed_changed: bool = False
    notes: list = field(default_factory=list)


class AutopilotState:
    def __init__(self, target_system: int, target_component: int):
        self.target_system, self.target_component = target_system, target_component
        self.clock = VehicleClock()
        self.seen_wall: Optional[float] = None      # wall time of the first heartbeat
        self.last_rx_wall: Optional[float] = None   # wall time of its last message of any kind
        self.armed = False
        self.mode: Optional[int] = None             # custom mode of the last heartbeat

    @property
    def found(self) -> bool:
        return self.seen_wall is not None

    def is_autopilot(self, msg) -> bool:
        """True for a message from the configured system and autopilot component (or any
        component of it when target_component is 0)."""
        return msg.get_srcSystem() == self.target_system and \
            self.target_component in (0, msg.get_srcComponent())

    def observe(self, msg, wall: float) -> Changes:
        """An autopilot message: liveness, clock, and a heartbeat's arming and mode."""
        ch = Changes()
        self.last_rx_wall = wall
        reboots = self.clock.reboots
        self.clock.observe(msg)
        ch.restarted = self.clock.reboots != reboots
        if msg.get_type() == "HEARTBEAT":
            ch.found = self.seen_wall is None
            if ch.found:
                self.seen_wall = wall
            armed = bool(msg.base_mode & d.MAV_MODE_FLAG_SAFETY_ARMED)
            mode = msg.custom_mode if msg.base_mode & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else None
            ch.armed_changed, ch.mode_changed = armed != self.armed, mode != self.mode
            self.armed, self.mode = armed, mode
        return ch

    def forget_state(self) -> None:
        """Arming and mode unknown again (a new peer speaks for the vehicle)."""
        self.armed, self.mode = False, None

    def silent(self, wall: float, limit_s: float) -> bool:
        """True when the autopilot, once heard, has said nothing for more than `limit_s`."""
        return self.last_rx_wall is not None and wall - self.last_rx_wall > limit_s
