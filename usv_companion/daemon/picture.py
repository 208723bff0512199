"""The daemon's picture of the scene: the local origin, the target and the obstacles.

Sans I/O: `feed(msg, t)` routes an input message (obstacle reports, the target) to its reader;
`obstacles(t)` is what the Pilot sees at vehicle time t. Readers raise `BadMessage` for fields
they cannot use, the plausibility checks for values that cannot be true (an obstacle 1e38 m
away or wide, a time stamp far from the vehicle clock); the caller drops and counts them.
"""

from __future__ import annotations

from typing import Optional

from ..core.types import EllipseObstacle
from ..mavlink import dialect as d
from ..mavlink.messages import BadMessage, ellipse_from_message
from .inputs import TargetInput, VehicleClock, message_time_s
from .mission import Mission, Origin
from .obstacle_sources import (ais_has_turn_rate, ais_has_velocity, ellipse_from_ais,
                               ellipses_from_obstacle_distance)
from .plausibility import check_obstacle, check_target, check_time
from .records import DecisionLog
from .tracks import ObstacleTracks


class Picture:
    def __init__(self, mission: Mission, records: DecisionLog, camera=None, clock: Optional[VehicleClock] = None):
        self.m, self.records, self.camera = mission, records, camera
        self.clock = clock
        inp = mission.inputs
        self.target = TargetInput(inp.target, inp.target_system, inp.target_motion)
        self.tracks = self._new_tracks()
        self.origin: Optional[Origin] = None
        self.origin_source: Optional[str] = None

    def _new_tracks(self) -> ObstacleTracks:
        return ObstacleTracks(expire_after_s=self.m.inputs.obstacle_expiry_s,
                              merge_margin_m=self.m.pilot.planner.inflation_m)

    def restart(self) -> None:
        """The autopilot restarted: its obstacle reports start afresh."""
        self.tracks = self._new_tracks()
        self.target.restart()

    # --- origin ----------------------------------------------------------------------------
    def set_origin(self, origin: Origin, source: str, t: Optional[float] = None) -> bool:
        """Take a local origin; HOME_POSITION only when there is none yet. True if taken."""
        if self.origin is not None and source == "HOME_POSITION":
            return False
        self.origin, self.origin_source = origin, source
        self.target.origin = origin
        self.records.add("event", event="origin", source=source, lat=origin.lat_deg, lon=origin.lon_deg)
        return True

    # --- reports ---------------------------------------------------------------------------
    def feed(self, msg, t: Optional[float], estimate: Optional[tuple[float, float, float]],
             from_autopilot: bool = True) -> None:
        """An obstacle or target message at vehicle time t; `estimate` is the latest estimated
        (north, east, yaw), which places range-sensor returns. A target report from another
        system than the autopilot carries that system's clock: it is stamped on arrival."""
        kind = msg.get_type()
        sources = self.m.inputs.obstacles
        if kind == "USV_ELLIPSE_OBSTACLE" and "ellipse" in sources:
            if msg.flags & d.USV_ELLIPSE_FLAGS_REMOVED:
                self.tracks.remove("ellipse", msg.id)
            else:
                ob = ellipse_from_message(msg)
                check_obstacle(ob)
                has_vel = bool(msg.flags & (d.USV_ELLIPSE_FLAGS_VELOCITY_VALID | d.USV_ELLIPSE_FLAGS_STATIC))
                if self.tracks.update("ellipse", msg.id, ob, self._stamp(t, msg, "USV_ELLIPSE_OBSTACLE"),
                                      has_vel) is None:
                    raise BadMessage(f"obstacle {msg.id} disagrees with its track (held for a second report)")
        elif kind == "AIS_VESSEL" and "ais" in sources and self.origin is not None:
            mmsi, ob = ellipse_from_ais(msg, self.origin.lat_deg, self.origin.lon_deg)
            check_obstacle(ob)
            if self.tracks.update("ais", mmsi, ob, t if t is not None else 0.0, ais_has_velocity(msg),
                                  ais_has_turn_rate(msg)) is None:
                raise BadMessage(f"AIS vessel {mmsi} disagrees with its track (held for a second report)")
        elif kind == "OBSTACLE_DISTANCE" and "obstacle_distance" in sources:
            if estimate is not None:                 # placed with the latest estimated pose
                n, e, yaw = estimate
                found = ellipses_from_obstacle_distance(msg, n, e, yaw)
                for ob in found:
                    check_obstacle(ob)
                self.tracks.update_unkeyed("range", found, self._stamp(t, msg, "OBSTACLE_DISTANCE"))
        else:
            before = (self.target.state, self.target.t, self.target.stamp)
            if self.target.feed(msg):
                try:
                    check_target(self.target.state)
                    if not from_autopilot and self._now() is not None:
                        self.target.t = self._now()
                    check_time(self.target.t, self._now(), "target")
                except BadMessage:
                    self.target.state, self.target.t, self.target.stamp = before
                    raise

    def _now(self) -> Optional[float]:
        return None if self.clock is None else self.clock.now

    def _stamp(self, t: Optional[float], msg, what: str) -> float:
        """The report's own time (checked against the vehicle clock), else the clock's."""
        stamp = message_or(t, msg)
        check_time(stamp, self._now(), what)
        return stamp

    def obstacles(self, t: float) -> list[EllipseObstacle]:
        """The obstacles at vehicle time t: tracks (merged when touching, if configured), the
        chart, the camera's."""
        inp = self.m.inputs
        obs = list(self.tracks.active(t) if inp.merge_touching else self.tracks.extrapolated(t))
        if "chart" in inp.obstacles:
            obs += list(inp.chart)
        if self.camera is not None and "camera" in inp.obstacles:
            obs += self.camera.obstacles_at(t)
        return obs


def message_or(t: Optional[float], msg) -> float:
    """The message's own vehicle time if it has one, else the clock's."""
    mt = message_time_s(msg)
    return mt if mt is not None else (t if t is not None else 0.0)
