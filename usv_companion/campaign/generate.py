"""`usv-companion campaign generate`: N valid, feasible scenario files, byte-identical for a seed.

Scene i draws from its own generator, seeded by (seed, i), so a scene does not depend on how
many others are generated; families are assigned round-robin in the order given. Each draw is
written as YAML, loaded back with the project's own loader (so every file is valid), checked by
`feasibility.problems`, and redrawn from the same generator until it passes. A `manifest.json`
lists every scene with its family, kind, vessel profile and drawn parameters.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Iterable, Optional

import numpy as np
import yaml

from ..config import load_scenario
from .families import FAMILIES, Layout, Redraw
from .feasibility import problems

MAX_DRAWS = 200
MANIFEST = "manifest.json"
STOP_AFTER_CATCH_S = 5.0


def _r(x: float, nd: int = 4) -> float:
    """Rounded for the file (and so that the file is the scene: no hidden digits)."""
    v = round(float(x), nd)
    return 0.0 if v == 0.0 else v


def scene_mapping(lay: Layout, name: str, bearing: float, seed: int) -> dict:
    """The scenario file's mapping: the course-frame layout turned to `bearing` (rad from north)."""
    p = lay.profile
    cb, sb = math.cos(bearing), math.sin(bearing)

    def ned(x, y):
        return x * cb - y * sb, x * sb + y * cb

    obstacles = []
    for i, ob in enumerate(lay.obstacles, start=1):
        n, e = ned(ob.x, ob.y)
        item = {"id": i, "north_m": _r(n), "east_m": _r(e), "semi_major_m": _r(max(ob.a, ob.b)),
                "semi_minor_m": _r(min(ob.a, ob.b)),
                "orientation_deg": _r(math.degrees(ob.phi + bearing + (math.pi / 2 if ob.b > ob.a else 0.0)) % 180.0, 3)}
        if ob.vx or ob.vy:
            vn, ve = ned(ob.vx, ob.vy)
            item["velocity"] = {"north_mps": _r(vn, 5), "east_mps": _r(ve, 5)}
        if ob.spin:
            item["turn_rate_deg_s"] = _r(math.degrees(ob.spin), 4)
        if ob.course_rate:
            item["course_rate_deg_s"] = _r(math.degrees(ob.course_rate), 4)
        obstacles.append(item)
    tg = lay.target
    tn, te = ned(tg.x, tg.y)
    target = {"north_m": _r(tn), "east_m": _r(te)}
    if tg.hold_s:
        target["hold_s"] = _r(tg.hold_s, 3)
    if tg.form == "velocity":
        vn, ve = ned(tg.vx, tg.vy)
        target["velocity"] = {"north_mps": _r(vn, 5), "east_mps": _r(ve, 5)}
    elif tg.form == "course":
        target["speed_mps"] = _r(tg.speed, 5)
        target["course_deg"] = _r(math.degrees(math.atan2(tg.vy, tg.vx) + bearing) % 360.0, 3)
    elif tg.form == "waypoints":
        target["speed_mps"] = _r(tg.speed, 5)
        target["waypoints"] = [dict(zip(("north_m", "east_m"), map(_r, ned(x, y)))) for x, y in tg.waypoints]
    planner = {"speed_cap_mps": p.speed_cap_mps}
    if p.hull_margin_m is None:
        planner["inflation_m"] = 0.0
    else:
        planner["hull_margin_m"] = p.hull_margin_m
    duration = 4.0 * lay.distance / p.speed_cap_mps + 60.0 + tg.hold_s
    sim = {"duration_s": _r(duration, 1), "dt_s": p.dt_s, "control_period_s": p.control_period_s,
           "seed": seed, "catch_radius_m": p.catch_radius_m, "collision_model": p.collision_model,
           "stop_after_catch_s": STOP_AFTER_CATCH_S}
    doc = {"name": name,
           "description": f"campaign scene: family {lay.family}, kind {lay.kind}, vessel profile {p.name}",
           "vessel": p.vessel(),
           "start": {"north_m": 0.0, "east_m": 0.0,
                     "yaw_deg": _r(math.degrees(lay.start_heading + bearing) % 360.0, 3)},
           "target": target, "obstacles": obstacles, "planner": planner}
    if p.controller:
        doc["controller"] = dict(p.controller)
    if lay.realistic:
        real = lay.realistic
        sim["position_noise_m"] = _r(real["position_noise_m"], 5)
        sim["heading_noise_deg"] = _r(real["heading_noise_deg"], 4)
        cn, ce = ned(real["current_x"], real["current_y"])
        doc["estimator"] = {"position_sigma_m": sim["position_noise_m"],
                            "heading_sigma_deg": sim["heading_noise_deg"], "estimate_current": True}
        doc["plant"] = {"scale": real["scale"], "thruster_time_constant_s": _r(real["lag_s"], 4),
                        "current": {"north_mps": _r(cn, 5), "east_mps": _r(ce, 5)}}
    doc["simulation"] = sim
    return doc


def dump(doc: dict) -> str:
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=110)


def draw_scene(seed: int, index: int, family: str, out_dir: Path, k: int = 0) -> tuple[str, dict]:
    """(file name, manifest entry) of scene `index`, the k-th of its family; the file is
    written to `out_dir`."""
    rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(index,)))
    name = f"s{seed}_{index:05d}_{family}"
    reasons: dict[str, int] = {}
    for draw in range(MAX_DRAWS):
        try:
            lay = FAMILIES[family](rng, k)
        except Redraw as exc:
            reasons[str(exc)] = reasons.get(str(exc), 0) + 1
            continue
        bearing = float(rng.uniform(-math.pi, math.pi))
        text = dump(scene_mapping(lay, name, bearing, seed=int(rng.integers(0, 2 ** 31 - 1))))
        path = out_dir / f"{name}.yaml"
        tmp = out_dir / f".{name}.yaml.tmp"
        tmp.write_text(text)
        scenario = load_scenario(tmp)
        why = problems(scenario, lay.profile.inflation_m(), lay.profile.scale_m,
                       lay.start_margin, lay.target_margin)
        if why:
            tmp.unlink()
            key = why[0].split(" at ")[0]
            reasons[key] = reasons.get(key, 0) + 1
            continue
        os.replace(tmp, path)
        entry = {"file": path.name, "name": name, "family": family, "kind": lay.kind,
                 "profile": lay.profile.name, "draws": draw + 1, "params": lay.params}
        return path.name, entry
    raise RuntimeError(f"scene {index} ({family}): no feasible draw in {MAX_DRAWS} ({reasons})")


def generate(seed: int, count: int, out_dir: Path, families: Optional[Iterable[str]] = None,
             progress=None) -> dict:
    """Write `count` scenes and the manifest; returns the manifest."""
    fams = list(families) if families else list(FAMILIES)
    unknown = [f for f in fams if f not in FAMILIES]
    if unknown:
        raise ValueError(f"unknown famil{'y' if len(unknown) == 1 else 'ies'} {', '.join(unknown)} "
                         f"(choose from {', '.join(FAMILIES)})")
    out_dir.mkdir(parents=True, exist_ok=True)
    entries = []
    for i in range(count):
        _, entry = draw_scene(seed, i, fams[i % len(fams)], out_dir, i // len(fams))
        entries.append(entry)
        if progress:
            progress(i + 1, count)
    manifest = {"generator": "usv-companion campaign generate", "seed": seed, "count": count,
                "families": fams, "scenes": entries}
    fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=".manifest")
    with os.fdopen(fd, "w") as fh:
        fh.write(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, out_dir / MANIFEST)
    return manifest
