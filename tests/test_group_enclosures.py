"""Enclosures of moving groups (core.group_enclosures): carried along or computed anew warm,
they always hold every member entirely (paper Section 2.3)."""

from __future__ import annotations

import math

import numpy as np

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
