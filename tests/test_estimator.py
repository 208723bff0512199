"""EKF velocities from noisy poses (Section 3's estimator): better than differencing, unbiased."""

import math

import numpy as np

from usv_companion.simulation.plant import Plant, PlantParams
from usv_companion.core.estimator import EstimatorConfig, StateEstimator
from usv_companion.core.model import PAPER_MODEL, forces_to_wrench
from usv_companion.core.types import Pose


NOISE = (0.003, math.radians(0.15))          # position (m), heading (rad)


def run(truth_model, seconds=30.0, dt=0.01, noise=NOISE, seed=0, current=(0.0, 0.0),
        estimate_current=False):
    rng = np.random.default_rng(seed)
    plant = Plant(PlantParams(truth_model, 0.07, 2.2, 2.2, 0.0, *current), 0.0, 0.0, 0.3)
    est = StateEstimator(PAPER_MODEL, EstimatorConfig(estimate_current=estimate_current))
    errs, raw_errs, prev = [], [], None
    for i in range(int(seconds / dt)):
        t = i * dt
        port = 1.0 + 0.6 * math.sin(0.4 * t)
        stbd = 1.0 + 0.6 * math.cos(0.3 * t)
        n, e, yaw = plant.pose
        meas = Pose(n + noise[0] * rng.standard_normal(), e + noise[0] * rng.standard_normal(),
                    yaw + noise[1] * rng.standard_normal())
        x = est.update(t, meas, *forces_to_wrench(port, stbd, 0.07))
        if t > 3.0:
            errs.append(np.array(x[3:6]) - np.array(plant.state[3:6]))
            if prev is not None:
                gv = math.hypot(meas.north - prev.north, meas.east - prev.east) / dt
                raw_errs.append(gv - math.hypot(*plant.ground_velocity()))
        prev = meas
        plant.step(dt, port, stbd)
    return np.array(errs), np.array(raw_errs), x


def test_velocities_from_noisy_poses_are_accurate_and_beat_differencing():
    errs, raw, _ = run(PAPER_MODEL)
    rms = np.sqrt((errs ** 2).mean(axis=0))
    assert rms[0] < 0.01 and rms[1] < 0.005 and rms[2] < 0.03         # vx, vy m/s; omega rad/s
    assert np.sqrt((raw ** 2).mean()) > 10 * rms[0]                     # raw differencing: ~0.4 m/s


def test_model_error_leaves_a_small_bias():
    """Truth 10-15 % off the model: the bias stays under a tenth of what is being measured."""
    errs, _, _ = run(PAPER_MODEL.scaled(m11=1.1, d1=0.9, d2=1.1, m33=1.15, d3=1.1), seed=1)
    bias = np.abs(errs.mean(axis=0))
    assert bias[0] < 0.02 and bias[1] < 0.005                             # m/s, at ~0.5 m/s
    assert bias[2] < 0.07                                                  # rad/s, at ~0.8 rad/s


def test_current_is_estimated_when_enabled():
    _, _, x = run(PAPER_MODEL, seconds=40.0, current=(0.05, -0.03), estimate_current=True, seed=2)
    assert abs(x[6] - 0.05) < 0.015 and abs(x[7] + 0.03) < 0.015
