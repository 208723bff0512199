#!/usr/bin/env python3
"""Soak test: `usv-companion run` against `usv-sitl` for an hour (default), with packet loss,
latency and a SITL restart every N minutes; reports memory, lag, failsafes and collisions.

The daemon runs as its own process for the whole soak (the shipped mission
config/missions/sitl_paper_case1.yaml: RC overrides through Rover's skid-steer path); the SITL
is restarted every `--restart-every` minutes as a new process (a new UDP source port and a
clock from zero, like a rebooted autopilot), so the daemon must re-lock, notice the restart
and fly again. Each SITL segment is judged by its ground truth. Memory is the daemon's
resident set (/proc/PID/status) sampled every `--sample` seconds; "flat" compares the mean of
the last tenth of the samples with the mean of the first tenth after the first segment.

    python scripts/soak.py [--minutes 60] [--restart-every 10] [--loss 0.10] [--latency 0.05]
                           [--scenario paper_sim_case1] [--speedup 1]

Prints the figures; exit 0 only if no segment collided, every segment caught its target and
memory stayed within 5 %.
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from usv_companion.daemon.demo import stop_process  # noqa: E402
from usv_companion.mavlink.transport import free_udp_port  # noqa: E402


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--restart-every", type=float, default=10.0, metavar="MIN")
    ap.add_argument("--loss", type=float, default=0.10)
    ap.add_argument("--latency", type=float, default=0.05, metavar="S")
    ap.add_argument("--scenario", default="paper_sim_case1")
    ap.add_argument("--speedup", type=float, default=1.0)
    ap.add_argument("--sample", type=float, default=5.0, metavar="S")
    ap.add_argument("--out", help="folder for logs (default: a temporary one)")
    args = ap.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="usv-soak-"))
    out.mkdir(parents=True, exist_ok=True)
    port = free_udp_port()

    scen = yaml.safe_load((ROOT / "config/scenarios" / f"{args.scenario}.yaml").read_text())
    scen["vessel"] = str((ROOT / "config/scenarios" / scen["vessel"]).resolve())
    scen["sitl"] = {"faults": {"packet_loss": args.loss, "latency_s": args.latency}, "truth_decimation_s": 0.05}
    scen_path = out / "scenario.yaml"
    scen_path.write_text(yaml.safe_dump(scen))
    mission = yaml.safe_load((ROOT / "config/missions/sitl_paper_case1.yaml").read_text())
    mission["vessel"] = str((ROOT / "config/missions" / mission["vessel"]).resolve())
    mission["link"]["connect"] = f"udpin:127.0.0.1:{port}"
    mission["logs"] = {"directory": str(out), "step_every": 10}
    mission_path = out / "mission.yaml"
    mission_path.write_text(yaml.safe_dump(mission))

    daemon_err = open(out / "daemon.err", "w")
    daemon = subprocess.Popen([sys.executable, "-m", "usv_companion.cli", "run", "--config", str(mission_path)],
                              stderr=daemon_err, cwd=str(ROOT))
    segment_s = args.restart_every * 60.0
    end = time.monotonic() + args.minutes * 60.0
    samples: list[tuple[float, float]] = []
    segments = []
    t0 = time.monotonic()
    try:
        n = 0
        while time.monotonic() < end and daemon.poll() is None:
            n += 1
            seg_len = min(segment_s, end - time.monotonic())
            truth = out / f"truth{n}.json"
            sitl_log = open(out / f"sitl{n}.log", "w")
            sitl = subprocess.Popen([sys.executable, "-m", "sitl.cli", str(scen_path), "--out", f"udp:127.0.0.1:{port}",
                                     "--speedup", f"{args.speedup:g}", "--truth", str(truth), "--truth-every", "5",
                                     "--duration", f"{seg_len * args.speedup + 60:g}", "-q"],
                                    stderr=sitl_log, cwd=str(ROOT))
            seg_end = time.monotonic() + seg_len
            next_sample = time.monotonic()
            while time.monotonic() < seg_end and daemon.poll() is None:
                if time.monotonic() >= next_sample:
                    samples.append((time.monotonic() - t0, rss_mb(daemon.pid)))
                    next_sample += args.sample
                time.sleep(min(1.0, max(seg_end - time.monotonic(), 0.0)))    # the soak's own pace
            stop_process(sitl)
            sitl_log.close()
            doc = json.loads(truth.read_text()) if truth.exists() else {}
            clear = [v for v in doc.get("min_clearance_m", {}).values() if v is not None]
            segments.append({"segment": n, "caught": doc.get("caught", False), "catch_time_s": doc.get("catch_time_s"),
                             "collided": doc.get("collided", True), "collided_with": doc.get("collided_with", []),
                             "min_clearance_m": min(clear) if clear else None, "sim_time_s": doc.get("sim_time_s")})
            s = segments[-1]
            print(f"segment {n}: caught {s['caught']} at {s['catch_time_s']}, collided {s['collided']}, "
                  f"min clearance {s['min_clearance_m']}, RSS {samples[-1][1] if samples else float('nan'):.1f} MB",
                  flush=True)
    finally:
        if daemon.poll() is None:
            daemon.send_signal(signal.SIGTERM)
            try:
                daemon.wait(30)
            except subprocess.TimeoutExpired:
                daemon.kill()
        daemon_err.close()
    err = (out / "daemon.err").read_text()
    exit_line = ([ln for ln in err.splitlines() if "stopped;" in ln] or ["(no exit line)"])[-1]
    events = Counter()
    jsonl = out / "mission.jsonl"
    if jsonl.exists():
        for line in jsonl.read_text().splitlines():
            if '"type":"event"' in line:
                rec = json.loads(line)
                key = rec["event"] + (f":{rec['reason']}" if "reason" in rec and rec["event"] in ("failsafe", "held") else "")
                events[key] += 1
    after_first = [m for t, m in samples if t > segment_s] or [m for _, m in samples]
    k = max(len(after_first) // 10, 1)
    first, last = sum(after_first[:k]) / k, sum(after_first[-k:]) / k
    drift = 100.0 * (last - first) / first if first else float("nan")
    lag = re.search(r"lag max (\d+) ms", exit_line)
    print(f"\nsoak: {args.minutes:g} min, SITL restart every {args.restart_every:g} min, loss {args.loss:.0%}, "
          f"latency {args.latency * 1e3:.0f} ms, speedup {args.speedup:g}; logs in {out}")
    print(f"  segments: {len(segments)}, caught {sum(s['caught'] for s in segments)}, "
          f"collided {sum(s['collided'] for s in segments)}; "
          f"min clearance {min((s['min_clearance_m'] for s in segments if s['min_clearance_m'] is not None), default=None)}")
    print(f"  daemon RSS: first tenth {first:.1f} MB, last tenth {last:.1f} MB, drift {drift:+.1f} %, "
          f"max {max(m for _, m in samples):.1f} MB ({len(samples)} samples)")
    print(f"  daemon lag max: {lag.group(1) + ' ms' if lag else 'n/a'}")
    print(f"  events: {dict(sorted(events.items()))}")
    print(f"  exit: {exit_line}")
    ok = segments and all(s["caught"] and not s["collided"] for s in segments) and abs(drift) <= 5.0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
