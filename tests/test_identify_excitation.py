"""The excitation program: open-loop manoeuvres with the Pilot's call shape, all stop at the
fence margin, outside the fence and after a failsafe; and its YAML section."""

import math

import numpy as np
import pytest

from identify_support import vessel
from usv_companion.config import ConfigError, Section
from usv_companion.core.types import Pose
from usv_companion.identify.excitation import (ExcitationConfig, ExcitationProgram, Manoeuvre,
                                               distance_to_edges, free_run)
from usv_companion.identify.flight import Conditions, fly_plan
from usv_companion.identify.flightlog import phase_of
from usv_companion.identify.mission_file import excitation_from, excitation_yaml

BIG = ((-50.0, -50.0), (50.0, -50.0), (50.0, 50.0), (-50.0, 50.0))


def phases(log):
    return np.array([phase_of(lb) for lb in log.label])


def test_a_run_holds_both_propellers_at_the_command_then_coasts_to_rest():
    v = vessel("paper_usv")
    cfg = ExcitationConfig((Manoeuvre("run", 0.6, duration_s=3.0, heading_rad=0.0),), start=(0.0, 0.0))
    log, truth, program = fly_plan(cfg, v, BIG, Conditions())
    ph = phases(log)
    ex = ph == "execute"
    assert ex.sum() == pytest.approx(300, abs=2)                      # 3 s at 100 Hz
    assert np.all(log.port_n[ex] == v.thrusters.force(0.6))
    assert np.all(log.starboard_n[ex] == v.thrusters.force(0.6))
    coast = ph == "coast"
    assert coast.sum() > 100 and np.all(log.port_n[coast] == 0.0) and np.all(log.starboard_n[coast] == 0.0)
    assert program.stopped == "complete"
    assert abs(truth["state"][-1, 3]) < 0.1                           # it came (nearly) to rest


def test_a_run_toward_the_fence_is_cut_short_at_the_margin():
    v = vessel("paper_usv")
    fence = ((-6.0, -6.0), (6.0, -6.0), (6.0, 6.0), (-6.0, 6.0))
    cfg = ExcitationConfig((Manoeuvre("run", 1.0, duration_s=30.0, heading_rad=0.0),), start=(0.0, 0.0),
                           fence_margin_m=3.0)
    log, truth, program = fly_plan(cfg, v, fence, Conditions())
    assert any(what == "cut short at the fence margin" for _, _, _, what in program.events)
    ph = phases(log)
    last_thrust = np.flatnonzero((ph == "execute") & (log.port_n > 0))[-1]
    assert distance_to_edges(fence, log.north[last_thrust], log.east[last_thrust]) >= 3.0 - 0.05
    assert np.all(np.abs(truth["state"][:, 0]) < 6.0)                # never left the fence


def test_outside_the_fence_all_stop_for_good():
    v = vessel("paper_usv")
    cfg = ExcitationConfig((Manoeuvre("run", 1.0, duration_s=30.0, heading_rad=0.0),), start=(0.0, 0.0))
    program = ExcitationProgram(cfg, v, BIG)
    assert program.step(0.0, Pose(0.0, 0.0, 0.0))[0].port_n == 0.0
    cmd, _ = program.step(0.1, Pose(60.0, 0.0, 0.0))
    assert (cmd.port_n, cmd.starboard_n) == (0.0, 0.0)
    assert program.stopped == "outside the geofence"
    cmd, st = program.step(0.2, Pose(0.0, 0.0, 0.0))                 # back inside: still stopped
    assert (cmd.port_n, cmd.starboard_n) == (0.0, 0.0) and st.mode == "identify:stopped"


def _executing(on_failsafe):
    v = vessel("paper_usv")
    cfg = ExcitationConfig((Manoeuvre("run", 0.5, duration_s=20.0, heading_rad=0.0),
                            Manoeuvre("run", 0.5, duration_s=20.0, heading_rad=0.0)),
                           start=(0.0, 0.0), on_failsafe=on_failsafe, max_settle_s=0.5)
    program = ExcitationProgram(cfg, v, BIG)
    t = 0.0
    while program.p.phase != "execute":
        program.step(t, Pose(0.0, 0.0, 0.0))
        t += 0.05
    cmd, _ = program.step(t, Pose(0.0, 0.0, 0.0))
    assert cmd.port_n > 0.0
    return program, t


def test_after_a_failsafe_the_program_stays_stopped():
    program, t = _executing("stop")
    program.resume()                                       # what the daemon calls after a gap
    for k in range(1, 200):
        cmd, st = program.step(t + 1.0 + 0.05 * k, Pose(0.0, 0.0, 0.0))
        assert (cmd.port_n, cmd.starboard_n) == (0.0, 0.0)
    assert program.stopped == "failsafe"


def test_on_failsafe_next_abandons_only_the_current_manoeuvre():
    program, t = _executing("next")
    program.resume()
    program.step(t + 1.0, Pose(0.0, 0.0, 0.0))
    assert program.stopped is None and program.p.index == 1


def test_zigzag_flips_the_differential_at_the_heading_excursion():
    v = vessel("paper_usv")
    m = Manoeuvre("zigzag", 0.3, differential=1.0, lead_in_s=1.5, duration_s=40.0, switches=4,
                  heading_rad=0.0)
    log, _, program = fly_plan(ExcitationConfig((m,), start=(0.0, 0.0)), v, BIG, Conditions())
    ex = phases(log) == "execute"
    diff = (log.port_n - log.starboard_n)[ex]
    yaw = np.degrees(np.unwrap(log.yaw))[ex]
    base = yaw[0]
    turning = np.flatnonzero(diff != 0.0)
    flips = [i for i in turning[1:] if np.sign(diff[i]) != np.sign(diff[i - 1]) and diff[i - 1] != 0.0]
    assert len(flips) == 4
    for i in flips:                                       # each flip at +-10 degrees, alternating
        assert abs(abs(yaw[i] - base) - 10.0) < 2.0
    assert np.sign(yaw[flips[0]] - base) == -np.sign(yaw[flips[1]] - base)
    assert not any("overshoot" in what for *_, what in program.events)


def test_a_zigzag_that_does_not_check_the_yaw_is_abandoned():
    v = vessel("paper_usv")
    m = Manoeuvre("zigzag", 0.6, differential=0.3, lead_in_s=1.5, duration_s=40.0, heading_rad=0.0)
    log, _, program = fly_plan(ExcitationConfig((m,), start=(0.0, 0.0)), v, BIG, Conditions())
    assert any("overshoot" in what for *_, what in program.events)
    ex = phases(log) == "execute"
    yaw = np.degrees(np.unwrap(log.yaw))[ex]
    assert np.max(np.abs(yaw - yaw[0])) < 50.0


def test_a_forward_only_vessel_never_gets_a_reverse_command():
    import dataclasses
    from usv_companion.core.vessel import ThrusterCurve
    v = vessel("paper_usv")
    fwd = dataclasses.replace(v, thrusters=ThrusterCurve(((0.0, 0.0), (1.0, 2.2))))
    cfg = ExcitationConfig((Manoeuvre("turn", 0.3, 0.3, "port", 5.0), Manoeuvre("run", 0.5, duration_s=3.0,
                                                                                 heading_rad=math.pi)),
                           start=(0.0, 0.0))
    log, _, program = fly_plan(cfg, fwd, BIG, Conditions())
    assert program.stopped == "complete"
    assert log.port_n.min() >= 0.0 and log.starboard_n.min() >= 0.0


def test_step_refuses_non_finite_input_and_time_going_back():
    v = vessel("paper_usv")
    program = ExcitationProgram(ExcitationConfig((Manoeuvre("run", 0.5),)), v, BIG)
    first = program.step(1.0, Pose(0.0, 0.0, 0.0))
    assert program.step(1.0, Pose(0.0, 0.0, 0.0)) is first
    with pytest.raises(ValueError):
        program.step(0.5, Pose(0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        program.step(2.0, Pose(math.nan, 0.0, 0.0))


def test_the_program_needs_a_fence_and_a_start_inside_it():
    v = vessel("paper_usv")
    with pytest.raises(ValueError):
        ExcitationProgram(ExcitationConfig((Manoeuvre("run", 0.5),)), v, ())
    with pytest.raises(ValueError):
        ExcitationProgram(ExcitationConfig((Manoeuvre("run", 0.5),), start=(100.0, 0.0)), v, BIG)


def test_modes_name_index_manoeuvre_and_phase():
    v = vessel("paper_usv")
    cfg = ExcitationConfig((Manoeuvre("turn", 0.3, 0.15, "port", 2.0),), start=(0.0, 0.0))
    log, _, _ = fly_plan(cfg, v, BIG, Conditions())
    assert {lb for lb in log.label} >= {"0:turn_port+30:settle", "0:turn_port+30:execute", "0:turn_port+30:coast"}


def test_free_run_measures_the_distance_to_the_fence():
    assert free_run(BIG, 0.0, 0.0, 0.0) == pytest.approx(50.0)
    assert free_run(BIG, 0.0, 0.0, math.pi / 4) == pytest.approx(50.0 * math.sqrt(2))
    assert free_run(BIG, 60.0, 0.0, 0.0) == 0.0


def test_the_yaml_section_round_trips_and_checks_its_keys():
    ms = (Manoeuvre("run", 0.6, duration_s=4.4, heading_rad=math.radians(45.0)),
          Manoeuvre("turn", 0.3, 0.15, "starboard", 10.7),
          Manoeuvre("zigzag", 0.3, 1.0, "starboard", 13.3, 1.7, math.radians(10.0), 6, math.radians(45.0)),
          Manoeuvre("pivot", 0.0, 0.5, "port", 6.6))
    cfg = ExcitationConfig(ms, start=(1.0, -2.0), fence_margin_m=3.1, on_failsafe="next")
    import yaml
    text = "\n".join(excitation_yaml(cfg))
    back = excitation_from(Section(yaml.safe_load(text)["excitation"], "m.yaml", "excitation"))
    assert back.start == cfg.start and back.on_failsafe == "next" and back.fence_margin_m == 3.1
    for a, b in zip(back.manoeuvres, ms):
        assert a.kind == b.kind and a.thrust == b.thrust and a.direction == b.direction
        assert a.duration_s == pytest.approx(b.duration_s)
        assert (a.heading_rad is None) == (b.heading_rad is None)
    bad = yaml.safe_load(text)["excitation"]
    bad["manoeuvres"][1]["thrust"] = 1.5
    with pytest.raises(ConfigError, match=r"excitation.manoeuvres\[1\].thrust"):
        excitation_from(Section(bad, "m.yaml", "excitation"))
    bad = yaml.safe_load(text)["excitation"]
    bad["manoeuvres"][0]["spead"] = 1
    with pytest.raises(ConfigError, match=r"manoeuvres\[0\].spead"):
        excitation_from(Section(bad, "m.yaml", "excitation"))
