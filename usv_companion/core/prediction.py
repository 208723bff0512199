"""Which ellipses block the vessel's way to the target (paper Section 2.4, Step 2, Remark 1),
judged on predicted motion rather than on the present instant.

The paper tests the straight line of sight (LOS) from the vessel to the target against each
ellipse *now*. For a moving obstacle that is too late (it is engaged when it already blocks,
often within the vessel's stopping distance) and too early (one that will have crossed by the
time the vessel gets there is circled anyway). Here the vessel is assumed to run straight at the
target at its cruise speed V; relative to an obstacle moving at v_o it then moves at
w = V u - v_o (u the unit LOS). The obstacle blocks if that relative straight run enters its
ellipse within the horizon (and before the vessel would reach the target): in the ellipse's
normalised frame a segment-versus-unit-disc test, the same quadratic as the static LOS test
(`geometry.unit_disc_entry`). A spinning obstacle sweeps more than its ellipse: over the horizon
its minor axis is widened toward the major one by (a - b) min(1, |phi_dot| tau).

With no horizon (`horizon_s: 0`) every obstacle is judged now, as in the paper.

The entry is reported as the distance the vessel runs before it (V times the entry time), so
static and moving obstacles compare on one scale, and with the relative direction w, from which
the rotation sense is chosen (the shorter way around in the obstacle's own frame passes behind a
crossing obstacle).
"""

from __future__ import annotations

import math
from typing import Optional

from .geometry import unit_disc_entry
from .types import EllipseObstacle

#: Below these an obstacle counts as static (m/s, rad/s).
STILL_SPEED = 1e-3
STILL_SPIN = 1e-3


def is_moving(ob: EllipseObstacle) -> bool:
    return math.hypot(ob.vn, ob.ve) > STILL_SPEED or abs(ob.turn_rate) > STILL_SPIN


def may_come_within(ob: EllipseObstacle, north: float, east: float, reach: float, horizon_s: float) -> bool:
    """Whether `ob` may come nearer than `reach` to (north, east) within `horizon_s`: its
    bounding circle (centre, max(a, b)) grown by its own travel at its speed over the horizon."""
    travel = math.hypot(ob.vn, ob.ve) * horizon_s
    return math.hypot(ob.north - north, ob.east - east) - max(ob.a, ob.b) - travel < reach


def blocking_entry(ob: EllipseObstacle, north: float, east: float, tn: float, te: float,
                   speed: float, horizon_s: float, shrink: float = 1.0, cs=None, moving=None
                   ) -> Optional[tuple[float, float, float]]:
    """(entry distance m, relative direction north, east) if `ob` blocks, else None.

    `shrink` scales the semi-axes for the test (a just-released obstacle re-engages only on a
    slightly smaller ellipse). Rules of `blocks`: an ellipse holding the target never blocks;
    one holding the vessel blocks only while the relative motion points further in. `cs`
    (cos, sin of the orientation) and `moving` (`is_moving(ob)`) may be given precomputed.
    """
    dn, de = tn - north, te - east
    los = math.hypot(dn, de)
    if los == 0.0:
        return None
    c, s = cs if cs is not None else (math.cos(ob.orientation), math.sin(ob.orientation))
    a, b = ob.a * shrink, ob.b * shrink
    x1, x2 = north - ob.north, east - ob.east
    y1, y2 = tn - ob.north, te - ob.east
    ut, vt = (c * y1 + s * y2) / a, (-s * y1 + c * y2) / b
    if ut * ut + vt * vt <= 1.0:
        return None                                 # the target is inside: it cannot be avoided
    if speed <= 0.0 or horizon_s <= 0.0 or not (is_moving(ob) if moving is None else moving):
        u0, v0 = (c * x1 + s * x2) / a, (-s * x1 + c * x2) / b
        entry = unit_disc_entry(u0, v0, ut, vt)
        if entry is None or not _points_in(u0, v0, ut - u0, vt - v0, entry):
            return None
        return entry * los, dn, de
    tau = min(horizon_s, los / speed)
    wn, we = speed * dn / los - ob.vn, speed * de / los - ob.ve
    b_eff = b + (a - b) * min(1.0, abs(ob.turn_rate) * tau)
    u0, v0 = (c * x1 + s * x2) / a, (-s * x1 + c * x2) / b_eff
    du, dv = (c * wn + s * we) * tau / a, (-s * wn + c * we) * tau / b_eff
    entry = unit_disc_entry(u0, v0, u0 + du, v0 + dv)
    if entry is None or not _points_in(u0, v0, du, dv, entry):
        return None
    return speed * tau * entry, wn, we


def _points_in(u0: float, v0: float, du: float, dv: float, entry: float) -> bool:
    """False when the vessel is inside (entry 0) and its motion points out of the ellipse."""
    return not (entry == 0.0 and u0 * du + v0 * dv >= 0.0)


def rotation_sense(ob: EllipseObstacle, north: float, east: float, dn: float, de: float) -> int:
    """+1 (Omega > 0, clockwise on a north-up map) or -1: the shorter way around `ob` for motion
    along (dn, de), sigma = sign(u0 x du) in the ellipse's normalised frame."""
    c, s = math.cos(ob.orientation), math.sin(ob.orientation)
    x1, x2 = north - ob.north, east - ob.east
    u0, v0 = (c * x1 + s * x2) / ob.a, (-s * x1 + c * x2) / ob.b
    du, dv = (c * dn + s * de) / ob.a, (-s * dn + c * de) / ob.b
    return 1 if u0 * dv - v0 * du >= 0.0 else -1
