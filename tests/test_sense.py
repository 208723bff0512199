"""Rule 15: the way round a moving obstacle is rolled out, and taken the other way where the
shorter way runs into another obstacle (usv_companion/core/sense.py)."""

from __future__ import annotations

import dataclasses

from usv_companion.campaign.generate import draw_scene
from usv_companion.config import load_scenario
from usv_companion.core.prediction import blocking_entry, rotation_sense
from usv_companion.core.sense import clearer_sense, others_in_reach, way_round_clearance
from usv_companion.core.types import EllipseObstacle, TargetState
from usv_companion.simulation.offline import simulate

TARGET = TargetState(0.0, -12.0)                       # due west of the vessel at the origin
# a crosser north-west of the vessel heading south across its way, onto a static obstacle
CROSSER = EllipseObstacle(1, 1.5, -4.0, 1.2, 1.0, 0.0, -0.35, 0.0)
IN_ITS_PATH = EllipseObstacle(2, -1.6, -4.2, 0.6, 0.5, 0.0)
RATE = 0.72 / 1.1                                      # about 0.72 m/s over the mean radius
SPEEDS = (0.72, 0.36)


def _shorter_way() -> int:
    hit = blocking_entry(CROSSER, 0.0, 0.0, TARGET.north, TARGET.east, 1.2, 8.0)
    assert hit is not None                             # the crosser blocks the way: it is engaged
    return rotation_sense(CROSSER, 0.0, 0.0, hit[1], hit[2])


def _clearance(sigma: int, others, speed: float) -> float:
    return way_round_clearance(CROSSER, sigma, RATE, 0.8 * RATE, 0.0, 0.0, TARGET, others, 1.2, speed, 8.0)


def test_the_shorter_way_between_a_crosser_and_what_it_heads_for_is_given_up():
    sigma = _shorter_way()
    assert sigma == 1                                  # clockwise: along the crosser's south side
    assert min(_clearance(sigma, [IN_ITS_PATH], s) for s in SPEEDS) < 0.11
    assert min(_clearance(-sigma, [IN_ITS_PATH], s) for s in SPEEDS) > 1.0      # behind it: clear
    assert clearer_sense(CROSSER, sigma, (RATE, RATE), 0.8, 0.0, 0.0, TARGET, [IN_ITS_PATH], 1.2,
                         SPEEDS, 8.0, 0.11) == -sigma


def test_the_shorter_way_is_kept_when_nothing_is_on_it_or_both_ways_are_as_near():
    sigma = _shorter_way()
    assert clearer_sense(CROSSER, sigma, (RATE, RATE), 0.8, 0.0, 0.0, TARGET, [], 1.2, SPEEDS, 8.0,
                         0.11) == sigma
    far = EllipseObstacle(2, -6.0, -4.2, 0.6, 0.5)
    assert clearer_sense(CROSSER, sigma, (RATE, RATE), 0.8, 0.0, 0.0, TARGET, [far], 1.2, SPEEDS, 8.0,
                         0.11) == sigma
    # an obstacle just astern of the vessel: both ways start as near it
    astern = EllipseObstacle(3, 0.0, 0.45, 0.4, 0.4)
    both = [IN_ITS_PATH, astern]
    assert min(_clearance(-sigma, both, s) for s in SPEEDS) < 0.11 + min(_clearance(sigma, both, s) for s in SPEEDS)
    assert clearer_sense(CROSSER, sigma, (RATE, RATE), 0.8, 0.0, 0.0, TARGET, both, 1.2, SPEEDS, 8.0,
                         0.11) == sigma


def test_the_run_stops_once_the_way_to_the_target_is_clear():
    """Released at once (the target is just beyond the start, on the far side from the
    crosser), the run never reaches an obstacle that lies further along the cycle."""
    sigma = _shorter_way()
    behind = TargetState(0.0, 5.0)
    assert _clearance(sigma, [IN_ITS_PATH], 0.72) < 0.11
    assert way_round_clearance(CROSSER, sigma, RATE, 0.8 * RATE, 0.0, 0.0, behind, [IN_ITS_PATH], 1.2,
                               0.72, 8.0) > 1.0


def test_others_in_reach_leave_out_the_members_and_what_is_out_of_reach():
    near = EllipseObstacle(5, 0.0, -3.0, 0.5, 0.5)
    coming = EllipseObstacle(6, 0.0, -40.0, 0.5, 0.5, 0.0, 0.0, 4.0)     # 32 m in 8 s
    away = EllipseObstacle(7, 0.0, -40.0, 0.5, 0.5)
    got = others_in_reach(CROSSER, [CROSSER, near, coming, away], {1}, 0.0, 0.0, 1.2, 8.0)
    assert [o.id for o in got] == [5, 6]


def test_campaign_scene_511_goes_behind_the_crosser_and_is_not_hit(tmp_path):
    """A campaign scene (seed 1, scene 511, crossing; generated, not stored): the shorter way
    round crosser 2 leads between it and static obstacle 5, over which it is about to pass.
    Without the rule the vessel is squeezed there, spinning, and hit; with it the vessel goes
    round the crosser's other side (behind it) and is caught clear."""
    name, _ = draw_scene(1, 511, "crossing", tmp_path, k=85)
    scenario = load_scenario(tmp_path / name)
    assert scenario.pilot.planner.sense_check
    without = dataclasses.replace(scenario, pilot=dataclasses.replace(
        scenario.pilot, planner=dataclasses.replace(scenario.pilot.planner, sense_check=False)))
    hit = simulate(without, keep_log=False).metrics
    assert hit["collided"] and hit["trajectories"][0]["obstacle_id"] == 2
    assert hit["trajectories"][0]["direction"] == "cw"
    clear = simulate(scenario, keep_log=False).metrics
    assert clear["trajectories"][0]["obstacle_id"] == 2 and clear["trajectories"][0]["direction"] == "ccw"
    assert clear["caught"] and not clear["collided"] and clear["clearance_m"] > 0.1
