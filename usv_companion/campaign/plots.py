"""The campaign report's figures (matplotlib, imported only here): clearance and efficiency
histograms per family, and a grid of thumbnails of the worst runs (the true path, the
obstacles at a few instants, moving obstacles with their tracks)."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..config import ConfigError, load_scenario
from .report import _family, _manifest, _run_info, load_results

WORST = 12


def draw_plots(result_dir: Path, summary: dict) -> dict:
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return {}
    records, _ = load_results(result_dir)
    info = _run_info(result_dir)
    manifest = _manifest(info)
    by_family = defaultdict(list)
    for r in records:
        if r["status"] == "ok":
            by_family[_family(r, manifest)].append(r)
    out = {}
    for key, label, get in (("clearance", "clearance (m)", lambda r: r["metrics"]["clearance_m"]),
                            ("efficiency", "efficiency (catch time / obstacle-free)", lambda r: r.get("efficiency"))):
        fams = sorted(by_family)
        fig, axes = plt.subplots(1, len(fams), figsize=(3.2 * len(fams), 2.6), squeeze=False)
        for ax, fam in zip(axes[0], fams):
            xs = [v for v in (get(r) for r in by_family[fam]) if v is not None and math.isfinite(v)]
            if xs:
                ax.hist(xs, bins=30, color="tab:blue" if key == "efficiency" else "tab:green")
            if key == "clearance":
                ax.axvline(0.0, color="tab:red", lw=1)
            ax.set_title(f"{fam} ({len(xs)})", fontsize=9)
            ax.set_xlabel(label, fontsize=8)
            ax.tick_params(labelsize=7)
        fig.tight_layout()
        name = f"{key}.png"
        fig.savefig(result_dir / name, dpi=90)
        plt.close(fig)
        out[key] = name
    worst = sorted((r for r in records if r["status"] == "ok"), key=_badness)[:WORST]
    scenes = Path(info["scenes"]) if info.get("scenes") else None
    if worst and scenes is not None and scenes.is_dir():
        cols = 4
        rows = math.ceil(len(worst) / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.4 * rows), squeeze=False)
        for ax in axes.flat:
            ax.set_axis_off()
        for ax, rec in zip(axes.flat, worst):
            _thumbnail(ax, rec, scenes / f"{rec['scene']}.yaml")
        fig.tight_layout()
        fig.savefig(result_dir / "worst.png", dpi=80)
        plt.close(fig)
        out["worst"] = "worst.png"
    return out


def _badness(r: dict):
    m = r["metrics"]
    clear = m["clearance_m"] if m["clearance_m"] is not None else math.inf
    return (not m["collided"], m["caught"], clear)


def _thumbnail(ax, rec: dict, scene_path: Path):
    ax.set_axis_on()
    try:
        sc = load_scenario(scene_path)
    except ConfigError:
        ax.set_title(f"{rec['scene']} (scene missing)", fontsize=7)
        return
    track = np.array(rec["track"]) if rec.get("track") else np.zeros((0, 4))
    t_end = float(track[-1, 0]) if len(track) else 0.0
    th = np.linspace(0.0, 2.0 * math.pi, 72)
    for k, t in enumerate(np.linspace(0.0, t_end, 3)):
        for ob in sc.obstacles_at(float(t)):
            c, s = math.cos(ob.orientation), math.sin(ob.orientation)
            n = ob.north + ob.a * np.cos(th) * c - ob.b * np.sin(th) * s
            e = ob.east + ob.a * np.cos(th) * s + ob.b * np.sin(th) * c
            ax.plot(e, n, color="saddlebrown", lw=0.8, alpha=0.3 + 0.35 * k)
    moving = [i for i, ob in enumerate(sc.obstacles) if ob.vn or ob.ve]
    if moving and t_end > 0:
        ts = np.linspace(0.0, t_end, 40)
        paths = [sc.obstacles_at(float(t)) for t in ts]
        for i in moving:
            ax.plot([p[i].east for p in paths], [p[i].north for p in paths], ":", color="saddlebrown", lw=0.8)
    if len(track):
        ax.plot(track[:, 2], track[:, 1], color="black", lw=1.0)
    tg = [sc.target.state(float(t)) for t in np.linspace(0.0, t_end, 30)]
    ax.plot([p.east for p in tg], [p.north for p in tg], color="tab:red", lw=0.8, ls="--")
    ax.plot([sc.start_east], [sc.start_north], "o", color="tab:blue", ms=3)
    ax.plot([tg[-1].east], [tg[-1].north], "x", color="tab:red", ms=4)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)
    m = rec["metrics"]
    flag = "COLLIDED" if m["collided"] else ("not caught" if not m["caught"] else "")
    clear = m["clearance_m"]
    ax.set_title(f"{rec['scene']}\n{flag} clear {clear:.2f} m" if clear is not None else rec["scene"], fontsize=7)
