"""Configuration limits (issue 11 "Configuration", issue 14 item 5): every case here was a
traceback, an exit 1, a hang or a silent acceptance before the schema; each must now be a
`FILE: key.path: what was expected` error with exit 2, or a warning naming the key."""

import logging
import os
import subprocess
import sys

import pytest

from helpers import ROOT, SCENARIOS, VESSELS
from usv_companion import cli
from usv_companion.config import ConfigError, load_scenario, load_vessel

MISSIONS = ROOT / "config" / "missions"
VESSEL = VESSELS / "paper_usv.yaml"

BASE = f"""
vessel: {VESSEL}
start: {{north_m: 0, east_m: 0, yaw_deg: 0}}
target: {{north_m: 5, east_m: 0}}
obstacles: [{{id: 1, north_m: 2, east_m: 0, semi_major_m: 1, semi_minor_m: 0.5}}]
"""

MISSION = f"vessel: {VESSEL}\n"


def write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def scenario_text(extra: str) -> str:
    """BASE with `extra`'s top-level sections replacing its own."""
    tops = {line.split(":")[0] for line in extra.splitlines() if line and not line.startswith(" ")}
    base = [line for line in BASE.splitlines() if line.split(":")[0] not in tops]
    return "\n".join(base) + "\n" + extra + "\n"


def scenario_error(tmp_path, extra) -> ConfigError:
    p = write(tmp_path, scenario_text(extra))
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert exc.value.file == str(p)
    return exc.value


def mission_error(tmp_path, extra) -> ConfigError:
    from usv_companion.daemon.mission import load_mission
    p = write(tmp_path, MISSION + extra, "m.yaml")
    with pytest.raises(ConfigError) as exc:
        load_mission(p)
    assert exc.value.file == str(p)
    return exc.value


# --- values that divided by zero, overflowed or were silently wrong ------------------------
@pytest.mark.parametrize("extra,key", [
    ("planner: {transition_s: 0}", "planner.transition_s"),
    ("controller: {boundary1: 0}", "controller.boundary1"),
    ("controller: {boundary2: 0}", "controller.boundary2"),
    ("controller: {b_min: 0}", "controller.b_min"),
    ("estimator: {position_sigma_m: 0}", "estimator.position_sigma_m"),
    ("planner: {reengage_shrink: 5}", "planner.reengage_shrink"),
    ("controller: {guard_enter_deg: 40, guard_exit_deg: 60}", "controller.guard_exit_deg"),
    ("simulation: {seed: -1}", "simulation.seed"),
    ("simulation: {duration_s: 1.0e+308}", "simulation.duration_s"),
    ("simulation: {duration_s: " + "9" * 400 + "}", "simulation.duration_s"),
    ("simulation: {seed: " + "9" * 400 + "}", "simulation.seed"),
    ("obstacles: [{id: 5000000000, north_m: 2, east_m: 0, semi_major_m: 1, semi_minor_m: 0.5}]",
     "obstacles[0].id"),
    ("obstacles: [{id: 1, north_m: 2, east_m: 0, semi_major_m: 1, semi_minor_m: 0.5},"
     " {id: 1, north_m: 4, east_m: 0, semi_major_m: 1, semi_minor_m: 0.5}]", "obstacles[1].id"),
])
def test_values_that_crashed_or_passed_silently_are_errors(tmp_path, extra, key):
    assert scenario_error(tmp_path, extra).key == key


def test_numbers_in_exponent_form_are_numbers(tmp_path):
    """PyYAML reads 1e-3 as a string; the loader reads it as YAML 1.2 does."""
    sc = load_scenario(write(tmp_path, BASE + "planner: {dwell_s: 5e-1}\n"))
    assert sc.pilot.planner.dwell_s == 0.5


# --- the sitl: section is validated by the offline simulator too --------------------------
@pytest.mark.parametrize("extra,key", [
    ("sitl: {home: {alt_m: 3.0e+6}}", "sitl.home.alt_m"),
    ("sitl: {faults: {packet_loss: 2}}", "sitl.faults.packet_loss"),
    ("sitl: {sensors: {ais: {enabeld: true}}}", "sitl.sensors.ais.enabeld"),
])
def test_load_scenario_validates_the_sitl_section(tmp_path, extra, key):
    assert scenario_error(tmp_path, extra).key == key


def test_simulate_rejects_a_bad_sitl_section_with_exit_2(tmp_path, capsys):
    p = write(tmp_path, BASE + "sitl: {home: {alt_m: 3.0e+6}}\n")
    assert cli.main(["simulate", str(p), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{p}: sitl.home.alt_m:" in err


# --- vessel files --------------------------------------------------------------------------
VESSEL_TEXT = VESSEL.read_text()


@pytest.mark.parametrize("point,key", [
    ("[0.0, .nan]", "thrusters.curve[1][1]"),
    ("[0.0, zero]", "thrusters.curve[1][1]"),
    ("[true, 0.0]", "thrusters.curve[1][0]"),
    ("[0.0]", "thrusters.curve[1]"),
])
def test_thruster_curve_points_are_checked_one_by_one(tmp_path, point, key):
    p = write(tmp_path, VESSEL_TEXT.replace("- [0.0, 0.0]", f"- {point}"), "v.yaml")
    with pytest.raises(ConfigError) as exc:
        load_vessel(p)
    assert exc.value.key == key and exc.value.file == str(p)


# --- missions ------------------------------------------------------------------------------
@pytest.mark.parametrize("extra,key", [
    ("safety: {geofence: [[0, 0], [10, 0], [.nan, 10]]}", "safety.geofence[2][0]"),
    ("safety: {geofence: [[0, 0], [10, 0], [20, 0]]}", "safety.geofence"),
    ("inputs: {obstacles: [chart], chart: [{id: 3, north_m: 1, east_m: 1, semi_major_m: 1, semi_minor_m: 1},"
     " {id: 3, north_m: 9, east_m: 9, semi_major_m: 1, semi_minor_m: 1}]}", "inputs.chart[1].id"),
    ("output: {skid: {steering_channel: 3, throttle_channel: 3}}", "output.skid.throttle_channel"),
    ("output: {passthrough: {pwm_min: 1600, pwm_trim: 1500}}", "output.passthrough.pwm_trim"),
    ("autopilot_params: {MOT_SLEWRATE: 1.0e+39}", "autopilot_params.MOT_SLEWRATE"),
])
def test_mission_values(tmp_path, extra, key):
    assert mission_error(tmp_path, extra).key == key


def test_every_shipped_mission_starts_a_companion():
    """ardupilot_boat.yaml (any mission with origin:) crashed: 'Companion' object has no
    attribute 'records'."""
    from usv_companion.daemon.companion import Companion
    from usv_companion.daemon.mission import load_mission
    m = load_mission(MISSIONS / "ardupilot_boat.yaml")
    assert m.origin is not None
    comp = Companion(m)
    assert any(r.get("event") == "origin" and r.get("source") == "mission" for r in comp.records)


# --- the YAML layer ------------------------------------------------------------------------
def test_duplicate_keys_are_errors(tmp_path):
    e = scenario_error(tmp_path, "planner:\n  dwell_s: 1\n  dwell_s: 2\n")
    assert e.key == "planner.dwell_s" and "duplicate key" in e.expected
    p = write(tmp_path, BASE + "target: {north_m: 5, east_m: 1}\n")     # `target` twice
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert exc.value.key == "target" and "duplicate key" in exc.value.expected


def laughs(levels: int) -> str:
    """A "billion laughs" value: `levels` nested lists of 9 aliases each, 9**levels strings."""
    items = ["&l0 [" + ",".join(['"lol"'] * 9) + "]"]
    for i in range(1, levels):
        items.append(f"&l{i} [" + ",".join([f"*l{i - 1}"] * 9) + "]")
    return "[" + ", ".join(items) + "]"


def test_billion_laughs_is_a_short_error(tmp_path):
    """9**7 strings from 700 bytes: the old loader built a 34 MB error message (9**9: 448 MB)."""
    p = write(tmp_path, BASE + "description: " + laughs(7) + "\n")
    assert p.stat().st_size < 1000
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert exc.value.file == str(p) and len(str(exc.value)) < 300


def test_recursive_alias_is_an_error(tmp_path):
    p = write(tmp_path, BASE + "controller: &c {lambda1: *c}\n")
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert exc.value.file == str(p) and "alias" in exc.value.expected


def test_small_aliases_still_work(tmp_path):
    sc = load_scenario(write(tmp_path, scenario_text(
        "obstacles:\n"
        "  - {id: 1, north_m: 2, east_m: 0, semi_major_m: 1, semi_minor_m: 0.5, velocity: &v {north_mps: 0.01}}\n"
        "  - {id: 2, north_m: 2, east_m: 4, semi_major_m: 1, semi_minor_m: 0.5, velocity: *v}")))
    assert [ob.vn for ob in sc.obstacles] == [0.01, 0.01]


@pytest.mark.parametrize("depth", [100, 1000, 100000])
def test_deep_nesting_is_an_error(tmp_path, depth):
    e = scenario_error(tmp_path, "planner: {dwell_s: " + "[" * depth + "]" * depth + "}\n")
    assert "nest" in e.expected


def test_non_utf8_is_an_error(tmp_path):
    p = tmp_path / "latin1.yaml"
    p.write_bytes((BASE + "description: caf\xe9\n").encode("latin-1"))
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert exc.value.file == str(p) and "UTF-8" in exc.value.expected


def test_oversized_file_is_an_error(tmp_path):
    p = write(tmp_path, BASE + "description: '" + "x" * (2 << 20) + "'\n")
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert "larger than" in exc.value.expected


def test_a_directory_is_an_error(tmp_path):
    with pytest.raises(ConfigError) as exc:
        load_scenario(tmp_path)
    assert exc.value.file == str(tmp_path) and "regular file" in exc.value.expected


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_is_an_error_not_a_hang(tmp_path):
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    r = subprocess.run([sys.executable, "-m", "usv_companion.cli", "simulate", str(fifo)],
                       capture_output=True, text=True, cwd=ROOT, timeout=30)
    assert r.returncode == 2 and f"{fifo}:" in r.stderr and "regular file" in r.stderr


# --- unsafe but valid: warnings that name the key ------------------------------------------
def test_forward_only_vessel_warns_naming_the_key(tmp_path, caplog):
    text = "".join(line for line in VESSEL_TEXT.splitlines(keepends=True) if "[-1.0, -2.2]" not in line)
    p = write(tmp_path, text.replace("max_reverse_n: 2.2", "max_reverse_n: 0"), "v.yaml")
    with caplog.at_level(logging.WARNING, logger="usv_companion.config"):
        v = load_vessel(p)
    assert v.max_reverse_n == 0
    assert any(f"{p}: thrusters.max_reverse_n:" in r.getMessage() for r in caplog.records)


def test_target_inside_an_obstacle_warns_naming_it(tmp_path, caplog):
    p = write(tmp_path, BASE.replace("target: {north_m: 5, east_m: 0}", "target: {north_m: 2.2, east_m: 0}"))
    with caplog.at_level(logging.WARNING, logger="usv_companion.config"):
        load_scenario(p)
    assert any(f"{p}: target:" in r.getMessage() and "obstacle 1" in r.getMessage() for r in caplog.records)


def test_shipped_files_give_no_warning(caplog):
    from usv_companion.daemon.mission import load_mission
    with caplog.at_level(logging.WARNING, logger="usv_companion.config"):
        for p in sorted(SCENARIOS.glob("*.yaml")):
            load_scenario(p)
        for p in sorted(VESSELS.glob("*.yaml")):
            load_vessel(p)
        for p in sorted(MISSIONS.glob("*.yaml")):
            load_mission(p)
    assert [r.getMessage() for r in caplog.records] == []


def test_control_characters_are_a_one_line_error(tmp_path):
    p = tmp_path / "ctl.yaml"
    p.write_bytes(BASE.encode() + b"description: a\x00b\n")
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert "control character #x00 on line" in exc.value.expected and "\n" not in str(exc.value)


def test_check_command_validates_every_kind(tmp_path, capsys):
    shipped = sorted(str(p) for d in (SCENARIOS, VESSELS, MISSIONS) for p in d.glob("*.yaml"))
    assert cli.main(["check", *shipped]) == 0
    assert capsys.readouterr().out.count(": valid ") == len(shipped)
    bad = write(tmp_path, MISSION + "link: {stream_rate_hz: 0.5}\n", "m.yaml")
    assert cli.main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: link.stream_rate_hz: must be at least" in err
    unknown = write(tmp_path, "name: what am I\n", "u.yaml")
    assert cli.main(["check", str(unknown)]) == 2
    assert "give --as" in capsys.readouterr().err
