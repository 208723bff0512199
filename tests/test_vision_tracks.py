"""Track ids across frames, velocity and turn-rate estimates, gating and expiry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vision_support import axis_error, renderer, rms, scenario
from usv_companion.core.types import EllipseObstacle, Pose
from usv_companion.vision import Tracker, TrackerConfig
from usv_companion.vision.tracks import Detection, TrackConfig, TrackSet

pytestmark = pytest.mark.slow          # rendered camera frames over whole runs

DT = 0.06


def vessel_path(t: float) -> Pose:
    """A slow loop in the free water east of obstacle 1."""
    a = 0.25 * t
    return Pose(1.55 + 0.35 * math.sin(a), 3.9 + 0.35 * math.cos(a), a + math.pi)


def test_ids_persist_and_target_velocity_converges_on_the_paper_scene():
    """The target holds, then moves at 0.104 m/s, course 73.3 deg; the vessel circles."""
    sc = scenario()
    r = renderer()
    tr = Tracker(TrackerConfig(), r.camera.calibration())
    target_ids, obstacle_ids, pos_err, tgt_err = set(), set(), [], []
    last = None
    for k in range(int(16.0 / DT)):
        t = k * DT
        pose = vessel_path(t)
        obs = tr.process(r.render(t, pose, frame_index=k), t, k)
        assert obs.pose is not None, obs.flags
        pos_err.append(math.hypot(obs.pose.north - pose.north, obs.pose.east - pose.east))
        truth = sc.target.state(t)
        tgt_err.append(math.hypot(obs.target.north - truth.north, obs.target.east - truth.east))
        target_ids.add(tr.target_tracks.tracks[0].id)
        obstacle_ids.add(tuple(o.id for o in obs.obstacles))
        last = obs, truth
    obs, truth = last
    assert len(target_ids) == 1
    assert obstacle_ids == {(1, 2, 3)}
    assert rms(pos_err) < 0.01 and rms(tgt_err) < 0.01
    verr = math.hypot(obs.target.vn - truth.vn, obs.target.ve - truth.ve)
    print(f"\ntarget velocity after 11 s of motion: ({obs.target.vn:.4f}, {obs.target.ve:.4f}) m/s, "
          f"truth ({truth.vn:.4f}, {truth.ve:.4f}), error {verr * 1000:.1f} mm/s; "
          f"filtered target position RMS {rms(tgt_err) * 1000:.2f} mm")
    assert verr < 0.01
    for o in obs.obstacles:                      # static obstacles: velocities near zero
        assert math.hypot(o.vn, o.ve) < 0.01 and abs(o.turn_rate) < 0.02


def test_moving_turning_obstacle_velocity_and_turn_rate():
    r = renderer()
    tr = Tracker(TrackerConfig(), r.camera.calibration())
    moving = EllipseObstacle(7, 1.8, 3.2, 0.45, 0.2, math.radians(20.0), vn=0.05, ve=-0.08, turn_rate=0.15)
    vessel = Pose(0.6, 4.3, 1.0)
    errs = []
    for k in range(int(10.0 / DT)):
        t = k * DT
        ob = moving.at(t)
        img = r.render_scene(vessel, [ob], None, 0.0, t, k)
        obs = tr.process(img, t, k)
        assert len(obs.obstacles) == 1 and obs.obstacles[0].id == 1
        m = obs.obstacles[0]
        errs.append(math.hypot(m.north - ob.north, m.east - ob.east))
    print(f"\nmoving obstacle: v = ({m.vn:.4f}, {m.ve:.4f}) m/s (truth 0.05, -0.08), "
          f"turn rate {m.turn_rate:.4f} rad/s (truth 0.15), centre RMS {rms(errs) * 1000:.2f} mm")
    assert abs(m.vn - 0.05) < 0.01 and abs(m.ve + 0.08) < 0.01
    assert abs(m.turn_rate - 0.15) < 0.03
    assert abs(axis_error(m.orientation, ob.orientation)) < math.radians(2.0)
    assert abs(m.a - 0.45) / 0.45 < 0.05 and abs(m.b - 0.2) / 0.2 < 0.05


def test_gating_spawns_new_tracks_and_expiry_drops_old_ones():
    ts = TrackSet(TrackConfig(gate_m=0.2, max_age_s=0.5))
    a = ts.update(0.0, [Detection(0.0, 0.0), Detection(2.0, 2.0)])
    assert [t.id for t in a] == [1, 2]
    b = ts.update(0.1, [Detection(2.01, 2.0), Detection(0.01, 0.0)])        # order swapped
    assert [t.id for t in b] == [2, 1]
    c = ts.update(0.2, [Detection(0.5, 0.0)])                               # outside the gate
    assert [t.id for t in c] == [3]
    ts.update(0.65, [Detection(0.5, 0.01)])
    assert sorted(t.id for t in ts.tracks) == [3]                           # 1 and 2 unseen > 0.5 s


def test_min_hits_delays_reporting():
    ts = TrackSet(TrackConfig(min_hits=3))
    for k in range(3):
        ts.update(0.1 * k, [Detection(1.0, 1.0)])
        assert len(ts.confirmed(0.1 * k)) == (1 if k == 2 else 0)


def test_constant_velocity_filter_converges_with_noise():
    rng = np.random.default_rng(4)
    ts = TrackSet(TrackConfig())
    for k in range(200):
        t = k * DT
        ts.update(t, [Detection(0.3 * t + rng.normal(0, 0.003), -0.2 * t + rng.normal(0, 0.003))])
    vn, ve = ts.tracks[0].velocity
    assert abs(vn - 0.3) < 0.01 and abs(ve + 0.2) < 0.01


def test_orientation_wraps_modulo_pi():
    """An ellipse turning through +90 deg keeps one track and a steady turn rate."""
    ts = TrackSet(TrackConfig())
    for k in range(100):
        t = k * DT
        o = math.remainder(math.radians(60) + 0.3 * t, math.pi)
        ts.update(t, [Detection(1.0, 1.0, 0.5, 0.2, o)])
    tr = ts.tracks[0]
    assert len(ts.tracks) == 1 and abs(tr.turn_rate - 0.3) < 0.02
