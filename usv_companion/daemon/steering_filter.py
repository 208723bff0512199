"""The output stage's steering filter (`output.steering_filter_s`).

At the daemon's 40-50 Hz the sliding-mode law can alternate the sign of the yaw moment from one
step to the next on a boat whose yaw answers at once (Rover's motorboat SITL: steering
override 1450 / 1545 µs every other step, about 20 reversals a second, just outside Rover's dead
zone). `SteeringFilter` passes the common part of the two propeller commands (the throttle)
unchanged and lets the differential part (the steering, (port - starboard) / 2) follow the
Pilot's through a first-order low-pass of time constant `time_constant_s`: an alternation at the
control rate is damped by about tau / dt, a steady turn passes whole. The Pilot is told the
forces really commanded (`Pilot.set_applied`, not as saturation: its integrators go on).

A stop restarts the filter from zero steering (`reset`). Sans I/O, pure.
"""

from __future__ import annotations

import math
from typing import Optional

from ..core.types import ThrustCommand
from ..core.vessel import ThrusterCurve

#: vehicle time (s) beyond which a gap between steps counts as this long
MAX_FILTER_GAP_S = 0.2


class SteeringFilter:
    def __init__(self, time_constant_s: float, curve: ThrusterCurve, period_s: float):
        if not time_constant_s > 0.0:
            raise ValueError("time_constant_s must be positive")
        self.tau, self.curve, self.period = time_constant_s, curve, min(period_s, MAX_FILTER_GAP_S)
        self.steering = 0.0                   # the differential command sent last
        self.last_t: Optional[float] = None

    def reset(self) -> None:
        """The propellers were stopped: steering starts again from zero."""
        self.steering, self.last_t = 0.0, None

    def filter(self, t: float, cmd: ThrustCommand) -> tuple[ThrustCommand, bool]:
        """`cmd` with its steering part low-passed; True if that changed it."""
        dt = self.period if self.last_t is None else min(max(t - self.last_t, 0.0), MAX_FILTER_GAP_S)
        self.last_t = t
        throttle = (cmd.port_cmd + cmd.starboard_cmd) / 2.0
        want = (cmd.port_cmd - cmd.starboard_cmd) / 2.0
        self.steering += (1.0 - math.exp(-dt / self.tau)) * (want - self.steering)
        port = min(max(throttle + self.steering, -1.0), 1.0)
        stbd = min(max(throttle - self.steering, -1.0), 1.0)
        if abs(port - cmd.port_cmd) < 1e-9 and abs(stbd - cmd.starboard_cmd) < 1e-9:
            return cmd, False
        return ThrustCommand(self.curve.force(port), self.curve.force(stbd), port, stbd), True
