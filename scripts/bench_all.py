#!/usr/bin/env python3
"""Run every benchmark of issue 13 and write one markdown table.

    python scripts/bench_all.py --out figures.json [--before before.json] [--markdown table.md]

Each bench writes its figures as JSON (`--json`); this collects them into `--out` and prints
the table. With `--before` (the `--out` of an earlier run, e.g. on the base commit), the table
has before and after columns. Figures only: nothing is asserted. Runs take a few minutes; the
daemon bench needs 20 s of real time against the SITL.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

BENCHES = [("bench_core.py", []), ("bench_sitl.py", [str(HERE.parent / "config/scenarios/paper_sim_case1.yaml")]),
           ("bench_daemon.py", ["--seconds", "20"]), ("bench_tracks.py", []), ("bench_tracker.py", ["--frames", "150"])]

#: (figure, keys, format, goal)
ROWS = [
    ("`Pilot.step` median / p99, 4 obstacles (µs)", ("step_4_median_us", "step_4_p99_us"), "{:.1f} / {:.0f}", "≤ 25 / 60"),
    ("`Pilot.step` median, 5000 static obstacles (µs)", ("step_5000_median_us",), "{:.0f}", "≤ 250"),
    ("`simulate` paper case 1 (× real time)", ("simulate_case1_rtf",), "{:.0f}×", "≥ 300×"),
    ("plant step alone, RK4 3-DOF (µs)", ("plant_step_us",), "{:.2f}", "keep"),
    ("SITL headless, calm, case 1 (× real time)", ("sitl_calm_rtf",), "{:.0f}×", "≥ 1000×"),
    ("SITL all streams over UDP, case 1 (× real time)", ("sitl_udp_rtf",), "{:.0f}×", "≥ 200×"),
    ("daemon pose → command p50 / p99, 50 Hz (µs)", ("daemon_p50_us", "daemon_p99_us"), "{:.0f} / {:.0f}", "≤ 300 / 1000"),
    ("daemon CPU at 50 Hz (% of a core)", ("daemon_cpu_pct",), "{:.1f}", "≤ 3"),
    ("daemon RSS, `run` without camera (MB; no bytecode cache)", ("rss_run_mb", "rss_run_mb_no_pyc"), "{:.0f} ({:.0f})", "≤ 60"),
    ("daemon RSS, `run` with camera (MB; no bytecode cache)", ("rss_run_camera_mb", "rss_run_camera_mb_no_pyc"), "{:.0f} ({:.0f})", "-"),
    ("tracks + merge_touching, harbour, 10 / 50 / 200 tracks (ms/step)", ("merge_10_ms", "merge_50_ms", "merge_200_ms"),
     "{:.2f} / {:.1f} / {:.1f}", "≤ 2 at 200"),
    ("tracks + merge_touching, all static, 10 / 50 / 200 tracks (ms/step)",
     ("merge_static_10_ms", "merge_static_50_ms", "merge_static_200_ms"), "{:.2f} / {:.2f} / {:.2f}", "≤ 2 at 200"),
    ("of which the touching groups, harbour, 10 / 50 / 200 tracks (median ms/step)",
     ("merge_10_groups_median_ms", "merge_50_groups_median_ms", "merge_200_groups_median_ms"),
     "{:.3f} / {:.3f} / {:.3f}", "-"),
    ("camera tracker 640×480 (fps)", ("tracker_640x480_fps",), "{:.0f}", "≥ 500"),
]


def cell(fig: dict, keys, fmt) -> str:
    vals = [fig.get(k) for k in keys]
    if any(v is None for v in vals):
        return "-"
    return fmt.format(*vals)


def table(after: dict, before: dict | None) -> str:
    head = "| figure | before | after | goal |\n|---|---|---|---|" if before else "| figure | now | goal |\n|---|---|---|"
    lines = [head]
    for name, keys, fmt, goal in ROWS:
        cols = ([cell(before, keys, fmt)] if before else []) + [cell(after, keys, fmt)]
        lines.append(f"| {name} | " + " | ".join(cols) + f" | {goal} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench_figures.json")
    ap.add_argument("--before", help="figures JSON of an earlier run (before column)")
    ap.add_argument("--markdown", help="write the table here too")
    ap.add_argument("--only", nargs="*", help="run only these benches (e.g. bench_sitl.py)")
    ap.add_argument("--table-only", action="store_true", help="no runs: the table of --out (and --before)")
    args = ap.parse_args(argv)
    figures: dict = {}
    if args.table_only:
        figures = json.loads(Path(args.out).read_text())
    else:
        for script, extra in BENCHES:
            if args.only and script not in args.only:
                continue
            with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
                path = f.name
            print(f"--- {script}", flush=True)
            subprocess.run([sys.executable, str(HERE / script), *extra, "--json", path], check=True)
            figures.update(json.loads(Path(path).read_text()))
        if args.only and Path(args.out).exists():
            figures = {**json.loads(Path(args.out).read_text()), **figures}
        Path(args.out).write_text(json.dumps(figures, indent=1))
    before = json.loads(Path(args.before).read_text()) if args.before else None
    md = table(figures, before)
    print(md)
    if args.markdown:
        Path(args.markdown).write_text(md + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
