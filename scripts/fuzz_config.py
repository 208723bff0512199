#!/usr/bin/env python3
"""Config fuzz at scale (issue 11's acceptance: 10^4 mutated configs, no crash, no traceback,
no hang; every error exit 2 naming the file and key).

    python scripts/fuzz_config.py [--cases 10000] [--seed 1] [--cli 100] [--json report.json]

Mutations and judging: tests/config_fuzz.py. Every case is loaded in-process (valid ones then
run the Pilot, the offline simulation, the SITL's streams and the daemon's Companion briefly);
`--cli N` of them also go through the command lines (usv-companion simulate / run / check,
usv-sitl) as subprocesses. Prints counts per kind and outcome and each finding; exit 1 if
there is any finding.
"""

from __future__ import annotations

import argparse
import collections
import json
import random
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from config_fuzz import make_cases, run_case, summary  # noqa: E402
from test_config_fuzz import _command  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cli", type=int, default=100, help="cases also run through the command lines")
    ap.add_argument("--limit", type=float, default=30.0, help="seconds per in-process case before it is a hang")
    ap.add_argument("--json", help="write the counts and findings here")
    args = ap.parse_args()

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="fuzz_config_") as tmp:
        cases = make_cases(args.cases, args.seed, Path(tmp))
        for i, c in enumerate(cases):
            run_case(c, limit_s=args.limit)
            if (i + 1) % 1000 == 0:
                print(f"  {i + 1} cases, {time.perf_counter() - t0:.0f} s: {summary(cases[:i + 1])}", flush=True)
        in_process_s = time.perf_counter() - t0
        findings = [c for c in cases if c.outcome not in ("valid", "error")]

        cli_counts: collections.Counter = collections.Counter()
        cli_findings = []
        sample = random.Random(args.seed).sample(cases, min(args.cli, len(cases)))
        sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sink.bind(("127.0.0.1", 0))
        for c in sample:
            if c.outcome not in ("valid", "error"):
                continue
            valid = c.outcome == "valid"
            try:
                r = subprocess.run(_command(c, valid, sink.getsockname()[1]), capture_output=True, text=True,
                                   cwd=ROOT, timeout=120)
            except subprocess.TimeoutExpired:
                cli_counts["hang"] += 1
                cli_findings.append((c, "timeout"))
                continue
            ok = r.returncode == (0 if valid else 2) and "Traceback" not in r.stderr
            if ok and not valid:
                ok = str(c.path) in r.stderr or "cannot be read" in r.stderr
            cli_counts[f"exit {r.returncode}" + ("" if ok else " (finding)")] += 1
            if not ok:
                cli_findings.append((c, r.stderr[-1500:]))
        sink.close()

    by_kind = collections.Counter((c.kind, c.outcome) for c in cases)
    by_op = collections.Counter()
    for c in cases:
        for m in c.mutations or ["none"]:
            by_op[(m.split("@")[0], c.outcome)] += 1
    slowest = max(cases, key=lambda c: c.seconds)
    print(f"\n{len(cases)} mutated configs (seed {args.seed}) in {in_process_s:.0f} s in-process: {summary(cases)}")
    for kind in ("vessel", "scenario", "mission"):
        print(f"  {kind:9s} " + ", ".join(f"{o}: {n}" for (k, o), n in sorted(by_kind.items()) if k == kind))
    print("  by mutation: " + ", ".join(f"{op}/{o}: {n}" for (op, o), n in sorted(by_op.items())))
    print(f"  slowest case: {slowest.seconds:.2f} s ({slowest.kind} {slowest.mutations})")
    print(f"{sum(cli_counts.values())} of them through the command lines: {dict(cli_counts)}")
    for c in findings:
        print(f"\nFINDING {c.outcome} {c.kind} {c.base} {c.mutations}\n{c.detail}")
    for c, err in cli_findings:
        print(f"\nCLI FINDING {c.kind} {c.base} {c.mutations}\n{err}")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "cases": len(cases), "seed": args.seed, "counts": summary(cases), "cli": dict(cli_counts),
            "findings": [{"outcome": c.outcome, "kind": c.kind, "base": c.base, "mutations": c.mutations,
                          "detail": c.detail} for c in findings]}, indent=2))
    return 1 if findings or cli_findings else 0


if __name__ == "__main__":
    sys.exit(main())
