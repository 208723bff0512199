"""Pilot.step: determinism, input checking, and the mirror symmetry of the NED conventions."""

import dataclasses
import math

import pytest

from helpers import SCENARIOS
from usv_companion.config import load_scenario
from usv_companion.core.pilot import Pilot, PilotConfig
from usv_companion.core.types import EllipseObstacle, Pose, TargetState
from usv_companion.scenario import TargetMotion
from usv_companion.simulation.offline import simulate

OBS = [EllipseObstacle(1, 5.0, 0.5, 1.0, 0.6, 0.3)]


def drive(pilot, steps=300):
    out = []
    for i in range(steps):
        t = i * 0.01
        out.append(pilot.step(t, Pose(0.002 * i, 0.001 * i, 0.1), TargetState(10.0, 1.0, 0.0, 0.05), OBS))
    return out


def test_same_inputs_give_the_same_outputs():
    a, b = drive(Pilot(PilotConfig())), drive(Pilot(PilotConfig()))
    assert [c for c, _ in a] == [c for c, _ in b]
    assert [s.s2 for _, s in a] == [s.s2 for _, s in b]
    assert all(c.is_finite() for c, _ in a)


def test_bad_inputs_are_refused_not_turned_into_thrust():
    p = Pilot(PilotConfig())
    p.step(0.0, Pose(0.0, 0.0, 0.0), TargetState(5.0, 0.0))
    with pytest.raises(ValueError):
        p.step(0.01, Pose(math.nan, 0.0, 0.0), TargetState(5.0, 0.0))
    with pytest.raises(ValueError):
        p.step(0.02, Pose(0.0, 0.0, 0.0), TargetState(5.0, math.inf))
    with pytest.raises(ValueError):
        p.step(-1.0, Pose(0.0, 0.0, 0.0), TargetState(5.0, 0.0))
    repeat = p.step(0.0, Pose(0.0, 0.0, 0.0), TargetState(5.0, 0.0))    # same time: same answer
    assert repeat[0].is_finite()
    cmd, status = p.step(0.05, Pose(0.0, 0.0, 0.0), None)                # no target: idle
    assert status.mode == "idle" and cmd.port_n == cmd.starboard_n == 0.0


def test_commands_stay_within_the_propeller_limits():
    cfg = PilotConfig()
    for cmd, _ in drive(Pilot(cfg), 500):
        for f, c in ((cmd.port_n, cmd.port_cmd), (cmd.starboard_n, cmd.starboard_cmd)):
            assert -cfg.vessel.max_reverse_n <= f <= cfg.vessel.max_forward_n
            assert -1.0 <= c <= 1.0


def test_a_replaced_configuration_limits_the_next_command():
    """The daemon limits the thrust by replacing `Pilot.config` with a vessel whose propellers
    give less (daemon.control.vessel_limited): the next command keeps to the new limits."""
    from usv_companion.core.vessel import ThrusterCurve
    pilot = Pilot(PilotConfig())
    full = drive(pilot, 100)
    assert max(max(abs(c.port_n), abs(c.starboard_n)) for c, _ in full) > 1.5
    v = pilot.config.vessel
    pilot.config = dataclasses.replace(pilot.config, vessel=dataclasses.replace(v, thrusters=ThrusterCurve.linear(1.0, 1.0)))
    for i in range(100, 200):
        cmd, _ = pilot.step(i * 0.01, Pose(0.002 * i, 0.001 * i, 0.1), TargetState(10.0, 1.0, 0.0, 0.05), OBS)
        assert max(abs(cmd.port_n), abs(cmd.starboard_n)) <= 1.0


def mirror(scenario):
    """Reflect the world across the north-east diagonal: north <-> east. Yaw theta becomes
    pi/2 - theta, so every turn changes hand: port and starboard, cw and ccw swap."""
    obstacles = tuple(EllipseObstacle(o.id, o.east, o.north, o.a, o.b, math.pi / 2 - o.orientation,
                                      o.ve, o.vn, -o.turn_rate) for o in scenario.obstacles)
    t = scenario.target
    target = TargetMotion(t.east, t.north, t.hold_s, t.ve, t.vn,
                          tuple((e, n) for n, e in t.waypoints), t.speed_mps)
    return dataclasses.replace(scenario, start_north=scenario.start_east, start_east=scenario.start_north,
                               start_yaw=math.pi / 2 - scenario.start_yaw, obstacles=obstacles, target=target)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_experiment", "paper_sim_case2"])
def test_the_mirrored_scenario_gives_the_same_numbers(name):
    sc = load_scenario(SCENARIOS / f"{name}.yaml")
    a, b = simulate(sc), simulate(mirror(sc))
    ma, mb = a.metrics, b.metrics
    assert ma["catch_time_s"] == pytest.approx(mb["catch_time_s"], abs=0.05)
    assert len(ma["trajectories"]) == len(mb["trajectories"])
    swap = {"cw": "ccw", "ccw": "cw", None: None}
    for ta, tb in zip(ma["trajectories"], mb["trajectories"]):
        assert ta["t_start_s"] == pytest.approx(tb["t_start_s"], abs=0.05)
        assert ta["obstacle_id"] == tb["obstacle_id"] and swap[ta["direction"]] == tb["direction"]
    for k, v in ma["min_clearance_m"].items():
        assert v == pytest.approx(mb["min_clearance_m"][k], abs=2e-3)
    # port in one world is starboard in the other
    i = len(a.log) // 3
    col = {"port_n": 16, "starboard_n": 17}
    assert a.log[i][col["port_n"]] == pytest.approx(b.log[i][col["starboard_n"]], abs=0.05)
