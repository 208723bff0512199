"""YAML validation: every shipped file loads; mistakes name the file, key and expectation."""

import math
import subprocess
import sys

import pytest

from helpers import ROOT, SCENARIOS, VESSELS
from usv_companion.config import ConfigError, load_scenario, load_vessel


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_scenarios_load(path):
    sc = load_scenario(path)
    assert sc.obstacles and sc.simulation.duration_s > 0


@pytest.mark.parametrize("path", sorted(VESSELS.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_vessels_load(path):
    v = load_vessel(path)
    assert v.model.m22 != v.model.m11 and v.separation_m > 0 and v.max_forward_n > 0
    if path.stem.startswith("paper_usv"):             # Table II
        assert v.model.m11 == 1.956 and v.separation_m == 0.07


def test_degrees_become_radians_and_hull_margin_sets_inflation():
    sc = load_scenario(SCENARIOS / "marina_hull_margin_noise.yaml")
    assert sc.start_yaw == pytest.approx(math.radians(20))
    assert sc.pilot.planner.inflation_m == pytest.approx(0.45 / 2 + 0.10)
    assert sc.pilot.estimator.heading_sigma_rad == pytest.approx(math.radians(0.15))
    assert sc.obstacles[4].turn_rate == pytest.approx(math.radians(1.0))


def write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = f"""
vessel: {VESSELS / 'paper_usv.yaml'}
start: {{north_m: 0, east_m: 0, yaw_deg: 0}}
target: {{north_m: 5, east_m: 0}}
obstacles: [{{id: 1, north_m: 2, east_m: 0, semi_major_m: 1, semi_minor_m: 0.5}}]
"""


@pytest.mark.parametrize("extra,key,words", [
    ("planner: {speed_cap: 1.0}\n", "planner.speed_cap", "unknown key"),
    ("controller: {lambda1: fast}\n", "controller.lambda1", "finite number"),
    ("simulation: {collision_model: sphere}\n", "simulation.collision_model", "one of point, hull"),
    ("simulation: {dt_s: 0.01, control_period_s: 0.015}\n", "simulation.control_period_s", "whole multiple"),
    ("plant: {scale: {m11: -1}}\n", "plant.scale.m11", "> 0"),
])
def test_mistakes_name_file_key_and_expectation(tmp_path, extra, key, words):
    p = write(tmp_path, BASE + extra)
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert exc.value.key == key and words in exc.value.expected and str(p) in str(exc.value)


def test_structural_mistakes(tmp_path):
    with pytest.raises(ConfigError, match="obstacles\\[0\\].semi_minor_m: must not exceed"):
        load_scenario(write(tmp_path, BASE.replace("semi_minor_m: 0.5", "semi_minor_m: 1.5")))
    with pytest.raises(ConfigError, match="start.yaw_deg: give yaw_deg or yaw_rad, not both"):
        load_scenario(write(tmp_path, BASE.replace("yaw_deg: 0", "yaw_deg: 0, yaw_rad: 0")))
    with pytest.raises(ConfigError, match="target: is required"):
        load_scenario(write(tmp_path, BASE.replace("target: {north_m: 5, east_m: 0}", "")))
    with pytest.raises(ConfigError, match="not valid YAML at line"):
        load_scenario(write(tmp_path, BASE + "planner: [unclosed\n"))
    with pytest.raises(ConfigError, match="cannot be read"):
        load_scenario(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="model.m22: is required"):
        load_vessel(write(tmp_path, "model: {m11: 1}\nthrusters: {max_forward_n: 1, max_reverse_n: 1}\n"
                                    "propeller_separation_m: 0.1\n", "v.yaml"))


def test_cli_reports_bad_input_with_exit_code_2_and_no_traceback(tmp_path):
    p = write(tmp_path, BASE + "planner: {speed_cap: 1.0}\n")
    r = subprocess.run([sys.executable, "-m", "usv_companion.cli", "simulate", str(p)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    assert "planner.speed_cap" in r.stderr and str(p) in r.stderr and "Traceback" not in r.stderr


MISSIONS = ROOT / "config" / "missions"


@pytest.mark.parametrize("path", sorted(MISSIONS.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_missions_load(path):
    from usv_companion.daemon.mission import load_mission
    m = load_mission(path)
    assert m.output.profile and m.link.component_id == 191
    if m.inputs.camera is not None:
        from usv_companion.daemon.camera_input import CameraInput
        assert CameraInput(m.inputs.camera, m.source).cfg.source.spec


@pytest.mark.parametrize("extra,key,words", [
    ("output: {profile: warp_drive}\n", "output.profile", "one of"),
    ("inputs: {pose: sonar}\n", "inputs.pose", "one of"),
    ("inputs: {target: system}\n", "inputs.target_system", "is required"),
    ("inputs: {pose: camera}\n", "inputs.camera", "is required"),
    ("safety: {mode: WARP}\n", "safety.mode", "unknown Rover mode"),
    ("safety: {geofence: [[0, 0], [1, 1]]}\n", "safety.geofence", "at least 3"),
    ("autopilot_params: {mot_slewrate: 0}\n", "autopilot_params.mot_slewrate", "upper-case"),
    ("link: {conect: udpin:0.0.0.0:1}\n", "link.conect", "unknown key"),
])
def test_mission_mistakes_name_file_key_and_expectation(tmp_path, extra, key, words):
    from usv_companion.daemon.mission import load_mission
    p = write(tmp_path, f"vessel: {VESSELS / 'paper_usv.yaml'}\n" + extra, "m.yaml")
    with pytest.raises(ConfigError) as exc:
        load_mission(p)
    assert exc.value.key == key and words in exc.value.expected and str(p) in str(exc.value)
