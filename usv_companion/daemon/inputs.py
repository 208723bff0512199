"""MAVLink messages to core types: the vessel pose, the target, and vehicle time.

Every reader raises `BadInput` for a garbled, non-finite or out-of-range field; the daemon
counts and drops such messages, so they never reach the Pilot.
"""

from __future__ import annotations

import math
from typing import Optional

from ..core.types import Pose, TargetState
from ..mavlink import dialect as d
from ..mavlink.messages import POSE_MESSAGES, BadMessage, global_to_local
from .mission import Origin
from .plausibility import MAX_OBJECT_SPEED_MPS

#: a time_usec beyond ~30 years is UNIX epoch time, not time since boot
_EPOCH_US = 10 ** 15


class BadInput(BadMessage):
    """A message field that must not be used."""


def _finite(*values: float):
    for v in values:
        if not isinstance(v, (int, float)) or not math.isfinite(v):
            raise BadInput(f"non-finite field {v!r}")


def quaternion_yaw(q) -> float:
    """Heading (rad, clockwise from north) of a [w, x, y, z] NED attitude quaternion."""
    w, x, y, z = q
    _finite(w, x, y, z)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not 0.5 < norm < 1.5:
        raise BadInput(f"quaternion of norm {norm:.3f}")
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def message_time_s(msg) -> Optional[float]:
    """Vehicle time (s since boot) a message carries, or None.

    `time_boot_ms`, or a 64-bit `time_usec` below ~30 years (above, it is UNIX epoch time). A
    32-bit `time_usec` (SERVO_OUTPUT_RAW) wraps after 71.6 minutes and is not a clock.
    """
    t_ms = getattr(msg, "time_boot_ms", None)
    if t_ms is not None:
        return t_ms / 1000.0
    t_us = getattr(msg, "time_usec", None)
    if t_us is not None and 0 < t_us < _EPOCH_US and _is_64bit_time(msg):
        return t_us / 1e6
    return None


def _is_64bit_time(msg) -> bool:
    names, types = getattr(msg, "fieldnames", ()), getattr(msg, "fieldtypes", ())
    try:
        return types[names.index("time_usec")] == "uint64_t"
    except (ValueError, IndexError):
        return True                       # not a generated message (a test double): trust it


class VehicleClock:
    """The newest vehicle time seen on the autopilot's messages.

    Time moves forward with the messages. A time further than `max_forward_s` ahead, or more
    than `back_s` behind, is believed only when `confirm` messages in a row agree on the new
    timeline (within `agree_s` of each other): then a backward move counts as a restart of
    the autopilot (`reboots`). One message with an absurd time stamp changes nothing.
    After `expect_new_timeline` (the link heard the vehicle at a new address) a backward move
    of more than `rebase_s` (beyond the skew between message types) is put to the same
    confirmation, so a vehicle restarted less than `back_s` after it last spoke is still seen
    to restart.
    """

    def __init__(self, max_forward_s: float = 5.0, back_s: float = 1.0, confirm: int = 3,
                 agree_s: float = 1.0, rebase_s: float = 0.1):
        self.now: Optional[float] = None
        self.reboots = 0
        self.jumps_refused = 0
        self.max_forward_s, self.back_s, self.confirm, self.agree_s = max_forward_s, back_s, confirm, agree_s
        self.rebase_s = rebase_s
        self._candidate: Optional[tuple[float, int]] = None     # (newest time, messages)
        self._rebase = False

    def expect_new_timeline(self) -> None:
        self._rebase = True

    def observe(self, msg) -> Optional[float]:
        t = message_time_s(msg)
        if t is None:
            return self.now
        back = min(self.rebase_s, self.back_s) if self._rebase else self.back_s
        if self.now is None or self.now - back <= t <= self.now + self.max_forward_s:
            self._rebase = False
            if self.now is None or t > self.now:
                self.now = t
            self._candidate = None
            return self.now
        c = self._candidate
        if c is not None and abs(t - c[0]) <= self.agree_s:
            c = (max(t, c[0]), c[1] + 1)
        else:
            c = (t, 1)
            self.jumps_refused += 1
        self._candidate = c
        if c[1] >= self.confirm:
            if c[0] < self.now:
                self.reboots += 1                # the autopilot restarted: follow its clock
            self.now, self._candidate, self._rebase = c[0], None, False
        return self.now


class PoseInput:
    """Assembles (t, Pose) from the configured source; `feed` returns a pose newer than the
    last one `used`, or None."""

    def __init__(self, source: str, max_attitude_age_s: float = 0.2):
        self.source = source
        self.origin: Optional[Origin] = None
        self._yaw: Optional[tuple[float, float]] = None     # (t, yaw) from ATTITUDE
        self.max_attitude_age_s = max_attitude_age_s
        self.last_t: Optional[float] = None
        self.wanted = POSE_MESSAGES.get(source, ())

    def feed(self, msg) -> Optional[tuple[float, Pose]]:
        kind = msg.get_type()
        if kind == "ATTITUDE":
            _finite(msg.yaw)
            self._yaw = (msg.time_boot_ms / 1000.0, msg.yaw)
            return None
        if self.source == "odometry" and kind == "ODOMETRY":
            if msg.frame_id not in (d.MAV_FRAME_LOCAL_NED, d.MAV_FRAME_LOCAL_FRD):
                raise BadInput(f"ODOMETRY frame {msg.frame_id} is not local NED")
            _finite(msg.x, msg.y)
            return self._new(msg.time_usec / 1e6, Pose(msg.x, msg.y, quaternion_yaw(msg.q)))
        if self.source == "local_position" and kind == "LOCAL_POSITION_NED":
            _finite(msg.x, msg.y)
            return self._with_attitude(msg.time_boot_ms / 1000.0, msg.x, msg.y)
        if self.source == "global_position" and kind == "GLOBAL_POSITION_INT":
            if self.origin is None:
                return None
            if not (-90e7 <= msg.lat <= 90e7 and -180e7 <= msg.lon <= 180e7) or (msg.lat == 0 and msg.lon == 0):
                raise BadInput("GLOBAL_POSITION_INT without a fix")
            n, e = global_to_local(self.origin.lat_deg, self.origin.lon_deg, msg.lat / 1e7, msg.lon / 1e7)
            return self._with_attitude(msg.time_boot_ms / 1000.0, n, e, None if msg.hdg == 0xFFFF else math.radians(msg.hdg / 100.0))
        return None

    def _with_attitude(self, t: float, north: float, east: float, fallback_yaw: Optional[float] = None):
        if self._yaw is not None and abs(t - self._yaw[0]) <= self.max_attitude_age_s:
            yaw = self._yaw[1]
        elif fallback_yaw is not None:
            yaw = fallback_yaw
        else:
            return None
        return self._new(t, Pose(north, east, yaw))

    def _new(self, t: float, pose: Pose):
        if self.last_t is not None and t <= self.last_t:
            return None                          # a repeat or out-of-order pose
        return t, pose

    def used(self, t: float) -> None:
        """The pose of time t was used: later ones must be newer (a rejected one sets nothing)."""
        self.last_t = t


class TargetInput:
    """The target from FOLLOW_TARGET, another system's GLOBAL_POSITION_INT, or the mission.

    Reports come in the order of their own time stamps (`stamp`): one no newer than the last
    taken is refused (a replay or a reordered datagram would move the target back, and a
    target that jumped back onto the vessel was once "caught" that way by the wire fuzz),
    unless it is more than `SENDER_RESTART_S` older (the sender restarted its clock)."""

    SENDER_RESTART_S = 10.0

    def __init__(self, source: str, system_id: Optional[int] = None, motion=None):
        self.source, self.system_id, self.motion = source, system_id, motion
        self.origin: Optional[Origin] = None
        self.state: Optional[TargetState] = None
        self.t: Optional[float] = None
        self.stamp: Optional[float] = None         # the last taken report's own time stamp (s)

    def restart(self) -> None:
        """The autopilot restarted: its clock, and so its reports' stamps, start again."""
        self.state = self.t = self.stamp = None

    def feed(self, msg) -> bool:
        """Take a message; True when it updated the target."""
        kind = msg.get_type()
        if self.origin is None or self.source in ("camera", "mission"):
            return False
        if self.source == "follow_target" and kind == "FOLLOW_TARGET":
            if not msg.est_capabilities & 1:
                return False                     # no position estimate
            vn = ve = 0.0
            if msg.est_capabilities & 2:
                _finite(msg.vel[0], msg.vel[1])
                vn, ve = msg.vel[0], msg.vel[1]
            return self._set(msg.timestamp / 1000.0, msg.lat, msg.lon, vn, ve)
        if self.source == "system" and kind == "GLOBAL_POSITION_INT" and msg.get_srcSystem() == self.system_id:
            return self._set(msg.time_boot_ms / 1000.0, msg.lat, msg.lon, msg.vx / 100.0, msg.vy / 100.0)
        return False

    def _set(self, t, lat, lon, vn, ve) -> bool:
        if self.stamp is not None and self.stamp - self.SENDER_RESTART_S < t <= self.stamp:
            raise BadInput(f"target report stamped {t:.3f} s, not after the last ({self.stamp:.3f} s)")
        if not (-90e7 <= lat <= 90e7 and -180e7 <= lon <= 180e7):
            raise BadInput("target position out of range")
        if abs(vn) > MAX_OBJECT_SPEED_MPS or abs(ve) > MAX_OBJECT_SPEED_MPS:
            raise BadInput(f"target velocity beyond {MAX_OBJECT_SPEED_MPS:g} m/s")
        n, e = global_to_local(self.origin.lat_deg, self.origin.lon_deg, lat / 1e7, lon / 1e7)
        self.state, self.t, self.stamp = TargetState(n, e, vn, ve), t, t
        return True

    def at(self, t: float, max_age_s: float = 5.0) -> Optional[TargetState]:
        """The target at vehicle time t: extrapolated at its velocity, None if too old."""
        if self.source == "mission":
            return self.motion.state(t) if self.motion is not None else None
        if self.state is None or self.t is None or t - self.t > max_age_s:
            return None
        dt = max(t - self.t, 0.0)
        s = self.state
        return TargetState(s.north + s.vn * dt, s.east + s.ve * dt, s.vn, s.ve)
