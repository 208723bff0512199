"""Closed-loop acceptance on the paper's examples (Section 4), with and without pose noise."""

import dataclasses
import json
import math
import subprocess
import sys

import pytest

from helpers import ROOT, SCENARIOS
from usv_companion.config import load_scenario
from usv_companion.simulation.offline import simulate

pytestmark = pytest.mark.slow          # the paper's scenes flown to the end, offline


def run(name, noise_seed=None, paper_mode=False):
    sc = load_scenario(SCENARIOS / f"{name}.yaml")
    if paper_mode:
        pilot = sc.pilot
        sc = dataclasses.replace(sc, pilot=dataclasses.replace(
            pilot, planner=dataclasses.replace(pilot.planner, paper_mode=True)))
    if noise_seed is not None:
        sc = dataclasses.replace(sc, simulation=dataclasses.replace(
            sc.simulation, position_noise_m=0.003, heading_noise_rad=math.radians(0.15), seed=noise_seed))
    return simulate(sc, keep_log=False).metrics


def sequence(m):
    return [(t["kind"], t["obstacle_id"]) for t in m["trajectories"]]


def check_clean(m):
    assert not m["non_finite"] and not m["collided"]
    assert all(v >= 0.0 for v in m["min_clearance_m"].values())


CASE1 = [("limit_cycle", 4), ("limit_cycle", 2), ("limit_cycle", 1), ("target", None)]
CASE2 = [("limit_cycle", 4), ("limit_cycle", 2), ("target", None)]
EXPERIMENT = [("limit_cycle", 1), ("target", None)]


@pytest.mark.parametrize("noise_seed", [None, 1, 2])
def test_case1_four_trajectories_caught_within_90_s(noise_seed):
    m = run("paper_sim_case1", noise_seed)
    assert sequence(m) == CASE1
    assert m["caught"] and m["catch_time_s"] <= 90.0
    check_clean(m)


@pytest.mark.parametrize("noise_seed", [None, 1, 2])
def test_case2_three_trajectories_caught_under_65_s_in_paper_mode(noise_seed):
    m = run("paper_sim_case2", noise_seed, paper_mode=True)
    assert sequence(m) == CASE2
    assert m["caught"] and m["catch_time_s"] < 65.0
    check_clean(m)


@pytest.mark.parametrize("noise_seed", [None, 1, 2])
def test_case2_in_safe_mode_circles_obstacle_1_too(noise_seed):
    """The safe planner's limit cycle around obstacle 2 lies a clearance further out and turns
    faster, so the vessel leaves it where the line of sight to the moving target crosses
    obstacle 1, and circles that too (docs/planner.md, "The paper's scenes"): one trajectory
    more than the paper's, caught in less than half its time."""
    m = run("paper_sim_case2", noise_seed)
    assert sequence(m) == CASE2[:2] + [("limit_cycle", 1), ("target", None)]
    assert m["caught"] and m["catch_time_s"] < 35.0
    check_clean(m)


@pytest.mark.parametrize("name, expected, limit_s", [("paper_sim_case1", CASE1, 90.0),
                                                    ("paper_experiment", EXPERIMENT, 25.0)])
def test_paper_mode_keeps_the_structure_of_cases_1_and_the_experiment(name, expected, limit_s):
    m = run(name, paper_mode=True)
    assert sequence(m) == expected
    assert m["caught"] and m["catch_time_s"] <= limit_s
    check_clean(m)


@pytest.mark.parametrize("noise_seed", [None, 1, 2])
def test_experiment_two_trajectories_caught_within_25_s(noise_seed):
    m = run("paper_experiment", noise_seed)
    assert sequence(m) == EXPERIMENT
    assert m["caught"] and m["catch_time_s"] <= 25.0
    check_clean(m)


def test_marina_with_hull_margin_noise_and_model_error():
    m = run("marina_hull_margin_noise")
    assert m["collision_model"] == "hull" and not m["collided"] and not m["non_finite"]
    assert m["caught"]
    # the hull rectangle reaches 0.25 m from the centre; the planner keeps 0.325 m + the margin
    assert min(m["min_clearance_m"].values()) > 0.25


def test_simulation_is_deterministic():
    a, b = run("paper_experiment", 5), run("paper_experiment", 5)
    for m in (a, b):
        del m["wall_time_s"], m["real_time_factor"]
    assert a == b
    assert run("paper_experiment", 6)["path_length_m"] != a["path_length_m"]    # the seed matters


def test_cli_simulate_writes_metrics_plot_and_log(tmp_path):
    metrics, plot, log = tmp_path / "m.json", tmp_path / "p.png", tmp_path / "l.csv"
    r = subprocess.run([sys.executable, "-m", "usv_companion.cli", "simulate",
                        str(SCENARIOS / "paper_experiment.yaml"), "--metrics", str(metrics),
                        "--plot", str(plot), "--log", str(log)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    m = json.loads(metrics.read_text())
    for key in ("caught", "catch_time_s", "trajectories", "min_clearance_m", "collided", "peak_force_n",
                "saturation_fraction", "path_length_m", "sim_time_s", "wall_time_s"):
        assert key in m
    assert m["trajectories"][0] == {"t_start_s": 0.0, "kind": "limit_cycle", "obstacle_id": 1, "direction": "cw"}
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plot.stat().st_size > 20000
    lines = log.read_text().splitlines()
    assert lines[0].startswith("t,north,east,yaw") and len(lines) > 300
    assert "caught at" in r.stdout
