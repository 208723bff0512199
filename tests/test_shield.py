"""The collision shield (core/shield.py, docs/planner.md rule 14): its rollout, when it takes
over, and the campaign scene it was built against."""

import dataclasses
import math
import random

import pytest

from usv_companion.campaign.generate import draw_scene
from usv_companion.config import load_scenario
from usv_companion.core.geometry import signed_distance
from usv_companion.core import pilot as pilot_module
from usv_companion.core.obstacles import ObstacleSet
from usv_companion.core.pilot import Pilot, PilotConfig, shield_horizons
from usv_companion.core.planner import max_yaw_rate
from usv_companion.core.shield import CollisionShield
from usv_companion.core.types import EllipseObstacle
from usv_companion.core.vessel import Vessel
from usv_companion.simulation.offline import simulate
from usv_companion.simulation.plant import Plant, PlantParams

VESSEL = Vessel()
AT_REST = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)      # north, east, yaw, vx, vy, omega, current


def shield(**kw) -> CollisionShield:
    return CollisionShield(VESSEL.model, VESSEL.separation_m, VESSEL.max_forward_n, VESSEL.max_reverse_n,
                           kw.pop("margin_m", 0.05), **kw)


def rammer(distance_m=0.5, speed=0.5) -> EllipseObstacle:
    """An ellipse abeam to port (west; its minor axis toward the vessel), closing on the
    resting vessel from `distance_m`."""
    return EllipseObstacle(1, 0.0, -(distance_m + 0.4), 0.6, 0.4, 0.0, 0.0, speed)


def test_the_rollout_follows_the_plant():
    """Held thrust, 2 s: the rollout's track passes within 8 cm of the simulated plant's (RK4,
    10 ms) end point (its clearance to a 1 mm ellipse placed there). Its 0.1 s Euler steps
    are that coarse at full ahead; the turns come within 3 cm."""
    for pair in [(2.2, 2.2), (2.2, -2.2), (2.2, 1.1), (-2.2, 0.0)]:
        plant = Plant(PlantParams(VESSEL.model, VESSEL.separation_m, 2.2, 2.2), 0.0, 0.0, 0.3)
        plant.state = (0.0, 0.0, 0.3, 0.4, 0.05, 0.2)
        for _ in range(200):
            plant.step(0.01, *pair)
        n, e = plant.state[:2]
        marker = EllipseObstacle(9, n, e, 1e-3, 1e-3)
        s = shield(margin_m=0.0)
        clear = s.clearance((0.0, 0.0, 0.3, 0.4, 0.05, 0.2, 0.0, 0.0), pair, [marker], 2.0)
        assert clear < (0.08 if pair == (2.2, 2.2) else 0.03), (pair, clear)


def test_a_resting_vessel_gets_out_of_the_way():
    """Zero thrust, an ellipse closing abeam at 0.5 m/s from 0.5 m: contact within the check.
    The shield sends an escape, and the plant driven by it stays clear where idling is hit."""
    s = shield()
    ob = rammer()
    assert s.clearance(AT_REST, (0.0, 0.0), [ob], 2.0) < 0.0
    escape = s.guard(AT_REST, (0.0, 0.0), [ob])
    assert escape is not None and s.active and s.engagements == 1
    for pair, hit in [((0.0, 0.0), True), (escape, False)]:
        plant = Plant(PlantParams(VESSEL.model, VESSEL.separation_m, 2.2, 2.2))
        least = math.inf
        for k in range(1, 201):
            plant.step(0.01, *pair)
            least = min(least, signed_distance(ob.at(0.01 * k), *plant.state[:2]))
        assert (least < 0.0) == hit, (pair, least)


def test_it_leaves_the_command_alone_when_nothing_moving_threatens():
    s = shield()
    static_ahead = EllipseObstacle(2, 0.5, 0.0, 0.3, 0.3)          # the planner's business
    assert s.guard(AT_REST, (2.2, 2.2), [static_ahead]) is None
    far = rammer(distance_m=3.0)                                    # 3 m at 0.5 m/s: not in 1 s
    assert s.guard(AT_REST, (0.0, 0.0), [far]) is None
    leaving = rammer()._replace(ve=-0.5)
    assert s.guard(AT_REST, (0.0, 0.0), [leaving]) is None
    assert not s.active and s.engagements == 0


def test_it_lets_go_only_once_the_planners_command_is_clear_by_the_release_margin():
    """Hysteresis: a threat the idle command clears by less than `release_m` is left alone by
    a fresh shield but not by one already engaged; one cleared by more releases it."""
    probe = shield(release_m=0.05)
    marginal = [d / 100.0 for d in range(50, 120)
                if 0.005 < probe.clearance(AT_REST, (0.0, 0.0), [rammer(d / 100.0)], probe.check_s) < 0.045]
    assert marginal
    threat = rammer(marginal[len(marginal) // 2])
    assert shield(release_m=0.05).guard(AT_REST, (0.0, 0.0), [threat]) is None
    engaged = shield(release_m=0.05)
    assert engaged.guard(AT_REST, (0.0, 0.0), [rammer()]) is not None
    assert engaged.guard(AT_REST, (0.0, 0.0), [threat]) is not None and engaged.active
    assert engaged.guard(AT_REST, (0.0, 0.0), [rammer(2.0)]) is None and not engaged.active
    assert engaged.engagements == 1


def test_an_obstacle_set_gives_the_same_answer_as_a_list():
    obstacles = [rammer(), EllipseObstacle(3, 1.0, 1.0, 0.4, 0.2, 0.5), EllipseObstacle(4, 40.0, 0.0, 1.0, 1.0)]
    assert shield().guard(AT_REST, (0.0, 0.0), obstacles) == shield().guard(AT_REST, (0.0, 0.0),
                                                                           ObstacleSet(obstacles))
    subset = ObstacleSet(obstacles)
    assert subset.moving == (obstacles[0],)
    assert subset.static_near(0.0, 0.0, 5.0) == [obstacles[1]]


def test_a_crosser_reaching_a_slow_boat_is_escaped(tmp_path):
    """A campaign scene (seed 1, scene 979, crossing; generated, not stored): the vessel is
    backing away from a spinning crosser's tip while another closes from astern at 0.56 m/s.
    Without the shield it is hit; with it the escape keeps it clear and it is still caught."""
    name, _ = draw_scene(1, 979, "crossing", tmp_path, k=163)
    scenario = load_scenario(tmp_path / name)
    planner = scenario.pilot.planner
    assert planner.shield
    unshielded = dataclasses.replace(scenario, pilot=dataclasses.replace(
        scenario.pilot, planner=dataclasses.replace(planner, shield=False)))
    hit = simulate(unshielded, keep_log=False).metrics
    assert hit["collided"] and hit["shield_fraction"] == 0.0
    clear = simulate(scenario, keep_log=False).metrics
    assert clear["caught"] and not clear["collided"] and clear["clearance_m"] > 0.05
    assert clear["shield_fraction"] > 0.0


def test_lagging_propellers_reach_less_far():
    """With a thruster time constant the rollout starts from the wrench acting now: full
    ahead from rest gets less far in 1 s than with propellers that take the command at once,
    and from full ahead already acting it gets as far."""
    wall = [EllipseObstacle(5, 2.0, 0.0, 0.1, 2.0)]                   # across the bow, 1.9 m off
    prompt = shield().clearance(AT_REST, (2.2, 2.2), wall, 1.0)
    lagging = shield(time_constant_s=0.5)
    assert lagging.clearance(AT_REST, (2.2, 2.2), wall, 1.0, (0.0, 0.0)) > prompt + 0.1
    assert lagging.clearance(AT_REST, (2.2, 2.2), wall, 1.0, (4.4, 0.0)) == pytest.approx(prompt)


def test_the_shield_looks_ahead_at_least_a_quarter_turn():
    """The check and escape horizons are the configured ones (1 s, 2 s) for the paper's
    vessel, which turns a quarter in 0.84 s, and a quarter turn and twice that for a boat
    that turns more slowly; a vessel that cannot turn keeps the configured ones."""
    paper = Vessel()
    rate = max_yaw_rate(paper)
    assert 0.5 * math.pi / rate < 1.0
    assert shield_horizons(paper, 1.0, 2.0) == (1.0, 2.0)
    slow = dataclasses.replace(paper, separation_m=paper.separation_m / 4.0)
    quarter = 0.5 * math.pi / max_yaw_rate(slow)
    assert quarter > 1.0
    assert shield_horizons(slow, 1.0, 2.0) == (quarter, 2.0 * quarter)
    assert shield_horizons(slow, 10.0, 20.0) == (10.0, 20.0)
    still = dataclasses.replace(paper, separation_m=0.0)
    assert shield_horizons(still, 1.0, 2.0) == (1.0, 2.0)
    pilot = Pilot(PilotConfig(vessel=slow))
    assert (pilot.shield.check_s, pilot.shield.escape_s) == (quarter, 2.0 * quarter)


def test_a_slow_turning_workboat_is_warned_in_time(tmp_path, monkeypatch):
    """A campaign scene (seed 2, scene 871, crossing; generated, not stored; the first 25 s,
    where it matters): a 2 m workboat, which needs 1.94 s for a quarter turn, turns among
    three crossers while a fourth, spinning at 15 deg/s, closes at 0.8 m/s. Checked over the
    configured 1 s, the shield takes over when no escape is clear any more (the best predicted
    0.35 m inside) and the hull is hit; over a quarter turn it takes over in time."""
    name, _ = draw_scene(2, 871, "crossing", tmp_path, k=145)
    scenario = load_scenario(tmp_path / name)
    scenario = dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation, duration_s=25.0))
    assert shield_horizons(scenario.pilot.vessel, 1.0, 2.0)[0] > 1.9
    clear = simulate(scenario, keep_log=False).metrics
    assert not clear["collided"] and clear["clearance_m"] > 0.05 and clear["shield_fraction"] > 0.0
    monkeypatch.setattr(pilot_module, "shield_horizons", lambda vessel, check_s, escape_s: (check_s, escape_s))
    hit = simulate(scenario, keep_log=False).metrics
    assert hit["collided"] and hit["collided_with"] == [1]


def _plain_clearance(s: CollisionShield, state, pair, obstacles, horizon_s, acting=(0.0, 0.0)) -> float:
    """The rollout written plainly (each obstacle's orientation and min(a, b) at every step)."""
    p = s.model
    n, e, yaw, vx, vy, w, cn, ce = state
    f_pair, T_pair = pair[0] + pair[1], (pair[0] - pair[1]) * s.separation_m / 2.0
    f, T = acting if s._lag < 1.0 else (f_pair, T_pair)
    dt, least = s.step_s, math.inf
    for k in range(1, int(round(horizon_s / dt)) + 1):
        if s._lag < 1.0:
            f += (f_pair - f) * s._lag
            T += (T_pair - T) * s._lag
        dvx = (f + p.m22 * vy * w - p.d1 * math.copysign(abs(vx) ** p.alpha1, vx)) / p.m11
        dvy = (-p.m11 * vx * w - p.d2 * math.copysign(abs(vy) ** p.alpha2, vy)) / p.m22
        dw = (T - (p.m22 - p.m11) * vx * vy - p.d3 * math.copysign(abs(w) ** p.alpha3, w)) / p.m33
        vx, vy, w = vx + dvx * dt, vy + dvy * dt, w + dw * dt
        yaw += w * dt
        n += (vx * math.cos(yaw) - vy * math.sin(yaw) + cn) * dt
        e += (vx * math.sin(yaw) + vy * math.cos(yaw) + ce) * dt
        t = k * dt
        for ob in obstacles:
            a, b = ob.a + s.margin_m, ob.b + s.margin_m
            x1, x2 = n - (ob.north + ob.vn * t), e - (ob.east + ob.ve * t)
            phi = ob.orientation + ob.turn_rate * t
            u = (math.cos(phi) * x1 + math.sin(phi) * x2) / a
            v = (-math.sin(phi) * x1 + math.cos(phi) * x2) / b
            least = min(least, (math.sqrt(u * u + v * v) - 1.0) * min(a, b))
    return least


def test_the_rollout_is_bit_for_bit_the_plain_one():
    """`clearance` keeps per obstacle what its steps read (the orientation's cos and sin of an
    obstacle that does not turn, -0.0 included): the same floats as the plain rollout."""
    rng = random.Random(7)
    for _ in range(300):
        s = shield(time_constant_s=rng.choice([0.0, 0.2]))
        obstacles = [EllipseObstacle(i, rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(0.2, 2.0),
                                     rng.uniform(0.1, 1.0), rng.choice([0.0, -0.0, rng.uniform(-3, 3)]),
                                     rng.choice([0.0, rng.uniform(-0.5, 0.5)]), rng.choice([0.0, rng.uniform(-0.5, 0.5)]),
                                     rng.choice([0.0, -0.0, rng.uniform(-0.2, 0.2)]))
                     for i in range(rng.randint(1, 4))]
        state = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3), rng.uniform(-0.5, 1.0),
                 rng.uniform(-0.2, 0.2), rng.uniform(-1, 1), 0.0, rng.choice([0.0, 0.05]))
        pair, acting = (rng.uniform(-2.2, 2.2), rng.uniform(-2.2, 2.2)), (rng.uniform(-1, 1), 0.01)
        for horizon in (1.0, 2.0):
            got = s.clearance(state, pair, obstacles, horizon, acting)
            want = _plain_clearance(s, state, pair, obstacles, horizon, acting)
            assert math.copysign(1.0, got) == math.copysign(1.0, want) and got == want
