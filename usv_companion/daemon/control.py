"""The control step: one Pilot step per new pose, inside the geofence, never non-finite.

Sans I/O. `outside_geofence(pose)` says whether to hold; `step(t, pose, target, obstacles)`
returns a `StepResult`: a command to send, or the reason there is none (the Pilot refused its
input, a non-finite result).
The Pilot's vessel has its propeller limits scaled by `safety.max_thrust_fraction`.
"""

from __future__ import annotations

import dataclasses
import logging
from collections import Counter
from dataclasses import dataclass
from typing import Optional

from ..core.obstacles import ObstacleSet
from ..core.pilot import Pilot, PilotConfig
from ..core.types import Pose, Status, ThrustCommand
from ..core.vessel import ThrusterCurve
from .mission import Mission

log = logging.getLogger(__name__)

#: above this many obstacles the Pilot gets an ObstacleSet (spatial index) instead of a list
OBSTACLE_SET_ABOVE = 16


def point_in_polygon(n: float, e: float, poly) -> bool:
    inside = False
    for (n1, e1), (n2, e2) in zip(poly, poly[1:] + poly[:1]):
        if (e1 > e) != (e2 > e) and n < n1 + (e - e1) * (n2 - n1) / (e2 - e1):
            inside = not inside
    return inside


def vessel_limited(mission: Mission) -> PilotConfig:
    """The Pilot's configuration with propeller limits scaled by safety.max_thrust_fraction."""
    frac = mission.safety.max_thrust_fraction
    pilot = mission.pilot
    if frac >= 1.0:
        return pilot
    v = pilot.vessel
    pts = tuple((c, f * frac) for c, f in v.thrusters.points)
    return dataclasses.replace(pilot, vessel=dataclasses.replace(v, thrusters=ThrusterCurve(pts)))


@dataclass(frozen=True)
class StepResult:
    command: Optional[ThrustCommand]          # None: stop the propellers
    status: Optional[Status] = None
    refused: Optional[str] = None             # why there is no command


class ControlStep:
    def __init__(self, mission: Mission, counters: Counter):
        self.pilot = Pilot(vessel_limited(mission))
        self.geofence = list(mission.safety.geofence)
        self.counters = counters

    def resume(self) -> None:
        """After a gap (failsafe, restart): the estimate restarts from the next pose."""
        self.pilot.resume()

    def outside_geofence(self, pose: Pose) -> bool:
        return bool(self.geofence) and not point_in_polygon(pose.north, pose.east, self.geofence)

    def step(self, t: float, pose: Pose, target, obstacles) -> StepResult:
        """One Pilot step (the caller has checked the geofence)."""
        try:
            cmd, status = self.pilot.step(t, pose, target,
                                          ObstacleSet(obstacles) if len(obstacles) > OBSTACLE_SET_ABOVE else obstacles)
        except (ValueError, ArithmeticError) as exc:   # the Pilot's documented refusals
            self.counters["pilot_refused"] += 1
            log.warning("pilot refused a step at t=%.3f: %s", t, exc)
            return StepResult(None, refused=f"pilot refused: {exc}")
        if not cmd.is_finite():                        # belt and braces: never command non-finite
            self.counters["non_finite_command"] += 1
            return StepResult(None, refused="non-finite command")
        return StepResult(cmd, status)
