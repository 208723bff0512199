"""The camera section of a YAML file: tracker settings, calibration reference, source."""

from __future__ import annotations

import math

import pytest

from sitl.camera import CameraSettings, OverheadRenderer, camera_settings_from
from usv_companion.config import ConfigError, Section
from usv_companion.vision import Tracker, load_camera_config

FULL = """
camera:
  source: "http://127.0.0.1:8080/stream.mjpg"
  reconnect_s: 2.0
  calibration: cal/pool.yaml
  search_width_px: 400
  colours:
    red: {h: [172, 6], s: [120, 255], v: [160, 255]}
    blue_led: {h: [100, 115], s: [150, 255], v: [200, 255]}
  vessel: {markers: leds, bow: red, stern: blue_led, baseline_m: 0.30, offset_forward_m: 0.02, heading_offset_deg: 1.5}
  target: {bow: magenta, stern: null}
  obstacles: {colours: [white], margin_m: 0.05, fit: minimal, every_n_frames: 2}
  quality: {min_mean_level: 10, min_sharpness: 0}
  tracks: {gate_m: 0.4, max_age_s: 2.0, min_hits: 2}
"""


@pytest.fixture
def cal_file(tmp_path):
    cam = OverheadRenderer(None, CameraSettings()).camera
    (tmp_path / "cal").mkdir()
    cam.calibration().save(tmp_path / "cal" / "pool.yaml")
    return tmp_path


def test_full_camera_section(cal_file):
    path = cal_file / "mission.yaml"
    path.write_text(FULL)
    cfg = load_camera_config(path, key="camera")
    assert cfg.source.spec == "http://127.0.0.1:8080/stream.mjpg" and cfg.source.reconnect_s == 2.0
    t = cfg.tracker
    assert t.search_width_px == 400
    assert t.colours["red"].h_lo == 172 and "blue_led" in t.colours and "green" in t.colours
    assert t.vessel.stern == "blue_led" and t.vessel.baseline_m == 0.30
    assert t.vessel.heading_offset_rad == pytest.approx(math.radians(1.5))
    assert t.target.stern is None and t.target.bow == "magenta"
    assert t.obstacles.colours == ("white",) and t.obstacles.fit == "minimal" and t.obstacles.every_n_frames == 2
    assert t.quality.min_sharpness == 0 and t.tracks.min_hits == 2 and t.tracks.gate_m == 0.4
    assert cfg.calibration is not None
    tracker = Tracker.from_yaml(path, key="camera")
    assert tracker.config == t


def test_defaults_with_inline_calibration(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("calibration:\n  homography: [[0, -0.01, 3], [0.01, 0, 0], [0, 0, 1]]\n")
    cfg = load_camera_config(path)
    assert cfg.tracker.vessel.bow == "red" and cfg.source.spec is None
    assert cfg.calibration.to_metres([[0.0, 0.0]])[0] == pytest.approx([3.0, 0.0])


BAD = {
    "unknown key": ("vessel: {bow: red, stren: green}\n", "vessel.stren", "unknown key"),
    "unknown colour": ("vessel: {bow: purple}\n", "vessel.bow", "colour name"),
    "bad hsv": ("colours: {red: {h: [170, 200]}}\n", "colours.red.h", "0 to 179"),
    "s range reversed": ("colours: {red: {h: [0, 10], s: [200, 100]}}\n", "colours.red", "low <= high"),
    "bad markers": ("vessel: {markers: qr}\n", "vessel.markers", "one of"),
    "bad fit": ("obstacles: {fit: fitEllipse}\n", "obstacles.fit", "one of"),
    "bad every": ("obstacles: {every_n_frames: 0}\n", "obstacles.every_n_frames", ">= 1"),
    "bad dictionary": ("vessel: {markers: aruco, aruco_dictionary: DICT_9X9}\n", "vessel.aruco_dictionary", "unknown ArUco"),
    "negative": ("tracks: {gate_m: -1}\n", "tracks.gate_m", ">= 0"),
    "bad source": ("source: [1, 2]\n", "source", "device index"),
    "missing calibration file": ("calibration: nope.yaml\n", "", "cannot be read"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_camera_sections(tmp_path, name):
    text, key, words = BAD[name]
    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_camera_config(path)
    assert err.value.key == key and words in err.value.expected


def test_tracker_needs_a_calibration(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("camera: {vessel: {bow: red}}\n")
    with pytest.raises(ConfigError, match="camera.calibration: is required"):
        Tracker.from_yaml(path, key="camera")


def test_sitl_camera_settings_from_yaml():
    s = camera_settings_from(Section({"width_px": 1280, "height_px": 720, "noise_sigma": 3, "tilt_deg": 5,
                                      "dist_coeffs": [-0.2, 0.05, 0, 0, 0], "obstacle_shape": "ellipse",
                                      "aruco_id": 3, "calibration_leds": [{"north_m": 0, "east_m": 0}]}, "m.yaml", "sitl.camera"))
    assert (s.width_px, s.height_px, s.noise_sigma, s.aruco_id) == (1280, 720, 3.0, 3)
    assert s.tilt_rad == pytest.approx(math.radians(5)) and s.calibration_leds == ((0.0, 0.0),)
    with pytest.raises(ConfigError) as err:
        camera_settings_from(Section({"obstacle_colours": ["pink"]}, "m.yaml", "sitl.camera"))
    assert err.value.key == "sitl.camera.obstacle_colours"
    with pytest.raises(ConfigError, match="unknown key"):
        camera_settings_from(Section({"fps": 10}, "m.yaml", "sitl.camera"))


LED_CAL = """
camera:
  calibration:
    leds:
      colour: cyan
      points:
        - {north_m: 0.0, east_m: 0.0}
        - {north_m: 0.0, east_m: 1.22}
        - {north_m: 0.0, east_m: 4.88}
        - {north_m: 3.05, east_m: 4.88}
        - {north_m: 3.05, east_m: 2.44}
        - {north_m: 3.05, east_m: 0.0}
"""


def test_self_calibration_from_the_pool_leds(tmp_path):
    """`calibration: {leds: ...}`: the tracker calibrates on the first frame showing the LEDs."""
    from vision_support import renderer
    from usv_companion.core.types import Pose
    path = tmp_path / "m.yaml"
    path.write_text(LED_CAL)
    tracker = Tracker.from_yaml(path, key="camera")
    assert tracker.calibration is None
    pose = Pose(1.6, 3.3, 0.7)
    no_leds = renderer(calibration_leds=()).render(6.0, pose, frame_index=0)
    obs = tracker.process(no_leds, 6.0)
    assert obs.pose is None and "uncalibrated" in obs.flags
    obs = tracker.process(renderer().render(6.06, pose, frame_index=1), 6.06)
    assert tracker.calibration is not None and tracker.calibration.residual_m < 0.002
    assert math.hypot(obs.pose.north - pose.north, obs.pose.east - pose.east) < 0.01


def test_bad_led_calibration_section(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text("calibration: {leds: {colour: cyan, points: [{north_m: 0, east_m: 0}]}}\n")
    with pytest.raises(ConfigError, match="at least 4 LED positions"):
        load_camera_config(path)
    path.write_text("calibration: {leds: {colour: teal, points: []}}\n")
    with pytest.raises(ConfigError, match="unknown colour 'teal'"):
        load_camera_config(path)
