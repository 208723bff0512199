"""Enclosures of moving groups (core.group_enclosures): carried along or computed anew warm,
they always hold every member entirely (paper Section 2.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usv_companion.core.enclosing import boundary_points, enclose_ellipses_warm, touching_groups
from usv_companion.core.group_enclosures import GroupEnclosures, carried_along, grown_axes, member_clearances
from usv_companion.core.types import EllipseObstacle
from usv_companion.daemon.tracks import ObstacleTracks


def E(id, n, e, a=1.0, b=0.5, phi=0.0, vn=0.0, ve=0.0, w=0.0):
    return EllipseObstacle(id, n, e, a, b, phi, vn, ve, w)


def worst_level(outer: EllipseObstacle, pts: np.ndarray) -> float:
    """Largest level (<= 0: inside) of the points in `outer`."""
    d = pts - [outer.north, outer.east]
    c, s = math.cos(outer.orientation), math.sin(outer.orientation)
    u, v = (c * d[:, 0] + s * d[:, 1]) / outer.a, (-s * d[:, 0] + c * d[:, 1]) / outer.b
    return float((u * u + v * v - 1.0).max())


def grown_boundary(a: float, b: float, reach: float, k: int = 4000) -> np.ndarray:
    """Boundary of the ellipse (a, b) at the origin grown by `reach` (its Minkowski sum with a
    disk): each boundary point moved `reach` along the outward normal."""
    th = np.linspace(0.0, 2.0 * math.pi, k, endpoint=False)
    p = np.column_stack([a * np.cos(th), b * np.sin(th)])
    normal = np.column_stack([b * np.cos(th), a * np.sin(th)])
    return p + reach * normal / np.hypot(normal[:, 0], normal[:, 1])[:, None]


def test_grown_axes_hold_the_ellipse_grown_by_the_reach_where_plain_addition_does_not():
    for a, b, reach in ((10.0, 1.0, 0.02), (10.0, 1.0, 1.0), (3.0, 2.9, 0.05), (5.0, 0.2, 0.3), (1.0, 1.0, 0.5)):
        A, B = grown_axes(a, b, reach)
        assert worst_level(E(0, 0.0, 0.0, A, B), grown_boundary(a, b, reach)) <= 1e-12
        assert A - a < 2.0 * reach * (math.sqrt(a / b) + math.sqrt(b / a)) / 2.0 + 1e-12   # not absurdly large
    # the plain a + reach, b + reach misses the grown long ellipse where its normal is oblique
    assert worst_level(E(0, 0.0, 0.0, 10.02, 1.02), grown_boundary(10.0, 1.0, 0.02)) > 1e-4
    assert grown_axes(4.0, 1.0, 0.0) == (4.0, 1.0)


def test_a_member_pushed_out_along_an_oblique_normal_stays_inside_the_carried_enclosure():
    """A small member touching a long enclosure where its normal is oblique, pushed outward
    along that normal by 2 cm while the other member stays: the carried enclosure holds it."""
    outer = E(1, 0.0, 0.0, 10.0, 1.0)
    t = math.atan2(10.0, 1.0) / 2.0 + 0.3                       # an oblique normal
    point = np.array([10.0 * math.cos(t), math.sin(t)])
    normal = np.array([math.cos(t) / 10.0, math.sin(t)])
    normal /= np.linalg.norm(normal)
    small = E(2, *(point - 0.011 * normal), a=0.01, b=0.01)    # just inside, touching within 1 mm
    long = E(1, 0.0, 0.0, 9.0, 0.5)
    assert worst_level(outer, boundary_points(small, 720)) <= 0.0
    pushed = small._replace(north=small.north + 0.02 * normal[0], east=small.east + 0.02 * normal[1])
    carried, growth = carried_along((long, small), outer, (long, pushed), (0.0, 0.0))
    assert 0.0 < growth
    assert worst_level(carried, boundary_points(pushed, 720)) <= 1e-12
    assert worst_level(carried, boundary_points(long, 720)) <= 1e-12


def test_a_member_well_inside_moves_freely_and_is_still_held():
    """A small member inside a group's enclosure moves toward its boundary and beyond: the
    enclosure is carried (not computed) while the member's clearance allows, and every step's
    answer holds every member."""
    row = (E(1, 0.0, 0.0, 3.0, 1.0), E(2, 0.0, 1.96, 3.0, 1.0), E(3, 0.0, 3.92, 3.0, 1.0))
    inner = E(4, 0.0, 1.96, 0.3, 0.2)
    cache = GroupEnclosures(tolerance_m=0.02)
    first = cache.enclosure("k", row + (inner,))
    assert cache.computed == 1
    (clearance,) = member_clearances(enclose_ellipses_warm(row + (inner,)), 4)[3:]
    assert clearance > 0.5                                      # well inside: not a determining member
    carried_steps = 0
    for step in range(1, 200):
        moved = inner._replace(north=0.02 * step)               # toward the boundary and out
        before = cache.computed
        got = cache.enclosure("k", row + (moved,))
        carried_steps += cache.computed == before
        for ob in row + (moved,):
            assert worst_level(got, boundary_points(ob, 720)) <= 1e-9
    assert got.a * got.b > first.a * first.b                    # it did grow when the member left
    assert carried_steps > 0.8 * clearance / 0.02               # carried while the clearance allowed


def test_merged_ellipses_hold_their_members_over_many_steps_of_random_tracks():
    """Seeded random scenes: moored rows, vessels under way (turning, some changing speed or
    size between reports), reports at their own rates; at every 50 Hz step each merged
    ellipse `active` gives holds every member's boundary (dense samples, level <= 1e-9)."""
    rng = np.random.default_rng(2024)
    for scene in range(3):
        tracks = ObstacleTracks(merge_margin_m=0.2)
        moored = []
        for r in range(4):
            n0, e0, phi = *rng.uniform(-12, 12, 2), rng.uniform(-1.5, 1.5)
            b = rng.uniform(0.6, 1.2)
            for j in range(int(rng.integers(2, 5))):
                off = 2.0 * b * 0.98 * j
                moored.append(E(100 * r + j + 1, n0 - off * math.sin(phi), e0 + off * math.cos(phi),
                                rng.uniform(2.0, 4.0), b, phi))
        under_way = [E(500 + i, *rng.uniform(-15, 15, 2), a=rng.uniform(1.0, 6.0), b=rng.uniform(0.4, 1.0),
                       phi=rng.uniform(-3, 3), vn=rng.uniform(-1.5, 1.5), ve=rng.uniform(-1.5, 1.5),
                       w=rng.uniform(-0.3, 0.3)) for i in range(10)]
        merged = 0
        for step in range(250):
            t = 0.02 * step
            if step % 25 == 0:
                for ob in moored:
                    tracks.update("chart", ob.id, ob, t, True)
            if step % 10 == 0:
                for i, ob in enumerate(under_way):
                    ob = ob.at(0.2 if step else 0.0)
                    if rng.random() < 0.3:                      # a new fix: speed and size change a little
                        ob = ob._replace(vn=ob.vn + rng.normal(0, 0.2), a=ob.a * rng.uniform(0.97, 1.03))
                    under_way[i] = ob
                    tracks.update("dialect", ob.id, ob, t, True, True)
            obs = tracks.extrapolated(t)
            out = {ob.id: ob for ob in tracks.active(t)}
            for g in touching_groups(obs, 0.2):
                if len(g) > 1:
                    merged += 1
                    got = out[obs[g[0]].id]
                    for i in g:
                        assert worst_level(got, boundary_points(obs[i], 720)) <= 1e-9, (scene, step, obs[i].id)
        assert merged > 200                                     # the scenes did merge, and move
        assert tracks._enclosures.computed < merged             # ... and enclosures were carried


# --- the warm enclosure's parts ----------------------------------------------------------------
def test_cached_unit_circles_are_read_only_and_equal_to_fresh_ones():
    from usv_companion.core.enclosing import _harmonics, _unit_circle
    th = np.linspace(0.0, 2.0 * math.pi, 48, endpoint=False)
    circle = _unit_circle(48)
    assert _unit_circle(48) is circle
    assert np.array_equal(circle, np.vstack([np.cos(th), np.sin(th)]))
    assert not circle.flags.writeable and not _harmonics(360).flags.writeable
    assert np.array_equal(_harmonics(48)[1:3], circle)
    try:
        circle[0, 0] = 2.0
    except ValueError:
        pass
    assert _unit_circle(48)[0, 0] == 1.0


def test_reaches_of_all_members_are_each_members_reach_and_bound_its_farthest_point():
    """`_reaches` is `_reach` for every member at once (up to rounding), and each is at least
    the member's farthest level-radius in the reference ellipse (its boundary densely sampled)."""
    from usv_companion.core.enclosing import _reach, _reaches
    rng = np.random.default_rng(31)
    for _ in range(200):
        members = tuple(E(i, *rng.uniform(-3, 3, 2), a=rng.uniform(0.2, 3), b=rng.uniform(0.1, 0.2) * 3,
                          phi=rng.uniform(-4, 4)) for i in range(int(rng.integers(1, 6))))
        ref = E(0, *rng.uniform(-1, 1, 2), a=rng.uniform(2, 6), b=rng.uniform(0.5, 2), phi=rng.uniform(-4, 4))
        got = _reaches(members, ref)
        assert got == pytest.approx([_reach(ob, ref) for ob in members], rel=1e-12, abs=1e-12)
        for ob, bound in zip(members, got):
            assert math.sqrt(worst_level(ref, boundary_points(ob, 20000)) + 1.0) <= bound + 1e-12


def test_the_closed_form_fit_is_the_lapack_one_up_to_rounding():
    """`_fitted_ellipse` gives what `_centre_and_shape` then `_holding_every_point` give."""
    from usv_companion.core.enclosing import (_centre_and_shape, _fitted_ellipse, _holding_every_point,
                                              _initial_weights, _khachiyan_weights)
    rng = np.random.default_rng(32)
    for _ in range(200):
        pts = rng.standard_normal((int(rng.integers(4, 200)), 2)) * rng.uniform(0.05, 3.0, 2)
        pts = pts @ np.array([[1.0, rng.uniform(-1, 1)], [0.0, 1.0]]) + rng.uniform(-50, 50, 2)
        mean = pts.mean(axis=0)
        scale = float(np.max(np.abs(pts - mean)))
        q = (pts - mean) / scale
        u, _ = _khachiyan_weights(q, 1e-3, 5000, _initial_weights(q))
        c, shape = _centre_and_shape(q, u)
        n, e, a, b, phi = _holding_every_point(q, c, shape, mean, scale)
        got = _fitted_ellipse(q, u, mean, scale)
        assert got[:4] == pytest.approx((n, e, a, b), rel=1e-9, abs=1e-9 * scale)
        if a > 1.01 * b:                                        # orientation: only where it is defined
            assert abs(math.remainder(got[4] - phi, math.pi)) < 1e-7


def test_a_warm_enclosure_is_the_one_the_weights_give_up_to_rounding_and_holds_every_member():
    """From an earlier call's weights, the warm path (first iteration as a quadratic form,
    closed-form fit, `_reaches`) gives the enclosure `enclose_ellipses`' steps give from the
    same weights, up to rounding, and it holds every member."""
    from usv_companion.core.enclosing import (_centre_and_shape, _holding_every_point, _khachiyan_weights,
                                              _reach, _stacked_boundary_points)
    rng = np.random.default_rng(33)
    for _ in range(100):
        k = int(rng.integers(2, 6))
        members = tuple(E(i, *rng.uniform(-3, 3, 2), a=rng.uniform(0.5, 3), b=rng.uniform(0.3, 0.5),
                          phi=rng.uniform(-3, 3)) for i in range(k))
        start = enclose_ellipses_warm(members).weights
        moved = tuple(ob._replace(north=ob.north + 0.03 * rng.standard_normal()) for ob in members)
        fit = enclose_ellipses_warm(moved, start=start)
        pts = _stacked_boundary_points(moved, 48)
        mean = pts.mean(axis=0)
        scale = float(np.max(np.abs(pts - mean)))
        q = (pts - mean) / scale
        u, _ = _khachiyan_weights(q, 1e-3, 5000, start)         # the first iteration by the inverse
        assert np.allclose(u, fit.weights, rtol=1e-9, atol=1e-12)
        n, e, a, b, phi = _holding_every_point(q, *_centre_and_shape(q, u), mean, scale)
        merged = E(0, n, e, a, b, phi)
        grow = max(1.0, max(_reach(ob, merged) for ob in moved))
        assert (fit.ellipse.north, fit.ellipse.east, fit.ellipse.a, fit.ellipse.b) == pytest.approx(
            (n, e, a * grow, b * grow), rel=1e-9, abs=1e-9)
        for ob in moved:
            assert worst_level(fit.ellipse, boundary_points(ob, 720)) <= 1e-9
