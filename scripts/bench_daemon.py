#!/usr/bin/env python3
"""Benchmark of the daemon over UDP loopback against the bundled SITL in real time:
pose received -> command sent latency (p50/p99), CPU use of the daemon process at a 50 Hz pose
rate, and its resident memory. Prints figures; asserts nothing.

    python scripts/bench_daemon.py [--seconds 30] [--rate 50] [--profile sitl_exact]
"""

from __future__ import annotations

import argparse
import resource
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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--rate", type=float, default=50.0, help="pose rate (Hz)")
    ap.add_argument("--profile", default="sitl_exact")
    args = ap.parse_args()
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


if __name__ == "__main__":
    main()
