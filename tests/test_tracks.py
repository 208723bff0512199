"""Obstacle tracks: ids, rate estimation, expiry, association and merging (daemon.tracks)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usv_companion.core.geometry import level
from usv_companion.core.types import EllipseObstacle
from usv_companion.daemon.tracks import ObstacleTracks
from usv_companion.core.enclosing import (boundary_points, enclose_ellipses,
                                         enclosing_ellipse, overlaps)


def E(id, n, e, a=1.0, b=0.5, phi=0.0, vn=0.0, ve=0.0, w=0.0):
    return EllipseObstacle(id, n, e, a, b, phi, vn, ve, w)


def levels(ob, pts):
    """Vectorised core.geometry.level over an (n, 2) array."""
    d = pts - [ob.north, ob.east]
    c, s = math.cos(ob.orientation), math.sin(ob.orientation)
    u, v = (c * d[:, 0] + s * d[:, 1]) / ob.a, (-s * d[:, 0] + c * d[:, 1]) / ob.b
    return u * u + v * v - 1.0


def encloses(outer, inner, k=720):
    return float(levels(outer, boundary_points(inner, k)).max()) <= 1e-9


# --- MVEE ------------------------------------------------------------------------------------
def test_enclosing_ellipse_recovers_an_ellipse_and_always_encloses():
    rng = np.random.default_rng(11)
    for _ in range(20):
        true = E(0, *rng.uniform(-50, 50, 2), a=rng.uniform(0.5, 4), b=0.3, phi=rng.uniform(-3, 3))
        pts = boundary_points(true, 200)
        n, e, a, b, phi = enclosing_ellipse(pts)
        assert a * b == pytest.approx(true.a * true.b, rel=0.01)
        assert (n, e) == pytest.approx((true.north, true.east), abs=0.01)
        assert -math.pi / 2 < phi <= math.pi / 2 and a >= b
        cloud = rng.normal(size=(50, 2)) * rng.uniform(0.01, 10, 2) + rng.uniform(-1e3, 1e3, 2)
        ob = E(0, *enclosing_ellipse(cloud))
        assert max(level(ob, *p) for p in cloud) <= 1e-12
    with pytest.raises(ValueError):
        enclosing_ellipse(np.array([[0.0, float("nan")]]))


def _plain_khachiyan_weights(q, tol, max_iter, start):
    """Khachiyan's iteration with Todd-Yildirim away steps written plainly (V, its inverse and g
    from the weights at every iteration, numpy scalars, a fresh array per operation): the
    weights and whether they reached `tol`."""
    n, dim = q.shape
    lifted = np.hstack([q, np.ones((n, 1))])
    u = np.array(start, dtype=float)
    m = dim + 1.0
    for _ in range(max_iter):
        v = (lifted * u[:, None]).T @ lifted
        g = np.einsum("ij,jk,ik->i", lifted, np.linalg.inv(v), lifted)
        j = int(np.argmax(g))
        held = np.flatnonzero(u > 0.0)
        k = int(held[np.argmin(g[held])])
        up, down = g[j] / m - 1.0, 1.0 - g[k] / m
        if max(up, down) <= tol:
            return u, True
        if up >= down:
            step = (g[j] - m) / (m * (g[j] - 1.0))
            u *= 1.0 - step
            u[j] += step
        else:
            cap = u[k] / (1.0 - u[k]) if u[k] < 1.0 else math.inf
            step = (m - g[k]) / (m * (g[k] - 1.0)) if g[k] > 1.0 else math.inf
            u *= 1.0 + min(step, cap)
            u[k] = 0.0 if step >= cap else max(u[k] - step, 0.0)
    return u, False


def _plain_khachiyan(q, tol, max_iter):
    """Centre and shape matrix of the ellipse the plain iteration's weights give."""
    from usv_companion.core.enclosing import _initial_weights
    u, _ = _plain_khachiyan_weights(q, tol, max_iter, _initial_weights(q))
    c = u @ q
    cov = (q * u[:, None]).T @ q - np.outer(c, c)
    return c, np.linalg.inv(cov) / q.shape[1]


def _normalised(p):
    q = p - p.mean(axis=0)
    return q / np.max(np.abs(q))


def _member_samples(rng, samples=24):
    members = [E(i, *rng.uniform(-4, 4, 2), a=rng.uniform(0.3, 3), b=rng.uniform(0.1, 1),
                 phi=rng.uniform(-3, 3)) for i in range(int(rng.integers(2, 6)))]
    return members, np.vstack([boundary_points(ob, samples) for ob in members])


def _thin_cloud(rng, thin):
    """A Gaussian cloud of 5-300 points with its minor spread `thin` times its major, turned."""
    p = rng.normal(size=(int(rng.integers(5, 300)), 2)) * [1.0, thin]
    th = rng.uniform(0.0, math.pi)
    return p @ np.array([[math.cos(th), math.sin(th)], [-math.sin(th), math.cos(th)]])


def _same_weights(q, tol, start, atol, cuts=(1, 2, 5, 20, 100, 5000)):
    """The weights of enclosing._khachiyan_weights after each of `cuts` iterations at most are
    the plain iteration's (so the two take the same steps, not only end near each other)."""
    from usv_companion.core.enclosing import _khachiyan_weights
    for max_iter in cuts:
        u, done = _khachiyan_weights(q, tol, max_iter, start)
        u0, done0 = _plain_khachiyan_weights(q, tol, max_iter, start)
        assert done == done0
        np.testing.assert_allclose(u, u0, rtol=0.0, atol=atol)
        assert np.all(u >= 0.0) and math.isclose(float(u.sum()), 1.0, rel_tol=1e-12)


def test_khachiyan_weights_are_the_plain_iterations_on_member_samples():
    """Boundary samples of a few ellipses (what the merging encloses), cold and warm started
    (the weights of the same samples before the members moved a little)."""
    from usv_companion.core.enclosing import _initial_weights, _khachiyan_weights
    rng = np.random.default_rng(5)
    for _ in range(30):
        members, p = _member_samples(rng)
        q = _normalised(p)
        for tol in (1e-2, 1e-3):
            _same_weights(q, tol, _initial_weights(q), atol=1e-11)
        moved = np.vstack([boundary_points(E(ob.id, ob.north + rng.normal(0.0, 0.05), ob.east, ob.a, ob.b,
                                             ob.orientation + rng.normal(0.0, 0.02)), 24) for ob in members])
        warm, _ = _khachiyan_weights(q, 1e-3, 5000, _initial_weights(q))
        _same_weights(_normalised(moved), 1e-3, warm, atol=1e-11)


def test_khachiyan_weights_are_the_plain_iterations_on_near_degenerate_clouds():
    """Random clouds from round to nearly collinear (the minor spread down to 1e-4 of the
    major, V's condition number ~1e8; thinner is a segment to enclosing_ellipse below 1e-9).
    Rounding in g grows with V's condition number, so the allowance does too."""
    from usv_companion.core.enclosing import _initial_weights
    rng = np.random.default_rng(17)
    for thin in (1.0, 0.3, 1e-2, 1e-3, 1e-4):
        for _ in range(12):
            q = _normalised(_thin_cloud(rng, thin))
            _same_weights(q, 1e-3, _initial_weights(q), atol=1e-13 / thin ** 2)
            _same_weights(q, 1e-3, np.full(len(q), 1.0 / len(q)), atol=1e-13 / thin ** 2)


def test_khachiyan_breaks_exact_ties_as_the_plain_iteration():
    """A row of equal touching hulls is symmetric: the extreme points of the cold start come
    in pairs with equal g, and which of a pair the first step goes to is up to rounding. The
    weights are the plain iteration's all the same."""
    from usv_companion.core.enclosing import _initial_weights
    for count in (2, 3, 4):
        for phi in (0.0, 0.3, math.pi / 2):
            row = [E(i, -2.0 * 0.98 * i * math.sin(phi), 2.0 * 0.98 * i * math.cos(phi), 3.0, 1.0, phi)
                   for i in range(count)]
            q = _normalised(np.vstack([boundary_points(ob, 48) for ob in row]))
            _same_weights(q, 1e-3, _initial_weights(q), atol=1e-11)


def test_khachiyan_gives_the_plain_iterations_ellipse():
    from usv_companion.core.enclosing import _khachiyan
    rng = np.random.default_rng(23)
    for _ in range(30):
        q = _normalised(_member_samples(rng)[1] if rng.random() < 0.5 else _thin_cloud(rng, 10 ** rng.uniform(-3, 0)))
        for tol in (1e-2, 1e-3):
            c, shape = _khachiyan(q, tol, 5000)
            c0, shape0 = _plain_khachiyan(q, tol, 5000)
            scale = float(np.max(np.abs(shape0)))
            np.testing.assert_allclose(c, c0, rtol=0.0, atol=1e-9)
            np.testing.assert_allclose(shape, shape0, rtol=0.0, atol=1e-9 * scale)


# --- ids -------------------------------------------------------------------------------------
def test_keyed_ids_are_stable():
    tr = ObstacleTracks()
    assert tr.update("dialect", 7, E(7, 0, 0), 0.0, True) == 7
    assert tr.update("ais", 211000001, E(0, 50, 0), 0.0, True) == 30000
    assert tr.update("ais", 211000002, E(0, 80, 0), 0.0, True) == 30001
    for k in range(1, 5):
        t = 0.2 * k
        assert tr.update("dialect", 7, E(7, 0.1 * k, 0), t, True) == 7
        assert tr.update("ais", 211000002, E(0, 80, 0), t, True) == 30001
        assert tr.update("ais", 211000001, E(0, 50, 0), t, True) == 30000
    assert len(tr) == 3 and tr.counters["created"] == 3
    assert [ob.id for ob in tr.active(1.0)] == [7, 30000, 30001]
    # a chart obstacle with a dialect obstacle's id gets a fresh one
    assert tr.update("chart", 7, E(7, -40, 0), 1.0, True) == 40000
    assert tr.counters["id_conflicts"] == 1
    assert tr.remove("chart", 7) and not tr.remove("chart", 7) and len(tr) == 3


def test_reported_velocity_is_used_and_extrapolated():
    tr = ObstacleTracks()
    tr.update("dialect", 3, E(3, 1.0, 2.0, phi=0.2, vn=0.5, ve=-0.25, w=0.1), 10.0, True)
    (ob,) = tr.active(12.0)
    assert (ob.north, ob.east, ob.orientation) == pytest.approx((2.0, 1.5, 0.4))
    assert (ob.vn, ob.ve, ob.turn_rate) == (0.5, -0.25, 0.1)


# --- rate estimation -------------------------------------------------------------------------
@pytest.mark.parametrize("noise", [0.0, 0.002])
def test_rates_converge_for_moving_turning_ellipse(noise):
    rng = np.random.default_rng(5)
    vn, ve, w = 0.1, -0.05, 0.05
    tr = ObstacleTracks()
    for k in range(20):                                   # 5 Hz, 4 s; crosses phi = pi/2
        t = 0.2 * k
        phi = 1.5 + w * t + noise * rng.standard_normal()
        phi = (phi + math.pi / 2) % math.pi - math.pi / 2  # as a source would report it
        n, e = 3.0 + vn * t, -2.0 + ve * t
        n, e = n + noise * rng.standard_normal(), e + noise * rng.standard_normal()
        tr.update("chart", 9, E(9, n, e, a=1.2, b=0.4, phi=phi), t, False)
    (ob,) = tr.active(t)
    assert ob.vn == pytest.approx(vn, rel=0.1)
    assert ob.ve == pytest.approx(ve, rel=0.1)
    assert ob.turn_rate == pytest.approx(w, rel=0.1)


def test_round_shapes_get_no_turn_rate_and_estimation_can_be_off():
    tr = ObstacleTracks()
    for k in range(5):
        tr.update("chart", 1, E(1, 0.1 * k, 0, a=1.0, b=0.99, phi=0.3 * k), 0.5 * k, False)
    (ob,) = tr.active(2.0)
    assert ob.turn_rate == 0.0 and ob.vn == pytest.approx(0.2)
    off = ObstacleTracks(estimate_rates=False)
    for k in range(5):
        off.update("chart", 1, E(1, 0.1 * k, 0), 0.5 * k, False)
    assert off.active(2.0)[0].vn == 0.0


def test_out_of_order_reports_are_dropped():
    tr = ObstacleTracks()
    tr.update("chart", 1, E(1, 0, 0), 1.0, False)
    tr.update("chart", 1, E(1, 5, 0), 0.5, False)
    assert tr.active(1.0)[0].north == 0.0 and tr.counters["stale"] == 1


# --- reports that disagree with their track --------------------------------------------------
@pytest.mark.parametrize("corrupt", [dict(n=3.0), dict(a=40.0), dict(b=0.01), dict(vn=-6.0), dict(w=-1.0)],
                         ids=["position", "major", "minor", "velocity", "turn_rate"])
def test_one_report_that_disagrees_with_its_track_is_held_and_dropped(corrupt):
    """A well-formed report whose fields are in range but cannot follow from the track (a
    corrupted field, issue 11's wire fuzz): not folded in; the next report that agrees is."""
    tr = ObstacleTracks()
    base = dict(n=0.0, a=1.0, b=0.5, vn=0.0, w=0.0)
    for k in range(5):
        assert tr.update("ellipse", 1, E(1, base["n"], 0.0, base["a"], base["b"], 0.0, base["vn"], 0.0, base["w"]),
                         0.1 * k, True) == 1
    bad = {**base, **corrupt}
    assert tr.update("ellipse", 1, E(1, bad["n"], 0.0, bad["a"], bad["b"], 0.0, bad["vn"], 0.0, bad["w"]),
                     0.5, True) is None
    assert tr.active(0.5)[0] == E(1, 0.0, 0.0)                       # the track as it was
    assert tr.update("ellipse", 1, E(1, 0.0, 0.0), 0.6, True) == 1
    assert tr.counters["held"] == 1 and tr.counters["jumps"] == 0 and tr.active(0.6)[0] == E(1, 0.0, 0.0)


def test_a_real_jump_is_taken_on_the_second_report_that_agrees_with_it():
    tr = ObstacleTracks()
    for k in range(3):
        tr.update("ellipse", 1, E(1, 0.0, 0.0), 0.1 * k, True)
    assert tr.update("ellipse", 1, E(1, 4.0, 0.0), 0.3, True) is None      # a re-association ...
    assert tr.update("ellipse", 1, E(1, 4.05, 0.0), 0.4, True) == 1        # ... confirmed
    assert tr.active(0.4)[0].north == pytest.approx(4.05)
    assert tr.counters["held"] == 1 and tr.counters["jumps"] == 1


def test_moving_and_growing_within_the_bounds_is_never_held():
    """A crosser at 3 m/s reported at 10 Hz, an AIS vessel reported every 10 s at 8 m/s with
    10 m of position noise, a camera ellipse growing 20 % a frame as it comes closer."""
    rng = np.random.default_rng(1)
    tr = ObstacleTracks(expire_after_s=30.0)
    for k in range(50):
        t = 0.1 * k
        tr.update("ellipse", 1, E(1, 3.0 * t, 0.0, vn=3.0), t, True)
        tr.update("ellipse", 2, E(2, 0.0, 20.0, a=0.5 * 1.2 ** min(k, 10), b=0.3), t, False)
    for k in range(10):
        t = 10.0 * k
        tr.update("ais", 5, E(5, 8.0 * t + rng.normal(0, 5), 100.0, a=10, b=3, vn=8.0), t, True)
    assert tr.counters["held"] == 0 and tr.counters["updated"] == 49 * 2 + 9


# --- expiry ----------------------------------------------------------------------------------
def test_expiry_after_expire_after_s():
    tr = ObstacleTracks(expire_after_s=3.0)
    tr.update("dialect", 1, E(1, 0, 0), 0.0, True)
    tr.update("dialect", 2, E(2, 10, 0), 1.0, True)
    assert [ob.id for ob in tr.active(2.9)] == [1, 2]
    assert [ob.id for ob in tr.active(3.1)] == [2]
    assert tr.expire(3.1) == 1 and len(tr) == 1 and tr.counters["expired"] == 1
    assert tr.active(4.5) == [] and tr.expire(4.5) == 1 and len(tr) == 0
    tr.update("dialect", 1, E(1, 0, 0), 5.0, True)       # comes back under its id
    assert [ob.id for ob in tr.active(5.0)] == [1]


# --- unkeyed association ---------------------------------------------------------------------
def test_unkeyed_association_keeps_ids_within_gate():
    tr = ObstacleTracks(gate_m=1.0)
    ids = tr.update_unkeyed("range", [E(0, 5, 0), E(0, 0, 5)], 0.0)
    assert ids == [20000, 20001]
    # moved a little, reported in the other order: ids follow the obstacles
    ids = tr.update_unkeyed("range", [E(0, 0.3, 5.2), E(0, 5.4, -0.1)], 0.2)
    assert ids == [20001, 20000]
    # one jumps beyond the gate: a new track; the old one lingers until it expires
    ids = tr.update_unkeyed("range", [E(0, 8.0, 0.0), E(0, 0.4, 5.3)], 0.4)
    assert ids == [20002, 20001]
    assert len(tr) == 3
    # other sources' tracks are never associated
    tr.update("chart", 5, E(5, 8.0, 0.0), 0.4, True)
    assert tr.update_unkeyed("range", [E(0, 8.1, 0.0)], 0.5) == [20002]
    assert tr.update_unkeyed("camera", [E(0, 8.1, 0.0)], 0.5) == [20003]


def test_unkeyed_rates_are_estimated_and_used_for_gating():
    tr = ObstacleTracks(gate_m=0.3)
    for k in range(30):                                   # 0.5 m/s: 0.1 m per report
        t = 0.2 * k
        assert tr.update_unkeyed("range", [E(0, 0.5 * t, 1.0)], t) == [20000]
    (ob,) = tr.active(t)
    assert ob.vn == pytest.approx(0.5, rel=0.05) and abs(ob.ve) < 0.01


# --- merging ---------------------------------------------------------------------------------
def test_overlap_is_exact_at_tangency():
    c = E(1, 0, 0, 1.0, 1.0)
    assert overlaps(c, E(2, 2.0, 0, 1.0, 1.0))
    assert not overlaps(c, E(2, 2.001, 0, 1.0, 1.0))
    assert overlaps(c, E(2, 2.3, 0, 1.0, 1.0), margin=0.15)
    assert overlaps(E(1, 0, 0, 5.0, 3.0), E(2, 0.5, 0.2, 0.5, 0.2))       # contained
    ea, eb = E(1, 0, 0, 2.0, 0.3, 0.0), E(2, 0, 2.3, 2.0, 0.3, math.pi / 2)
    assert overlaps(ea, eb) == (float(levels(eb, boundary_points(ea, 4000)).min()) <= 0)


def test_overlap_agrees_with_dense_sampling():
    rng = np.random.default_rng(2)
    for _ in range(200):
        e1 = E(1, *rng.uniform(-3, 3, 2), a=rng.uniform(0.5, 2), b=0.3, phi=rng.uniform(-3, 3))
        e2 = E(2, *rng.uniform(-3, 3, 2), a=rng.uniform(0.5, 2), b=0.4, phi=rng.uniform(-3, 3))
        s1 = float(levels(e2, boundary_points(e1, 2000)).min())
        s2 = float(levels(e1, boundary_points(e2, 2000)).min())
        sampled = min(s1, s2, level(e2, e1.north, e1.east), level(e1, e2.north, e2.east)) <= 0
        if abs(min(s1, s2)) > 1e-3:                     # away from tangency
            assert overlaps(e1, e2) == sampled


def test_touching_ellipses_merge_into_one_enclosing_both():
    tr = ObstacleTracks()
    a = E(4, 0.0, 0.0, 1.5, 0.5, 0.3, vn=0.2, ve=0.0)
    b = E(2, 1.7, 0.9, 1.0, 0.6, -0.7, vn=0.0, ve=0.1, w=0.2)
    far = E(9, 20.0, 20.0, 1.0, 1.0)
    assert overlaps(a, b) and not overlaps(a, far)
    for ob in (a, b, far):
        tr.update("dialect", ob.id, ob, 0.0, True)
    out = tr.active(0.0)
    assert [ob.id for ob in out] == [2, 9]
    merged = out[0]
    assert encloses(merged, a) and encloses(merged, b)
    assert (merged.vn, merged.ve, merged.turn_rate) == pytest.approx((0.1, 0.05, 0.0))
    assert out[1] == far
    assert merged.a * merged.b < 2.0 * (a.a * a.b + b.a * b.b)     # not absurdly large
    assert tr.counters["merged"] == 1


def test_merging_is_transitive_and_margin_bridges_gaps():
    chain = [E(1, 0.0, 0.0, 1.0, 0.4), E(2, 1.9, 0.0, 1.0, 0.4), E(3, 3.8, 0.0, 1.0, 0.4)]
    assert not overlaps(chain[0], chain[2])
    tr = ObstacleTracks()
    for ob in chain:
        tr.update("chart", ob.id, ob, 0.0, True)
    (merged,) = tr.active(0.0)
    assert merged.id == 1 and all(encloses(merged, ob) for ob in chain)
    gap = [E(1, 0.0, 0.0, 1.0, 1.0), E(2, 2.4, 0.0, 1.0, 1.0)]
    for margin, count in ((0.0, 2), (0.25, 1)):
        tr = ObstacleTracks(merge_margin_m=margin)
        for ob in gap:
            tr.update("chart", ob.id, ob, 0.0, True)
        assert len(tr.active(0.0)) == count


def test_merge_happens_after_extrapolation():
    tr = ObstacleTracks()
    tr.update("dialect", 1, E(1, 0.0, 0.0, 1.0, 1.0, vn=2.0), 0.0, True)
    tr.update("dialect", 2, E(2, 5.0, 0.0, 1.0, 1.0), 0.0, True)
    assert len(tr.active(0.0)) == 2
    (merged,) = tr.active(1.6)
    assert encloses(merged, E(1, 3.2, 0.0, 1.0, 1.0)) and encloses(merged, E(2, 5.0, 0.0, 1.0, 1.0))


def test_active_with_its_memory_while_tracks_move_holds_the_fresh_groups():
    """The memory `active` keeps: pair tests and groups are speed only (each step's groups are
    what touching_groups without memory gives on the extrapolated tracks); each merged group's
    enclosure is carried along while the group moves nearly rigidly, so it holds every member
    (sampled boundaries, level <= 0) and is at most about twice merge_tolerance_m larger per
    semi-axis than a fresh enclosure (the tolerance, plus the fresh one's own change)."""
    from usv_companion.core.enclosing import touching_groups
    tol = 0.2
    tr = ObstacleTracks(merge_margin_m=0.2, merge_tolerance_m=tol)
    moored = [E(i, 0.0, 1.96 * i, 3.0, 1.0, 0.1) for i in range(1, 4)]      # a row, touching
    under_way = [E(7, -6.0, 2.0, 2.0, 0.8, 1.2, vn=1.5), E(8, 9.0, -3.0, 1.5, 0.6, -0.4, vn=-1.0, ve=0.6, w=0.3),
                 E(11, -20.0, -20.0, 2.0, 0.7, 0.5, vn=0.4, ve=0.3, w=0.4),  # a convoy, one turning
                 E(12, -18.7, -20.0, 1.0, 0.5, -0.3, vn=0.4, ve=0.3)]
    for ob in moored + under_way:
        tr.update("dialect", ob.id, ob, 0.0, True)
    merged_sizes, emitted, slack = set(), 0, 0.0
    for step in range(120):                                     # 8.4 s at 1/0.07 Hz: both pass the row
        t = 0.07 * step
        obs = tr.extrapolated(t)
        groups = touching_groups(obs, 0.2)
        out = {ob.id: ob for ob in tr.active(t)}
        assert sorted(out) == sorted(obs[g[0]].id for g in groups)            # one per fresh group
        for g in groups:
            members = [obs[i] for i in g]
            got = out[members[0].id]
            if len(g) == 1:
                assert got == members[0]
                continue
            emitted += 1
            for ob in members:                                  # the enclosure holds every member
                assert float(levels(got, boundary_points(ob, 720)).max()) <= 1e-9
            fresh = enclose_ellipses(members)
            assert (got.vn, got.ve, got.turn_rate) == pytest.approx((fresh.vn, fresh.ve, 0.0))
            slack = max(slack, got.a - fresh.a, got.b - fresh.b)
            assert got.a <= fresh.a + 2 * tol + 1e-3 * fresh.a and got.b <= fresh.b + 2 * tol + 1e-3 * fresh.a
        merged_sizes.update(len(g) for g in groups)
    assert merged_sizes >= {1, 2, 3, 4}                         # the vessels did join the row
    assert tr._enclosures.computed < emitted / 2                # most enclosures were carried
    assert slack > 0.5 * tol                                    # ... and grew on the way


def test_enclose_ellipses_random_groups():
    rng = np.random.default_rng(9)
    for _ in range(10):
        members = [E(i, *rng.uniform(-2, 2, 2), a=rng.uniform(0.3, 2), b=0.25,
                     phi=rng.uniform(-3, 3)) for i in range(3)]
        merged = enclose_ellipses(members)
        assert merged.id == 0 and all(encloses(merged, ob) for ob in members)
        assert merged.a >= merged.b > 0


def test_a_track_without_rates_is_extrapolated_as_its_report_itself():
    """A moored boat (no velocity, no turn rate) extrapolates to an equal ellipse at any time:
    `extrapolated` gives the report object itself, so that the next step's comparisons stop at
    identity; a track with rates is moved as `at` moves it."""
    tr = ObstacleTracks()
    tr.update("dialect", 1, E(1, 0.0, 0.0, 1.0, 0.5), 0.0, True)
    tr.update("dialect", 2, E(2, 5.0, 0.0, 1.0, 0.5, vn=1.0, w=0.1), 0.0, True)
    first = tr.extrapolated(0.5)
    again = tr.extrapolated(1.0)
    assert first[0] is again[0] and first[0] == E(1, 0.0, 0.0, 1.0, 0.5).at(1.0)
    assert again[1] == E(2, 5.0, 0.0, 1.0, 0.5, vn=1.0, w=0.1).at(1.0)
    assert [ob.id for ob in again] == [1, 2]


def test_active_at_harbour_scale_gives_the_fresh_groups_and_holds_every_member():
    """120 tracks (moored rows, vessels under way at 50 Hz extrapolation and 5 Hz reports): the
    touching groups are kept in numpy across steps (`TouchingGroups`), and each step's output
    is one ellipse per fresh group (`touching_groups` without memory), each merged one
    holding its members (sampled boundaries, level <= 1e-9)."""
    from usv_companion.core.enclosing import touching_groups
    rng = np.random.default_rng(120)
    side = 15.0 * math.sqrt(120)
    moored, under_way, k = [], [], 1
    while len(moored) < 84:
        n0, e0, phi = *rng.uniform(-side / 2, side / 2, 2), rng.uniform(-1.5, 1.5)
        a, b = rng.uniform(2.0, 4.0), rng.uniform(0.8, 1.5)
        for j in range(int(rng.integers(2, 5))):
            off = 2.0 * b * 0.98 * j
            moored.append(E(k, n0 - off * math.sin(phi), e0 + off * math.cos(phi), a, b, phi))
            k += 1
    while len(moored) + len(under_way) < 120:
        speed, course = rng.uniform(0.3, 1.5), rng.uniform(-math.pi, math.pi)
        a = rng.uniform(2.0, 8.0)
        under_way.append(E(k, *rng.uniform(-side / 2, side / 2, 2), a, a * rng.uniform(0.3, 0.5), course,
                           speed * math.cos(course), speed * math.sin(course)))
        k += 1
    tr = ObstacleTracks(merge_margin_m=0.2)
    merged = 0
    for step in range(60):
        t = 0.02 * step
        if step % 25 == 0:
            for ob in moored:
                tr.update("chart", ob.id, ob, t, True)
        if step % 10 == 0:
            for ob in under_way:
                tr.update("ais", ob.id, ob.at(t), t, True, True)
        obs = tr.extrapolated(t)
        out = {ob.id: ob for ob in tr.active(t)}
        groups = touching_groups(obs, 0.2)
        assert sorted(out) == sorted(obs[g[0]].id for g in groups)
        for g in groups:
            if len(g) > 1:
                merged += 1
                for i in g:
                    assert float(levels(out[obs[g[0]].id], boundary_points(obs[i], 360)).max()) <= 1e-9
    assert tr._groups._obs is not None                          # the numpy way
    assert merged > 500
