"""The output stage's rate limit on the propeller commands (`output.max_command_rate_per_s`).

The sliding-mode law answers a planner switch (a new obstacle, the target, a blend) with a step
of the wanted force, which on a light boat is a step of the whole command range: full-scale RC
jumps (1000 <-> 2000 µs) and propellers reversing several times a second. `CommandSlew` lets
each propeller's normalised command (-1..1) move at most `rate_per_s` per second of vehicle
time; the Pilot is told the forces that were really commanded (`Pilot.set_applied`), so its
estimate stays true and its integrators do not wind up.

A stop is never slowed down: after one (`reset`) the limit starts again from zero thrust.

Sans I/O, pure.
"""

from __future__ import annotations

from typing import Optional

from ..core.types import ThrustCommand
from ..core.vessel import ThrusterCurve

#: vehicle time (s) beyond which a gap between steps counts as this long (a stall is no licence
#: for a full-scale step)
MAX_SLEW_GAP_S = 0.2


class CommandSlew:
    def __init__(self, rate_per_s: float, curve: ThrusterCurve, period_s: float):
        """`period_s`: the design control period (the first step after a reset moves this long)."""
        if not rate_per_s > 0.0:
            raise ValueError("rate_per_s must be positive")
        self.rate, self.curve, self.period = rate_per_s, curve, min(period_s, MAX_SLEW_GAP_S)
        self.last: tuple[float, float] = (0.0, 0.0)     # port, starboard commands sent last
        self.last_t: Optional[float] = None

    def reset(self) -> None:
        """The propellers were stopped: the next command starts from zero."""
        self.last, self.last_t = (0.0, 0.0), None

    def limit(self, t: float, cmd: ThrustCommand) -> tuple[ThrustCommand, bool]:
        """`cmd` with each command moved at most rate x dt from the last one; True if limited."""
        dt = self.period if self.last_t is None else min(max(t - self.last_t, 0.0), MAX_SLEW_GAP_S)
        step = self.rate * dt
        want = (cmd.port_cmd, cmd.starboard_cmd)
        got = tuple(min(max(w, p - step), p + step) for w, p in zip(want, self.last))
        self.last, self.last_t = got, t
        if got == want:
            return cmd, False
        return ThrustCommand(self.curve.force(got[0]), self.curve.force(got[1]), got[0], got[1]), True
