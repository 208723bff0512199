"""Ellipse relations (paper Section 2.3): overlap, and one ellipse enclosing several.

"When two or more obstacles collide or are in close contact to each other, they can be
approximated as a single obstacle and enclosed by a larger ellipse." The planner merges
touching inflated ellipses with these (a gap narrower than the hull is closed), the daemon's
obstacle tracks and the camera tracker use the same minimum-volume enclosing ellipse.
"""

from __future__ import annotations

import functools
import itertools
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


def _khachiyan_weights(q: np.ndarray, tol: float, max_iter: int, start: np.ndarray,
                       first_by_inverse: bool = True) -> tuple[np.ndarray, bool]:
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
    overhead per call is the cost at these sizes; np.dot has less of it than the @ operator,
    for the same BLAS product). V, V^-1 and g are still computed from the
    weights at every iteration: nothing but u is carried from one iteration to the next, so no
    rounding accumulates. (Rank-one Sherman-Morrison updates of V^-1 and g would need a fresh
    computation every few tens of iterations for that reason, and measured slower.) A singular
    V, impossible while the weighted points span the plane, raises as np.linalg.inv does.

    The first iteration's g comes from V^-1 and the lifted points (`_leverages`, the way every
    iteration's did) unless `first_by_inverse` is False: a symmetric point set (a row of equal
    hulls, cold started) has exact ties in g, which rounding decides, and this way they are
    decided as before. A later tie decided the other way gives other weights, within the same
    stopping rule. A warm start (`enclose_ellipses_warm`) takes the quadratic form from the
    first iteration on: its points are the last ones moved, not a symmetric set, and the
    inverse and einsum cost as much as the rest of a warm start that is optimal already.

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
        if i == 0 and first_by_inverse:
            g = _leverages(q, u)
        else:
            sxx, sxy, syy, sx, sy, s1 = np.dot(moments, u).tolist()
            c00 = syy * s1 - sy * sy                       # cofactors of V (symmetric)
            c01 = sy * sx - sxy * s1
            c02 = sxy * sy - syy * sx
            det = sxx * c00 + sxy * c01 + sx * c02
            if det == 0.0:
                raise np.linalg.LinAlgError("Singular matrix")
            r = 1.0 / det
            g = np.dot((c00 * r, c01 * r, (sxx * s1 - sx * sx) * r, c02 * r,
                        (sxy * sx - sxx * sy) * r, (sxx * syy - sxy * sxy) * r), quadratic)
        j = int(g.argmax())
        k = int(held[g[held].argmin()])
        gj, gk = g.item(j), g.item(k)
        up, down = gj / m - 1.0, 1.0 - gk / m
        if max(up, down) <= tol:
            return u, True
        if up >= down:                                     # Khachiyan step toward point j
            step = (gj - m) / (m * (gj - 1.0))
            u *= 1.0 - step
            uj = u.item(j)
            if uj == 0.0:
                u[j] = step
                held = (u > 0.0).nonzero()[0]
            else:
                u[j] = uj + step
        else:                                              # away step: shed weight from k
            uk = u.item(k)
            cap = uk / (1.0 - uk) if uk < 1.0 else math.inf
            step = (m - gk) / (m * (gk - 1.0)) if gk > 1.0 else math.inf
            step = min(step, cap)
            u *= 1.0 + step
            left = u.item(k) - step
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
    most `max_iter` iterations (`converged` says whether that reached `tol`); from `start`, the
    first iteration too takes g as a quadratic form (`_khachiyan_weights`). The ellipse of the
    weights (`_fitted_ellipse`: `enclosing_ellipse`'s, in closed form) is then scaled until the
    bound on each member's farthest point (`_reaches`, the bound of `_reach` for all members at
    once) is inside. Members without area (a or b zero) go the plain way (`enclose_ellipses`,
    no weights). Velocity: the members' mean; turn rate zero.
    """
    if len(members) == 1:
        return WarmEnclosure(members[0], None, None)
    if not all(ob.a > 0.0 and ob.b > 0.0 for ob in members):
        return WarmEnclosure(enclose_ellipses(list(members), samples, tol), None, None)
    pts = _stacked_boundary_points(members, samples)
    if not np.all(np.isfinite(pts)):
        raise ValueError("non-finite member")
    mean = pts.sum(axis=0) / len(pts)                      # = pts.mean(axis=0), bit for bit
    q = pts - mean
    scale = float(np.max(np.abs(q)))
    q = q / scale
    cold = start is None or len(start) != len(q)
    if start is None or cold:
        start = _initial_weights(q)
    u, converged = _khachiyan_weights(q, tol, max_iter, start, cold)
    n, e, a, b, phi = _fitted_ellipse(q, u, mean, scale)
    merged = EllipseObstacle(0, n, e, a, max(b, 1e-9 * a), phi)
    reaches = _reaches(members, merged)
    grow = max(1.0, float(np.max(reaches)))
    ellipse = EllipseObstacle(min(ob.id for ob in members), n, e, a * grow, merged.b * grow, phi,
                              sum(ob.vn for ob in members) / len(members),
                              sum(ob.ve for ob in members) / len(members), 0.0)
    return WarmEnclosure(ellipse, u, reaches / grow, converged)


def _fitted_ellipse(q: np.ndarray, u: np.ndarray, mean: np.ndarray,
                    scale: float) -> tuple[float, float, float, float, float]:
    """(north, east, a, b, orientation) of the ellipse Khachiyan's weights u on the normalised
    points q give, scaled about its centre until it holds every point: `_centre_and_shape`
    then `_holding_every_point`, with the 2 x 2 inverse and eigen-decomposition in closed form
    (Python floats; numpy's inv and eigh cost more than the rest of it at this size), so equal
    to those up to rounding.

    E = cov^-1 / 2 with cov the weighted covariance; its eigenvalues are 1 / (2 mu) for cov's
    eigenvalues mu, mu_1 >= mu_0 = (s -+ hypot(cxx - cyy, 2 cxy)) / 2 (s the trace), and the
    major axis is cov's first eigenvector, at half the angle atan2(2 cxy, cxx - cyy). The
    smaller one is taken as det / mu_1 (no cancellation). Every point's level in E is then
    scaled to at most 1, as `_holding_every_point` does."""
    c = u @ q
    c0, c1 = float(c[0]), float(c[1])
    (sxx, sxy), (_, syy) = ((q * u[:, None]).T @ q).tolist()
    cxx, cxy, cyy = sxx - c0 * c0, sxy - c0 * c1, syy - c1 * c1
    det = cxx * cyy - cxy * cxy
    if not det > 0.0:
        raise np.linalg.LinAlgError("Singular matrix")
    half = 0.5 / det                                       # E = adj(cov) / (2 det)
    e00, e01, e11 = cyy * half, -cxy * half, cxx * half
    d0, d1 = q[:, 0] - c0, q[:, 1] - c1
    worst = float(np.max(e00 * d0 * d0 + (2.0 * e01) * d0 * d1 + e11 * d1 * d1))
    grow = worst if worst > 1.0 else 1.0                   # guaranteed enclosure: E / worst
    mu1 = 0.5 * (cxx + cyy + math.hypot(cxx - cyy, 2.0 * cxy))
    mu0 = det / mu1
    a = scale * math.sqrt(2.0 * mu1 * grow)                # = scale / sqrt(eigenvalue of E / worst)
    b = scale * math.sqrt(2.0 * mu0 * grow)
    angle = 0.5 * math.atan2(2.0 * cxy, cxx - cyy)
    return float(mean[0]) + scale * c0, float(mean[1]) + scale * c1, a, b, wrap_half_turn(angle)


@functools.lru_cache(maxsize=None)
def _unit_circle(samples: int) -> np.ndarray:
    """(2, samples) cosines and sines of `samples` angles evenly spaced from 0 (`boundary_points`).

    Computed once per sample count and shared (read-only): every enclosure needs the same."""
    th = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    out = np.vstack([np.cos(th), np.sin(th)])
    out.flags.writeable = False
    return out


@functools.lru_cache(maxsize=None)
def _harmonics(samples: int) -> np.ndarray:
    """(5, samples) rows 1, cos t, sin t, cos 2t, sin 2t at the angles of `_unit_circle`
    (read-only, computed once per sample count): the basis of a squared distance to an
    ellipse's boundary point, a trigonometric polynomial of degree 2 in its parameter."""
    th = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    out = np.vstack([np.ones(samples), np.cos(th), np.sin(th), np.cos(2.0 * th), np.sin(2.0 * th)])
    out.flags.writeable = False
    return out


def _frames_of(members: tuple[EllipseObstacle, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Centres (k x 2) and matrices L (k x 2 x 2) of `_frame` for every member at once."""
    rows = []
    for ob in members:
        c, s = math.cos(ob.orientation), math.sin(ob.orientation)
        rows.append((ob.north, ob.east, c * ob.a, -s * ob.b, s * ob.a, c * ob.b))
    table = np.array(rows)
    return table[:, :2], np.ascontiguousarray(table[:, 2:]).reshape(-1, 2, 2)


def _stacked_boundary_points(members: tuple[EllipseObstacle, ...], samples: int) -> np.ndarray:
    """`boundary_points` of every member, stacked in member order ((k * samples) x 2)."""
    centres, frames = _frames_of(members)
    pts = centres[:, :, None] + frames @ _unit_circle(samples)
    return pts.transpose(0, 2, 1).reshape(-1, 2)


def _reaches(members: tuple[EllipseObstacle, ...], ref: EllipseObstacle, samples: int = 360) -> np.ndarray:
    """`_reach` of every member in `ref`'s unit frame at once: upper bounds on each member's
    farthest level-radius (<= 1: that member lies inside `ref`).

    The sampled maximum of |c + M w(theta)| plus |M|_2 * pi / samples, as in `_reach`: the
    boundary point moves at most |M|_2 per radian, and every angle is within pi / samples of
    a sample. The same samples and the same bound as `_reach`, computed another way: c and M
    in closed form (M = diag(1/A, 1/B) R(phi - phi_ref) diag(a, b), as in `_frame_distance`),
    |c + M w(theta)|^2 as its five coefficients on 1, cos, sin, cos 2t, sin 2t (`_harmonics`:
    one product for all members and samples), |M|_2 from M's 2 x 2 closed form. The rounding
    of the squared form (about 1e-15 of the level-radius) lies far inside the slack."""
    cr, sr = math.cos(ref.orientation), math.sin(ref.orientation)
    ia, ib = 1.0 / ref.a, 1.0 / ref.b
    rows = []
    slack = []
    for ob in members:
        dn, de = ob.north - ref.north, ob.east - ref.east
        x, y = (cr * dn + sr * de) * ia, (-sr * dn + cr * de) * ib       # centre in ref's frame
        d = ob.orientation - ref.orientation
        cd, sd = math.cos(d), math.sin(d)
        p, q = cd * ob.a * ia, -sd * ob.b * ia                            # M = [[p, q], [r, t]]
        r, t = sd * ob.a * ib, cd * ob.b * ib
        pr, qt = p * p + r * r, q * q + t * t
        rows.append((x * x + y * y + 0.5 * (pr + qt), 2.0 * (x * p + y * r), 2.0 * (x * q + y * t),
                     0.5 * (pr - qt), p * q + r * t))
        slack.append(math.hypot(0.5 * (p + t), 0.5 * (r - q)) + math.hypot(0.5 * (p - t), 0.5 * (r + q)))
    squared = np.array(rows) @ _harmonics(samples)
    farthest = np.sqrt(np.maximum(squared.max(axis=1), 0.0))
    return farthest + np.array(slack) * (math.pi / samples)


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


class TouchingGroups:
    """`touching_groups` (Section 2.3: obstacles "in close contact" are enclosed as one) for a
    caller that asks again and again about obstacles most of which have not moved since its
    last call (the daemon's tracks at every control step: moored boats re-reported where they
    were), at a fixed `margin`: the same groups, at a cost that grows with the obstacles that
    moved rather than with all near pairs.

    The pairs whose bounding circles (radius a + margin) meet are found by a sort and sweep on
    north in numpy, and the circle test is `touching_groups'`, in the same floating-point
    operations; each pair is tested the way `touching_groups` tests it (the later one in the
    order by north - a first: `overlaps` is exact only up to rounding in its orientation). A
    pair's outcome depends on the two ellipses alone (centre, semi-axes, orientation), so a
    pair whose two ellipses are exactly those of the last call has the last call's outcome,
    kept by the ranks of the pair's ids. A pair that moved keeps its outcome while it moved
    less than its clearance (`_carried`'s rule and bound, for all such pairs at once), else it
    is tested exactly (`_tested`), and only while its two lie in different groups so far, as
    in `touching_groups`.

    The components of the touching pairs of obstacles that did not move are kept; while the
    same obstacles (by index and id) move call after call and the others stay exactly where
    they were, a call compares the obstacles with the last call's (the same objects stop it at
    identity: `ObstacleTracks.extrapolated`), updates the moved ones' shapes and looks only at
    the pairs with a moved obstacle, on top of the kept components. Otherwise it sweeps all
    pairs, with the outcomes and clearances it kept, and keeps the components anew.

    A call is a plain `touching_groups` one (with this object's pair cache and clearances)
    when the ids repeat or an ellipse is not finite (they could not key the memory), and for
    fewer than `numpy_from` obstacles: below some 80, numpy's cost per call (some tens of
    calls of a few microseconds each) exceeds the Python sweep's (measured on the harbour
    scene of scripts/bench_tracks.py).
    """

    def __init__(self, margin: float = 0.0, numpy_from: int = 80):
        self.margin, self.numpy_from = margin, numpy_from
        self._pairs: dict = {}                   # `touching_groups`' memory, for the plain calls
        self._clearances: dict = {}
        self._forget()

    def _forget(self) -> None:
        """Drop what the last call left. Pairs are keyed i * n + j, i < j the ranks of their
        ids in the last call (n of them), in two parts: pairs of obstacles that did not move at
        the last sweep of all pairs (kept since: those obstacles have not moved) and the others
        (the last call's). Outcomes: a row (hit); clearances: the two shapes when tested
        (north, east, a, b, orientation; lower id first), the outcome and the clearance (m)."""
        self._obs: Optional[list[EllipseObstacle]] = None   # last call's obstacles
        self._ids = np.empty(0)                  # their ids, ascending
        self._by_id = np.empty(0, np.int64)      # ... the index of each in obs
        self._rank = np.empty(0, np.int64)       # the rank of each index's id
        self._shapes = np.empty((0, 5))          # their shapes, in obs order
        self._moved: list[int] = []              # the indices that moved at the last sweep of all
        self._still = (_PairTable(1), _PairTable(12))       # outcomes, clearances: pairs that stayed
        self._moving = (_PairTable(1), _PairTable(12))      # ... and pairs with a moved obstacle
        self._roots: list[int] = []              # each index's smallest member, pairs that stayed
        self._groups: tuple[list[int], list[int], list[int]] = ([], [], [])   # the last answer: indices, starts, ends

    def __call__(self, obs: list[EllipseObstacle]) -> list[list[int]]:
        """Indices of `obs` grouped into connected components of the `overlaps` relation at
        `margin`: `touching_groups(obs, margin)`, each group in increasing order, ordered by
        their smallest index."""
        n = len(obs)
        if n < max(self.numpy_from, 2):
            return self._plain(obs)
        moved = self._moved_again(obs)
        if moved is None:
            return self._sweep_all(obs)
        if not moved:
            self._obs = obs
            return self._last_answer()
        return self._sweep_moved(obs, moved)

    def _plain(self, obs: list[EllipseObstacle]) -> list[list[int]]:
        """`touching_groups` with this object's pair cache and clearances; the memory of the
        numpy calls is dropped (the next one sweeps all pairs)."""
        if self._obs is not None:
            self._forget()
        return touching_groups(obs, self.margin, self._pairs, self._clearances)

    def _moved_again(self, obs: list[EllipseObstacle]) -> Optional[list[int]]:
        """The indices of `obs` whose shape differs from the last call's, if the ids are the
        last call's in the same order and those indices are the ones that moved at the last
        sweep of all pairs (or none moved); else None."""
        last = self._obs
        if last is None or len(last) != len(obs):
            return None
        moved = []
        for k, (ob, was) in enumerate(zip(obs, last)):
            if ob is not was:
                if ob.id != was.id:
                    return None
                if ob[1:6] != was[1:6]:
                    moved.append(k)
        return moved if not moved or moved == self._moved else None

    def _sweep_all(self, obs: list[EllipseObstacle]) -> list[list[int]]:
        """Every near pair: outcomes and clearances from memory where they hold, tested
        otherwise; the components of the pairs that stayed kept for the next calls."""
        n = len(obs)
        width = len(EllipseObstacle._fields)
        table = np.fromiter(itertools.chain.from_iterable(obs), float, count=width * n).reshape(n, width)
        ids = table[:, 0]
        by_id = np.argsort(ids, kind="stable")
        sorted_ids = ids[by_id]
        if not (np.all(np.isfinite(table[:, :6])) and np.all(sorted_ids[1:] > sorted_ids[:-1])):
            return self._plain(obs)
        shapes = np.ascontiguousarray(table[:, 1:6])
        rank = np.empty(n, np.int64)
        rank[by_id] = np.arange(n)
        i, j, lo, hi, pair = self._near_pairs(shapes, rank)
        # the last call's memory of each pair: its outcome if both ellipses are as they were,
        # its clearance if it had one
        count = len(self._ids)
        last = np.minimum(np.searchsorted(self._ids, ids), max(count - 1, 0))
        present = self._ids[last] == ids if count else np.zeros(n, bool)
        if count:
            same = present & np.all(self._shapes[self._by_id][last] == shapes, axis=1)
        else:
            same = present
        unmoved = same[i] & same[j]
        old = last[lo] * count + last[hi]
        outcomes = self._still[0].join(self._moving[0])
        clearances = self._still[1].join(self._moving[1])
        hit = np.zeros(len(i), bool)
        at = np.where(unmoved, outcomes.find(old), -1)
        known = at >= 0
        hit[known] = outcomes.rows[at[known], 0] > 0.0
        entry = np.where(present[i] & present[j], clearances.find(old), -1)
        carried = self._carried(clearances, entry, shapes[lo], shapes[hi])
        fresh = carried & ~known
        hit[fresh] = clearances.rows[entry[fresh], 10] > 0.0
        known |= carried
        new_keys: list[int] = []
        new_rows: list[tuple] = []
        for x in np.flatnonzero(unmoved & ~known).tolist():      # unmoved pairs new to the memory
            hit[x] = self._test(obs, int(i[x]), int(j[x]), int(lo[x]), int(pair[x]), new_keys, new_rows)
            known[x] = True
        touching = unmoved & hit
        self._roots = _smallest_members(n, np.minimum(i[touching], j[touching]).tolist(),
                                        np.maximum(i[touching], j[touching]).tolist())
        parent = list(self._roots)
        _join_and_test(self, obs, parent, i, j, lo, pair, ~unmoved, hit, known, new_keys, new_rows)
        kept = clearances.take(entry[carried], pair[carried]).join(_PairTable.of(new_keys, new_rows, 12))
        outcome = _PairTable.of(pair[known], hit[known, None].astype(float), 1)
        stayed, kept_stayed = _both_of(outcome.keys, n, same[by_id]), _both_of(kept.keys, n, same[by_id])
        self._still = (outcome.where(stayed), kept.where(kept_stayed))
        self._moving = (outcome.where(~stayed), kept.where(~kept_stayed))
        self._obs, self._ids, self._by_id, self._rank, self._shapes = obs, sorted_ids, by_id, rank, shapes
        self._moved = np.flatnonzero(~same).tolist()
        return self._answer(parent)

    def _sweep_moved(self, obs: list[EllipseObstacle], moved: list[int]) -> list[list[int]]:
        """The near pairs with a moved obstacle, on top of the kept components: the others'
        ellipses and outcomes are the last call's."""
        n = len(obs)
        shapes = self._shapes.copy()
        shapes[moved] = [obs[k][1:6] for k in moved]
        if not np.all(np.isfinite(shapes[moved])):
            return self._sweep_all(obs)
        rank = self._rank
        i, j, lo, hi, pair = self._near_pairs(shapes, rank)
        mask = np.zeros(n, bool)
        mask[moved] = True
        sel = mask[i] | mask[j]
        i, j, lo, hi, pair = i[sel], j[sel], lo[sel], hi[sel], pair[sel]
        clearances = self._moving[1]
        entry = clearances.find(pair)
        carried = self._carried(clearances, entry, shapes[lo], shapes[hi])
        hit = np.zeros(len(i), bool)
        hit[carried] = clearances.rows[entry[carried], 10] > 0.0
        known = carried.copy()
        new_keys: list[int] = []
        new_rows: list[tuple] = []
        parent = list(self._roots)
        _join_and_test(self, obs, parent, i, j, lo, pair, np.ones(len(i), bool), hit, known, new_keys, new_rows)
        kept = clearances.take(entry[carried], pair[carried]).join(_PairTable.of(new_keys, new_rows, 12))
        self._moving = (_PairTable.of(pair[known], hit[known, None].astype(float), 1), kept)
        self._obs, self._shapes = obs, shapes
        return self._answer(parent)

    def _near_pairs(self, shapes: np.ndarray, rank: np.ndarray) -> tuple[np.ndarray, ...]:
        """(i, j, lower, higher, key) of the pairs whose bounding circles meet by
        `touching_groups`' test: i the later in the order by north - a, lower and higher the
        pair by id, key its rank key. Swept on north over intervals padded far beyond rounding,
        so that the circle test alone decides."""
        n = len(shapes)
        north, east, axis = shapes[:, 0], shapes[:, 1], shapes[:, 2]
        reach = axis + self.margin
        key = north - axis
        order = np.argsort(key, kind="stable")
        pad = 1e-12 * (float(np.max(np.abs(north))) + float(np.max(reach))) + 1e-300
        low = (key - self.margin)[order]
        end = np.searchsorted(low, (north + reach)[order] + pad, side="right")
        count = np.maximum(end - np.arange(1, n + 1), 0)
        first = np.repeat(np.arange(n), count)
        second = first + 1 + np.arange(len(first)) - np.repeat(np.cumsum(count) - count, count)
        i, j = order[second], order[first]
        dn, de, r = north[i] - north[j], east[i] - east[j], reach[i] + reach[j]
        near = dn * dn + de * de <= r * r
        i, j = i[near], j[near]
        lower = rank[i] < rank[j]
        lo, hi = np.where(lower, i, j), np.where(lower, j, i)
        return i, j, lo, hi, rank[lo] * n + rank[hi]

    def _carried(self, clearances: "_PairTable", entry: np.ndarray, lower: np.ndarray,
                 higher: np.ndarray) -> np.ndarray:
        """Which pairs keep the outcome of their clearance `entry` (-1: none): `_carried`'s rule,
        on the pairs' shapes now (lower id first, rows of north, east, a, b, orientation)."""
        ok = entry >= 0
        if not ok.any():
            return ok
        then = clearances.rows[entry[ok]]
        lower, higher = lower[ok], higher[ok]
        margin = self.margin
        axes = np.hstack([lower[:, 2:4], higher[:, 2:4]])
        amax, amin = axes.max(axis=1) + margin, axes.min(axis=1) + margin
        moved = _moved_by_rows(then[:, :5], lower, margin) + _moved_by_rows(then[:, 5:10], higher, margin)
        with np.errstate(divide="ignore", invalid="ignore"):
            holds = (amin > 0.0) & (moved < then[:, 11] - _ALLOW * amax * (1.0 + amax / amin))
        ok[ok] = holds
        return ok

    def _test(self, obs: list[EllipseObstacle], i: int, j: int, lower: int, key: int,
              keys: list[int], rows: list[tuple]) -> bool:
        """`overlaps(obs[i], obs[j], margin)`, its clearance (if any) noted under `key`."""
        oi, oj = obs[i], obs[j]
        hit, clearance = _outcome(oi, oj, self.margin)
        if clearance > 0.0:
            first, second = (oi, oj) if lower == i else (oj, oi)
            keys.append(key)
            rows.append((*first[1:6], *second[1:6], float(hit), clearance))
        return hit

    def _answer(self, parent: list[int]) -> list[list[int]]:
        """The groups of the forest `parent` (each root its set's smallest index), kept."""
        n = len(parent)
        roots = np.array(parent)
        while True:                                                # every index to its root
            up = roots[roots]
            if np.array_equal(up, roots):
                break
            roots = up
        members = np.argsort(roots, kind="stable")
        cuts = (np.flatnonzero(np.diff(roots[members])) + 1).tolist()
        self._groups = (members.tolist(), [0] + cuts, cuts + [n])
        return self._last_answer()

    def _last_answer(self) -> list[list[int]]:
        """The last answer, as new lists."""
        flat, starts, ends = self._groups
        return [flat[s:e] for s, e in zip(starts, ends)]


def _join_and_test(groups: TouchingGroups, obs: list[EllipseObstacle], parent: list[int], i: np.ndarray,
                   j: np.ndarray, lo: np.ndarray, pair: np.ndarray, moving: np.ndarray, hit: np.ndarray,
                   known: np.ndarray, keys: list[int], rows: list[tuple]) -> None:
    """Join in `parent` (roots: smallest index) the `moving` pairs known to touch, then test
    those without an outcome whose two lie in different groups so far (`touching_groups`' rule)."""
    join = moving & hit
    for a, b in zip(i[join].tolist(), j[join].tolist()):
        a, b = _root(parent, a), _root(parent, b)
        if a != b:
            parent[max(a, b)] = min(a, b)
    xs = np.flatnonzero(moving & ~known)
    for x, ix, jx, lx, key in zip(xs.tolist(), i[xs].tolist(), j[xs].tolist(), lo[xs].tolist(), pair[xs].tolist()):
        a, b = _root(parent, ix), _root(parent, jx)
        if a == b:
            continue
        known[x] = True
        if groups._test(obs, ix, jx, lx, key, keys, rows):
            hit[x] = True
            parent[max(a, b)] = min(a, b)


def _both_of(keys: np.ndarray, n: int, flag: np.ndarray) -> np.ndarray:
    """For pair keys i * n + j (ranks): whether `flag` (by rank) holds for both."""
    return flag[keys // n] & flag[keys % n]


class _PairTable:
    """Rows of values keyed by pair (an int64 key each), keys ascending."""

    def __init__(self, width: int, keys: Optional[np.ndarray] = None, rows: Optional[np.ndarray] = None):
        self.keys = np.empty(0, np.int64) if keys is None else keys
        self.rows = np.empty((0, width)) if rows is None else rows

    @staticmethod
    def of(keys, rows, width: int) -> "_PairTable":
        """A table of these keys and rows (any order; keys distinct)."""
        keys = np.asarray(keys, np.int64)
        rows = np.asarray(rows, float).reshape(len(keys), width)
        order = np.argsort(keys, kind="stable")
        return _PairTable(width, keys[order], rows[order])

    def find(self, wanted: np.ndarray) -> np.ndarray:
        """The row of each wanted key, -1 where there is none."""
        if not len(self.keys):
            return np.full(len(wanted), -1)
        at = np.minimum(np.searchsorted(self.keys, wanted), len(self.keys) - 1)
        return np.where(self.keys[at] == wanted, at, -1)

    def take(self, rows: np.ndarray, keys: np.ndarray) -> "_PairTable":
        """These rows under new keys."""
        return _PairTable.of(keys, self.rows[rows], self.rows.shape[1])

    def where(self, mask: np.ndarray) -> "_PairTable":
        return _PairTable(self.rows.shape[1], self.keys[mask], self.rows[mask])

    def join(self, other: "_PairTable") -> "_PairTable":
        """Both tables' rows (keys distinct between them; else `find` gives this one's)."""
        if not len(other.keys):
            return self
        if not len(self.keys):
            return other
        return _PairTable.of(np.concatenate([self.keys, other.keys]), np.vstack([self.rows, other.rows]),
                             self.rows.shape[1])


def _moved_by_rows(old: np.ndarray, new: np.ndarray, margin: float) -> np.ndarray:
    """`_moved_by` for rows of (north, east, a, b, orientation)."""
    return (np.hypot(new[:, 0] - old[:, 0], new[:, 1] - old[:, 1])
            + np.abs(new[:, 4] - old[:, 4]) * (np.maximum(old[:, 2], old[:, 3]) + margin)
            + np.maximum(np.abs(new[:, 2] - old[:, 2]), np.abs(new[:, 3] - old[:, 3])))


def _root(parent: list[int], i: int) -> int:
    """The root of i in the forest `parent` (path halving)."""
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def _smallest_members(n: int, first: list[int], second: list[int]) -> list[int]:
    """For each of 0..n-1 the smallest index of its component under the edges (first, second)."""
    parent = list(range(n))
    for i, j in zip(first, second):
        a, b = _root(parent, i), _root(parent, j)
        if a != b:
            parent[max(a, b)] = min(a, b)
    return [_root(parent, i) for i in range(n)]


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
    hit, clearance = _outcome(oi, oj, margin)
    if clearance > 0.0:
        now = (oi, oj) if oi.id <= oj.id else (oj, oi)
        kept[(now[0].id, now[1].id)] = _Clearance(now[0], now[1], margin, hit, clearance)
    return hit


def _outcome(oi: EllipseObstacle, oj: EllipseObstacle, margin: float) -> tuple[bool, float]:
    """(`overlaps(oi, oj, margin)`, the clearance of that outcome (`_carried`); <= 0: none)."""
    dist = _frame_distance(oi.inflated(margin), oj.inflated(margin))
    hit = dist <= _TOUCH
    amax, amin = _axis_range(oi, oj, margin)
    if not amin > 0.0:
        return hit, 0.0
    return hit, (abs(1.0 - max(dist, 0.0)) - _ALLOW * (1.0 + abs(dist) + amax / amin)) * amin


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
