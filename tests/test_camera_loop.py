"""The paper's experiment closed through images: the SITL renders an overhead camera and
serves it as MJPEG; the daemon's tracker reads the stream (vessel, target and obstacles from
the picture, calibrated from the pool's LEDs), and its commands go back to the SITL over
MAVLink. Judged by the SITL's ground truth. Real time (an IP camera has no lockstep)."""

import dataclasses
import json

import pytest

from helpers import SCENARIOS
from sitl.camera import CameraSettings
from usv_companion.config import load_scenario
from usv_companion.daemon.demo import mission_for, start_sitl, stop_process
from usv_companion.mavlink.transport import free_tcp_port, free_udp_port
from usv_companion.daemon.runner import Runner

pytestmark = pytest.mark.slow          # the SITL and its camera as their own processes


def test_experiment_closes_the_loop_through_the_camera(tmp_path):
    path = SCENARIOS / "paper_experiment.yaml"
    scenario = load_scenario(path)
    udp, http = free_udp_port(), free_tcp_port()
    leds = [{"north_m": n, "east_m": e} for n, e in CameraSettings().calibration_leds]
    camera = {"source": f"http://127.0.0.1:{http}/stream.mjpg", "reconnect_s": 0.2,
              "calibration": {"leds": {"colour": "cyan", "points": leds}}}
    base = mission_for(scenario, f"udpin:127.0.0.1:{udp}", "sitl_exact", str(tmp_path))
    mission = dataclasses.replace(base, inputs=dataclasses.replace(
        base.inputs, pose="camera", target="camera", obstacles=("camera",), camera=camera))
    sitl = start_sitl(path, udp, tmp_path / "truth.json", 1.0, False, 60.0, ("--camera", f"127.0.0.1:{http}"))
    runner = Runner(mission)
    try:
        runner.open()

        def done(c):
            t = c.clock.now or 0.0
            return sitl.poll() is not None or t > 45.0 or (c.caught_t is not None and t > c.caught_t + 2.0)

        runner.run(until=done)
        counters = dict(runner.companion.counters)
        steps = runner.companion.steps
        seen = {o.id for o in runner.camera.obstacles}
    finally:
        runner.close()
        stop_process(sitl)
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert steps > 200, counters                      # ~16 camera poses a second
    assert len(seen) == 3, seen                       # the three obstacles, from the picture
    assert truth["caught"] and not truth["collided"], {k: truth[k] for k in ("caught", "collided", "min_clearance_m")}
    assert truth["catch_time_s"] < 40.0, truth["catch_time_s"]
