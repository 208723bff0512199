"""Benchmark the SITL: plant steps per second headless, and the real-time factor reached
free-running (--speedup inf) with every stream and sensor on, over a real UDP socket.

    PYTHONPATH=. python scripts/bench_sitl.py [SCENARIO.yaml ...] [--seconds S]

Prints figures only; goals are >= 200x headless and >= 50x with streams.
"""

from __future__ import annotations

import argparse
import socket
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

DISTURBED = {
    "disturbances": {"current": {"north_mps": 0.05, "variation_mps": 0.02},
                     "wind": {"force_n": 0.2, "gust_n": 0.1, "yaw_arm_m": 0.02},
                     "waves": {"drift_force_n": 0.05, "variation_n": 0.05}},
    "noise": {"position_m": 0.02, "heading_deg": 1.0},
}


def _scenario(path: Path, disturbed: bool):
    from dataclasses import replace

    from usv_companion.config import load_scenario
    sc = load_scenario(path)
    return replace(sc, sitl={**DISTURBED, **sc.sitl}) if disturbed else sc


def headless(path: Path, sim_seconds: float, disturbed: bool) -> tuple[float, float]:
    from sitl.config import sitl_config
    from sitl.world import World
    sc = _scenario(path, disturbed)
    w = World(sc, sitl_config(sc), 0)
    periods = int(round(sim_seconds / sc.simulation.control_period_s))
    t0 = time.perf_counter()
    for i in range(periods):
        w.advance(1.0 if i % 200 < 120 else 0.2, 0.8)
    wall = time.perf_counter() - t0
    steps = periods * w.steps_per_period
    return steps / wall, w.t / wall


def with_streams(path: Path, sim_seconds: float) -> tuple[float, int, float]:
    from sitl.config import sitl_config
    from sitl.runner import Runner
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.setblocking(False)
    port = sink.getsockname()[1]
    sc = _scenario(path, True)
    r = Runner(sc, sitl_config(sc), 0, [f"udp:127.0.0.1:{port}"], speedup=float("inf"),
               duration_s=sim_seconds)
    received = 0
    t0 = time.perf_counter()
    r.publish()
    while not r.finished():
        for _ in range(20):
            if r.finished():
                break
            r.advance()
        r.poll(0.0)
        while True:
            try:
                sink.recv(65535)
                received += 1
            except BlockingIOError:
                break
    wall = time.perf_counter() - t0
    sent = r.endpoints[0].packets_out
    r.close()
    sink.close()
    return r.world.t / wall, sent, sent / wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenarios", nargs="*", default=[str(ROOT / "config/scenarios/paper_sim_case1.yaml"),
                                                     str(ROOT / "config/scenarios/paper_experiment.yaml")])
    ap.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per run")
    ap.add_argument("--json", help="write the figures of the first scenario here")
    args = ap.parse_args()
    figures: dict = {}
    import sys
    sys.path.insert(0, str(ROOT))
    for s in args.scenarios:
        path = Path(s)
        from usv_companion.config import load_scenario
        from sitl.config import sitl_config
        sc = load_scenario(path)
        cfg = sitl_config(sc)
        print(f"{sc.name}: plant {cfg.plant_rate_hz:g} Hz, control period {sc.simulation.control_period_s} s, "
              f"pose streams {cfg.pose_hz:g} Hz")
        sps, rtf = headless(path, args.seconds, disturbed=False)
        print(f"  headless, calm:          {sps:10.0f} plant steps/s   real-time factor {rtf:7.1f}x")
        figures.setdefault("sitl_calm_rtf", rtf)
        figures.setdefault("sitl_calm_steps_per_s", sps)
        sps, rtf = headless(path, args.seconds, disturbed=True)
        print(f"  headless, disturbances:  {sps:10.0f} plant steps/s   real-time factor {rtf:7.1f}x")
        rtf, sent, rate = with_streams(path, args.seconds)
        print(f"  all streams over UDP:    real-time factor {rtf:7.1f}x   ({sent} packets, {rate:.0f} packets/s)")
        figures.setdefault("sitl_udp_rtf", rtf)
    if args.json:
        import json
        Path(args.json).write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
