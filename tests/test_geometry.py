"""Ellipse level function (Eq. 9), parametric line of sight (Remark 1), signed distance, touching groups."""

import math

import numpy as np
import pytest

from usv_companion.core.geometry import level, segment_entries, segment_entry, signed_distance
from usv_companion.core.types import EllipseObstacle


def test_level_is_zero_on_the_rotated_boundary():
    ob = EllipseObstacle(1, 2.0, -1.0, 2.0, 0.5, math.radians(30))
    for th in np.linspace(0, 2 * math.pi, 13):
        x, y = 2.0 * math.cos(th), 0.5 * math.sin(th)
        c, s = math.cos(ob.orientation), math.sin(ob.orientation)
        n, e = ob.north + c * x - s * y, ob.east + s * x + c * y
        assert level(ob, n, e) == pytest.approx(0.0, abs=1e-12)
    assert level(ob, ob.north, ob.east) == -1.0


def test_line_of_sight_works_when_the_slope_form_fails():
    ob = EllipseObstacle(1, 5.0, 0.0, 1.0, 1.0)
    # vessel and target on the same north line: Eq. 19's slope (y - yt)/(x - xt) is 0/0 in
    # the paper's frame when x = x_t; the parametric form has no such case
    assert segment_entry(ob, 0.0, 0.0, 10.0, 0.0) == pytest.approx(0.4)
    assert segment_entry(ob, 0.0, 2.0, 10.0, 2.0) is None           # misses
    assert segment_entry(ob, 0.0, 0.0, 3.0, 0.0) is None             # stops short
    assert segment_entry(ob, 5.0, 0.5, 10.0, 0.5) == 0.0             # starts inside


def test_vectorised_line_of_sight_matches_the_scalar_one():
    rng = np.random.default_rng(3)
    obs = [EllipseObstacle(i, *rng.uniform(-10, 10, 2), a := rng.uniform(0.3, 3), a * rng.uniform(0.2, 1),
                           rng.uniform(-3, 3)) for i in range(300)]
    n0, e0, n1, e1 = -9.0, -8.0, 9.5, 7.0
    arr = np.array([(o.north, o.east, o.orientation, o.a, o.b) for o in obs])
    s = segment_entries(n0, e0, n1, e1, arr[:, 0], arr[:, 1], np.cos(arr[:, 2]), np.sin(arr[:, 2]),
                        arr[:, 3], arr[:, 4])
    hits = 0
    for o, sv in zip(obs, s):
        ref = segment_entry(o, n0, e0, n1, e1)
        if ref is None:
            assert math.isnan(sv)
        else:
            hits += 1
            assert sv == pytest.approx(ref, abs=1e-12)
    assert hits > 10


def test_signed_distance_matches_a_dense_boundary_sample():
    rng = np.random.default_rng(11)
    th = np.linspace(0, 2 * np.pi, 200001)
    for _ in range(150):
        a = rng.uniform(0.2, 3.0)
        ob = EllipseObstacle(1, *rng.uniform(-2, 2, 2), a, a * rng.uniform(0.05, 1.0), rng.uniform(-3, 3))
        pn, pe = rng.uniform(-6, 6, 2)
        c, s = math.cos(ob.orientation), math.sin(ob.orientation)
        bn = ob.north + ob.a * np.cos(th) * c - ob.b * np.sin(th) * s
        be = ob.east + ob.a * np.cos(th) * s + ob.b * np.sin(th) * c
        brute = float(np.min(np.hypot(bn - pn, be - pe)))
        d = signed_distance(ob, pn, pe)
        assert abs(d) == pytest.approx(brute, abs=2e-6)
        assert (d < 0) == (level(ob, pn, pe) < 0)


def test_signed_distance_on_axes_and_centre():
    ob = EllipseObstacle(1, 0.0, 0.0, 2.0, 1.0)
    assert signed_distance(ob, 0.0, 0.0) == pytest.approx(-1.0)
    assert signed_distance(ob, 5.0, 0.0) == pytest.approx(3.0)
    assert signed_distance(ob, 0.0, 3.0) == pytest.approx(2.0)
    # inside on the major axis the nearest boundary point is off-axis: (4/3, sqrt(5)/3)
    assert signed_distance(ob, 1.0, 0.0) == pytest.approx(-math.sqrt(6.0) / 3.0)


@pytest.mark.parametrize("q", [1e-12, 1e-16, 1e-17, 1e-20, 1e-300])
def test_signed_distance_a_hair_off_the_major_axis(q):
    """Found by the config fuzz: a point 1e-17 b off the major axis divided by zero in the root
    search (z1 - 1 rounds to -1), and 1e-16 off it gave 1.044 for a distance of 1."""
    ob = EllipseObstacle(1, 0.0, 0.0, 2.0, 1.0)
    assert signed_distance(ob, 3.0, q) == pytest.approx(1.0, abs=1e-9)
    assert signed_distance(ob, 1.0, q) == pytest.approx(-math.hypot(1.0 / 3.0, math.sqrt(5.0) / 3.0), abs=1e-9)
    circle = EllipseObstacle(2, 0.0, 0.0, 1.0, 1.0)
    assert signed_distance(circle, q, q) == pytest.approx(-1.0, abs=1e-9)        # at the centre


def test_disjoint_sets_join_transitively_and_list_groups_by_smallest_item():
    from usv_companion.core.components import DisjointSets
    sets = DisjointSets(6)
    sets.union(4, 1)
    sets.union(1, 5)
    sets.union(3, 0)
    assert sets.find(5) == sets.find(4) and sets.find(0) == sets.find(3) and sets.find(2) == 2
    assert sets.groups() == [[0, 3], [1, 4, 5], [2]]


def test_touching_groups_chain_through_overlaps_and_keep_a_near_miss_apart():
    from usv_companion.core.enclosing import touching_groups
    chain = [EllipseObstacle(i, 0.0, 1.9 * i, 1.0, 1.0, 0.0) for i in range(3)]     # 0.1 m overlaps
    apart = EllipseObstacle(9, 0.0, 3.8 + 2.3, 1.0, 1.0, 0.0)                       # 0.3 m from the last
    obs = [chain[2], apart, chain[0], chain[1]]
    assert touching_groups(obs) == [[0, 2, 3], [1]]
    assert touching_groups(obs, margin=0.2) == [[0, 1, 2, 3]]                        # gap 0.3 < 2 x 0.2
    cache: dict = {}
    touching_groups(obs, 0.0, cache)
    assert cache and all(isinstance(k[0], EllipseObstacle) for k in cache)
    assert touching_groups(obs, 0.0, {k: False for k in cache}) == [[0], [1], [2], [3]]   # cache answers
