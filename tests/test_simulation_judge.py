"""The offline simulator's shortcuts give exactly what the plain computation gives: static
obstacles built once (`ObstacleTimeline`), hull-clearance edges skipped against the running
minimum (`hull_clearance(skip_above=...)`)."""

import math

import numpy as np

from usv_companion.campaign.generate import draw_scene
from usv_companion.config import load_scenario
from usv_companion.core.types import EllipseObstacle
from usv_companion.simulation.offline import ObstacleTimeline
from usv_companion.simulation import truth
from usv_companion.simulation.truth import hull_clearance


def test_the_timeline_gives_the_scenarios_obstacles_bit_for_bit(tmp_path):
    """Seed 1 scene 451 (crossing): two static obstacles, three moving, two of them on arcs."""
    name, _ = draw_scene(1, 451, "crossing", tmp_path, k=75)
    scenario = load_scenario(tmp_path / name)
    timeline = ObstacleTimeline(scenario)
    assert 0 < len(timeline.moving) < len(scenario.obstacles)      # both kinds present
    assert any(scenario.course_rates)
    for t in (0.0, 0.01, 1.37, 12.5, 99.99):
        assert timeline.at(t) == scenario.obstacles_at(t)


def test_skipped_edges_never_change_the_running_minimum(monkeypatch):
    searched = []
    search = truth._edge_clearance
    monkeypatch.setattr(truth, "_edge_clearance", lambda *args: searched.append(1) or search(*args))
    rng = np.random.default_rng(12)
    fast_calls = fast_searches = 0
    for _ in range(400):
        a = rng.uniform(0.3, 2.0)
        ob = EllipseObstacle(1, 0.0, 0.0, a, a * rng.uniform(0.3, 1.0), rng.uniform(-math.pi, math.pi))
        n, e = rng.uniform(-3.0, 3.0, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        exact = hull_clearance(ob, n, e, yaw, 0.45, 0.2)
        for running in (exact - 0.3, exact - 1e-9, exact, exact + 1e-9, exact + 0.3, math.inf):
            before = len(searched)
            fast = hull_clearance(ob, n, e, yaw, 0.45, 0.2, skip_above=running)
            fast_calls += 1
            fast_searches += len(searched) - before
            assert min(running, fast) == min(running, exact)
    assert fast_searches < 0.75 * 4 * fast_calls      # edges were skipped: the shortcut was taken
