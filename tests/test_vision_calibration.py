"""Calibration: homography fits, round trips, lens distortion, YAML, clear errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.camera import CameraSettings, OverheadRenderer
from vision_support import renderer
from usv_companion.config import ConfigError
from usv_companion.vision import Calibration, calibrate_from_leds
from usv_companion.vision.colour import DEFAULT_COLOURS

GRID = np.array([(n, e) for n in np.linspace(-0.2, 3.2, 8) for e in np.linspace(-0.2, 5.0, 10)])


def camera(**kw):
    return OverheadRenderer(None, CameraSettings(**kw)).camera


def points_of(cam, ne):
    return cam.pixels(np.asarray(ne, float))


CORNERS = [(0.0, 0.0), (0.0, 4.88), (3.05, 4.88), (3.05, 0.0)]


@pytest.mark.parametrize("kw", [{}, {"tilt_rad": 0.12, "yaw_rad": 0.3}])
def test_homography_from_four_points_round_trip(kw):
    cam = camera(**kw)
    cal = Calibration.fit(points_of(cam, CORNERS), CORNERS)
    assert cal.residual_m < 1e-6
    px = points_of(cam, GRID)
    assert np.abs(cal.to_metres(px) - GRID).max() < 1e-6           # image -> metres
    assert np.abs(cal.to_pixels(cal.to_metres(px)) - px).max() < 1e-6   # and back
    assert cal.metres_per_pixel(px[0]) == pytest.approx(5.7 / 640, rel=0.2)


def test_lens_distortion_round_trip():
    dist = (-0.25, 0.08, 0.001, -0.0005, 0.0)
    cam = camera(dist_coeffs=dist, tilt_rad=0.05)
    pts = [(0, 0), (0, 2.4), (0, 4.88), (1.5, 4.88), (3.05, 4.88), (3.05, 2.4), (3.05, 0), (1.5, 0)]
    cal = Calibration.fit(points_of(cam, pts), pts, cam.K, cam.dist)
    px = points_of(cam, GRID)
    assert np.abs(cal.to_metres(px) - GRID).max() < 1e-4
    assert np.abs(cal.to_pixels(GRID) - px).max() < 1e-3
    # without the lens model the same points do not fit one plane
    with pytest.raises(ConfigError, match="do not fit one plane"):
        Calibration.fit(points_of(cam, pts), pts, max_residual_m=0.003)


def test_yaml_save_and_load(tmp_path):
    cam = camera(dist_coeffs=(-0.1, 0.01, 0, 0, 0))
    pts = CORNERS + [(1.5, 2.4)]
    cal = Calibration.fit(points_of(cam, pts), pts, cam.K, cam.dist, (640, 480), (1.525, 2.44, 3.0))
    path = tmp_path / "cal.yaml"
    cal.save(path)
    back = Calibration.load(path)
    px = points_of(cam, GRID)
    assert np.abs(back.to_metres(px) - cal.to_metres(px)).max() < 1e-9
    assert back.image_size == (640, 480) and back.camera_position == (1.525, 2.44, 3.0)
    assert back.residual_m == pytest.approx(cal.residual_m, abs=1e-12)
    # points only (no homography): recomputed on load
    text = "points:\n" + "".join(f"  - {{u_px: {u}, v_px: {v}, north_m: {n}, east_m: {e}}}\n"
                                 for (u, v), (n, e) in zip(points_of(camera(), CORNERS), CORNERS))
    p2 = tmp_path / "points.yaml"
    p2.write_text(text)
    c2 = Calibration.load(p2)
    assert np.abs(c2.to_metres(points_of(camera(), GRID)) - GRID).max() < 1e-6


BAD = {
    "three points": ("points:\n" + "".join(f"  - {{u_px: {i * 10}, v_px: {i * i}, north_m: {i}, east_m: {i * 2}}}\n"
                                            for i in range(3)), "points", "at least 4 points"),
    "collinear": ("points:\n" + "".join(f"  - {{u_px: {i * 10}, v_px: {i * 5}, north_m: {i}, east_m: {i * 0.5}}}\n"
                                         for i in range(5)), "points", "degenerate"),
    "missing key": ("points:\n  - {u_px: 1, v_px: 2, north_m: 0}\n", "points[0].east_m", "is required"),
    "not a number": ("points:\n  - {u_px: one, v_px: 2, north_m: 0, east_m: 0}\n", "points[0].u_px", "finite number"),
    "unknown key": ("homograph: [[1,0,0],[0,1,0],[0,0,1]]\n", "homograph", "unknown key"),
    "bad matrix": ("homography: [[1,0],[0,1]]\n", "homography", "3x3"),
    "singular": ("homography: [[1,0,0],[2,0,0],[0,0,1]]\n", "homography", "singular"),
    "dist without K": ("homography: [[1,0,0],[0,1,0],[0,0,1]]\ndist_coeffs: [0.1, 0, 0, 0]\n", "dist_coeffs", "camera_matrix"),
    "nothing": ("image_size: [640, 480]\n", "points", "required"),
    "not a mapping": ("- 1\n- 2\n", "", "mapping"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_calibration_files_give_clear_errors(tmp_path, name):
    text, key, words = BAD[name]
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        Calibration.load(path)
    assert err.value.file == str(path)
    assert err.value.key == key
    assert words in err.value.expected


def test_mismatched_point_order_is_caught():
    cam = camera()
    px = points_of(cam, CORNERS + [(1.5, 2.0)])
    with pytest.raises(ConfigError, match="do not fit one plane"):
        Calibration.fit(px[[1, 0, 2, 3, 4]], CORNERS + [(1.5, 2.0)])


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot be read"):
        Calibration.load(tmp_path / "nope.yaml")


def test_calibrate_from_leds_in_a_rendered_frame():
    r = renderer(yaw_rad=math.radians(180.0), tilt_rad=0.04)         # camera mounted the other way round
    assert (r.calibration_pixels() > 3).all()
    img = r.render(0.0, None_pose(), frame_index=0)
    cal = calibrate_from_leds(img, r.settings.calibration_leds, DEFAULT_COLOURS["cyan"])
    true = r.camera.calibration()
    px = true.to_pixels(GRID)
    assert np.abs(cal.to_metres(px) - GRID).max() < 0.003


def test_calibrate_from_leds_rejects_a_symmetric_layout_and_a_wrong_count():
    sym = ((0.0, 0.0), (0.0, 2.44), (0.0, 4.88), (3.05, 4.88), (3.05, 2.44), (3.05, 0.0))
    r = renderer(calibration_leds=sym)
    img = r.render(0.0, None_pose(), frame_index=0)
    with pytest.raises(ConfigError, match="symmetric"):
        calibrate_from_leds(img, sym, DEFAULT_COLOURS["cyan"])
    with pytest.raises(ConfigError, match="found 6 LEDs"):
        calibrate_from_leds(img, sym[:5], DEFAULT_COLOURS["cyan"])


def test_parallax_correction():
    cal = Calibration(np.eye(3), camera_position=(1.5, 2.5, 3.0))
    seen = np.array([[2.5, 2.5], [1.5, 4.5]])
    np.testing.assert_allclose(cal.correct_parallax(seen, 0.3), [[2.4, 2.5], [1.5, 4.3]])
    np.testing.assert_allclose(Calibration(np.eye(3)).correct_parallax(seen, 0.3), seen)


def None_pose():
    from usv_companion.core.types import Pose
    return Pose(1.5, 3.5, 0.0)
