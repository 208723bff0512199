"""Thrust allocation: (surge force f, yaw moment T) to port and starboard propeller forces.

Inverts f = f_p + f_s, T = (f_p - f_s) B/2 (NED) with yaw priority (docs/paper-notes.md, 4): the differential part
D = 2T/B is clipped to what the pair can give (|D| <= F + R), then the common part is fitted
into what remains, so each propeller stays within [-R, F] (R: reverse limit, F: forward limit).

With unequal limits (F != R) a full differential leaves only one common part, (F - R)/2, so
yaw priority alone would push a boat that was asked to stop or back off forward (toward what it
is turning away from, as seen on random scenes). So the differential is further limited to keep
the common part on the requested side of zero: |D| <= 2R when f <= 0, |D| <= 2F when f >= 0
(for a boat that can push both ways).

A surge reserve k (a fraction of a propeller's limit L on the requested side, given by the
controller while the boat is slow to follow a desired velocity ahead: docs/planner.md, rule 13)
keeps a common part of at least min(|f|/2, k L): |D| <= 2 (L - min(|f|/2, k L)).
"""

from __future__ import annotations

import math
from typing import NamedTuple


class Allocation(NamedTuple):
    port_n: float
    starboard_n: float
    saturated: bool


def allocate(f: float, T: float, separation_m: float, max_forward_n: float,
             max_reverse_n: float, max_surge_n: float = math.inf,
             max_moment_nm: float = math.inf, surge_reserve: float = 0.0) -> Allocation:
    """Propeller forces for (f, T) with yaw priority, per-propeller and optional wrench limits;
    `surge_reserve` of a propeller's limit is kept for the common part (see above)."""
    f_req, T_req = f, T
    f = min(max(f, -max_surge_n), max_surge_n)
    T = min(max(T, -max_moment_nm), max_moment_nm)
    span = max_forward_n + max_reverse_n
    if max_forward_n > 0.0 and max_reverse_n > 0.0:
        span = min(span, 2.0 * (max_reverse_n if f <= 0.0 else max_forward_n))
    limit = max_forward_n if f > 0.0 else max_reverse_n
    if surge_reserve > 0.0 and f != 0.0 and limit > 0.0:
        kept = min(abs(f) / 2.0, surge_reserve * limit)
        span = min(span, 2.0 * (limit - kept))
    diff = 2.0 * T / separation_m
    diff_c = min(max(diff, -span), span)
    half = abs(diff_c) / 2.0
    lo, hi = -max_reverse_n + half, max_forward_n - half
    common = min(max(f / 2.0, lo), hi)
    saturated = diff_c != 2.0 * T_req / separation_m or common != f_req / 2.0
    return Allocation(common + diff_c / 2.0, common - diff_c / 2.0, saturated)
