#!/usr/bin/env python3
"""Check that a code change leaves `usv-companion simulate` bit-for-bit unchanged.

    python scripts/check_identical.py record OUT_DIR --python PY   # run the scenes, write files
    python scripts/check_identical.py compare BEFORE_DIR AFTER_DIR   # byte-compare the files

For each scene two runs: `--metrics --log` (log kept) and `--metrics` alone (keep_log False,
the path the benchmark times). The metrics' wall-clock fields (wall_time_s, real_time_factor)
are dropped before writing the comparison copy, since they differ from run to run.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAPER = ["paper_sim_case1", "paper_sim_case2", "paper_experiment", "marina_hull_margin_noise",
         "workboat_harbour"]
WALL_CLOCK = ("wall_time_s", "real_time_factor")


def scenes(python: str, campaign_dir: Path) -> list[Path]:
    """The five paper scenes and the first 24 campaign scenes of seed 1 (generated into
    `campaign_dir`: the generator draws each scene from its own index's seed)."""
    if not any(campaign_dir.glob("s1_*.yaml")):
        subprocess.run([python, "-m", "usv_companion.cli", "campaign", "generate", "--seed", "1",
                        "--count", "24", "--out", str(campaign_dir)], check=True, cwd="/tmp")
    out = [ROOT / "config" / "scenarios" / f"{name}.yaml" for name in PAPER]
    return out + sorted(campaign_dir.glob("s1_*.yaml"))


def strip_wall_clock(path: Path) -> None:
    """Rewrite a metrics file without its wall-clock fields (same JSON layout otherwise)."""
    m = json.loads(path.read_text())
    for key in WALL_CLOCK:
        m.pop(key, None)
    path.write_text(json.dumps(m, indent=2) + "\n")


def record(out_dir: Path, python: str) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    for scene in scenes(python, out_dir.parent / f"{out_dir.name}.scenes"):
        stem = scene.stem
        base = [python, "-m", "usv_companion.cli", "simulate", str(scene), "--quiet"]
        subprocess.run(base + ["--metrics", str(out_dir / f"{stem}.log_kept.json"),
                               "--log", str(out_dir / f"{stem}.csv")], check=True, cwd="/tmp")
        subprocess.run(base + ["--metrics", str(out_dir / f"{stem}.no_log.json")], check=True, cwd="/tmp")
        for kind in ("log_kept", "no_log"):
            strip_wall_clock(out_dir / f"{stem}.{kind}.json")
        print(stem, flush=True)


def compare(before: Path, after: Path) -> int:
    names = sorted(p.name for p in before.iterdir())
    missing = [n for n in names if not (after / n).exists()]
    differ = [n for n in names if n not in missing and not filecmp.cmp(before / n, after / n, shallow=False)]
    print(f"{len(names)} files compared: {len(differ)} differ, {len(missing)} missing")
    for n in differ + missing:
        print("  ", n)
    return 1 if differ or missing else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("out_dir", type=Path)
    r.add_argument("--python", default=sys.executable)
    c = sub.add_parser("compare")
    c.add_argument("before", type=Path)
    c.add_argument("after", type=Path)
    args = ap.parse_args()
    if args.cmd == "record":
        record(args.out_dir, args.python)
        return 0
    return compare(args.before, args.after)


if __name__ == "__main__":
    sys.exit(main())
