#!/usr/bin/env python3
"""Benchmark of the daemon over UDP loopback against the bundled SITL in real time:
pose received -> command sent latency (p50/p99), CPU use of the daemon process at a 50 Hz pose
rate, and its resident memory. Prints figures; asserts nothing.

    python scripts/bench_daemon.py [--seconds 30] [--rate 50] [--profile sitl_exact]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import statistics
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from usv_companion.config import load_scenario  # noqa: E402
from usv_companion.daemon.demo import mission_for, start_sitl, stop_process  # noqa: E402
from usv_companion.mavlink.transport import free_udp_port  # noqa: E402
from usv_companion.daemon.runner import Runner  # noqa: E402


RSS_CHILD = """
import resource, sys, tempfile
sys.path.insert(0, sys.argv[1])
import numpy as np
from usv_companion.daemon.mission import load_mission
from usv_companion.daemon.runner import Runner
mission = load_mission(sys.argv[2])
runner = Runner(mission, log_dir=tempfile.mkdtemp(prefix="bench-rss-"))
if runner.camera is not None:                   # the tracker at work on 640x480 frames
    frame = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    for k in range(30):
        runner.camera.tracker.process(frame, 0.05 * k)
mods = sorted(m for m in ("cv2", "matplotlib") if m in sys.modules)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, ",".join(mods) or "-")
"""


def rss_of_run(mission: Path, compiled: bool = True) -> tuple[float, str]:
    """Peak resident memory (MB) of a process that loads `mission` and builds the daemon's
    Runner (and, for a camera mission, runs its tracker on 30 frames), and the optional modules
    it imported. `compiled=False` hides the bytecode cache (as PYTHONDONTWRITEBYTECODE on a
    fresh checkout does): every module, the 1.8 MB MAVLink dialect among them, is compiled in
    memory."""
    env = dict(os.environ)
    if not compiled:
        env["PYTHONPYCACHEPREFIX"] = tempfile.mkdtemp(prefix="bench-nopyc-")
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    out = subprocess.run([sys.executable, "-c", RSS_CHILD, str(ROOT), str(mission)], env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    return float(out[0]), out[1]


def memory(figures: dict) -> None:
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "usv_companion"), str(ROOT / "sitl")],
                   check=False, capture_output=True)
    for key, mission in (("rss_run_mb", "sitl_paper_case1.yaml"), ("rss_run_camera_mb", "sitl_pool_camera.yaml")):
        mb, mods = rss_of_run(ROOT / "config/missions" / mission)
        raw, _ = rss_of_run(ROOT / "config/missions" / mission, compiled=False)
        figures[key], figures[key + "_no_pyc"] = mb, raw
        print(f"  run --config {mission}: peak RSS {mb:.0f} MB ({raw:.0f} MB without a bytecode cache); "
              f"optional modules imported: {mods}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--memory-only", action="store_true", help="only the memory of `run` with and without a camera")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--rate", type=float, default=50.0, help="pose rate (Hz)")
    ap.add_argument("--profile", default="sitl_exact")
    args = ap.parse_args()
    figures: dict = {}
    if args.memory_only:
        memory(figures)
        if args.json:
            Path(args.json).write_text(json.dumps(figures, indent=1))
        return
    tmp = Path(tempfile.mkdtemp(prefix="bench-daemon-"))
    doc = yaml.safe_load((ROOT / "config/scenarios/paper_sim_case1.yaml").read_text())
    doc["vessel"] = str((ROOT / "config/scenarios" / doc["vessel"]).resolve())
    doc["simulation"]["control_period_s"] = 1.0 / args.rate
    doc["simulation"]["dt_s"] = 1.0 / args.rate / 4
    scen = tmp / "bench.yaml"
    scen.write_text(yaml.safe_dump(doc))
    scenario = load_scenario(scen)
    port = free_udp_port()
    sitl = start_sitl(scen, port, tmp / "truth.json", 1.0, False, args.seconds + 10.0)
    runner = Runner(mission_for(scenario, f"udpin:127.0.0.1:{port}", args.profile, str(tmp)))
    runner.latencies_ns = []
    try:
        runner.open()
        # settle: wait for the first commands, then measure a window of wall time
        runner.run(until=lambda c: c.last_status is not None)
        runner.latencies_ns.clear()
        r0, w0, n0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic(), runner.received
        runner.run(until=lambda c: time.monotonic() - w0 >= args.seconds)
        r1, w1, n1 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic(), runner.received
    finally:
        runner.close()
        stop_process(sitl)
    lat = sorted(v / 1e3 for v in runner.latencies_ns)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    wall = w1 - w0
    print(f"daemon against usv-sitl in real time, {args.rate:g} Hz poses, profile {args.profile}, {wall:.1f} s")
    print(f"  commands: {len(lat)} ({len(lat) / wall:.1f}/s); messages in: {(n1 - n0) / wall:.0f}/s")
    if lat:
        print(f"  pose received -> command sent: p50 {statistics.median(lat):.0f} us, "
              f"p99 {lat[int(0.99 * (len(lat) - 1))]:.0f} us, max {lat[-1]:.0f} us")
    print(f"  CPU: {100 * cpu / wall:.1f} % of one core")
    print(f"  resident memory (peak): {r1.ru_maxrss / 1024:.0f} MB")
    figures.update(daemon_p50_us=statistics.median(lat) if lat else None,
                   daemon_p99_us=lat[int(0.99 * (len(lat) - 1))] if lat else None,
                   daemon_cpu_pct=100 * cpu / wall, daemon_rss_mb=r1.ru_maxrss / 1024)
    memory(figures)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
