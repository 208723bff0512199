"""Shared scene helpers for the camera tracker tests (no tests here)."""

from __future__ import annotations

import math

import numpy as np

from helpers import SCENARIOS
from sitl.camera import CameraSettings, OverheadRenderer
from usv_companion.config import load_scenario
from usv_companion.core.enclosing import wrap_half_turn
from usv_companion.core.model import wrap_angle
from usv_companion.core.types import Pose

POOL_SCENE = SCENARIOS / "paper_experiment.yaml"


def scenario():
    return load_scenario(POOL_SCENE)


def renderer(**settings) -> OverheadRenderer:
    settings.setdefault("noise_sigma", 4.0)
    settings.setdefault("seed", 11)
    return OverheadRenderer(scenario(), CameraSettings(**settings))


def free_poses(sc, n: int, seed: int, clearance: float = 0.35):
    """`n` seeded (t, Pose) pairs in the pool, clear of the obstacles and of the target."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        t = float(rng.uniform(0.0, 25.0))
        p = Pose(float(rng.uniform(0.3, 2.75)), float(rng.uniform(0.3, 4.6)), float(rng.uniform(-math.pi, math.pi)))
        tgt = sc.target.state(t)
        if all(math.hypot(p.north - o.north, p.east - o.east) > o.a + clearance for o in sc.obstacles) \
                and math.hypot(p.north - tgt.north, p.east - tgt.east) > 0.6:
            out.append((t, p))
    return out


def angle_error(a: float, b: float) -> float:
    return wrap_angle(a - b)


def axis_error(a: float, b: float) -> float:
    """Difference of two ellipse orientations (modulo pi)."""
    return wrap_half_turn(a - b)


def rms(xs) -> float:
    return float(np.sqrt(np.mean(np.square(xs))))
