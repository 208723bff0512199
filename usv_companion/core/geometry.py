"""Ellipse geometry: the level function of Eq. 9, line-of-sight intersection (Remark 1, in
parametric form: docs/paper-notes.md, 2.7) and the signed Euclidean distance to an ellipse boundary."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from .types import EllipseObstacle


def normalised(ob: EllipseObstacle, north: float, east: float) -> tuple[float, float]:
    """Point in the ellipse's normalised frame: (u, v) with ell = u^2 + v^2 - 1 (Eq. 9)."""
    x1, x2 = north - ob.north, east - ob.east
    c, s = math.cos(ob.orientation), math.sin(ob.orientation)
    return (c * x1 + s * x2) / ob.a, (-s * x1 + c * x2) / ob.b


def level(ob: EllipseObstacle, north: float, east: float) -> float:
    """Eq. 9: ell(x1, x2) < 0 inside, 0 on the boundary, > 0 outside."""
    u, v = normalised(ob, north, east)
    return u * u + v * v - 1.0


def segment_entry(ob: EllipseObstacle, n0: float, e0: float, n1: float, e1: float) -> Optional[float]:
    """Where the segment p0 + s (p1 - p0), s in [0, 1], meets the ellipse, or None.

    Returns the smallest s in [0, 1] at which the segment is inside the ellipse; 0 when p0 is
    already inside. The quadratic |u0 + s du|^2 = 1 replaces Remark 1's slope form, which fails
    when the line is vertical (x = x_t).
    """
    u0, v0 = normalised(ob, n0, e0)
    u1, v1 = normalised(ob, n1, e1)
    return unit_disc_entry(u0, v0, u1, v1)


def unit_disc_entry(u0: float, v0: float, u1: float, v1: float) -> Optional[float]:
    """`segment_entry` in the ellipse's normalised frame, where the ellipse is the unit disc."""
    du, dv = u1 - u0, v1 - v0
    A = du * du + dv * dv
    C = u0 * u0 + v0 * v0 - 1.0
    if C <= 0.0:
        return 0.0
    if A == 0.0:
        return None
    B = u0 * du + v0 * dv
    disc = B * B - A * C
    if disc < 0.0:
        return None
    s = (-B - math.sqrt(disc)) / A
    return s if 0.0 <= s <= 1.0 else None


def segment_entries(n0: float, e0: float, n1: float, e1: float, centres_n: np.ndarray,
                    centres_e: np.ndarray, cos_phi: np.ndarray, sin_phi: np.ndarray,
                    a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Vectorised `segment_entry` for many ellipses: s per ellipse, NaN where it misses."""
    x1, x2 = n0 - centres_n, e0 - centres_e
    u0 = (cos_phi * x1 + sin_phi * x2) / a
    v0 = (-sin_phi * x1 + cos_phi * x2) / b
    dn, de = n1 - n0, e1 - e0
    du = (cos_phi * dn + sin_phi * de) / a
    dv = (-sin_phi * dn + cos_phi * de) / b
    A = du * du + dv * dv
    B = u0 * du + v0 * dv
    C = u0 * u0 + v0 * v0 - 1.0
    disc = B * B - A * C
    with np.errstate(invalid="ignore", divide="ignore"):
        s = (-B - np.sqrt(disc)) / A
    s = np.where((disc >= 0.0) & (s >= 0.0) & (s <= 1.0), s, np.nan)
    return np.where(C <= 0.0, 0.0, s)


def signed_distance(ob: EllipseObstacle, north: float, east: float) -> float:
    """Signed Euclidean distance from a point to the ellipse boundary (negative inside).

    Closest point by Eberly's robust bisection on the quarter ellipse.
    """
    x1, x2 = north - ob.north, east - ob.east
    c, s = math.cos(ob.orientation), math.sin(ob.orientation)
    p, q = abs(c * x1 + s * x2), abs(-s * x1 + c * x2)
    a, b = ob.a, ob.b
    swap = b > a
    if swap:
        a, b, p, q = b, a, q, p
    inside = (p / a) ** 2 + (q / b) ** 2 < 1.0
    d = _distance_first_quadrant(a, b, p, q)
    return -d if inside else d


def _distance_first_quadrant(a: float, b: float, p: float, q: float) -> float:
    """Distance from (p, q), p, q >= 0, to the ellipse (x/a)^2 + (y/b)^2 = 1 with a >= b.

    A point within 1e-9 b of the major axis is taken as on it (the distance is 1-Lipschitz, so
    by at most that much): nearer, the root search's s + 1 cancels to nothing."""
    if q > 1e-9 * b:
        if p > 0.0:
            z0, z1 = p / a, q / b
            g = z0 * z0 + z1 * z1 - 1.0
            if g == 0.0:
                return 0.0
            r0 = (a / b) ** 2
            sv = _root(r0, z0, z1, g)
            x0 = r0 * p / (sv + r0)
            x1 = q / (sv + 1.0)
            return math.hypot(x0 - p, x1 - q)
        return abs(q - b)
    # on the major axis
    num, den = a * p, a * a - b * b
    if num < den:
        xr = num / den
        x0 = a * xr
        x1 = b * math.sqrt(max(1.0 - xr * xr, 0.0))
        return math.hypot(x0 - p, x1)
    return abs(p - a)


def _root(r0: float, z0: float, z1: float, g: float) -> float:
    """Root of G(s) = (r0 z0/(s + r0))^2 + (z1/(s + 1))^2 - 1 on s > -1 (Eberly).

    G is convex and decreasing there, so Newton's method from a point with G >= 0 climbs
    monotonically to the root; bisection guards the rare case where it stalls.
    """
    lo = z1 - 1.0
    hi = math.hypot(r0 * z0, z1) - 1.0 if g > 0.0 else 0.0
    s = lo
    for _ in range(60):
        n0, n1 = r0 * z0 / (s + r0), z1 / (s + 1.0)
        gv = n0 * n0 + n1 * n1 - 1.0
        if gv <= 0.0:
            return s                             # at the root to rounding
        if not math.isfinite(gv):
            break
        dg = -2.0 * (n0 * n0 / (s + r0) + n1 * n1 / (s + 1.0))
        step = -gv / dg
        s += step
        if step <= 1e-15 * (1.0 + abs(s)):
            return s
    for _ in range(200):                         # fallback: plain bisection
        s = 0.5 * (lo + hi)
        n0, n1 = r0 * z0 / (s + r0), z1 / (s + 1.0)
        gv = n0 * n0 + n1 * n1 - 1.0
        if gv > 0.0:
            lo = s
        else:
            hi = s
        if hi - lo <= 1e-15 * (1.0 + abs(s)):
            break
    return s
