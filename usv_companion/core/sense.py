"""Which way round a moving obstacle: the shorter way, unless it runs into another (rule 15).

The paper fixes the rotation sense at a switch as sigma = sign(u0 x du) (Section 2.4, Step 3),
the shorter way round for the motion along the line of sight; the safe mode takes that motion
relative to a moving obstacle (`prediction.rotation_sense`). Neither looks at what lies on that
way. Against a moving obstacle that matters: the gap between it and another obstacle it is
heading for closes while the vessel goes round, and a vessel sent into that gap is squeezed
between the two (`s1_00511_crossing`: the shorter way round a crosser led between it and the
static obstacle it was about to pass over; the vessel ended spinning in the gap and was hit).

`way_round_clearance` rolls the vessel out kinematically along the limit cycle of one sense
(Eq. 17 with its final gain and rate, the vessel at the field's velocity limited to a given
speed, the obstacle and the others each carried along at their velocity and spin) until the
obstacle no longer blocks the way to the target (the planner's release, rule 5) or for the
horizon, and returns the least clearance it keeps from the other obstacles on the way. The
planner runs each way at the cycle's tangential speed and at half of it, and keeps the
shorter sense unless its way comes nearer than the clearance (rule 1) to another obstacle and
the other way keeps at least that much more (`clearer_sense`).
"""

from __future__ import annotations

import math
from typing import Container, Sequence

from .fields import LimitCycleField
from .prediction import blocking_entry, may_come_within
from .ramps import QuinticRamp
from .types import EllipseObstacle, TargetState


def way_round_clearance(ob: EllipseObstacle, sigma: int, rate: float, gain: float, north: float,
                        east: float, target: TargetState, others: Sequence[EllipseObstacle], cap: float,
                        speed: float, horizon_s: float, step_s: float = 0.1) -> float:
    """The least clearance lower bound (m) to `others` of a kinematic run along the limit cycle
    of `ob` in the sense `sigma` at rate |Omega_bar| `rate` and gain k_bar `gain`, from the
    vessel at (north, east) at no more than `speed`, the obstacles at their present positions
    carried along, until `ob` no longer blocks the way to `target` (`prediction.blocking_entry`
    at the cap `cap`, the planner's release) or for `horizon_s`.

    Clearance to an ellipse with semi-axes (a, b) at normalised radius rho is at least
    min(a, b) (rho - 1), negative inside. inf when no other obstacle is given."""
    if not others:
        return math.inf
    field = LimitCycleField(ob, 0.0, QuinticRamp(0.0, 0.0, gain, gain), QuinticRamp(0.0, 0.0, rate, rate), sigma)
    terms = [(o, math.cos(o.orientation), math.sin(o.orientation), min(o.a, o.b)) for o in others]
    least = math.inf
    n, e = north, east
    for k in range(1, max(1, int(math.ceil(horizon_s / step_s))) + 1):
        t = (k - 1) * step_s
        vn, ve = field.velocity(n, e, t)
        asked = math.hypot(vn, ve)
        if asked > speed:
            vn, ve = vn * speed / asked, ve * speed / asked
        n += vn * step_s
        e += ve * step_s
        t += step_s
        if blocking_entry(ob.at(t), n, e, target.north + target.vn * t, target.east + target.ve * t,
                          cap, horizon_s) is None:
            break                        # released: the way to the target clears this obstacle
        for o, co, so, small in terms:
            y1 = n - (o.north + o.vn * t)
            y2 = e - (o.east + o.ve * t)
            if o.turn_rate:
                phi = o.orientation + o.turn_rate * t
                co, so = math.cos(phi), math.sin(phi)
            u = (co * y1 + so * y2) / o.a
            v = (-so * y1 + co * y2) / o.b
            least = min(least, (math.sqrt(u * u + v * v) - 1.0) * small)
    return least


def others_in_reach(ob: EllipseObstacle, hull: Sequence[EllipseObstacle], members: Container[int],
                    north: float, east: float, cap: float, horizon_s: float) -> list[EllipseObstacle]:
    """The obstacles of `hull` other than `members` that a run of `horizon_s` at `cap` from
    (north, east) could come near, each allowed its own travel over the horizon."""
    reach = cap * horizon_s
    return [o for o in hull if o.id not in members and may_come_within(o, north, east, reach, horizon_s)]


def clearer_sense(ob: EllipseObstacle, sigma: int, rates: tuple[float, float], gain_per_rate: float,
                  north: float, east: float, target: TargetState, others: Sequence[EllipseObstacle],
                  cap: float, speeds: Sequence[float], horizon_s: float, keep_m: float) -> int:
    """`sigma`, or -sigma where the way round in `sigma` comes within `keep_m` of another
    obstacle and the way round in -sigma keeps at least `keep_m` more clearance.

    Each way is run at each of `speeds` and judged by the least clearance of those runs: a way
    round a moving obstacle is a race with the others, which a vessel slower than the cycle
    asks (accelerating, turning, saturated) can lose where a fast one does not.
    `rates`: |Omega_bar| for (sigma, -sigma) (an opposing spin raises it, `Planner._cycle_rate`);
    the gain k_bar is `gain_per_rate` times the rate, as at the switch."""
    if not others:
        return sigma

    def clearance(sense: int, rate: float) -> float:
        return min(way_round_clearance(ob, sense, rate, gain_per_rate * rate, north, east, target,
                                       others, cap, speed, horizon_s) for speed in speeds)

    first = clearance(sigma, rates[0])
    if first >= keep_m:
        return sigma
    return -sigma if clearance(-sigma, rates[1]) >= first + keep_m else sigma
