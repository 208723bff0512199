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


# --- touching groups against brute force ------------------------------------------------------
def _brute_force_groups(obs, margin):
    """touching_groups the slow way: every pair, in the sweep's orientation (later, earlier in
    the order by north - a), whose bounding circles (radius a + margin) meet and that overlap."""
    from usv_companion.core.components import DisjointSets
    from usv_companion.core.enclosing import overlaps
    order = sorted(range(len(obs)), key=lambda i: obs[i].north - obs[i].a)
    sets = DisjointSets(len(obs))
    for x, i in enumerate(order):
        for j in order[:x]:
            oi, oj = obs[i], obs[j]
            r = (oi.a + margin) + (oj.a + margin)
            dn, de = oi.north - oj.north, oi.east - oj.east
            if dn * dn + de * de <= r * r and overlaps(oi, oj, margin):
                sets.union(i, j)
    return sets.groups()


def _at_threshold(rng, ob, k, margin):
    """A random ellipse beside `ob`, at (or a relative hair either side of) the distance where
    `overlaps` turns false: found by bisection along a random direction."""
    from usv_companion.core.enclosing import overlaps
    a = rng.uniform(0.3, 3.0)
    b, phi, th = a * rng.uniform(0.1, 1.0), rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi)

    def at(t):
        return EllipseObstacle(k, ob.north + t * math.cos(th), ob.east + t * math.sin(th), a, b, phi)
    lo, hi = 0.0, ob.a + a + 2.0 * margin + 1.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if overlaps(at(mid), ob, margin) else (lo, mid)
    offset = rng.choice([0.0, 1e-12, 1e-9, 1e-7, 1e-6, 1e-5, 1e-3]) * rng.choice([-1.0, 1.0])
    return at(rng.choice([lo, hi]) * (1.0 + offset))


def test_touching_groups_with_its_caches_are_the_brute_force_groups_on_moving_scenes():
    """Exactly the brute-force groups, call after call with the same pair cache and clearances
    while the ellipses move (some drift through tangency; steps from 1e-7 m to 0.1 m)."""
    from usv_companion.core.enclosing import touching_groups
    rng = np.random.default_rng(13)
    for _ in range(300):
        margin = float(rng.choice([0.0, 0.25]))
        obs: list = []
        for k in range(int(rng.integers(2, 10))):
            if obs and rng.random() < 0.5:
                obs.append(_at_threshold(rng, obs[int(rng.integers(len(obs)))], k, margin))
            else:
                a = rng.uniform(0.3, 3.0)
                obs.append(EllipseObstacle(k, *rng.uniform(-6.0, 6.0, 2), a, a * rng.uniform(0.1, 1.0),
                                           rng.uniform(-math.pi, math.pi)))
        step = 10.0 ** rng.uniform(-7, -1)
        moves = [(*(step * rng.standard_normal(2)), 0.1 * step * rng.standard_normal(),
                  step * rng.standard_normal() * rng.integers(0, 2)) for _ in obs]
        pairs: dict = {}
        clearances: dict = {}
        for _ in range(8):
            assert touching_groups(obs, margin, pairs, clearances) == _brute_force_groups(obs, margin)
            obs = [o._replace(north=o.north + dn, east=o.east + de, orientation=o.orientation + dphi,
                              a=o.a + abs(da), b=o.b + abs(da))
                   for o, (dn, de, dphi, da) in zip(obs, moves)]


# --- the daemon's touching groups, kept across calls (TouchingGroups) -------------------------
def test_touching_groups_kept_across_calls_are_the_brute_force_groups_on_moving_scenes():
    """TouchingGroups call after call, while some ellipses move (some drift through tangency),
    others stay exactly where they were, one starts or stops moving, the list is reordered or
    loses an obstacle: every call gives exactly the brute-force groups, swept in numpy
    (numpy_from=0) or the plain way (a few obstacles, the default)."""
    from usv_companion.core.enclosing import TouchingGroups
    rng = np.random.default_rng(17)
    for scene in range(300):
        margin = float(rng.choice([0.0, 0.25]))
        obs: list = []
        for k in range(int(rng.integers(2, 14))):
            if obs and rng.random() < 0.5:
                obs.append(_at_threshold(rng, obs[int(rng.integers(len(obs)))], k, margin))
            else:
                a = rng.uniform(0.3, 3.0)
                obs.append(EllipseObstacle(k, *rng.uniform(-6.0, 6.0, 2), a, a * rng.uniform(0.1, 1.0),
                                           rng.uniform(-math.pi, math.pi)))
        step = 10.0 ** rng.uniform(-7, -1)
        moves = {o.id: (*(step * rng.standard_normal(2)), 0.1 * step * rng.standard_normal(),
                        step * rng.standard_normal() * rng.integers(0, 2)) for o in obs if rng.random() < 0.6}
        groups = TouchingGroups(margin, numpy_from=0 if scene % 3 else 80)
        for _ in range(12):
            assert groups(obs) == _brute_force_groups(obs, margin)
            obs = [o._replace(north=o.north + dn, east=o.east + de, orientation=o.orientation + dphi,
                              a=o.a + abs(da), b=o.b + abs(da)) if (dn, de, dphi, da) != (0, 0, 0, 0) else o
                   for o in obs for dn, de, dphi, da in [moves.get(o.id, (0, 0, 0, 0))]]
            if rng.random() < 0.2:                              # one starts or stops moving
                k = int(obs[int(rng.integers(len(obs)))].id)
                moves.pop(k, None) if k in moves else moves.update({k: (step, -step, 0.0, 0.0)})
            if rng.random() < 0.1:
                rng.shuffle(obs)
            if rng.random() < 0.05 and len(obs) > 2:
                obs = obs[1:]


@pytest.fixture
def exact_tests(monkeypatch) -> list:
    """The pairs given an exact distance test (`enclosing._frame_distance`) from now on."""
    import usv_companion.core.enclosing as enclosing
    tests: list = []
    real = enclosing._frame_distance

    def counted(e1, e2):
        tests.append((e1.id, e2.id))
        return real(e1, e2)
    monkeypatch.setattr(enclosing, "_frame_distance", counted)
    return tests


def test_touching_groups_kept_across_calls_answer_a_moved_obstacle_afresh(exact_tests):
    """The memory is keyed by the ellipses as they were: a row left where it was keeps its
    group from memory (no test runs), the same answer as a fresh call; a member moved away
    splits it, moved back joins it again, and each answer is a fresh call's."""
    from usv_companion.core.enclosing import TouchingGroups, touching_groups
    row = [EllipseObstacle(i + 1, 0.0, 1.9 * i, 1.0, 1.0, 0.0) for i in range(4)]    # 0.1 m overlaps
    boat = EllipseObstacle(9, 10.0, 0.0, 1.0, 0.5, 0.0)
    groups = TouchingGroups(0.0, numpy_from=0)
    assert groups(row + [boat]) == [[0, 1, 2, 3], [4]]
    exact_tests.clear()
    for _ in range(3):                                          # the row stays, the boat passes far off
        boat = boat._replace(east=boat.east + 0.5)
        assert groups(row + [boat]) == [[0, 1, 2, 3], [4]]
    assert exact_tests == []                                    # all from memory
    away = row[:2] + [row[2]._replace(east=row[2].east + 0.5)] + row[3:]
    assert groups(away + [boat]) == [[0, 1], [2, 3], [4]]
    assert {2, 3} & {i for pair in exact_tests for i in pair}   # the moved member's pairs were tested
    assert touching_groups(away + [boat]) == [[0, 1], [2, 3], [4]]
    assert groups(row + [boat]) == [[0, 1, 2, 3], [4]]          # back where it was: joined again


def test_touching_groups_kept_across_calls_fall_back_on_repeated_or_non_finite_ids():
    """Ids that repeat (or are not numbers) cannot key the memory: those calls are plain
    `touching_groups` ones, call after call while the ellipses move."""
    from usv_companion.core.enclosing import TouchingGroups, touching_groups
    rng = np.random.default_rng(5)
    groups = TouchingGroups(0.0, numpy_from=0)
    chain = [EllipseObstacle(i % 3, 0.0, 1.9 * i, 1.0, 1.0, 0.0) for i in range(6)]   # ids 0, 1, 2 twice
    for _ in range(40):
        assert groups(chain) == touching_groups(chain)
        k = int(rng.integers(len(chain)))
        chain[k] = chain[k]._replace(east=chain[k].east + rng.choice([-0.3, 0.3]))
    far = [chain[0], chain[1]._replace(east=50.0), chain[2]._replace(id=float("nan"))]
    assert groups(far) == touching_groups(far) == [[0], [1], [2]]
    lost = [chain[0]._replace(east=0.0), chain[1]._replace(east=1.9), chain[2]._replace(north=math.inf, id=7)]
    assert groups(lost) == touching_groups(lost) == [[0, 1], [2]]          # a lost fix: not swept
    assert groups([]) == [] and groups(chain[:1]) == [[0]]


def test_touching_groups_kept_across_calls_when_a_vessel_stops_against_a_moored_one(exact_tests):
    """A vessel closes on a moored boat call after call (its pair tested or carried each call,
    the moored one's other pairs from memory) and stops just touching it (tangent: no
    clearance to carry) while another vessel keeps moving far off: the stop is answered from
    the outcome at the vessel's last position (no exact test), and it is that fresh outcome,
    not the one of the pair before the vessel moved."""
    from usv_companion.core.enclosing import TouchingGroups, touching_groups
    moored = EllipseObstacle(1, 0.0, 0.0, 1.0, 1.0, 0.0)
    far = EllipseObstacle(3, 50.0, 0.0, 1.0, 0.5, 0.0)
    groups = TouchingGroups(0.0, numpy_from=0)
    for k in range(10):                                          # 2.45 m to 2 m: apart, then tangent
        vessel = EllipseObstacle(2, 0.0, 2.0 + 0.05 * (9 - k), 2.0, 1.0, 0.0)     # beam 1 m east
        far = far._replace(north=far.north + 0.3)
        obs = [moored, vessel, far]
        assert groups(obs) == touching_groups(obs)
    assert vessel.east == 2.0
    assert touching_groups([moored, vessel, far]) == [[0, 1], [2]]
    exact_tests.clear()
    far = far._replace(north=far.north + 0.3)                   # the vessel stopped
    assert groups([moored, vessel, far]) == [[0, 1], [2]]
    assert exact_tests == []
