"""The rules the safe planner adds to the paper's method (docs/planner.md), one test each.

Each test builds the situation the rule exists for and checks the outcome that the rule
produces; the literal paper mode (`paper_mode: true`) is the contrast where it helps show that
the situation really needs the rule."""

import dataclasses
import math

import pytest

from usv_companion.campaign.generate import draw_scene
from usv_companion.config import load_scenario
from usv_companion.core.geometry import level
from usv_companion.core.planner import Planner, PlannerConfig, max_yaw_rate
from usv_companion.core.prediction import blocking_entry, rotation_sense
from usv_companion.core.safety import BarrierFilter
from usv_companion.core.types import EllipseObstacle, TargetState
from usv_companion.core.vessel import Vessel
from usv_companion.simulation.offline import simulate

TARGET = TargetState(30.0, 0.0)


def test_a_crosser_is_engaged_before_it_blocks_the_line_of_sight():
    """Remark 7's crosser: 3.6 m east of the line, closing at 0.6 m/s, it meets the vessel's
    straight run 6 m ahead. Now it does not block; predicted over 8 s, it does."""
    crosser = EllipseObstacle(1, 6.0, 3.6, 1.0, 0.6, 0.0, vn=0.0, ve=-0.6)
    assert blocking_entry(crosser, 0.0, 0.0, 30.0, 0.0, 1.0, 0.0) is None          # now: clear
    hit = blocking_entry(crosser, 0.0, 0.0, 30.0, 0.0, 1.0, 8.0)
    assert hit is not None and 3.0 < hit[0] < 6.0
    safe = Planner(PlannerConfig(speed_cap_mps=1.0))
    safe.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [crosser])
    assert safe.plan.kind == "limit_cycle" and safe.plan.obstacle_id == 1
    literal = Planner(PlannerConfig(speed_cap_mps=1.0, paper_mode=True))
    literal.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [crosser])
    assert literal.plan.kind == "target"


def test_an_obstacle_that_will_have_crossed_is_not_circled():
    """Moving away from the line at 0.5 m/s from 1 m beside it, it is gone when the vessel
    gets there, although it clips the line of sight now."""
    leaving = EllipseObstacle(1, 15.0, 1.0, 1.0, 1.2, 0.0, vn=0.0, ve=0.5)
    assert blocking_entry(leaving, 0.0, 0.0, 30.0, 0.0, 1.0, 0.0) is not None
    assert blocking_entry(leaving, 0.0, 0.0, 30.0, 0.0, 1.0, 15.0) is None


def test_overlapping_inflated_ellipses_are_planned_as_one():
    """A gap narrower than the hull: the limit cycle goes around both, never between."""
    vessel = Vessel()
    gap = 0.5 * vessel.length_m
    a = EllipseObstacle(1, 15.0, -1.0 - gap / 2, 1.0, 1.0)
    b = EllipseObstacle(2, 15.0, 1.0 + gap / 2, 1.0, 1.0)
    merged = Planner(PlannerConfig(), vessel)
    merged.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [a, b])
    assert merged.plan.kind == "limit_cycle"
    assert merged.members[merged.plan.obstacle_id] == (1, 2)
    alone = Planner(PlannerConfig(merge_touching=False), vessel)
    alone.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [a, b])
    assert alone.members[alone.plan.obstacle_id] in ((1,), (2,))


def test_the_limit_cycle_lies_outside_the_inflated_ellipse_by_the_clearance():
    vessel = Vessel()
    ob = EllipseObstacle(1, 15.0, 0.0, 2.0, 1.0)
    p = Planner(PlannerConfig(inflation_m=0.3), vessel)
    p.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [ob])
    cycle = p._field.obstacle
    assert p.clearance_m == pytest.approx(0.25 * vessel.length_m)
    assert cycle.a == pytest.approx(2.0 + 0.3 + p.clearance_m)
    assert cycle.b == pytest.approx(1.0 + 0.3 + p.clearance_m)
    literal = Planner(PlannerConfig(inflation_m=0.3, paper_mode=True), vessel)
    literal.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [ob])
    assert literal._field.obstacle.a == pytest.approx(2.3)


def test_a_target_inside_the_clearance_ring_stays_outside_the_planning_ellipse():
    vessel = Vessel()
    ob = EllipseObstacle(1, 15.0, 0.0, 2.0, 1.0)
    target = TargetState(17.0 + 0.3 + 0.5 * 0.25 * vessel.length_m, 0.0)   # within the ring
    p = Planner(PlannerConfig(inflation_m=0.3), vessel)
    p.update(0.0, 0.0, 0.0, (0.0, 0.0), target, [ob])
    assert p.plan.kind == "limit_cycle" and p.plan.obstacle_id == 1
    assert level(p._field.obstacle, target.north, target.east) > 0.0         # still reachable


def test_the_final_desired_velocity_never_exceeds_the_cap():
    cap = 0.8
    obs = [EllipseObstacle(1, 8.0, 0.5, 2.0, 1.0), EllipseObstacle(2, 12.0, -2.0, 1.5, 1.0)]
    p = Planner(PlannerConfig(speed_cap_mps=cap))
    p.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, obs)
    worst = 0.0
    for i in range(200):
        n, e = 4.0 + 0.05 * i, -3.0 + 0.03 * i
        p.update(0.1 * i, n, e, (0.5, 0.0), TARGET, obs)
        worst = max(worst, math.hypot(*p.desired(n, e, 0.1 * i + 0.05)))
    assert worst <= cap + 1e-9
    assert worst > 0.5 * cap


def test_the_barrier_looks_ahead_as_far_as_the_vessel_needs_to_stop():
    """An obstacle 1.3 m ahead is outside the paper filter's fixed range but inside the
    stopping distance at the cap: the safe filter slows the run at it, the paper's does not."""
    ob = EllipseObstacle(7, 5.0, 0.0, 1.0, 1.0)
    target = TargetState(5.0, 30.0)          # target east: the line of sight does not cross it
    safe = Planner(PlannerConfig(speed_cap_mps=1.5))
    literal = Planner(PlannerConfig(speed_cap_mps=1.5, paper_mode=True))
    for p in (safe, literal):
        p.update(0.0, 2.7, 0.0, (1.5, 0.0), target, [ob])
        assert p.plan.kind == "target"
    # a field pointing straight at the ellipse: the run north from (2.7, 0)
    vn_safe, _ = safe.barrier.apply(2.7, 0.0, 0.0, 1.5, 0.0)
    vn_paper, _ = literal._paper_barrier(2.7, 0.0, 0.0, 1.5, 0.0)
    assert vn_paper == pytest.approx(1.5)
    assert vn_safe < 1.2


def test_the_rotation_sense_passes_behind_a_crosser():
    """A westbound crosser east of the line: passing behind it means going round its east
    side (ccw, the convention of test_planner's rotation sign test). The relative motion picks
    that sense; the line of sight to a target slightly west would pick the west side, ahead of
    the crosser."""
    crosser = EllipseObstacle(1, 6.0, 2.0, 1.5, 1.0, 0.0, vn=0.0, ve=-0.4)
    target = TargetState(30.0, -0.5)
    assert rotation_sense(crosser, 0.0, 0.0, target.north, target.east) == 1       # cw: ahead
    safe = Planner(PlannerConfig(speed_cap_mps=1.0))
    safe.update(0.0, 0.0, 0.0, (0.0, 0.0), target, [crosser])
    assert safe.plan.kind == "limit_cycle" and safe.plan.direction == "ccw"


def test_a_spinning_ellipse_is_planned_as_the_shape_it_sweeps():
    vessel = Vessel()
    stick = EllipseObstacle(1, 15.0, 0.0, 3.0, 0.3, 0.0, turn_rate=0.5)
    p = Planner(PlannerConfig(), vessel)
    swept = p._swept(stick)
    assert swept.b > 0.3 + 0.5 * (3.0 - 0.3)           # nearly a disc at this spin
    assert abs(swept.turn_rate) < abs(stick.turn_rate)
    still = EllipseObstacle(1, 15.0, 0.0, 3.0, 0.3, 0.0)
    assert p._swept(still) is still


def test_a_small_slender_ellipse_is_circled_no_faster_than_the_vessel_turns():
    """On a 0.37 x 0.15 m stick the cycle's speed would ask 3.4 rad/s at the ends of the
    major axis (Omega a / b), more than the vessel can; the rate is held to half its top yaw rate."""
    vessel = Vessel()
    stick = EllipseObstacle(1, 10.0, 0.0, 0.37, 0.15, 0.3)
    limited = Planner(PlannerConfig(), vessel)
    limited.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [stick])
    unlimited = Planner(PlannerConfig(cycle_turn_fraction=0.0), vessel)
    unlimited.update(0.0, 0.0, 0.0, (0.0, 0.0), TARGET, [stick])
    cycle = limited._field.obstacle
    turn = limited._cycle_rate(cycle, 1) * cycle.a / cycle.b
    assert turn == pytest.approx(0.5 * max_yaw_rate(vessel))
    assert unlimited._cycle_rate(cycle, 1) * cycle.a / cycle.b > 1.5 * max_yaw_rate(vessel)   # beyond the top rate
    # a large ellipse keeps the speed rule
    big = EllipseObstacle(2, 10.0, 0.0, 2.0, 1.5)
    assert limited._cycle_rate(big, 1) == pytest.approx(unlimited._cycle_rate(big, 1))


def test_the_bow_limit_never_backs_the_vessel_into_an_obstacle_astern():
    """Bow 0.02 m from one ellipse closing at 0.3 m/s, stern 0.05 m from another: backing away
    from the first at its speed would reverse into the second, so the vessel backs no faster
    than the barrier allows toward the one astern; with nothing astern it backs off at 0.3.
    (Filter margin 0.02 m, so that both lie outside it.)"""
    ahead = EllipseObstacle(1, 1.02, 0.0, 1.0, 1.0, vn=-0.3)    # closing in on the bow
    astern = EllipseObstacle(2, -1.05, 0.0, 1.0, 1.0)
    target = TargetState(0.0, 30.0)
    pinned = Planner(PlannerConfig(barrier_margin_m=0.02))
    pinned.update(0.0, 0.0, 0.0, (0.0, 0.0), target, [ahead, astern])
    free = Planner(PlannerConfig(barrier_margin_m=0.02))
    free.update(0.0, 0.0, 0.0, (0.0, 0.0), target, [ahead])
    assert free.bow_speed_limit(0.0, 0.0, 0.0, 0.0) == pytest.approx(-0.3)
    allowed_astern = pinned.barrier.speed_limit_along(0.0, 0.0, 0.0, -1.0, 0.0)
    assert 0.0 < allowed_astern < 0.1
    assert pinned.bow_speed_limit(0.0, 0.0, 0.0, 0.0) == pytest.approx(-allowed_astern)


def test_the_filter_rate_leaves_time_for_a_quarter_turn():
    """Safe mode bounds the barrier rate by the vessel's top yaw rate over pi/2 (and braking);
    the paper mode's filter keeps the configured rate. The margin defaults per mode."""
    from usv_companion.config import load_vessel
    from usv_companion.core.safety import braking_rate
    from helpers import VESSELS
    for name in ("paper_usv", "workboat_2m", "ardupilot_motorboat"):
        vessel = load_vessel(VESSELS / f"{name}.yaml")
        m = vessel.model
        cfg = PlannerConfig(speed_cap_mps=1.2, barrier_rate=2.0)
        turn = max_yaw_rate(vessel) / (0.5 * math.pi)
        brake = braking_rate(vessel.max_reverse_n, m.m11, m.d1, m.alpha1, 1.2)
        assert Planner(cfg, vessel).barrier.rate == pytest.approx(min(2.0, brake, turn))
    slow = load_vessel(VESSELS / "workboat_2m.yaml")
    assert max_yaw_rate(slow) / (0.5 * math.pi) < 0.6            # the bound binds for the workboat
    assert Planner(PlannerConfig(barrier_rate=2.0), slow).barrier.rate < 0.6
    assert Planner(PlannerConfig()).barrier.margin_m == pytest.approx(0.5 * 1.2 * 2.405 / 12.992)
    assert Planner(PlannerConfig(paper_mode=True)).barrier_margin_m == 0.02
    assert Planner(PlannerConfig(barrier_margin_m=0.3)).barrier.margin_m == 0.3


@pytest.mark.parametrize("count", [8, 40])
def test_the_watch_index_keeps_every_obstacle_the_filter_watches(count):
    """scan_cache.WatchIndex, scalar (few obstacles) and vectorised (many): its candidates
    include every obstacle BarrierFilter.watch takes from the full list (scalar: exactly)."""
    import numpy as np
    from usv_companion.core.scan_cache import WatchIndex
    rng = np.random.default_rng(count)
    hull = [EllipseObstacle(i, *rng.uniform(-15, 15, 2), *sorted(rng.uniform(0.2, 2.0, 2))[::-1],
                            rng.uniform(-3, 3), *rng.uniform(-0.4, 0.4, 2)) for i in range(count)]
    planner = Planner(PlannerConfig(speed_cap_mps=1.2))
    b = planner.barrier
    index = WatchIndex(hull, b)
    watched_any = 0
    for _ in range(200):
        n, e = rng.uniform(-10, 10, 2)
        vel = tuple(rng.uniform(-1.2, 1.2, 2))
        lead = math.hypot(vel[0] * b.lookahead_s, vel[1] * b.lookahead_s)
        b.watch(0.0, n, e, hull, vel)
        full = {o.id for o in b.watched}
        b.watch(0.0, n, e, index.candidates(n, e, lead), vel)
        assert {o.id for o in b.watched} == full
        if count <= 16:
            assert {o.id for o in index.candidates(n, e, lead)} == full
        watched_any += len(full)
    assert watched_any > 100


@pytest.mark.parametrize("count", [8, 40])
def test_the_blocking_index_keeps_every_ellipse_that_blocks(count):
    """scan_cache.BlockingIndex, in floats (few ellipses) and in numpy (many): its candidates
    include every planning ellipse for which `blocking_entry` finds an entry, moving or not,
    shrunk or not, with every obstacle judged now (`all_static`) or predicted; and some
    static ellipses off the segment are left out."""
    import numpy as np
    from usv_companion.core.merging import PlanningEllipse
    from usv_companion.core.prediction import is_moving
    from usv_companion.core.scan_cache import BlockingIndex
    rng = np.random.default_rng(count)
    obs = [EllipseObstacle(i, *rng.uniform(-15, 15, 2), *sorted(rng.uniform(0.2, 3.0, 2))[::-1],
                           rng.uniform(-3, 3), *(rng.uniform(-0.4, 0.4, 2) if i % 3 == 0 else (0.0, 0.0)))
           for i in range(count)]
    index = BlockingIndex([PlanningEllipse(o, (o.id,)) for o in obs], 0.95)
    blocked = dropped = 0
    for _ in range(300):
        n, e, tn, te = rng.uniform(-15, 15, 4)
        for all_static in (False, True):
            speed, horizon = (0.0, 0.0) if all_static else (1.2, 8.0)
            kept = set(index.candidates(n, e, tn, te, all_static))
            for i, ob in enumerate(obs):
                for shrink in (1.0, 0.95):
                    if blocking_entry(ob, n, e, tn, te, speed, horizon, shrink) is not None:
                        assert i in kept
                        blocked += 1
                if not is_moving(ob) and i not in kept:
                    dropped += 1
    assert blocked > 50 and dropped > 1000


def test_the_derivatives_reuse_only_the_desired_velocity_of_the_same_state():
    """Planner._desired_at: along a run that circles obstacles under the filter (and stalls
    and switches), `derivatives` gives bit for bit what three plain `desired` calls give."""
    obstacles = [EllipseObstacle(1, 5.0, 0.3, 1.2, 0.8, 0.3), EllipseObstacle(2, 7.0, -1.6, 1.0, 0.7, -0.5),
                 EllipseObstacle(3, 9.0, 1.5, 0.8, 0.8, 0.0, vn=0.0, ve=-0.3)]
    planner = Planner(PlannerConfig(speed_cap_mps=1.0))
    n, e, h, reused = 0.0, 0.0, 1e-3, 0
    for i in range(1500):
        t = i * 0.01
        vel = planner.desired(n, e, t) if planner.plan is not None else (0.5, 0.0)
        planner.update(t, n, e, vel, TARGET, obstacles)
        reused += planner._at_vessel is not None and planner._at_vessel[2] is t
        f0 = planner.desired(n, e, t)
        fp = planner.desired(n + vel[0] * h, e + vel[1] * h, t + h)
        fm = planner.desired(n - vel[0] * h, e - vel[1] * h, t - h)
        plain = (f0, ((fp[0] - fm[0]) / (2 * h), (fp[1] - fm[1]) / (2 * h)),
                 ((fp[0] - 2 * f0[0] + fm[0]) / (h * h), (fp[1] - 2 * f0[1] + fm[1]) / (h * h)))
        assert planner.derivatives(n, e, t, vel) == plain
        off = n + 0.05                               # another point at the same time: no reuse
        assert planner.derivatives(off, e, t, vel)[0] == planner.desired(off, e, t)
        n, e = n + 0.8 * vel[0] * 0.01, e + 0.8 * vel[1] * 0.01
    assert reused > 100


def test_the_filter_keeps_its_constraints_at_the_vessel_only_until_the_next_watch():
    """BarrierFilter._rows_at: the filter and the bow speed limit at the watch's own point and
    time (the same float objects) give what a filter computing afresh gives, after queries
    elsewhere too, and a new watch with other obstacles at the same objects starts afresh."""
    import numpy as np
    rng = np.random.default_rng(3)
    n, e, t = 0.25, -0.5, 4.0
    for _ in range(100):
        obs = [EllipseObstacle(i, *rng.uniform(-2.5, 2.5, 2), *sorted(rng.uniform(0.2, 1.2, 2))[::-1],
                               rng.uniform(-3, 3), *rng.uniform(-0.4, 0.4, 2), rng.uniform(-0.2, 0.2))
               for i in range(3)]
        vel, v, d = tuple(rng.uniform(-1, 1, 2)), tuple(rng.uniform(-1.2, 1.2, 2)), (0.6, 0.8)
        kept, fresh = BarrierFilter(1.2, 0.1, 1.2, 0.5), BarrierFilter(1.2, 0.1, 1.2, 0.5)
        for _ in range(2):                           # the second watch: other obstacles
            kept.watch(t, n, e, obs, vel)
            fresh.watch(t, n, e, obs, vel)
            for _ in range(2):
                assert kept.apply(n, e, t, *v) == fresh.apply(float(repr(n)), e, t, *v)
                assert kept.speed_limit_along(n, e, t, *d) == fresh.speed_limit_along(float(repr(n)), e, t, *d)
                assert kept.apply(n + 0.3, e, t + 0.1, *v) == fresh.apply(n + 0.3, e, t + 0.1, *v)
            obs = [ob._replace(north=ob.north + 0.4) for ob in obs]


def test_the_filter_meets_every_watched_constraint_at_once():
    """A vessel squeezed between a small static obstacle (south-east) and a crosser closing
    from the north-west (a replayed campaign collision, s1_00049_crossing): the filter's
    constraints, at the vessel and at its look-ahead point, are all met by its output, where
    correcting for one after the other leaves the last ones' corrections undone."""
    static = EllipseObstacle(4, -0.35, 0.30, 0.45, 0.15, math.radians(92.4))
    crosser = EllipseObstacle(1, 1.2, -0.70, 1.43, 0.75, math.radians(178.4), vn=-0.25, ve=0.0)
    f = BarrierFilter(1.2, 0.0, 1.2, lookahead_s=0.5)
    f.watch(0.0, 0.0, 0.0, [static, crosser], velocity=(-0.2, -0.2))
    assert sorted(o.id for o in f.watched) == [1, 4]
    rows = f._constraints(0.0, 0.0, 0.0) + f._constraints(f._lead[0], f._lead[1], 0.5)
    one_at_a_time = [-0.6, -0.4]
    for gn, ge, need, _ in rows:
        deficit = need - (gn * one_at_a_time[0] + ge * one_at_a_time[1])
        if deficit > 0.0:
            one_at_a_time[0] += deficit * gn / (gn * gn + ge * ge)
            one_at_a_time[1] += deficit * ge / (gn * gn + ge * ge)
    assert min(gn * one_at_a_time[0] + ge * one_at_a_time[1] - need for gn, ge, need, _ in rows) < -0.05
    vn, ve = f.apply(0.0, 0.0, 0.0, -0.6, -0.4)
    assert min(gn * vn + ge * ve - need for gn, ge, need, _ in rows) >= -1e-9


def _scene_and_variant(tmp_path, index: int, family: str, k: int, **planner):
    """A campaign scene of seed 1 (the k-th of its family), generated into tmp_path rather than
    stored, and the same scene with the `planner` keys changed."""
    name, _ = draw_scene(1, index, family, tmp_path, k=k)
    scenario = load_scenario(tmp_path / name)
    variant = dataclasses.replace(scenario, pilot=dataclasses.replace(
        scenario.pilot, planner=dataclasses.replace(scenario.pilot.planner, **planner)))
    return scenario, variant


def test_a_limit_cycle_stalled_in_a_cusp_is_reversed(tmp_path):
    """A campaign scene (seed 1, scene 138, clutter; generated, not stored): on obstacle 5's
    cycle the vessel runs into the cusp it makes with obstacle 4, where the filter holds it
    still. Without the rule it stays there to the end of the run; with it the cycle is
    reversed after `stall_s` and the vessel goes round the other way to the target."""
    scenario, never = _scene_and_variant(tmp_path, 138, "clutter", 23, stall_s=0.0)
    stuck = simulate(never, keep_log=False).metrics
    assert not stuck["caught"] and not stuck["collided"]
    freed = simulate(scenario, keep_log=False).metrics
    assert freed["caught"] and not freed["collided"]
    plans = [(p["obstacle_id"], p["direction"]) for p in freed["trajectories"]]
    assert any(a[0] == b[0] is not None and a[1] != b[1] for a, b in zip(plans, plans[1:]))


def test_two_cycles_that_block_in_turn_wait_longer_each_time(tmp_path):
    """A campaign scene (seed 1, scene 454, realistic; generated, not stored): a moving
    obstacle and a static one block the way in turn, and with a fixed dwell
    (`dwell_doublings: 0`) the plan goes back and forth between their cycles every second,
    four times (flicker). With the dwell doubling at each switch between the same two cycles it
    switches between them fewer times, at growing intervals, and the vessel is still caught
    clear."""
    scenario, fixed = _scene_and_variant(tmp_path, 454, "realistic", 75, dwell_doublings=0)
    assert scenario.pilot.planner.dwell_doublings == 3 and scenario.pilot.planner.dwell_s == 1.0

    def pair_switches(metrics):
        ids = [p["obstacle_id"] for p in metrics["trajectories"]]
        steps = [frozenset(s) for s in zip(ids, ids[1:]) if None not in s]
        return max((steps.count(s), s) for s in steps), metrics["trajectories"]

    (n_fixed, pair), plans = pair_switches(simulate(fixed, keep_log=False).metrics)
    assert n_fixed >= 4
    times = [b["t_start_s"] for a, b in zip(plans, plans[1:]) if {a["obstacle_id"], b["obstacle_id"]} == pair]
    assert max(b - a for a, b in zip(times, times[1:])) < 1.5      # back and forth at the fixed dwell
    doubled = simulate(scenario, keep_log=False).metrics
    (n_doubled, _), plans = pair_switches(doubled)
    assert n_doubled <= 3 and n_doubled < n_fixed
    assert doubled["caught"] and not doubled["collided"] and doubled["clearance_m"] > 0.05


def test_an_obstacle_released_again_waits_longer_each_time(tmp_path):
    """A campaign scene (seed 1, scene 553, crossing; generated, not stored): a spinning
    crosser is released when the way to the target clears it, and the vessel's turn to the
    target brings it back into the way. With a fixed dwell it is released and taken up again
    twice (five switches between its cycle and the target plan); with the dwell before a
    repeated release doubled, the vessel stays on the cycle until the crosser is clear, and is
    caught sooner and further from it."""
    scenario, fixed = _scene_and_variant(tmp_path, 553, "crossing", 92, dwell_doublings=0)
    before = simulate(fixed, keep_log=False).metrics
    after = simulate(scenario, keep_log=False).metrics

    def releases(metrics):
        plans = metrics["trajectories"]
        return sum(a["obstacle_id"] is not None and b["kind"] == "target" for a, b in zip(plans, plans[1:]))

    assert releases(before) == 3 and releases(after) < releases(before)
    assert after["caught"] and not after["collided"]
    assert after["catch_time_s"] < before["catch_time_s"] and after["clearance_m"] > before["clearance_m"]


def test_a_slow_boat_keeps_surge_thrust_while_it_turns(tmp_path):
    """A campaign scene (seed 1, scene 1705, crossing; generated, not stored): four moving
    obstacles, one turning. With the yaw moment's priority alone (`surge_reserve: 0`) the
    saturated heading loop leaves no surge, the vessel turns on the spot while obstacle 4
    closes, and is hit. With the reserve it gets under way as it turns and passes clear (both
    without the collision shield, which would take over before the hit)."""
    name, _ = draw_scene(1, 1705, "crossing", tmp_path, k=284)
    scenario = load_scenario(tmp_path / name)
    unshielded = dataclasses.replace(scenario.pilot.planner, shield=False)   # the reserve alone
    scenario = dataclasses.replace(scenario, pilot=dataclasses.replace(scenario.pilot, planner=unshielded))
    controller = scenario.pilot.controller
    assert controller.surge_reserve > 0.0
    pivoting = dataclasses.replace(scenario, pilot=dataclasses.replace(
        scenario.pilot, controller=dataclasses.replace(controller, surge_reserve=0.0)))
    hit = simulate(pivoting, keep_log=False).metrics
    assert hit["collided"]
    clear = simulate(scenario, keep_log=False).metrics
    assert clear["caught"] and not clear["collided"] and clear["clearance_m"] > 0.05
