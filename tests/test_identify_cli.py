"""`usv-companion identify plan|fit|check` as a user runs them."""

import re

import numpy as np
import pytest
import yaml

from helpers import SCENARIOS, VESSELS
from identify_support import COEFFICIENTS, daemon_logs, guessed, small_flight, standard_flight, vessel
from usv_companion.cli import main
from usv_companion.config import Section, load_scenario, load_vessel
from usv_companion.daemon.mission import load_mission
from usv_companion.identify.check import compare
from usv_companion.identify.flight import default_conditions, straight_run
from usv_companion.identify.mission_file import excitation_from

pytestmark = pytest.mark.slow          # plans, simulated flights and fits


def _write_vessel(path, v, source=VESSELS / "paper_usv.yaml"):
    """A vessel file like `source` with `v`'s model (the user's guess)."""
    doc = yaml.safe_load(source.read_text())
    doc["model"] = {n: float(getattr(v.model, n)) for n in COEFFICIENTS}
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("sitl", [False, True])
def test_plan_writes_a_mission_with_the_manoeuvres_inside_its_fence(tmp_path, capsys, sitl):
    guess = _write_vessel(tmp_path / "guess.yaml", guessed(vessel("paper_usv")))
    out = tmp_path / "mission.yaml"
    args = ["identify", "plan", "--vessel", str(guess), "--out", str(out),
            "--fence=-12,-15 12,-15 12,15 -12,15"]
    if sitl:
        args += ["--sitl", "--sitl-scenario", str(tmp_path / "world.yaml"), "--no-preview"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert bool(re.search(r"predicted with \S+ model: [\d.]+ min, closest to the fence [\d.]+ m", printed)) != sitl
    doc = yaml.safe_load(out.read_text())
    assert doc["safety"]["geofence"] == [[-12.0, -15.0], [12.0, -15.0], [12.0, 15.0], [-12.0, 15.0]]
    assert doc["logs"]["step_every"] == 1
    cfg = excitation_from(Section(doc["excitation"], str(out), "excitation"))
    mission = load_mission(out)                            # the daemon takes it as it is
    assert mission.excitation == cfg and mission.safety.geofence == tuple(map(tuple, doc["safety"]["geofence"]))
    kinds = [m.kind for m in cfg.manoeuvres]
    assert kinds.count("run") == 7 and kinds.count("turn") == 4 and kinds.count("pivot") == 2
    assert load_vessel((out.parent / doc["vessel"]).resolve()).name == "paper_usv"
    if sitl:
        assert doc["output"]["profile"] == "sitl_exact" and doc["safety"]["arm"] is True
        world = load_scenario(tmp_path / "world.yaml")
        assert world.simulation.position_noise_m == 0.003 and world.truth.current_n == 0.03
    else:
        assert doc["output"]["profile"] == "ardupilot_skid" and doc["safety"]["arm"] is False
        assert doc["autopilot_params"] == {"MOT_SLEWRATE": 0}


def test_plan_refuses_a_fence_too_small_for_the_vessel(tmp_path, capsys):
    code = main(["identify", "plan", "--vessel", str(VESSELS / "workboat_2m5.yaml"), "--out",
                 str(tmp_path / "m.yaml"), "--fence=-3,-3 3,-3 3,3 -3,3"])
    assert code == 2 and "fence is too small" in capsys.readouterr().err


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """The paper vessel's standard flight as daemon logs, fitted by the CLI from a guess."""
    tmp = tmp_path_factory.mktemp("fit")
    v, plan, log, truth, program = standard_flight("paper_usv", 0.02)
    tl, js = daemon_logs(log, tmp / "identify_paper")
    guess = _write_vessel(tmp / "guess.yaml", guessed(v))
    args = ["identify", "fit", str(tl), str(js), "--vessel", str(guess), "--out", str(tmp / "fitted.yaml"),
            "--report", str(tmp / "report.md"), "--thrust-curve", "measured",
            "--compare", str(VESSELS / "paper_usv.yaml")]
    return tmp, main(args)


def test_fit_writes_a_valid_vessel_file_within_the_acceptance(fitted):
    tmp, code = fitted
    assert code == 0
    v = load_vessel(tmp / "fitted.yaml")
    truth = vessel("paper_usv")
    for n in COEFFICIENTS:
        tv, ev = getattr(truth.model, n), getattr(v.model, n)
        assert (abs(ev - tv) < 0.1) if n.startswith("alpha") else (abs(ev - tv) / tv < 0.1), n
    assert v.thruster_time_constant_s == pytest.approx(0.1, rel=0.2)
    assert v.separation_m == truth.separation_m and v.thrusters == truth.thrusters
    text = (tmp / "fitted.yaml").read_text()
    assert "m33:" in text and "identified" in text and "Force scale" in text


def test_fit_report_has_intervals_residuals_and_the_held_out_plot(fitted):
    tmp, _ = fitted
    report = (tmp / "report.md").read_text()
    for row in ("| m11 [kg] |", "| alpha3 [] |", "| surge |", "| sway |", "| yaw |"):
        assert row in report
    assert re.search(r"\| m22 \[kg\] \| [\d.]+ \| [\d.]+ … [\d.]+ \| identified \|", report)
    assert "Held-out manoeuvre" in report and "zigzag" in report
    for png in ("report_heldout.png", "report_flight.png"):
        assert f"({png})" in report
        data = (tmp / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) < 300_000


def test_the_identified_file_flies_case_1_like_the_true_one(fitted):
    tmp, _ = fitted
    res = compare(load_scenario(SCENARIOS / "paper_sim_case1.yaml"), load_vessel(tmp / "fitted.yaml"))
    assert res["true"]["caught"] and res["fitted"]["caught"]
    assert res["fitted"]["sequence"] == res["true"]["sequence"]
    assert abs(res["catch_time_change"]) < 0.05
    assert res["agree"]


def test_check_can_tell_a_bad_file(tmp_path, capsys):
    import dataclasses
    v = vessel("paper_usv")
    bad = dataclasses.replace(v, model=v.model.scaled(m11=3.0, m22=3.0, m33=3.0))
    p = _write_vessel(tmp_path / "bad.yaml", bad)
    code = main(["identify", "check", str(p), "--scenario", str(SCENARIOS / "paper_sim_case1.yaml")])
    assert code == 1 and "DIFFER" in capsys.readouterr().out


def test_a_straight_run_log_warns_through_the_cli(tmp_path, capsys):
    v = vessel("paper_usv")
    log, _ = straight_run(v, 0.6, 8.0, default_conditions(2))
    tl, js = daemon_logs(log, tmp_path / "straight")
    code = main(["identify", "fit", str(tl), str(js), "--vessel", str(VESSELS / "paper_usv.yaml"),
                 "--out", str(tmp_path / "v.yaml"), "--no-plots"])
    err = capsys.readouterr().err
    assert code == 0
    assert "warning: cannot be identified from this log: m22, m33, d2, d3, alpha2, alpha3" in err
    assert "force scale unknown" in err                        # --thrust-curve defaults to nominal
    text = (tmp_path / "v.yaml").read_text()
    assert re.search(r"m33: 0\.043 +# no interval, not identified", text)
    assert load_vessel(tmp_path / "v.yaml").model.m33 == 0.043


def test_hold_out_by_index_and_none(tmp_path):
    v, log, truth, program = small_flight()
    tl, js = daemon_logs(log, tmp_path / "r")
    for hold, expect in (("2", "2:turn_starboard+40"), ("none", None)):
        out = tmp_path / f"v{hold}.yaml"
        assert main(["identify", "fit", str(js), "--vessel", str(VESSELS / "paper_usv.yaml"), "--out", str(out),
                     "--report", str(tmp_path / f"r{hold}.md"), "--hold-out", hold, "--no-plots"]) == 0
        rep = (tmp_path / f"r{hold}.md").read_text()
        if expect:
            assert f"held out for validation: **{expect}" in rep
        else:
            assert "held out" not in rep
    assert np.isfinite(load_vessel(tmp_path / "vnone.yaml").model.m11)
