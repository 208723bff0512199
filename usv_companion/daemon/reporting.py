"""What the daemon tells people: STATUSTEXT on planner switches, a catch, entering an
inflated ellipse and the collision shield taking over (at most every `SHIELD_QUIET_S`; each
engagement is a decision-log event); NAMED_VALUE_FLOAT telemetry; the decision log's step records.

Sans I/O: `after_step(...)` returns the messages of one control step and adds its records.
"""

from __future__ import annotations

import math
from typing import Optional

from ..core.geometry import level
from ..core.types import Status, ThrustCommand
from ..mavlink import dialect as d
from ..mavlink.messages import statustext
from .outputs import Outgoing
from .records import DecisionLog

#: the shield may engage and let go several times in a second: it is said no more often than this
SHIELD_QUIET_S = 5.0


def text(severity: int, s: str) -> Outgoing:
    return Outgoing(statustext(severity, s))


class Reporter:
    def __init__(self, records: DecisionLog, catch_radius_m: float, inflation_m: float,
                 step_every: int, named_values_hz: float):
        self.records = records
        self.catch_radius_m, self.inflation_m = catch_radius_m, inflation_m
        self.step_every, self.named_values_hz = step_every, named_values_hz
        self.caught_t: Optional[float] = None
        self._inside: set[int] = set()
        self._last_named_t = -math.inf
        self._shielded = False
        self._shield_said_t = -math.inf

    def restart(self) -> None:
        """The autopilot restarted (a new run): a catch is news again."""
        self.caught_t = None
        self._inside = set()
        self._last_named_t = -math.inf
        self._shielded = False
        self._shield_said_t = -math.inf

    def after_step(self, t: float, pose, status: Status, cmd: ThrustCommand, target, obstacles,
                   steps: int) -> list[Outgoing]:
        out = []
        if status.switched:
            what = ("target" if status.obstacle_id is None else
                    f"limit cycle around obstacle {status.obstacle_id} ({status.direction})")
            out.append(text(d.MAV_SEVERITY_INFO, f"USV planner: {what}"))
            self.records.add("switch", t=t, trajectory="target" if status.obstacle_id is None else "limit_cycle",
                             obstacle_id=status.obstacle_id, direction=status.direction,
                             obstacles=[list(o) for o in obstacles])
        if target is not None and status.distance_to_target_m < self.catch_radius_m and self.caught_t is None:
            self.caught_t = t
            out.append(text(d.MAV_SEVERITY_NOTICE, f"USV target caught at t={t:.2f} s: keeping station"))
            self.records.add("event", t=t, event="caught")
        inside = {o.id for o in obstacles if level(o.inflated(self.inflation_m), pose.north, pose.east) < 0.0}
        for oid in inside - self._inside:
            out.append(text(d.MAV_SEVERITY_WARNING, f"USV inside obstacle {oid}: steering out"))
            self.records.add("event", t=t, event="inside", obstacle_id=oid)
        self._inside = inside
        shielded = status.mode == "shield"
        if shielded and not self._shielded:
            if t - self._shield_said_t >= SHIELD_QUIET_S:
                self._shield_said_t = t
                out.append(text(d.MAV_SEVERITY_WARNING, "USV collision shield: escaping a moving obstacle"))
            self.records.add("event", t=t, event="shield")
        self._shielded = shielded
        if steps % self.step_every == 0:
            self.records.add("step", t=t, north=pose.north, east=pose.east, yaw=pose.yaw,
                             vx=status.estimate[3], vy=status.estimate[4], omega=status.estimate[5],
                             target_north=None if target is None else target.north,
                             target_east=None if target is None else target.east, mode=status.mode,
                             obstacle_id=status.obstacle_id, desired_vn=status.desired_vn,
                             desired_ve=status.desired_ve, port_n=cmd.port_n, starboard_n=cmd.starboard_n,
                             s1=status.s1, s2=status.s2, distance_m=status.distance_to_target_m,
                             saturated=status.saturated)
        hz = self.named_values_hz
        if hz > 0 and t - self._last_named_t >= 1.0 / hz:
            self._last_named_t = t
            out += named_values(t, status, cmd)
        return out


def named_values(t: float, status: Status, cmd: ThrustCommand) -> list[Outgoing]:
    """NAMED_VALUE_FLOAT telemetry of one step (QGroundControl and MAVProxy can plot them)."""
    ms = int(t * 1000) & 0xFFFFFFFF
    dist = status.distance_to_target_m if math.isfinite(status.distance_to_target_m) else -1.0
    values = (("usv_dist", dist), ("usv_vdes", math.hypot(status.desired_vn, status.desired_ve)),
              ("usv_s1", status.s1), ("usv_s2", status.s2),
              ("usv_obst", -1.0 if status.obstacle_id is None else float(status.obstacle_id)),
              ("usv_fport", cmd.port_n), ("usv_fstbd", cmd.starboard_n))
    return [Outgoing(d.MAVLink_named_value_float_message(ms, name.encode(), _float32(v))) for name, v in values]


FLOAT32_MAX = 3.4028234663852886e38


def _float32(v: float) -> float:
    """A value a float32 field can carry (beyond its range: the largest float32 of that sign)."""
    v = float(v)
    return v if not math.isfinite(v) or abs(v) <= FLOAT32_MAX else math.copysign(FLOAT32_MAX, v)
