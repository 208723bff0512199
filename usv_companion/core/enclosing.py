"""Ellipse relations (paper Section 2.3): overlap, and one ellipse enclosing several.

"When two or more obstacles collide or are in close contact to each other, they can be
approximated as a single obstacle and enclosed by a larger ellipse." The planner merges
touching inflated ellipses with these (a gap narrower than the hull is closed), the daemon's
obstacle tracks and the camera tracker use the same minimum-volume enclosing ellipse.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional

import numpy as np

from .components import DisjointSets
from .geometry import signed_distance
from .types import EllipseObstacle


# --- minimum-volume enclosing ellipse ------------------------------------------------------
def enclosing_ellipse(points: np.ndarray, tol: float = 1e-3,
                      max_iter: int = 5000) -> tuple[float, float, float, float, float]:
    """(north, east, a, b, orientation) of an ellipse enclosing every point, a >= b >= 0.

    Khachiyan's minimum-volume enclosing ellipse with Todd-Yildirim away steps, run to a
    relative tolerance `tol` (area within about (1 + tol) of the optimum), then scaled about its
    centre so that every point satisfies level <= 0 exactly (the iteration alone only
    guarantees level <= tol). One point gives a = b = 0; collinear points a segment (b = 0).
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) == 0:
        raise ValueError("no points")
    if not np.all(np.isfinite(p)):
        raise ValueError("non-finite point")
    mean = p.mean(axis=0)
    q = p - mean
    scale = float(np.max(np.abs(q)))
    if scale == 0.0:
        return float(mean[0]), float(mean[1]), 0.0, 0.0, 0.0
    q = q / scale                                          # conditioning: unit-size cloud
    _, sv, vt = np.linalg.svd(q, full_matrices=False)
    if sv[1] <= 1e-9 * sv[0]:
        return _segment(mean, q, vt[0], scale)
    c, shape = _khachiyan(q, tol, max_iter)
    return _holding_every_point(q, c, shape, mean, scale)


def _holding_every_point(q: np.ndarray, c: np.ndarray, shape: np.ndarray, mean: np.ndarray,
                         scale: float) -> tuple[float, float, float, float, float]:
    """(north, east, a, b, orientation) of the ellipse (x - c)^T E (x - c) <= 1 on the
    normalised points q (x = (p - mean) / scale), scaled about c until it holds every point."""
    d = q - c
    worst = float(np.max(np.einsum("ij,jk,ik->i", d, shape, d)))
    if worst > 1.0:
        shape = shape / worst                              # guaranteed enclosure
    evals, evecs = np.linalg.eigh(shape)                   # ascending: major axis first
    a = scale / math.sqrt(evals[0])
    b = scale / math.sqrt(evals[1])
    major = evecs[:, 0]
    centre = mean + scale * c
    return float(centre[0]), float(centre[1]), float(a), float(b), _axis_angle(major[0], major[1])


def _segment(mean: np.ndarray, q: np.ndarray, direction: np.ndarray,
             scale: float) -> tuple[float, float, float, float, float]:
    """Degenerate MVEE of collinear points: the segment between the extreme projections."""
    s = q @ direction
    lo, hi = float(s.min()), float(s.max())
    centre = mean + scale * direction * 0.5 * (lo + hi)
    return (float(centre[0]), float(centre[1]), 0.5 * (hi - lo) * scale, 0.0,
            _axis_angle(direction[0], direction[1]))


def _khachiyan(q: np.ndarray, tol: float, max_iter: int) -> tuple[np.ndarray, np.ndarray]:
    """Centre c and shape matrix E, (x - c)^T E (x - c) <= 1 + O(tol), of the MVEE of q (n x 2)."""
    return _centre_and_shape(q, _khachiyan_weights(q, tol, max_iter, _initial_weights(q))[0])


def _khachiyan_weights(q: np.ndarray, tol: float, max_iter: int, start: np.ndarray) -> tuple[np.ndarray, bool]:
    """Khachiyan's weights on the points q (n x 2), iterated from `start` (n weights summing
    to 1) until optimal to a relative tolerance `tol` or for `max_iter` iterations, and
    whether they are optimal to `tol`.

    Each iteration needs g_i = x_i^T V^-1 x_i for every lifted point x_i = (p_i, 1), with
    V = sum_i u_i x_i x_i^T (3 x 3). In the plane g is a quadratic form in the point's
    coordinates: g_i = f_i . w with f_i = (x^2, 2xy, y^2, 2x, 2y, 1) and w the six distinct
    entries of V^-1. V's six distinct entries are the weighted moments M u (M: the 6 x n
    moments x^2, xy, y^2, x, y, 1), and V^-1 is its adjugate over its determinant, in Python
    floats. An iteration is then two products with a 6 x n matrix, where V from the lifted
    points, a LAPACK inverse and a three-operand einsum cost some four times as much (numpy's
    overhead per call is the cost at these sizes). V, V^-1 and g are still computed from the
    weights at every iteration: nothing but u is carried from one iteration to the next, so no
    rounding accumulates. (Rank-one Sherman-Morrison updates of V^-1 and g would need a fresh
    computation every few tens of iterations for that reason, and measured slower.) A singular
    V, impossible while the weighted points span the plane, raises as np.linalg.inv does.

    The first iteration's g comes from V^-1 and the lifted points (`_leverages`, the way every
    iteration's did): a symmetric point set (a row of equal hulls, cold started) has exact ties
    in g, which rounding decides, and this way they are decided as before. A later tie decided
    the other way gives other weights, within the same stopping rule.

    The away step capped at the point's weight (Todd and Yildirim's drop step) sets that weight
    to 0: u_k (1 + cap) - cap is 0 only up to rounding, and a leftover of 1e-17 would keep the
    point among those with weight for one more, empty, iteration. The indices of the points
    with weight change only there and where a Khachiyan step reaches a point without weight.

    The iteration is affine invariant, so the weights of an earlier, slightly different point
    set (the same samples of the same members, moved a little) are a good `start`: they are
    optimal already, or nearly (a warm start, `enclose_ellipses_warm`)."""
    n, dim = q.shape
    x, y = q[:, 0], q[:, 1]
    moments = np.vstack([x * x, x * y, y * y, x, y, np.ones(n)])
    quadratic = moments * _QUADRATIC
    u = start.copy()
    m = dim + 1.0
    held = (u > 0.0).nonzero()[0]
    for i in range(max_iter):
        if i == 0:
            g = _leverages(q, u)
        else:
            sxx, sxy, syy, sx, sy, s1 = (moments @ u).tolist()
            c00 = syy * s1 - sy * sy                       # cofactors of V (symmetric)
            c01 = sy * sx - sxy * s1
            c02 = sxy * sy - syy * sx
            det = sxx * c00 + sxy * c01 + sx * c02
            if det == 0.0:
                raise np.linalg.LinAlgError("Singular matrix")
            r = 1.0 / det
            g = np.array((c00 * r, c01 * r, (sxx * s1 - sx * sx) * r, c02 * r,
                          (sxy * sx - sxx * sy) * r, (sxx * syy - sxy * sxy) * r)) @ quadratic
        j = int(g.argmax())
        k = int(held[g[held].argmin()])
        gj, gk = float(g[j]), float(g[k])
        up, down = gj / m - 1.0, 1.0 - gk / m
        if max(up, down) <= tol:
            return u, True
        if up >= down:                                     # Khachiyan step toward point j
            step = (gj - m) / (m * (gj - 1.0))
            u *= 1.0 - step
            if u[j] == 0.0:
                u[j] = step
                held = (u > 0.0).nonzero()[0]
            else:
                u[j] += step
        else:                                              # away step: shed weight from k
            uk = float(u[k])
            cap = uk / (1.0 - uk) if uk < 1.0 else math.inf
            step = (m - gk) / (m * (gk - 1.0)) if gk > 1.0 else math.inf
            step = min(step, cap)
            u *= 1.0 + step
            left = float(u[k]) - step
            if step < cap and left > 0.0:
                u[k] = left
            else:                                          # a drop step: k's weight is 0
                u[k] = 0.0
                held = (u > 0.0).nonzero()[0]
    return u, False


#: the factors that make the moments (x^2, xy, y^2, x, y, 1) the quadratic-form terms of g
_QUADRATIC = np.array([[1.0], [2.0], [1.0], [2.0], [2.0], [1.0]])


def _leverages(q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """g_i = x_i^T V^-1 x_i of the lifted points x_i = (q_i, 1), V = sum_i u_i x_i x_i^T,
    from V^-1 and the lifted points (an inverse and an einsum)."""
    lifted = np.hstack([q, np.ones((len(q), 1))])
    v = (lifted * u[:, None]).T @ lifted
    return np.einsum("ij,jk,ik->i", lifted, np.linalg.inv(v), lifted)


def _centre_and_shape(q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre c and shape matrix E of the ellipse Khachiyan's weights u on q (n x 2) give."""
    c = u @ q
    cov = (q * u[:, None]).T @ q - np.outer(c, c)
    return c, np.linalg.inv(cov) / q.shape[1]


def _initial_weights(q: np.ndarray) -> np.ndarray:
    """Weights on the extreme points along four directions (a Kumar-Yildirim style start).

    Starting from a few extreme points instead of uniform weights saves most of the
    iterations; uniform weights remain the fallback when those points are collinear.
    """
    n = len(q)
    idx: set[int] = set()
    for direction in ((1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, -1.0)):
        s = q @ np.array(direction)
        idx.update((int(np.argmax(s)), int(np.argmin(s))))
    chosen = q[sorted(idx)]
    spread = np.linalg.svd(chosen - chosen.mean(axis=0), compute_uv=False)
    if len(chosen) < 3 or spread[1] <= 1e-6 * spread[0]:
        return np.full(n, 1.0 / n)
    u = np.zeros(n)
    u[sorted(idx)] = 1.0 / len(idx)
    return u


def _axis_angle(n: float, e: float) -> float:
    """Angle of an axis direction from north toward east, in (-pi/2, pi/2]."""
    return wrap_half_turn(math.atan2(e, n))


def wrap_half_turn(x: float) -> float:
    """Angle modulo pi into (-pi/2, pi/2] (an ellipse is symmetric under a half turn)."""
    y = math.fmod(x + 0.5 * math.pi, math.pi)
    if y <= 0.0:
        y += math.pi
    return y - 0.5 * math.pi


# --- ellipse-ellipse relations ---------------------------------------------------------------
def _frame(ob: EllipseObstacle) -> tuple[np.ndarray, np.ndarray]:
    """Centre and matrix L of the ellipse {centre + L w : |w| <= 1}."""
    c, s = math.cos(ob.orientation), math.sin(ob.orientation)
    return np.array([ob.north, ob.east]), np.array([[c * ob.a, -s * ob.b], [s * ob.a, c * ob.b]])


def _in_unit_frame(ob: EllipseObstacle, ref: EllipseObstacle) -> tuple[np.ndarray, np.ndarray]:
    """`ob` as {c + M w : |w| <= 1} in coordinates where `ref` is the unit disk."""
    c_ob, l_ob = _frame(ob)
    c_ref, l_ref = _frame(ref)
    inv = np.linalg.inv(l_ref)
    return inv @ (c_ob - c_ref), inv @ l_ob


def overlaps(e1: EllipseObstacle, e2: EllipseObstacle, margin: float = 0.0) -> bool:
    """True when the two ellipses, each grown by `margin`, intersect or touch (exact).

    An affine map takes `e2` to the unit disk and `e1` to another ellipse; they meet iff that
    ellipse comes within distance 1 of the origin (or contains it), which the exact
    point-to-ellipse distance of `core.geometry.signed_distance` decides (`_frame_distance`).
    """
    return _frame_distance(e1.inflated(margin), e2.inflated(margin)) <= _TOUCH


#: `overlaps`' threshold on `_frame_distance` (1 is tangency; the rest absorbs rounding)
_TOUCH = 1.0 + 1e-9


def _frame_distance(e1: EllipseObstacle, e2: EllipseObstacle) -> float:
    """Signed distance from the origin to `e1` mapped into `e2`'s unit-disk frame (<= 1: meet)."""
    # e1 in e2's unit frame, {c + M w}, M = diag(1/a2, 1/b2) R(phi1 - phi2) diag(a1, b1); the
    # image ellipse from M's singular values and left singular vector (2 x 2 closed form:
    # scalar arithmetic costs a small fraction of numpy's inv and svd on such small matrices)
    c2, s2 = math.cos(e2.orientation), math.sin(e2.orientation)
    x1, x2 = e1.north - e2.north, e1.east - e2.east
    cu, cv = (c2 * x1 + s2 * x2) / e2.a, (-s2 * x1 + c2 * x2) / e2.b
    d = e1.orientation - e2.orientation
    cd, sd = math.cos(d), math.sin(d)
    p, q = cd * e1.a / e2.a, -sd * e1.b / e2.a
    r, t = sd * e1.a / e2.b, cd * e1.b / e2.b
    E, F, G, H = 0.5 * (p + t), 0.5 * (p - t), 0.5 * (r + q), 0.5 * (r - q)
    big, small = math.hypot(E, H), math.hypot(F, G)
    theta = 0.5 * (math.atan2(H, E) + math.atan2(G, F))
    image = EllipseObstacle(0, cu, cv, big + small, max(abs(big - small), 1e-12), theta)
    return signed_distance(image, 0.0, 0.0)


def _reach(ob: EllipseObstacle, ref: EllipseObstacle, samples: int = 360) -> float:
    """Upper bound on max level-radius of `ob` in `ref`'s unit frame (<= 1: ob inside ref).

    The boundary point c + M w(theta) moves at most |M|_2 per radian, so the true maximum
    exceeds the sampled one by at most |M|_2 * pi / samples.
    """
    c, m = _in_unit_frame(ob, ref)
    th = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    pts = c[:, None] + m @ np.vstack([np.cos(th), np.sin(th)])
    return float(np.max(np.hypot(pts[0], pts[1]))) + float(np.linalg.norm(m, 2)) * math.pi / samples


def boundary_points(ob: EllipseObstacle, samples: int = 48) -> np.ndarray:
    """`samples` points (n x 2, north/east) evenly spaced in parameter on the boundary."""
    c, m = _frame(ob)
    th = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    return (c[:, None] + m @ np.vstack([np.cos(th), np.sin(th)])).T


def enclose_ellipses(members: list[EllipseObstacle], samples: int = 48, tol: float = 1e-3) -> EllipseObstacle:
    """One ellipse containing every member entirely (Section 2.3), id = smallest member id.

    MVEE of densely sampled member boundaries, then scaled about its centre until a bound on
    each member's farthest point (`_reach`) is inside: enclosure is guaranteed, not sampled.
    Velocity is the members' mean; the turn rate is zero (a merged shape does not rotate
    rigidly).
    """
    if len(members) == 1:
        return members[0]
    pts = np.vstack([boundary_points(ob, samples) for ob in members])
    n, e, a, b, phi = enclosing_ellipse(pts, tol=tol)
    merged = EllipseObstacle(0, n, e, a, max(b, 1e-9 * a), phi)
    grow = max(1.0, max(_reach(ob, merged) for ob in members))
    return EllipseObstacle(min(ob.id for ob in members), n, e, a * grow, merged.b * grow, phi,
                           float(np.mean([ob.vn for ob in members])),
                           float(np.mean([ob.ve for ob in members])), 0.0)


class WarmEnclosure(NamedTuple):
    """An enclosure of ellipses (`enclose_ellipses_warm`), the Khachiyan weights it came
    from, one per boundary sample of each member in order, and a bound on each member's
    farthest level-radius in it (`_reaches`, <= 1), both None when it came another way; and
    whether the weights were optimal to the tolerance (else the enclosure, which holds every
    member all the same, may be looser than a converged one: iterate on from `weights`)."""

    ellipse: EllipseObstacle
    weights: Optional[np.ndarray]
    reaches: Optional[np.ndarray]
    converged: bool = True


def enclose_ellipses_warm(members: tuple[EllipseObstacle, ...], samples: int = 48, tol: float = 1e-3,
                          start: Optional[np.ndarray] = None, max_iter: int = 5000) -> WarmEnclosure:
    """`enclose_ellipses` (Section 2.3) warm-started, with the same guarantee: every member
    lies entirely inside.

    The MVEE of the members' boundary samples is iterated from `start`, the weights an
    earlier call returned for the same members in the same order (they moved a little since:
    a few iterations, often none, instead of some hundreds), else from the usual start, for at
    most `max_iter` iterations (`converged` says whether that reached `tol`). Then
    scaled until the bound on each member's farthest point (`_reaches`, the bound of `_reach`
    for all members at once) is inside. Members without area (a or b zero) go the plain way
    (`enclose_ellipses`, no weights). Velocity: the members' mean; turn rate zero.
    """
    if len(members) == 1:
        return WarmEnclosure(members[0], None, None)
    if not all(ob.a > 0.0 and ob.b > 0.0 for ob in members):
        return WarmEnclosure(enclose_ellipses(list(members), samples, tol), None, None)
    pts = _stacked_boundary_points(members, samples)
    if not np.all(np.isfinite(pts)):
        raise ValueError("non-finite member")
    mean = pts.mean(axis=0)
    q = pts - mean
    scale = float(np.max(np.abs(q)))
    q = q / scale
    if start is None or len(start) != len(q):
        start = _initial_weights(q)
    u, converged = _khachiyan_weights(q, tol, max_iter, start)
    c, shape = _centre_and_shape(q, u)
    n, e, a, b, phi = _holding_every_point(q, c, shape, mean, scale)
    merged = EllipseObstacle(0, n, e, a, max(b, 1e-9 * a), phi)
    reaches = _reaches(members, merged)
    grow = max(1.0, float(np.max(reaches)))
    ellipse = EllipseObstacle(min(ob.id for ob in members), n, e, a * grow, merged.b * grow, phi,
                              sum(ob.vn for ob in members) / len(members),
                              sum(ob.ve for ob in members) / len(members), 0.0)
    return WarmEnclosure(ellipse, u, reaches / grow, converged)


def _unit_circle(samples: int) -> np.ndarray:
    """(2, samples) cosines and sines of `samples` angles evenly spaced from 0 (`boundary_points`)."""
    th = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    return np.vstack([np.cos(th), np.sin(th)])


def _frames_of(members: tuple[EllipseObstacle, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Centres (k x 2) and matrices L (k x 2 x 2) of `_frame` for every member at once."""
    k = len(members)
    centres = np.empty((k, 2))
    frames = np.empty((k, 2, 2))
    for i, ob in enumerate(members):
        c, s = math.cos(ob.orientation), math.sin(ob.orientation)
        centres[i] = ob.north, ob.east
        frames[i] = (c * ob.a, -s * ob.b), (s * ob.a, c * ob.b)
    return centres, frames


def _stacked_boundary_points(members: tuple[EllipseObstacle, ...], samples: int) -> np.ndarray:
    """`boundary_points` of every member, stacked in member order ((k * samples) x 2)."""
    centres, frames = _frames_of(members)
    pts = centres[:, :, None] + frames @ _unit_circle(samples)
    return pts.transpose(0, 2, 1).reshape(-1, 2)


def _reaches(members: tuple[EllipseObstacle, ...], ref: EllipseObstacle, samples: int = 360) -> np.ndarray:
    """`_reach` of every member in `ref`'s unit frame at once: upper bounds on each member's
    farthest level-radius (<= 1: that member lies inside `ref`).

    The sampled maximum of |c + M w(theta)| plus |M|_2 * pi / samples, as in `_reach`: the
    boundary point moves at most |M|_2 per radian."""
    c_ref, l_ref = _frame(ref)
    inv = np.linalg.inv(l_ref)
    centres, frames = _frames_of(members)
    offsets = (centres - c_ref) @ inv.T                     # member centres in ref's frame
    maps = inv @ frames                                      # member shapes in ref's frame
    pts = offsets[:, :, None] + maps @ _unit_circle(samples)
    farthest = np.max(np.hypot(pts[:, 0], pts[:, 1]), axis=1)
    return farthest + np.linalg.norm(maps, 2, axis=(1, 2)) * math.pi / samples


def touching_groups(obs: list[EllipseObstacle], margin: float = 0.0,
                    pair_cache: Optional[dict] = None,
                    clearances: Optional[dict] = None) -> list[list[int]]:
    """Indices of `obs` grouped into connected components of the `overlaps` relation.

    Sweep and prune: sorted by north, a pair is tested exactly only when the bounding circles
    (radius a + margin) of the two meet, so n scattered obstacles cost O(n log n) and the exact
    test runs only for near pairs. `pair_cache`, if given, maps (ellipse, ellipse) to the
    outcome of the exact test: pairs found in it are not tested again, and it is refilled with
    the pairs tested in this call (a caller that passes the same dict every step retests only
    the pairs that moved). `clearances`, if given, carries outcomes across calls for pairs that
    move (`_carried`, asked when `pair_cache` has no answer): keyed by the pair's ids, refilled
    with the clearances used or found in this call."""
    n = len(obs)
    sets = DisjointSets(n)
    previous = pair_cache if pair_cache is not None else {}
    tested: dict = {}
    kept: dict = {}
    order = sorted(range(n), key=lambda i: obs[i].north - obs[i].a)
    reach = [ob.a + margin for ob in obs]
    active: list[int] = []
    for i in order:
        oi = obs[i]
        low = oi.north - reach[i]
        active = [j for j in active if obs[j].north + reach[j] >= low]
        for j in active:
            oj = obs[j]
            r = reach[i] + reach[j]
            dn, de = oi.north - oj.north, oi.east - oj.east
            if dn * dn + de * de <= r * r and sets.find(i) != sets.find(j):
                key = (oi, oj)
                hit = previous.get(key)
                if hit is None and clearances is not None:
                    hit = _carried(oi, oj, margin, clearances, kept)
                if hit is None:
                    hit = overlaps(oi, oj, margin) if clearances is None else _tested(oi, oj, margin, kept)
                tested[key] = hit
                if hit:
                    sets.union(i, j)
        active.append(i)
    if pair_cache is not None:
        pair_cache.clear()
        pair_cache.update(tested)
    if clearances is not None:
        clearances.clear()
        clearances.update(kept)
    return sets.groups()


# --- outcomes carried across calls -----------------------------------------------------------
#: Relative allowance of a carried outcome: some 1000 times the 1e-9 tolerance of `overlaps`
#: and the rounding of `_frame_distance` (its distance root is exact to ~1e-9 of the image's
#: semi-minor axis, at most amax / amin of the pair, in frame units).
_ALLOW = 1e-6


class _Clearance(NamedTuple):
    """An exact test's outcome for the pair (first, second) and how far it holds (m)."""

    first: EllipseObstacle
    second: EllipseObstacle
    margin: float
    hit: bool
    clearance: float


def _carried(oi: EllipseObstacle, oj: EllipseObstacle, margin: float, carried: dict,
             kept: dict) -> Optional[bool]:
    """`overlaps(oi, oj, margin)` from the pair's clearance in `carried` if it holds, else None.

    An exact test at frame distance D (`_frame_distance` in e2's frame, semi-axes of the grown
    pair between amin and amax) leaves a clearance (`_tested`). Apart (D > 1): the Euclidean
    gap is at least (D - 1) amin. Meeting: a point of e1 lies at frame radius max(D, 0) in e2,
    so the ball of radius (1 - max(D, 0)) amin about it lies in e2. Both less the rounding
    allowance `_ALLOW` (1 + |D| + amax / amin) amin. An ellipse moves by at most `_moved_by`
    (Hausdorff); while the two moves since the test sum to less than the clearance, less the
    allowance `_ALLOW` amax (1 + amax / amin) of the pair as it is now, the gap stays open (or
    the ball shrunk by the moves still holds a point of e1) by more than the exact test could
    misjudge, so it would give the same outcome. Any pairing of old and new ellipses will do,
    so the pair is keyed and ordered by id.
    """
    now = (oi, oj) if oi.id <= oj.id else (oj, oi)
    key = (now[0].id, now[1].id)
    c = carried.get(key)
    if c is None or c.margin != margin:
        return None
    amax, amin = _axis_range(oi, oj, margin)
    if not amin > 0.0:
        return None
    moved = _moved_by(c.first, now[0], margin) + _moved_by(c.second, now[1], margin)
    if not moved < c.clearance - _ALLOW * amax * (1.0 + amax / amin):
        return None
    kept[key] = c
    return c.hit


def _tested(oi: EllipseObstacle, oj: EllipseObstacle, margin: float, kept: dict) -> bool:
    """`overlaps(oi, oj, margin)`, its clearance (`_carried`) noted in `kept`."""
    dist = _frame_distance(oi.inflated(margin), oj.inflated(margin))
    hit = dist <= _TOUCH
    amax, amin = _axis_range(oi, oj, margin)
    if amin > 0.0:
        clearance = (abs(1.0 - max(dist, 0.0)) - _ALLOW * (1.0 + abs(dist) + amax / amin)) * amin
        if clearance > 0.0:
            now = (oi, oj) if oi.id <= oj.id else (oj, oi)
            kept[(now[0].id, now[1].id)] = _Clearance(now[0], now[1], margin, hit, clearance)
    return hit


def _axis_range(e1: EllipseObstacle, e2: EllipseObstacle, margin: float) -> tuple[float, float]:
    """Largest and smallest semi-axis of the two ellipses grown by `margin`."""
    return (max(e1.a, e1.b, e2.a, e2.b) + margin, min(e1.a, e1.b, e2.a, e2.b) + margin)


def _moved_by(old: EllipseObstacle, new: EllipseObstacle, margin: float) -> float:
    """Bound on the Hausdorff distance between `old` and `new`, each grown by `margin`.

    c + R(phi) S w moves to c' + R(phi') S' w by at most |c' - c| + |phi' - phi| |S w|
    + |(S' - S) w|, with |S w| <= max(a, b) + margin and |(S' - S) w| <= max(|a' - a|, |b' - b|).
    """
    return (math.hypot(new.north - old.north, new.east - old.east)
            + abs(new.orientation - old.orientation) * (max(old.a, old.b) + margin)
            + max(abs(new.a - old.a), abs(new.b - old.b)))
