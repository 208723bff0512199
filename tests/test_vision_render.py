"""The SITL's overhead renderer: geometry, determinism, the realism knobs, frame output."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from sitl.camera import (PALETTE, CameraSettings, FrameWriter, OverheadRenderer, inscribed_rectangle,
                         target_heading)
from vision_support import renderer, scenario
from usv_companion.core.types import EllipseObstacle, Pose
from usv_companion.vision.colour import DEFAULT_COLOURS
from usv_companion.vision.markers import find_blobs

POSE = Pose(1.6, 3.3, 0.7)


def test_same_seed_and_frame_give_the_same_image_and_others_differ():
    a = renderer(seed=5).render(3.0, POSE, frame_index=7)
    b = renderer(seed=5).render(3.0, POSE, frame_index=7)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, renderer(seed=6).render(3.0, POSE, frame_index=7))
    assert not np.array_equal(a, renderer(seed=5).render(3.0, POSE, frame_index=8))
    clean = renderer(noise_sigma=0.0).render(3.0, POSE, frame_index=7)
    assert np.std(a.astype(float) - clean) == pytest.approx(4.0, rel=0.1)


def test_resolution_and_scale():
    r = renderer(width_px=1280, height_px=720)
    img = r.render(0.0, POSE)
    assert img.shape == (720, 1280, 3) and img.dtype == np.uint8
    cal = r.camera.calibration()
    assert cal.metres_per_pixel((640, 360)) == pytest.approx(5.7 / 1280, rel=1e-6)


def test_obstacle_area_matches_its_inscribed_rectangle():
    """The drawn rectangle's area (coverage-weighted) equals the rectangle's true area."""
    ob = EllipseObstacle(1, 1.5, 2.4, 0.6, 0.3, math.radians(35))
    r = OverheadRenderer(None, CameraSettings(obstacle_colours=("white",), tile_m=0.0))
    img = r.render_scene(None, [ob], None)
    empty = r.render_scene(None, [], None)
    white = np.array(PALETTE["white"], float)
    water = np.array(PALETTE["water"], float)
    diff = (img.astype(float) - empty.astype(float)) / (white - water)
    coverage = diff.mean(axis=2).sum()
    mpp = r.camera.calibration().metres_per_pixel((319.5, 239.5))
    corners = inscribed_rectangle(ob)
    area = 2 * ob.a / math.sqrt(2) * 2 * ob.b / math.sqrt(2)
    assert np.allclose(np.linalg.norm(corners[0] - corners[1]), 2 * ob.b / math.sqrt(2))
    assert coverage * mpp * mpp == pytest.approx(area, rel=0.003)


def test_leds_appear_where_the_camera_projects_them():
    r = renderer(noise_sigma=0.0, dist_coeffs=(-0.2, 0.05, 0.0, 0.0, 0.0))
    img = r.render(0.0, POSE)
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    blobs = find_blobs(DEFAULT_COLOURS["cyan"].mask(hsv))
    found = np.array(sorted((b.u, b.v) for b in blobs))
    expect = np.array(sorted(map(tuple, r.calibration_pixels())))
    assert len(found) == 6 and np.abs(found - expect).max() < 0.3
    c, s = math.cos(POSE.yaw), math.sin(POSE.yaw)
    bow = r.camera.pixels(np.array([[POSE.north + 0.17 * c, POSE.east + 0.17 * s]]))[0]
    red = find_blobs(DEFAULT_COLOURS["red"].mask(hsv))
    assert len(red) == 1 and math.hypot(red[0].u - bow[0], red[0].v - bow[1]) < 0.3


def test_lighting_changes_reflective_surfaces_not_leds():
    r = renderer(noise_sigma=0.0, light_swing=0.3, light_period_s=4.0)
    bright = r.render(1.0, POSE)              # sin = 1: gain 1.3
    dim = r.render(3.0, POSE)                 # gain 0.7
    water = r.camera.pixels(np.array([[1.0, 0.8]]))[0].astype(int)
    assert bright[water[1], water[0]].mean() > 1.6 * dim[water[1], water[0]].mean()
    calib = r.calibration_pixels()[0].round().astype(int)
    assert np.array_equal(bright[calib[1], calib[0]], dim[calib[1], calib[0]])


def test_blur_vignetting_and_aruco_tag():
    sharp = renderer(noise_sigma=0.0).render(0.0, POSE)
    blurred = renderer(noise_sigma=0.0, blur_sigma_px=2.0).render(0.0, POSE)

    def lap(im):
        return cv2.Laplacian(cv2.cvtColor(im, cv2.COLOR_BGR2GRAY), cv2.CV_64F).var()

    assert lap(blurred) < 0.5 * lap(sharp)
    vig = renderer(noise_sigma=0.0, vignetting=0.4).render(0.0, POSE)
    assert vig[2, 2].mean() < 0.75 * sharp[2, 2].mean()
    tagged = renderer(noise_sigma=0.0, aruco_id=3).render(0.0, POSE)
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    _, ids, _ = det.detectMarkers(cv2.cvtColor(tagged, cv2.COLOR_BGR2GRAY))
    assert ids is not None and list(ids.ravel()) == [3]


def test_target_heading_while_holding_and_moving():
    sc = scenario()
    assert target_heading(sc.target, 0.0) == pytest.approx(math.radians(73.3))
    assert target_heading(sc.target, 10.0) == pytest.approx(math.radians(73.3))


def test_render_needs_a_scenario_but_render_scene_does_not():
    r = OverheadRenderer(None, CameraSettings())
    with pytest.raises(ValueError):
        r.render(0.0, POSE)
    assert r.render_scene(POSE, []).shape == (480, 640, 3)


def test_frame_writer(tmp_path):
    r = renderer()
    with FrameWriter(tmp_path / "out", ext=".jpg") as w:
        for k in range(3):
            w.write(r.render(0.06 * k, POSE, frame_index=k), 0.06 * k)
    files = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert files == ["frame_000000.jpg", "frame_000001.jpg", "frame_000002.jpg", "timestamps.csv"]
    rows = (tmp_path / "out" / "timestamps.csv").read_text().splitlines()
    assert rows[0] == "file,t_s" and rows[2] == "frame_000001.jpg,0.060000"


def test_sitl_camera_serves_the_fed_state_and_records(tmp_path):
    from sitl.camera import SitlCamera
    from usv_companion.vision import Tracker, TrackerConfig
    sc = scenario()
    cam = SitlCamera(sc, CameraSettings(noise_sigma=3.0, rate_hz=50.0), record_dir=tmp_path / "rec")
    assert cam.frame() is None
    cam.start()
    try:
        for k in range(5):
            cam.update(0.02 * k, POSE)
        cap = cv2.VideoCapture(cam.url)
        ok, img = cap.read()
        cap.release()
    finally:
        cam.stop()
    assert ok
    obs = Tracker(TrackerConfig(), cam.renderer.camera.calibration()).process(img, 0.08)
    assert math.hypot(obs.pose.north - POSE.north, obs.pose.east - POSE.east) < 0.01
    assert len(list((tmp_path / "rec").glob("frame_*.png"))) == 5
