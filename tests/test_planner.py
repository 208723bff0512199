"""Obstacle selection (Steps 1-5), rotation sign, hysteresis, blend continuity, safety filter."""

import math

import numpy as np
import pytest

from usv_companion.core.geometry import level
from usv_companion.core.obstacles import ObstacleSet
from usv_companion.core.planner import Planner, PlannerConfig
from usv_companion.core.types import EllipseObstacle, TargetState

TARGET = TargetState(20.0, 0.0)


def test_nearest_blocking_obstacle_is_chosen_and_others_ignored():
    obs = [EllipseObstacle(1, 12.0, 0.0, 1.0, 1.0), EllipseObstacle(2, 6.0, 0.3, 1.0, 0.5),
           EllipseObstacle(3, 8.0, 5.0, 1.0, 1.0)]
    p = Planner(PlannerConfig())
    assert p.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, obs)
    assert p.plan.kind == "limit_cycle" and p.plan.obstacle_id == 2


def test_rotation_sign_takes_the_short_way_round():
    ob = EllipseObstacle(1, 10.0, 0.0, 2.0, 1.0)
    # target slightly east of the centre line: go round the east side, i.e. from the south
    # end of the ellipse toward east, which in NED is a negative angle rate: counter-clockwise
    # on a north-up map
    east = Planner(PlannerConfig())
    east.update(0.0, 0.0, 0.0, (0.0, 0.0), TargetState(20.0, 0.4), [ob])
    west = Planner(PlannerConfig())
    west.update(0.0, 0.0, 0.0, (0.0, 0.0), TargetState(20.0, -0.4), [ob])
    assert east.plan.direction == "ccw" and west.plan.direction == "cw"
    # the field then heads east of north on the first side
    assert east.desired(7.0, 0.0, 5.0)[1] > 0 and west.desired(7.0, 0.0, 5.0)[1] < 0


def test_clear_line_of_sight_gives_the_target_field():
    p = Planner(PlannerConfig())
    p.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [EllipseObstacle(1, 10.0, 5.0, 1.0, 1.0)])
    assert p.plan.kind == "target" and p.plan.obstacle_id is None


def test_noisy_poses_at_a_tangent_do_not_flicker():
    """The vessel rides the tangent where the LOS grazes the ellipse: noise flips the raw
    test every few samples, the hysteresis rules keep the plan."""
    ob = EllipseObstacle(1, 10.0, 1.0, 2.0, 1.0)
    rng = np.random.default_rng(1)
    p = Planner(PlannerConfig())
    literal = Planner(PlannerConfig(paper_mode=True))          # the raw line-of-sight test
    switches = 0
    raw_flips = 0
    prev_raw = None
    for i in range(2000):
        t = i * 0.01
        n, e = 4.0 + 0.001 * i, -0.0 + 0.003 * rng.standard_normal()
        tgt = TargetState(16.0, 0.0 + 0.003 * rng.standard_normal())
        switches += p.update(t, n, e, (0.1, 0.0), tgt, [ob])
        raw = literal._scan(n, e, tgt, [ob])[0] != []
        raw_flips += prev_raw is not None and raw != prev_raw
        prev_raw = raw
    assert raw_flips > 20                     # the situation really is ambiguous
    assert switches <= 3


def test_dwell_and_release_rules():
    cfg = PlannerConfig(dwell_s=1.0, paper_mode=True)     # no clearance: the paper's ellipse
    ob = EllipseObstacle(1, 10.0, 0.0, 2.0, 1.0)
    p = Planner(cfg)
    p.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [ob])
    assert p.plan.obstacle_id == 1
    # LOS now misses the ellipse, but within the dwell the plan is kept
    assert not p.update(0.5, 0.0, 5.0, (0.0, 0.0), TargetState(20.0, 5.0), [ob])
    assert p.update(1.1, 0.0, 5.0, (0.0, 0.0), TargetState(20.0, 5.0), [ob])
    assert p.plan.kind == "target"
    # the released obstacle re-engages only on the shrunk ellipse: a LOS that just clips the
    # full-size ellipse (passes 0.97 b from the centre) does not bring it back
    clip = TargetState(20.0, 0.97)
    assert not p.update(2.5, 0.0, 0.97, (0.0, 0.0), clip, [ob])
    assert p.update(3.6, 0.0, 0.0, (0.0, 0.0), TARGET, [ob])
    assert p.plan.obstacle_id == 1


def test_a_new_obstacle_replaces_the_current_only_when_clearly_nearer():
    cfg = PlannerConfig(dwell_s=0.0, switch_margin_m=0.5)
    a, b = EllipseObstacle(1, 10.0, 0.0, 1.0, 1.0), EllipseObstacle(2, 9.8, 0.0, 0.5, 0.5)
    p = Planner(cfg)
    p.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [a])
    assert not p.update(1.0, 0.0, 0.0, (0.0, 0.0), TARGET, [a, b])     # 0.3 m nearer: keep
    c = EllipseObstacle(3, 5.0, 0.0, 0.5, 0.5)
    assert p.update(2.0, 0.0, 0.0, (0.0, 0.0), TARGET, [a, b, c])
    assert p.plan.obstacle_id == 3


def test_inside_an_ellipse_only_an_inward_line_of_sight_blocks():
    ob = EllipseObstacle(1, 0.0, 0.0, 2.0, 1.0)
    p = Planner(PlannerConfig(paper_mode=True))
    hits, _, _ = p._scan(1.5, 0.0, TargetState(10.0, 0.0), [ob])      # heading out
    assert hits == []
    hits, _, _ = p._scan(1.5, 0.0, TargetState(-10.0, 0.0), [ob])     # heading through
    assert [o.id for o, _, _ in hits] == [1]


def test_desired_velocity_is_continuous_across_a_switch():
    ob = EllipseObstacle(1, 10.0, 0.0, 2.0, 1.0)
    p = Planner(PlannerConfig(dwell_s=0.0))
    p.update(0.0, 0.0, 3.0, (0.0, 0.0), TargetState(20.0, 3.0), [ob])       # target field
    assert p.plan.kind == "target"
    before = p.desired(0.0, 3.0, 1.0)
    p.update(1.0, 0.0, 3.0, (0.5, 0.0), TargetState(20.0, -3.0), [ob])      # now blocked
    assert p.plan.kind == "limit_cycle"
    after = p.desired(0.0, 3.0, 1.0)
    assert after == pytest.approx(before, abs=1e-9)
    later = p.desired(0.0, 3.0, 1.0 + p.config.transition_s + 0.01)          # blend gone
    assert math.hypot(later[0] - before[0], later[1] - before[1]) > 0.05


def test_safety_filter_enforces_the_barrier_condition_on_other_ellipses():
    """For an ellipse that is not the active one, the desired velocity satisfies
    d ell/dt >= -gamma ell (moving, rotating ellipse), and following it never enters."""
    gamma = 2.0
    ob = EllipseObstacle(2, 5.0, 1.45, 2.0, 1.0, 0.2, vn=-0.05, ve=0.02, turn_rate=0.05)
    p = Planner(PlannerConfig(barrier_rate=gamma, barrier_margin_m=0.0, paper_mode=True))
    p.update(0.0, 2.0, 0.0, (0.0, 0.0), TargetState(12.0, 0.0), [ob])
    assert p.plan.kind == "target"                  # the LOS passes west of the ellipse
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(400):
        n, e = rng.uniform(1.0, 9.0), rng.uniform(-1.5, 4.5)
        ell = level(ob, n, e)
        if ell <= 0.0:
            continue
        vn, ve = p.desired(n, e, 0.0)
        h = 1e-6
        rate = (level(ob.at(h), n + vn * h, e + ve * h) - level(ob.at(-h), n - vn * h, e - ve * h)) / (2 * h)
        assert rate >= -gamma * ell - 1e-5
        checked += 1
    assert checked > 100
    # from (1, 2.2) the target field heads for (12, 0) straight through the ellipse
    def deepest(planner):
        n, e, t, low = 1.0, 2.2, 0.0, math.inf
        for _ in range(2000):
            vn, ve = planner.desired(n, e, t)
            n, e, t = n + vn * 0.005, e + ve * 0.005, t + 0.005
            low = min(low, level(ob.at(t), n, e))
        return low
    unfiltered = Planner(PlannerConfig(barrier_rate=0.0, paper_mode=True))
    unfiltered.update(0.0, 2.0, 0.0, (0.0, 0.0), TargetState(12.0, 0.0), [ob])
    assert deepest(unfiltered) < -0.3
    assert deepest(p) > -1e-3


def test_vectorised_scan_agrees_with_the_loop():
    rng = np.random.default_rng(2)
    obs = [EllipseObstacle(i, *rng.uniform(0, 30, 2), a := rng.uniform(0.5, 2), a * 0.6, rng.uniform(-3, 3))
           for i in range(60)]
    compared = 0
    for k in range(30):
        p = Planner(PlannerConfig(inflation_m=0.3, paper_mode=True))
        p._released_id = obs[k].id
        n, e = rng.uniform(0, 30, 2)
        tgt = TargetState(*rng.uniform(0, 30, 2))
        h1, c1, n1 = p._scan(n, e, tgt, obs)
        h2, c2, n2 = p._scan_vectorised(n, e, tgt, ObstacleSet(obs))
        assert [(o.id, pytest.approx(s)) for o, s, _ in h1] == [(o.id, s) for o, s, _ in h2]
        compared += len(h1)
        assert c1 == c2 and sorted(o.id for o in n1) == sorted(o.id for o in n2)
    assert compared > 30                      # the lines of sight did cross ellipses


def test_a_vessel_inside_the_active_ellipse_steers_out_at_the_barrier_rate():
    ob = EllipseObstacle(1, 10.0, 0.0, 2.0, 1.0)
    p = Planner(PlannerConfig(barrier_rate=2.0, paper_mode=True))
    p.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [ob])
    assert p.plan.obstacle_id == 1
    p.update(0.1, 9.0, 0.5, (0.0, 0.0), TargetState(-20.0, 0.0), [ob])   # pushed inside
    for n, e in ((9.0, 0.5), (10.5, -0.4), (11.2, 0.1)):
        ell = level(ob, n, e)
        vn, ve = p.desired(n, e, 5.0)
        h = 1e-6
        rate = (level(ob, n + vn * h, e + ve * h) - level(ob, n - vn * h, e - ve * h)) / (2 * h)
        assert ell < 0 and rate >= 2.0 * -ell - 1e-6
    literal = Planner(PlannerConfig(barrier_rate=0.0, paper_mode=True))
    literal.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [ob])
    vn, ve = literal.desired(9.0, 0.5, 5.0)
    h = 1e-6
    slow = (level(ob, 9.0 + vn * h, 0.5 + ve * h) - level(ob, 9.0 - vn * h, 0.5 - ve * h)) / (2 * h)
    assert 0 < slow < 0.2                         # the paper's field alone drifts out slowly
