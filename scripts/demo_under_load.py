#!/usr/bin/env python3
"""The README's demo on a loaded machine: `usv-companion demo` N times while busy processes
(`python3 -c 'while True: pass'`, one per core by default) hog the CPU. Prints each run's
result and the daemon's lag figures; exit 0 only if every run caught the target with no
collision.

    python scripts/demo_under_load.py [--runs 5] [--busy 2] [-- DEMO ARGS...]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--busy", type=int, default=os.cpu_count() or 2, help="busy processes (default: one per core)")
    ap.add_argument("demo_args", nargs="*", help="extra arguments for `usv-companion demo`")
    args = ap.parse_args()
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.busy)]
    results = []
    try:
        for i in range(args.runs):
            out = Path(tempfile.mkdtemp(prefix=f"demo-load-{i}-"))
            t0 = time.monotonic()
            p = subprocess.run([sys.executable, "-m", "usv_companion.cli", "demo", "--out", str(out), *args.demo_args],
                               capture_output=True, text=True)
            wall = time.monotonic() - t0
            truth = json.loads((out / "truth.json").read_text()) if (out / "truth.json").exists() else {}
            steps = [json.loads(line) for line in (out / "paper_sim_case1.jsonl").read_text().splitlines()
                     if '"type":"step"' in line] if (out / "paper_sim_case1.jsonl").exists() else []
            gaps = sorted(b["t"] - a["t"] for a, b in zip(steps, steps[1:]))
            summary = re.findall(r"^.*over MAVLink.*$", p.stdout, re.M)
            results.append(p.returncode == 0)
            print(f"run {i + 1}: exit {p.returncode}, {wall:.0f} s wall; {summary[0] if summary else p.stderr[-300:]}")
            if gaps:
                print(f"   control steps {len(steps)}, vehicle-time gap median {gaps[len(gaps) // 2] * 1e3:.0f} ms, "
                      f"max {gaps[-1] * 1e3:.0f} ms; min clearance "
                      f"{min((v for v in truth.get('min_clearance_m', {}).values() if v is not None), default=float('nan')):.3f} m")
    finally:
        for b in busy:
            b.kill()
            b.wait()
    print(f"{sum(results)} of {len(results)} runs caught the target with no collision "
          f"({args.busy} busy processes, {os.cpu_count()} cores)")
    return 0 if all(results) else 1


if __name__ == "__main__":
    sys.exit(main())
