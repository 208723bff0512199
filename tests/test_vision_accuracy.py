"""Tracker accuracy on rendered 640x480 frames of the paper's pool scene (issue 5 acceptance).

Each case renders the paper_experiment scene at seeded vessel poses and times with seeded
noise, calibrates from the calibration LEDs seen in the image, and compares the tracker's
output with the scene's truth: position RMS <= 1 cm, heading RMS <= 2 deg, target position
RMS <= 1 cm, every obstacle centre within 2 cm and semi-axes within 5 %.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from vision_support import angle_error, axis_error, free_poses, renderer, rms, scenario
from usv_companion.scenario import obstacles_at
from usv_companion.vision import BodyConfig, Tracker, TrackerConfig, calibrate_from_leds
from usv_companion.vision.colour import DEFAULT_COLOURS

CASES = {
    "paper": dict(settings=dict(light_swing=0.15, light_flicker=0.02), tracker={}),
    "distorted_tilted": dict(settings=dict(dist_coeffs=(-0.22, 0.06, 0.001, -0.001, 0.0), tilt_deg=6.0,
                                           yaw_deg=4.0, vignetting=0.15, blur_sigma_px=0.6), tracker={}),
    "aruco": dict(settings=dict(aruco_id=7), tracker=dict(vessel=BodyConfig(markers="aruco", aruco_id=7))),
    "ellipse_shapes": dict(settings=dict(obstacle_shape="ellipse"), tracker={}, t_min=10.0),
    "jpeg": dict(settings=dict(light_swing=0.1), tracker={}, jpeg=85),
}


def _settings(raw: dict) -> dict:
    out = dict(raw)
    for k in ("tilt", "yaw"):
        if f"{k}_deg" in out:
            out[f"{k}_rad"] = math.radians(out.pop(f"{k}_deg"))
    return out


def measure(case: dict, n: int = 24, seed: int = 3):
    import cv2
    sc = scenario()
    r = renderer(**_settings(case["settings"]))
    cam = r.camera
    first = r.render(0.0, sc_start(sc), frame_index=0)
    cal = calibrate_from_leds(first, r.settings.calibration_leds, DEFAULT_COLOURS["cyan"],
                              cam.K if cam.distorted else None, cam.dist if cam.distorted else None)
    cfg = dataclasses.replace(TrackerConfig(), **case["tracker"])
    errs = dict(pos=[], yaw=[], target=[], centre=[], a=[], b=[], orient=[])
    poses = [(t, p) for t, p in free_poses(sc, 4 * n, seed) if t >= case.get("t_min", 0.0)][:n]
    for k, (t, pose) in enumerate(poses):
        img = r.render(t, pose, frame_index=k + 1)
        if case.get("jpeg"):
            ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, case["jpeg"]])
            img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        obs = Tracker(cfg, cal).process(img, t)
        assert obs.pose is not None, f"no pose at frame {k}: {sorted(obs.flags)}"
        errs["pos"].append(math.hypot(obs.pose.north - pose.north, obs.pose.east - pose.east))
        errs["yaw"].append(angle_error(obs.pose.yaw, pose.yaw))
        truth_t = sc.target.state(t)
        assert obs.target is not None, f"no target at frame {k}: {sorted(obs.flags)}"
        errs["target"].append(math.hypot(obs.target.north - truth_t.north, obs.target.east - truth_t.east))
        truth = obstacles_at(sc.obstacles, t)
        assert len(obs.obstacles) == len(truth), f"frame {k}: {len(obs.obstacles)} obstacles"
        for m in obs.obstacles:
            g = min(truth, key=lambda g: math.hypot(g.north - m.north, g.east - m.east))
            errs["centre"].append(math.hypot(g.north - m.north, g.east - m.east))
            errs["a"].append((m.a - g.a) / g.a)
            errs["b"].append((m.b - g.b) / g.b)
            if g.a > 1.05 * g.b:
                errs["orient"].append(axis_error(m.orientation, g.orientation))
    return cal, errs


def sc_start(sc):
    from usv_companion.core.types import Pose
    return Pose(sc.start_north, sc.start_east, sc.start_yaw)


@pytest.mark.parametrize("name", list(CASES))
def test_accuracy_on_rendered_frames(name):
    cal, e = measure(CASES[name])
    pos, yaw, tgt = rms(e["pos"]), math.degrees(rms(e["yaw"])), rms(e["target"])
    print(f"\n[{name}] calibration residual {cal.residual_m * 1000:.2f} mm; position RMS {pos * 1000:.2f} mm "
          f"(max {max(e['pos']) * 1000:.2f}); heading RMS {yaw:.3f} deg (max {math.degrees(max(map(abs, e['yaw']))):.3f}); "
          f"target RMS {tgt * 1000:.2f} mm; obstacle centre max {max(e['centre']) * 1000:.2f} mm; "
          f"semi-major {100 * min(e['a']):+.2f}..{100 * max(e['a']):+.2f} %; "
          f"semi-minor {100 * min(e['b']):+.2f}..{100 * max(e['b']):+.2f} %; "
          f"orientation max {math.degrees(max(map(abs, e['orient']))):.2f} deg")
    assert pos <= 0.01
    assert yaw <= 2.0
    assert tgt <= 0.01
    assert max(e["centre"]) <= 0.02
    assert max(abs(x) for x in e["a"] + e["b"]) <= 0.05
    assert max(abs(x) for x in e["orient"]) <= math.radians(3.0)


def test_true_calibration_matches_led_calibration():
    """Self-calibration from the LEDs agrees with the renderer's exact camera to a millimetre."""
    sc = scenario()
    r = renderer()
    img = r.render(0.0, sc_start(sc), frame_index=0)
    cal = calibrate_from_leds(img, r.settings.calibration_leds, DEFAULT_COLOURS["cyan"])
    true = r.camera.calibration()
    grid = np.array([(n, e) for n in np.linspace(0, 3.05, 7) for e in np.linspace(0, 4.88, 9)])
    px = true.to_pixels(grid)
    err = np.hypot(*(cal.to_metres(px) - grid).T)
    assert err.max() < 0.002
