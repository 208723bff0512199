"""One campaign scene, run and judged: a plain function of the scene file's text, so that any
executor (a local process, a Dask worker on another machine) gives the same record.

The scene is simulated twice with the offline simulator: as written, and with its obstacles
removed (the reference that the efficiency figures divide by). Everything in the record but
`timing` is a deterministic function of the scene text.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import tempfile
import traceback
from collections import Counter
from pathlib import Path

from ..config import ConfigError, load_scenario
from ..simulation.offline import simulate

TRACK_PERIOD_S = 0.5
RECORD_VERSION = 1


def scene_digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def plan_switches(trajectories: list[dict]) -> tuple[int, int]:
    """(number of switches, most switches between one unordered pair of plans)."""
    keys = [(t["kind"], t["obstacle_id"]) for t in trajectories]
    pairs = Counter(frozenset((a, b)) for a, b in zip(keys, keys[1:]) if a != b)
    return max(len(keys) - 1, 0), max(pairs.values(), default=0)


def flickered(max_pair_switches: int) -> bool:
    """Flicker: more than 3 switches between the same pair of plans."""
    return max_pair_switches > 3


def run_scene(text: str, name: str) -> dict:
    """The result record of one scene (never raises for a bad scene: the error is recorded)."""
    record = {"version": RECORD_VERSION, "scene": name, "scene_sha256": scene_digest(text)}
    try:
        with tempfile.TemporaryDirectory(prefix="usv-scene-") as tmp:
            path = Path(tmp) / f"{name}.yaml"
            path.write_text(text)
            scenario = load_scenario(path)
        main = simulate(scenario, keep_log=False, track_period_s=TRACK_PERIOD_S).metrics
        bare = dataclasses.replace(
            scenario, obstacles=(), course_rates=(),
            simulation=dataclasses.replace(scenario.simulation, stop_when_caught_s=0.0))
        ref = simulate(bare, keep_log=False).metrics
    except ConfigError as exc:
        record.update(status="error", error=f"bad scene: {exc}")
        return record
    except Exception as exc:           # a crash of the simulator is a finding, not a stop
        record.update(status="error", error=f"{type(exc).__name__}: {exc}",
                      traceback=traceback.format_exc(limit=8))
        return record
    switches, pair_max = plan_switches(main["trajectories"])
    metrics = {k: main[k] for k in ("caught", "catch_time_s", "collided", "collided_with", "collision_model",
                                    "clearance_m", "min_clearance_m", "trajectories", "saturation_fraction",
                                    "guard_fraction", "shield_fraction", "peak_force_n", "peak_speed_mps",
                                    "peak_desired_speed_mps", "path_length_m", "path_to_catch_m",
                                    "final_distance_m", "non_finite", "sim_time_s")}
    metrics.update(switches=switches, max_pair_switches=pair_max, flicker=flickered(pair_max))
    reference = {k: ref[k] for k in ("caught", "catch_time_s", "path_to_catch_m", "sim_time_s", "non_finite")}
    record.update(status="ok", metrics=metrics, reference=reference,
                  efficiency=_ratio(main["catch_time_s"], ref["catch_time_s"]),
                  path_efficiency=_ratio(main["path_to_catch_m"], ref["path_to_catch_m"]),
                  track=main["track"],
                  timing={"wall_s": main["wall_time_s"], "reference_wall_s": ref["wall_time_s"]})
    return record


def _ratio(x, y):
    if x is None or y is None or y <= 0.0 or not math.isfinite(x) or not math.isfinite(y):
        return None
    return x / y


def comparable(record: dict) -> dict:
    """The record without its wall-clock timing: what must be identical between two runs."""
    return {k: v for k, v in record.items() if k != "timing"}
