"""The `usv-companion campaign` subcommands (generate, run, report)."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from ..config import ConfigError
from .executors import CampaignError


def add_parser(sub):
    c = sub.add_parser("campaign", help="thousands of random scenes: generate, run, report (docs/campaign.md)")
    cs = c.add_subparsers(dest="campaign_command", required=True)
    g = cs.add_parser("generate", help="write N feasible scenario files, byte-identical for a seed")
    g.add_argument("--seed", type=int, required=True)
    g.add_argument("--count", type=int, required=True)
    g.add_argument("--out", required=True, help="folder for the scene files and manifest.json")
    g.add_argument("--families", nargs="+", metavar="FAMILY",
                   help="families to draw, round-robin (default: all)")
    r = cs.add_parser("run", help="run every scene offline (resumable)")
    r.add_argument("scenes", help="folder of scene files")
    r.add_argument("--out", required=True, help="folder for the result files")
    ex = r.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=int, help="local processes (default: the number of cores)")
    ex.add_argument("--scheduler", help="Dask: tcp://host:8786 for a cluster, or 'local' for a LocalCluster")
    r.add_argument("--dask-workers", type=int, default=None, help="workers of a --scheduler local cluster")
    r.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for a Dask scheduler")
    p = cs.add_parser("report", help="summary.json, report.md and plots from a results folder")
    p.add_argument("results")
    p.add_argument("--no-plots", action="store_true", help="skip the figures (no matplotlib needed)")


def main(args) -> int:
    try:
        if args.campaign_command == "generate":
            return _generate(args)
        if args.campaign_command == "run":
            return _run(args)
        return _report(args)
    except CampaignError as exc:
        print(f"usv-companion: bad input: {exc}", file=sys.stderr)
        return 2


def _generate(args) -> int:
    from .families import FAMILIES
    from .generate import generate

    if args.count < 1:
        raise ConfigError("--count", "", f"expected a positive number of scenes, got {args.count}")
    fams = args.families or list(FAMILIES)
    bad = [f for f in fams if f not in FAMILIES]
    if bad:
        raise ConfigError("--families", "", f"unknown {', '.join(bad)} (choose from {', '.join(FAMILIES)})")
    out = Path(args.out)
    t0 = time.monotonic()

    def progress(done, total):
        if done == total or done % 100 == 0:
            print(f"[{done}/{total}] scenes", file=sys.stderr)
    m = generate(args.seed, args.count, out, fams, progress)
    print(f"{m['count']} scenes ({', '.join(m['families'])}) in {out} ({time.monotonic() - t0:.1f} s)")
    return 0


def _run(args) -> int:
    from .executors import run_campaign

    scenes, out = Path(args.scenes), Path(args.out)
    workers = args.workers if args.workers is not None else (args.dask_workers or os.cpu_count() or 1)
    if workers < 1:
        raise ConfigError("--workers", "", f"expected at least 1, got {workers}")
    executor = (f"dask {args.scheduler}" + (f" ({workers} workers)" if args.scheduler == "local" else "")
                if args.scheduler else f"local processes ({workers})")
    t0 = time.monotonic()
    counts = run_campaign(scenes, out, workers=workers, scheduler=args.scheduler, timeout_s=args.timeout)
    wall = time.monotonic() - t0
    info_path = out / "run.json"
    try:
        before = json.loads(info_path.read_text()).get("wall_time_s", 0.0) if counts["skipped"] else 0.0
    except (OSError, ValueError):
        before = 0.0
    info = {"scenes": str(scenes.resolve()), "executor": executor, "wall_time_s": round(before + wall, 1),
            "last_invocation_s": round(wall, 1), **counts}
    info_path.write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")
    print(f"{counts['ran']} scenes run, {counts['skipped']} already done, {counts['corrupt']} corrupt results "
          f"re-run; {counts['collided']} collided, {counts['errors']} errors; {wall:.0f} s on {executor}")
    return 0


def _report(args) -> int:
    from .report import REPORT, SUMMARY, write_report

    res = Path(args.results)
    s = write_report(res, plots=not args.no_plots)
    o = s["overall"]
    print(f"{o['scenes']} scenes: caught {o['caught_pct']:.1f} %, collided {o['collided_pct']:.1f} %, "
          f"{len(s['failures'])} failing; {res / REPORT}, {res / SUMMARY}")
    return 0
