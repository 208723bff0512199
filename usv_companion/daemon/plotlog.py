"""`usv-companion plot LOG`: a run's figure from its decision log (and SITL truth if given)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

from ..core.types import EllipseObstacle
from ..plotting import plot_run
from .logs import read_jsonl


def plot_log(jsonl: Path, png: Path, truth: Optional[Path] = None):
    recs = read_jsonl(jsonl)
    steps = [r for r in recs if r.get("type") == "step"]
    if not steps:
        raise ValueError(f"{jsonl}: no control steps recorded")
    cols = {k: [r.get(k) for r in steps] for k in ("t", "north", "east", "yaw", "vx", "vy",
                                                   "port_n", "starboard_n", "distance_m")}
    cols["target_north"] = [math.nan if r.get("target_north") is None else r["target_north"] for r in steps]
    cols["target_east"] = [math.nan if r.get("target_east") is None else r["target_east"] for r in steps]
    cols["distance_m"] = [math.nan if v is None else v for v in cols["distance_m"]]
    if truth is not None:                       # prefer the true path and body velocities
        doc = json.loads(Path(truth).read_text())
        c = doc["columns"]
        rows = doc["trajectory"]
        if rows:
            tr = {k: [r[c.index(k)] for r in rows] for k in ("t", "north", "east", "yaw", "vx", "vy")}
            steps_t = cols["t"]
            for k in ("north", "east", "yaw", "vx", "vy"):
                cols[k] = [_at(tr["t"], tr[k], t) for t in steps_t]
    snaps = [(r["t"], [EllipseObstacle(*o) for o in r.get("obstacles", [])]) for r in recs if r.get("type") == "switch"]
    inflation = next((r.get("inflation_m", 0.0) for r in recs if r.get("type") == "config"), 0.0)
    plot_run(cols, snaps, str(png), title=Path(jsonl).stem, inflation_m=inflation)


def _at(ts, vs, t):
    """Nearest-sample lookup (the truth is decimated; good enough for a figure)."""
    import bisect
    i = min(max(bisect.bisect_left(ts, t), 0), len(ts) - 1)
    return vs[i]
