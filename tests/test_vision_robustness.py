"""Bad input never crashes the tracker: black, saturated, blurred and broken frames and lost
markers give no pose (the daemon's stale-pose failsafe acts), and good frames recover."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from vision_support import renderer, scenario
from usv_companion.core.types import Pose
from usv_companion.vision import Tracker, TrackerConfig

POSE = Pose(1.6, 3.3, 0.7)


@pytest.fixture(scope="module")
def scene():
    r = renderer()
    return r, r.camera.calibration()


def good(r, t=6.0, k=1):
    return r.render(t, POSE, frame_index=k)


def test_black_frame_gives_no_pose(scene):
    r, cal = scene
    obs = Tracker(TrackerConfig(), cal).process(np.zeros((480, 640, 3), np.uint8), 1.0)
    assert obs.pose is None and "dark" in obs.flags and "vessel_lost" in obs.flags


def test_dim_frame_gives_no_pose(scene):
    r, cal = scene
    dim = cv2.convertScaleAbs(good(r), alpha=0.12)
    obs = Tracker(TrackerConfig(), cal).process(dim, 1.0)
    assert obs.pose is None and "dark" in obs.flags


@pytest.mark.parametrize("gain", [None, 4.0])
def test_saturated_frame_gives_no_pose(scene, gain):
    r, cal = scene
    img = np.full((480, 640, 3), 255, np.uint8) if gain is None else cv2.convertScaleAbs(good(r), alpha=gain)
    obs = Tracker(TrackerConfig(), cal).process(img, 1.0)
    assert obs.pose is None and "saturated" in obs.flags


def test_strongly_blurred_frame_is_flagged(scene):
    r, cal = scene
    img = cv2.GaussianBlur(good(r), (0, 0), 7.0)
    obs = Tracker(TrackerConfig(), cal).process(img, 1.0)
    assert obs.pose is None and "blurred" in obs.flags


def test_moderately_blurred_frame_loses_the_leds(scene):
    """Blur below the whole-frame threshold still spreads the LEDs below their colour limits."""
    r, cal = scene
    img = cv2.GaussianBlur(good(r), (0, 0), 3.5)
    obs = Tracker(TrackerConfig(), cal).process(img, 1.0)
    assert obs.pose is None and "vessel_lost" in obs.flags


@pytest.mark.parametrize("frame", [None, "gray", "float", "tiny", "empty", "four_channels", "not_an_array"])
def test_broken_frames_are_invalid_not_errors(scene, frame):
    r, cal = scene
    img = good(r)
    bad = {None: None, "gray": cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), "float": img.astype(np.float32),
           "tiny": img[:8, :8], "empty": np.zeros((0, 0, 3), np.uint8),
           "four_channels": cv2.cvtColor(img, cv2.COLOR_BGR2BGRA), "not_an_array": b"jpeg?"}[frame]
    obs = Tracker(TrackerConfig(), cal).process(bad, 2.0, frame_index=5)
    assert obs.pose is None and "invalid_frame" in obs.flags and obs.frame_index == 5


def _hide_led(r, img, pose, forward):
    """Paint over one of the vessel's LEDs with the hull colour."""
    from sitl.camera import PALETTE
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    off = r.settings.led_offset_m * forward
    u, v = r.camera.pixels(np.array([[pose.north + off * c, pose.east + off * s]]))[0]
    cv2.circle(img, (int(round(u)), int(round(v))), 6, PALETTE["dark_blue"], -1)
    return img


@pytest.mark.parametrize("which", [1, -1])
def test_one_led_hidden_gives_no_pose(scene, which):
    r, cal = scene
    img = _hide_led(r, good(r), POSE, which)
    obs = Tracker(TrackerConfig(), cal).process(img, 6.0)
    assert obs.pose is None and "vessel_lost" in obs.flags
    assert obs.target is not None and len(obs.obstacles) == 3      # the rest of the scene still seen


def test_vessel_out_of_view_gives_no_pose(scene):
    r, cal = scene
    sc = scenario()
    from usv_companion.scenario import obstacles_at
    img = r.render_scene(None, obstacles_at(sc.obstacles, 6.0), sc.target.state(6.0), 1.28, 6.0, 1)
    obs = Tracker(TrackerConfig(), cal).process(img, 6.0)
    assert obs.pose is None and "vessel_lost" in obs.flags


def test_leds_too_far_apart_are_not_a_vessel(scene):
    """A red and a green light 1 m apart do not pass the baseline check."""
    r, cal = scene
    img = good(r)
    from sitl.camera import PALETTE
    img = _hide_led(r, img, POSE, 1)
    c, s = math.cos(POSE.yaw), math.sin(POSE.yaw)
    u, v = r.camera.pixels(np.array([[POSE.north + 1.0 * c, POSE.east + 1.0 * s]]))[0]
    cv2.circle(img, (int(round(u)), int(round(v))), 3, PALETTE["red"], -1)
    obs = Tracker(TrackerConfig(), cal).process(img, 6.0)
    assert obs.pose is None


def test_loss_and_recovery_in_a_sequence(scene):
    """Good, then black and lost-marker frames, then good again: pose present, None, present;
    the static obstacles stay tracked through a short outage (same ids), and expire after a long one."""
    r, cal = scene
    tr = Tracker(TrackerConfig(), cal)
    t, k = 6.0, 0
    seen = []
    for phase, n in (("good", 5), ("black", 5), ("hidden", 5), ("good", 5)):
        for _ in range(n):
            t, k = t + 0.06, k + 1
            img = good(r, t, k)
            if phase == "black":
                img = np.zeros_like(img)
            elif phase == "hidden":
                img = _hide_led(r, img, POSE, 1)
            obs = tr.process(img, t, k)
            seen.append((phase, obs))
    for phase, obs in seen:
        assert (obs.pose is not None) == (phase == "good"), (phase, obs.flags)
    ids = {tuple(o.id for o in obs.obstacles) for _, obs in seen}
    assert ids == {(1, 2, 3)}
    # a long outage: every track expires (max_age_s = 1 s), the frames still come back clean
    black = np.zeros((480, 640, 3), np.uint8)
    for _ in range(30):
        t += 0.06
        obs = tr.process(black, t)
    assert obs.pose is None and obs.obstacles == () and obs.target is None
    obs = tr.process(good(r, t + 0.06, 99), t + 0.06)
    assert obs.pose is not None and len(obs.obstacles) == 3


def test_noise_only_frames_do_not_crash(scene):
    r, cal = scene
    tr = Tracker(TrackerConfig(), cal)
    rng = np.random.default_rng(0)
    for k in range(10):
        img = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
        obs = tr.process(img, 0.06 * k, k)
        assert obs.frame_index == k
