"""The control step: one Pilot step per new pose, inside the geofence, never non-finite.

Sans I/O. `outside_geofence(pose)` says whether to hold; `step(t, pose, target, obstacles)`
returns a `StepResult`: a command to send, or the reason there is none (the Pilot refused its
input, a non-finite result, an estimate that has run away).

The Pilot's estimator predicts from one pose to the next with the vessel model; over a long
gap (the daemon fell behind and acts on the newest pose only) that prediction is not to be
trusted (its midpoint step is unstable beyond ~0.3 s at this vessel's damping), so a gap
longer than `MAX_STEP_GAP_S` restarts the estimate from the new pose, and so does any refused
step: the next one starts afresh instead of every later one being refused.

Falling behind, the daemon also slows down: when the Pilot steps less often than every
`SLOW_DOWN_AFTER` design periods (an average over about a second of vehicle time), the
propeller limits shrink in proportion, down to `MIN_THRUST_SCALE` of the mission's; a slower
boat overshoots less between late commands. `thrust_scale` says where it stands. The
normalised propeller commands always come from the vessel's real thruster curve, so a lower
limit means less thrust on every profile.
The Pilot's vessel has its propeller limits scaled by `safety.max_thrust_fraction`. With
`output.steering_filter_s` its steering part first passes the low-pass of
`steering_filter.SteeringFilter`; with `output.max_command_rate_per_s` the command then passes
the rate limit of `slew.CommandSlew` (the Pilot is told what was really commanded); a stop or
restart starts both from zero.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections import Counter
from dataclasses import dataclass
from typing import Optional

from ..core.obstacles import ObstacleSet
from ..core.pilot import Pilot, PilotConfig
from ..core.types import Pose, Status, ThrustCommand
from ..core.vessel import ThrusterCurve
from ..identify.excitation import ExcitationProgram
from .mission import Mission
from .slew import CommandSlew
from .steering_filter import SteeringFilter

log = logging.getLogger(__name__)

#: above this many obstacles the Pilot gets an ObstacleSet (spatial index) instead of a list
OBSTACLE_SET_ABOVE = 16
#: vehicle time (s) between two Pilot steps beyond which the estimate restarts
MAX_STEP_GAP_S = 0.2
#: an estimated speed this many times the plausible one means the estimate ran away
RUNAWAY_FACTOR = 3.0
#: slowing down when behind: full thrust up to this many design periods between steps ...
SLOW_DOWN_AFTER = 2.0
#: ... and never below this share of the mission's thrust, in steps of THRUST_SCALE_STEP
#: (each change is announced)
MIN_THRUST_SCALE = 0.5
THRUST_SCALE_STEP = 0.1
#: weight of one step's interval in the running average
INTERVAL_AVERAGING = 0.05
#: vehicle time the control rate must stay better before the thrust limit goes back up
SPEED_UP_AFTER_S = 2.0


def point_in_polygon(n: float, e: float, poly) -> bool:
    inside = False
    for (n1, e1), (n2, e2) in zip(poly, poly[1:] + poly[:1]):
        if (e1 > e) != (e2 > e) and n < n1 + (e - e1) * (n2 - n1) / (e2 - e1):
            inside = not inside
    return inside


def vessel_limited(mission: Mission, scale: float = 1.0) -> PilotConfig:
    """The Pilot's configuration with propeller limits scaled by safety.max_thrust_fraction
    (times `scale`)."""
    frac = mission.safety.max_thrust_fraction * scale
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
    def __init__(self, mission: Mission, counters: Counter, max_speed_mps: float = math.inf,
                 max_yaw_rate: float = math.inf, design_period_s: Optional[float] = None):
        self.mission = mission
        #: with an `excitation:` section the identification manoeuvres fly instead of the Pilot
        #: (open loop, same step signature; docs/identify.md)
        self.program = mission.excitation is not None
        self.pilot = Pilot(vessel_limited(mission)) if not self.program else ExcitationProgram(
            mission.excitation, mission.pilot.vessel, mission.safety.geofence, mission.safety.max_thrust_fraction)
        self.curve = mission.pilot.vessel.thrusters          # the real propellers
        self.geofence = list(mission.safety.geofence)
        self.counters = counters
        self.max_speed, self.max_yaw_rate = max_speed_mps, max_yaw_rate
        self.design_period_s = design_period_s or 1.0 / mission.link.stream_rate_hz
        self.last_t: Optional[float] = None
        rate = mission.output.max_command_rate_per_s
        #: the output stage's rate limit (None: unlimited; not for an open-loop program)
        self.slew = None if rate is None or self.program else CommandSlew(rate, self.curve, self.design_period_s)
        tau = mission.output.steering_filter_s
        #: the output stage's steering low-pass (None: none; not for an open-loop program)
        self.steering = None if tau is None or self.program else SteeringFilter(tau, self.curve, self.design_period_s)
        self.interval_s = self.design_period_s
        self.thrust_scale = 1.0
        self._faster_since: Optional[float] = None

    def resume(self, why: str = "failsafe") -> None:
        """After a gap (failsafe, restart, the operator's takeover): the estimate restarts from
        the next pose (an excitation program stops, or skips to its next manoeuvre)."""
        if self.program:
            self.pilot.resume(why)
        else:
            self.pilot.resume()
        self.last_t = None
        if self.slew is not None:
            self.slew.reset()
        if self.steering is not None:
            self.steering.reset()

    def announcements(self) -> list[str]:
        """What the excitation program has to say to the operator since the last call."""
        return self.pilot.announcements() if self.program else []

    def outside_geofence(self, pose: Pose) -> bool:
        return bool(self.geofence) and not point_in_polygon(pose.north, pose.east, self.geofence)

    def step(self, t: float, pose: Pose, target, obstacles) -> StepResult:
        """One Pilot step (the caller has checked the geofence)."""
        if self.last_t is not None and not self.program:
            gap = t - self.last_t
            if gap > MAX_STEP_GAP_S:
                self.counters["estimate_restarted_after_gap"] += 1
                self.pilot.resume()
            self.interval_s += INTERVAL_AVERAGING * (min(gap, MAX_STEP_GAP_S) - self.interval_s)
        self.last_t = t
        try:
            cmd, status = self.pilot.step(t, pose, target,
                                          ObstacleSet(obstacles) if len(obstacles) > OBSTACLE_SET_ABOVE else obstacles)
        except (ValueError, ArithmeticError) as exc:   # the Pilot's documented refusals
            self.counters["pilot_refused"] += 1
            log.warning("pilot refused a step at t=%.3f: %s; its estimate restarts", t, exc)
            self.resume()
            return StepResult(None, refused=f"pilot refused: {exc}")
        if not cmd.is_finite():                        # belt and braces: never command non-finite
            self.counters["non_finite_command"] += 1
            self.resume()
            return StepResult(None, refused="non-finite command")
        vx, vy, w = status.estimate[3:6] if not self.program else (0.0, 0.0, 0.0)
        if math.hypot(vx, vy) > RUNAWAY_FACTOR * self.max_speed or abs(w) > RUNAWAY_FACTOR * self.max_yaw_rate:
            self.counters["estimate_ran_away"] += 1
            log.warning("estimate ran away at t=%.3f (v = %.3g m/s, r = %.3g rad/s): restarting it",
                        t, math.hypot(vx, vy), w)
            self.resume()
            return StepResult(None, refused="estimate ran away")
        c = self.curve                                  # commands of the real thruster curve
        cmd = ThrustCommand(cmd.port_n, cmd.starboard_n, c.command(cmd.port_n), c.command(cmd.starboard_n))
        filtered = limited = False
        if self.steering is not None:
            cmd, filtered = self.steering.filter(t, cmd)
        if self.slew is not None:
            cmd, limited = self.slew.limit(t, cmd)
            if limited:
                self.counters["command_rate_limited"] += 1
        if filtered or limited:                         # the Pilot predicts with what was sent
            self.pilot.set_applied(cmd.port_n, cmd.starboard_n, saturated=limited)
        return StepResult(cmd, status)

    def adapt(self) -> Optional[float]:
        """Slow down (or back up) to the control rate achieved; the new scale if it changed.

        Down at once, up only after `SPEED_UP_AFTER_S` of vehicle time of better rates, and
        neither for less than three quarters of a step (no flapping between levels)."""
        if self.program:
            return None                          # open loop: no control rate to keep up
        behind = self.interval_s / (SLOW_DOWN_AFTER * self.design_period_s)
        raw = min(1.0, max(MIN_THRUST_SCALE, 1.0 / behind)) if behind > 0 else 1.0
        band = 0.75 * THRUST_SCALE_STEP
        if raw > self.thrust_scale + band or (raw == 1.0 and self.thrust_scale < 1.0):
            if self._faster_since is None:
                self._faster_since = self.last_t
            if self.last_t is None or self.last_t - self._faster_since < SPEED_UP_AFTER_S:
                return None
        elif raw >= self.thrust_scale - band:
            self._faster_since = None
            return None
        self._faster_since = None
        want = round(round(raw / THRUST_SCALE_STEP) * THRUST_SCALE_STEP, 2)   # a few levels only
        if want == self.thrust_scale:
            return None
        self.thrust_scale = want
        self.pilot.config = vessel_limited(self.mission, self.thrust_scale)
        self.counters["thrust_scale_changes"] += 1
        return self.thrust_scale
