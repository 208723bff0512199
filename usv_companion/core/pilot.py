"""`Pilot`: estimator, planner, sliding-mode controller and allocation in one deterministic step.

    command, status = pilot.step(t, pose, target, obstacles)

`t` is vehicle time (s, strictly increasing), `pose` the measured pose, `target` the target's
position and velocity (None: idle, zero thrust), `obstacles` the ellipses known at t
(uninflated; a sequence or an ObstacleSet). No I/O, no clock. Non-finite inputs and time going
backwards raise ValueError before any state changes; the same t again returns the last answer.
In safe mode the allocated propeller pair passes the collision shield (`shield.py`, rule 14 of
docs/planner.md) before it is sent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

from .allocation import allocate
from .controller import ControllerConfig, SlidingModeController
from .estimator import EstimatorConfig, StateEstimator
from .model import body_accelerations, forces_to_wrench
from .planner import Planner, PlannerConfig, max_yaw_rate
from .shield import CollisionShield
from .types import EllipseObstacle, Pose, Status, TargetState, ThrustCommand
from .vessel import Vessel


#: the allocation's limits: separation (m), forward and reverse propeller limits (N), surge
#: force (N) and yaw moment (N m) limits
Limits = tuple[float, float, float, float, float]


@dataclass(frozen=True)
class PilotConfig:
    vessel: Vessel = field(default_factory=Vessel)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)


class Pilot:
    def __init__(self, config: PilotConfig):
        self.config = config
        v = config.vessel
        self.estimator = StateEstimator(v.model, config.estimator)
        self.planner = Planner(config.planner, v)
        self.controller = SlidingModeController(v.model, config.controller, v.min_turn_speed_mps,
                                                config.planner.speed_cap_mps)
        self._t: Optional[float] = None
        self._applied = (0.0, 0.0)     # (f, T) of the last command actually allocated
        self._saturated = False
        self._last: Optional[tuple[ThrustCommand, Status]] = None
        self._limits_of: Optional[tuple[Vessel, Limits]] = None   # `_allocation_limits`
        p = config.planner
        check_s, escape_s = shield_horizons(v, p.shield_check_s, p.shield_escape_s)
        self.shield = (CollisionShield(v.model, v.separation_m, v.max_forward_n, v.max_reverse_n,
                                       p.inflation_m + p.shield_margin_m, check_s, escape_s,
                                       time_constant_s=v.thruster_time_constant_s)
                       if p.shield and not p.paper_mode else None)

    def step(self, t: float, pose: Pose, target: Optional[TargetState],
             obstacles: Sequence[EllipseObstacle] = ()) -> tuple[ThrustCommand, Status]:
        isfinite = math.isfinite
        if not (isfinite(t) and isfinite(pose.north) and isfinite(pose.east) and isfinite(pose.yaw)):
            _require_finite("t", t)
            _require_finite("pose", pose.north, pose.east, pose.yaw)
        if target is not None and not (isfinite(target.north) and isfinite(target.east)
                                       and isfinite(target.vn) and isfinite(target.ve)):
            _require_finite("target", target.north, target.east, target.vn, target.ve)
        if self._t is not None and t <= self._t:
            if self._last is not None and t == self._t:
                return self._last
            raise ValueError(f"time went backwards: {t} after {self._t}")
        dt = 0.0 if self._t is None else t - self._t
        self._t = t
        est = self.estimator.update(t, pose, *self._applied)
        n, e, yaw, vx, vy, w, cn, ce = est
        if target is None:
            return self._idle(t, est)
        c, s = math.cos(yaw), math.sin(yaw)
        heading = (c, s)
        vel = (vx * c - vy * s + cn, vx * s + vy * c + ce)

        planner, controller = self.planner, self.controller
        switched = planner.update(t, n, e, vel, target, obstacles)
        F, dF, ddF0 = planner.derivatives(n, e, t, vel)
        Fw = (F[0] - cn, F[1] - ce)                # desired velocity through the water
        controller.integrate(dt, yaw, vx, vy, Fw, self._saturated, heading)
        model = self.config.vessel.model

        def ddF_of_f(f: float):
            ax, ay, _ = body_accelerations(model, vx, vy, w, f, 0.0)
            acc = (ax * c - ay * s - w * (vx * s + vy * c), ax * s + ay * c + w * (vx * c - vy * s))
            ja = planner.along(n, e, t, F, acc)
            return ddF0[0] + ja[0], ddF0[1] + ja[1]

        bow_limit = planner.bow_speed_limit(n, e, yaw, t) - (cn * c + ce * s)   # through the water
        out = controller.compute(yaw, vx, vy, w, Fw, dF, ddF_of_f, bow_limit, heading)
        vessel = self.config.vessel
        if not (math.isfinite(out.f) and math.isfinite(out.T)):
            raise ArithmeticError(f"controller produced a non-finite wrench at t={t}")
        alloc = allocate(out.f, out.T, *self._allocation_limits(vessel),
                         controller.surge_reserve(yaw, vx, Fw, heading))
        port, starboard = alloc.port_n, alloc.starboard_n
        self._saturated = alloc.saturated
        escape = (self.shield.guard(est, (port, starboard), obstacles, self._applied)
                  if self.shield is not None else None)
        if escape is not None:          # the integrators do not wind up on thrust not asked for
            port, starboard = escape
            self._saturated = True
        self._applied = forces_to_wrench(port, starboard, vessel.separation_m)
        cmd = ThrustCommand(port, starboard, vessel.thrusters.command(port), vessel.thrusters.command(starboard))
        plan = planner.plan
        assert plan is not None                    # set by the first update
        mode = "shield" if escape is not None else "guard" if out.mode == "guard" else plan.kind
        status = Status(t=t, mode=mode, obstacle_id=plan.obstacle_id, direction=plan.direction,
                        desired_vn=F[0], desired_ve=F[1], surge_force_n=self._applied[0],
                        yaw_moment_nm=self._applied[1], s1=out.s1, s2=out.s2,
                        saturated=self._saturated,
                        distance_to_target_m=math.hypot(target.north - n, target.east - e),
                        switched=switched, estimate=est[:6])
        self._last = (cmd, status)
        return cmd, status

    def _allocation_limits(self, vessel: Vessel) -> Limits:
        """(separation, forward and reverse limits, surge force and yaw moment limits) of the
        vessel in force, read once per vessel (the propeller limits are properties of its
        thruster curve; the daemon replaces `config` when it limits the thrust)."""
        kept = self._limits_of
        if kept is None or kept[0] is not vessel:
            kept = self._limits_of = (vessel, (vessel.separation_m, vessel.max_forward_n, vessel.max_reverse_n,
                                               vessel.max_surge_force_n, vessel.max_yaw_moment_nm))
        return kept[1]

    def set_applied(self, port_n: float, starboard_n: float, saturated: bool = True) -> None:
        """The propellers got other forces than the last step's command (an output stage
        limited or filtered it): the estimator predicts the next pose with these; with
        `saturated` (a limit) the controller counts the step as saturated (its integrators do
        not wind up on thrust that was not given), without it (a filter that only delays the
        command) the integrators go on."""
        _require_finite("applied thrust", port_n, starboard_n)
        self._applied = forces_to_wrench(port_n, starboard_n, self.config.vessel.separation_m)
        self._saturated = self._saturated or saturated

    def resume(self):
        """After a failsafe gap: restart the estimate from the next pose and clear the
        controller's integrators; the plan is kept (its ramps and blend restart at the next
        switch)."""
        self.estimator = StateEstimator(self.config.vessel.model, self.config.estimator)
        self.controller = SlidingModeController(self.config.vessel.model, self.config.controller,
                                                self.config.vessel.min_turn_speed_mps,
                                                self.config.planner.speed_cap_mps)
        self._t = None
        self._applied = (0.0, 0.0)
        self._saturated = False
        self._last = None
        if self.shield is not None:
            self.shield.active = False

    def _idle(self, t, est):
        self._applied = (0.0, 0.0)
        status = Status(t=t, mode="idle", obstacle_id=None, direction=None, desired_vn=0.0,
                        desired_ve=0.0, surge_force_n=0.0, yaw_moment_nm=0.0, s1=0.0, s2=0.0,
                        saturated=False, distance_to_target_m=math.nan, estimate=est[:6])
        self._last = (ThrustCommand.zero(), status)
        return self._last


def shield_horizons(vessel: Vessel, check_s: float, escape_s: float) -> tuple[float, float]:
    """(check, escape) horizons of the collision shield (rule 14) for `vessel`: at least the
    time it needs for a quarter turn at its top yaw rate (`planner.max_yaw_rate`), and twice
    that for the escapes, so that a boat that turns slowly is warned while a turn away can still
    take it clear; the configured ones where they are longer (the paper's vessel turns a
    quarter in 0.84 s, inside the default 1 s and 2 s; the campaign's 2 m workboat needs 1.94 s).
    A vessel that cannot turn keeps the configured ones."""
    rate = max_yaw_rate(vessel)
    quarter = 0.5 * math.pi / rate if rate > 0.0 else 0.0
    return max(check_s, quarter), max(escape_s, 2.0 * quarter)


def _require_finite(name: str, *values: float):
    for v in values:
        if not math.isfinite(v):
            raise ValueError(f"{name} has a non-finite value: {values}")
