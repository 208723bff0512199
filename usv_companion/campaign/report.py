"""`usv-companion campaign report RESULTS`: the JSON summary, the markdown report and its plots.

Figures per family and overall (docs/campaign.md): caught %, collided %, catch time median/p90,
efficiency (catch time over the same scene's obstacle-free catch time) and path efficiency
(path length to the catch over the obstacle-free one) median/p90, the run's clearance (hull
outline for hull-judged scenes, centre for point-judged ones) min/p5/median, plan switches,
flicker (more than 3 switches between the same pair of plans), saturation, wall time per
simulated second, errors. Every failing scene is listed with the command that replays it.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Iterable, Optional

import numpy as np

from .executors import RESULT_SUFFIX, CampaignError, read_result

RUN_INFO = "run.json"
SUMMARY = "summary.json"
REPORT = "report.md"


def load_results(result_dir: Path) -> tuple[list[dict], list[str]]:
    """(records, problems): every readable record, and a line per unreadable file."""
    if not result_dir.is_dir():
        raise CampaignError(f"{result_dir}: is not a folder of results (run `usv-companion campaign run` first)")
    records, bad = [], []
    for f in sorted(result_dir.glob(f"*{RESULT_SUFFIX}")):
        if f.name in (RUN_INFO, SUMMARY) or f.name.startswith("."):
            continue
        try:
            rec = read_result(f)
        except ValueError as exc:
            bad.append(f"{f.name}: {exc}")
            continue
        records.append(rec)
    if not records and not bad:
        raise CampaignError(f"{result_dir}: has no result files")
    return records, bad


def _family(rec: dict, manifest: dict) -> str:
    return manifest.get(rec["scene"], {}).get("family") or rec["scene"].split("_", 2)[-1]


def _pct(xs: list, q: float) -> Optional[float]:
    return float(np.percentile(xs, q)) if xs else None


def figures(records: list[dict]) -> dict:
    """The summary figures of a group of records."""
    ok = [r for r in records if r["status"] == "ok"]
    n = len(records)
    m = [r["metrics"] for r in ok]
    caught = [x for x in m if x["caught"]]
    catch_t = [x["catch_time_s"] for x in caught]
    eff = [r["efficiency"] for r in ok if r.get("efficiency") is not None]
    peff = [r["path_efficiency"] for r in ok if r.get("path_efficiency") is not None]
    clear = [x["clearance_m"] for x in m if x["clearance_m"] is not None]
    sim_s = sum(x["sim_time_s"] + r["reference"]["sim_time_s"] for x, r in zip(m, ok))
    wall_s = sum(r["timing"]["wall_s"] + r["timing"]["reference_wall_s"] for r in ok)
    return {
        "scenes": n,
        "errors": n - len(ok),
        "caught_pct": 100.0 * len(caught) / len(ok) if ok else None,
        "collided_pct": 100.0 * sum(x["collided"] for x in m) / len(ok) if ok else None,
        "collided": sum(x["collided"] for x in m),
        "not_caught": len(ok) - len(caught),
        "catch_time_median_s": _pct(catch_t, 50), "catch_time_p90_s": _pct(catch_t, 90),
        "efficiency_median": _pct(eff, 50), "efficiency_p90": _pct(eff, 90),
        "path_efficiency_median": _pct(peff, 50), "path_efficiency_p90": _pct(peff, 90),
        "clearance_min_m": min(clear) if clear else None, "clearance_p5_m": _pct(clear, 5),
        "clearance_median_m": _pct(clear, 50),
        "switches_median": _pct([x["switches"] for x in m], 50),
        "switches_max": max((x["switches"] for x in m), default=None),
        "flicker": sum(x["flicker"] for x in m),
        "saturation_mean_pct": 100.0 * float(np.mean([x["saturation_fraction"] for x in m])) if m else None,
        "non_finite": sum(x["non_finite"] for x in m),
        "wall_s_per_sim_s": wall_s / sim_s if sim_s else None,
    }


def failures(records: list[dict]) -> list[tuple[dict, str]]:
    """(record, why) for every scene that collided, was not caught, flickered, went non-finite
    or could not be run."""
    out = []
    for r in records:
        if r["status"] != "ok":
            out.append((r, f"error: {r.get('error', '?')}"))
            continue
        x = r["metrics"]
        why = []
        if x["collided"]:
            why.append(f"collided with {x['collided_with']} (clearance {x['clearance_m']:.3f} m)")
        if not x["caught"]:
            why.append(f"not caught (final distance {x['final_distance_m']:.2f} m)")
        if x["flicker"]:
            why.append(f"flicker ({x['max_pair_switches']} switches between one pair)")
        if x["non_finite"]:
            why.append("non-finite value")
        if why:
            out.append((r, "; ".join(why)))
    return out


def summarise(result_dir: Path) -> dict:
    records, bad = load_results(result_dir)
    info = _run_info(result_dir)
    manifest = _manifest(info)
    groups: dict[str, list] = defaultdict(list)
    profiles: dict[str, list] = defaultdict(list)
    kinds: dict[str, list] = defaultdict(list)
    for r in records:
        fam = _family(r, manifest)
        groups[fam].append(r)
        entry = manifest.get(r["scene"], {})
        if entry.get("profile"):
            profiles[entry["profile"]].append(r)
        if fam == "degenerate" and entry.get("kind"):
            kinds[entry["kind"]].append(r)
    summary = {
        "results": str(result_dir), "scenes_dir": info.get("scenes"), "executor": info.get("executor"),
        "wall_time_s": info.get("wall_time_s"),
        "overall": figures(records),
        "families": {k: figures(v) for k, v in sorted(groups.items())},
        "profiles": {k: figures(v) for k, v in sorted(profiles.items())},
        "degenerate_kinds": {k: figures(v) for k, v in sorted(kinds.items())},
        "failures": [{"scene": r["scene"], "family": _family(r, manifest), "why": why}
                     for r, why in failures(records)],
        "unreadable": bad,
    }
    return summary


def _run_info(result_dir: Path) -> dict:
    p = result_dir / RUN_INFO
    try:
        return json.loads(p.read_text()) if p.exists() else {}
    except (OSError, json.JSONDecodeError):
        return {}


def _manifest(info: dict) -> dict:
    scenes = info.get("scenes")
    if not scenes:
        return {}
    p = Path(scenes) / "manifest.json"
    try:
        doc = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    return {e["name"]: e for e in doc.get("scenes", [])}


# --- markdown -------------------------------------------------------------------------------
COLUMNS = (("scenes", "scenes", "{:d}"), ("caught_pct", "caught %", "{:.1f}"),
           ("collided_pct", "collided %", "{:.1f}"), ("catch_time_median_s", "catch s p50", "{:.1f}"),
           ("catch_time_p90_s", "catch s p90", "{:.1f}"), ("efficiency_median", "eff. p50", "{:.2f}"),
           ("efficiency_p90", "eff. p90", "{:.2f}"), ("path_efficiency_median", "path eff. p50", "{:.2f}"),
           ("clearance_min_m", "clear. min m", "{:.3f}"), ("clearance_p5_m", "clear. p5 m", "{:.3f}"),
           ("clearance_median_m", "clear. p50 m", "{:.3f}"), ("switches_median", "switches p50", "{:.0f}"),
           ("switches_max", "switches max", "{:d}"), ("flicker", "flicker", "{:d}"),
           ("saturation_mean_pct", "sat. %", "{:.1f}"), ("wall_s_per_sim_s", "wall/sim", "{:.4f}"),
           ("errors", "errors", "{:d}"))


def table(rows: Iterable[tuple[str, dict]], first: str = "family") -> str:
    head = "| " + first + " | " + " | ".join(c[1] for c in COLUMNS) + " |"
    sep = "|---" * (len(COLUMNS) + 1) + "|"
    lines = [head, sep]
    for name, f in rows:
        cells = []
        for key, _, fmt in COLUMNS:
            v = f.get(key)
            cells.append("–" if v is None else fmt.format(v))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown(summary: dict, plots: dict) -> str:
    scenes = summary.get("scenes_dir") or "SCENES"
    out = ["# Campaign report", ""]
    o = summary["overall"]
    out.append(f"{o['scenes']} scenes from `{scenes}`; executor {summary.get('executor') or '?'}"
               + (f"; wall time {summary['wall_time_s']:.0f} s" if summary.get("wall_time_s") else "") + ".")
    out += ["", "## Per family", "", table(list(summary["families"].items()) + [("**all**", o)]), ""]
    if summary["profiles"]:
        out += ["## Per vessel profile", "", table(summary["profiles"].items(), "profile"), ""]
    if summary["degenerate_kinds"]:
        out += ["## Degenerate arrangements", "", table(summary["degenerate_kinds"].items(), "kind"), ""]
    out += ["Efficiency: catch time over the catch time of the same scene with its obstacles removed; "
            "path efficiency likewise for the path length to the catch. Clearance: the hull outline's "
            "distance to the real ellipse for hull-judged scenes, the centre's for point-judged ones "
            "(negative inside). Flicker: more than 3 switches between the same pair of plans.", ""]
    for title, key in (("Clearance", "clearance"), ("Efficiency", "efficiency"), ("Worst runs", "worst")):
        if key in plots:
            out += [f"## {title}", "", f"![{title}]({plots[key]})", ""]
    fails = summary["failures"]
    out += [f"## Failing scenes ({len(fails)})", ""]
    if not fails:
        out.append("None.")
    for f in fails:
        out.append(f"- `{f['scene']}` ({f['family']}): {f['why']}  \n"
                   f"  `usv-companion simulate {scenes}/{f['scene']}.yaml --plot {f['scene']}.png`")
    if summary["unreadable"]:
        out += ["", "## Unreadable result files", ""] + [f"- {b}" for b in summary["unreadable"]]
    return "\n".join(out) + "\n"


def write_report(result_dir: Path, plots: bool = True) -> dict:
    summary = summarise(result_dir)
    made = {}
    if plots:
        from .plots import draw_plots                 # matplotlib, the [plot] extra
        made = draw_plots(result_dir, summary)
    (result_dir / SUMMARY).write_text(json.dumps(summary, indent=1, sort_keys=True, default=_json) + "\n")
    (result_dir / REPORT).write_text(markdown(summary, made))
    return summary


def _json(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    raise TypeError(type(v).__name__)
