"""Mutated configuration files and what the programs make of them (issue 11's config fuzz).

Each case takes a shipped file (vessel, scenario or mission), applies one to three seeded
mutations - keys dropped, renamed, duplicated or added; values retyped, made extreme (NaN, inf,
1e308, huge integers, negative, zero), nested deeply, aliased ("billion laughs", recursive);
bytes re-encoded, flipped or truncated; the path made a directory, a FIFO or a missing file -
and loads the result as the program would. The outcome must be one of:

- a valid load, after which the consumers run briefly without an exception: the Pilot, the
  offline simulation (1 s), the SITL (its settings with the camera's, its streams built and
  packed with pymavlink, a few periods), the daemon's camera settings and Companion (messages
  in, messages out, packed);
- a ConfigError naming the file, and a key path unless the problem is the file itself
  (encoding, syntax, size, nesting).

Anything else is a finding: a traceback while loading ("crash"), a valid load that a consumer
cannot run ("consumer"), an error without file or key, or a case over its time budget ("hang").
Used by tests/test_config_fuzz.py (bounded) and scripts/fuzz_config.py (10^4 cases).
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
import os
import random
import re
import signal
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import yaml

from config_cases import document, shipped

FILE_LEVEL = ("is not UTF-8", "is not valid YAML", "is larger than", "is not a regular file", "cannot be read",
              "nests lists and mappings", "expected a mapping, got")

NASTY = [None, True, False, 0, -1, 1, 2 ** 31, 2 ** 63, 5_000_000_000, 10 ** 400, -(10 ** 400), 0.0, -0.0,
         1e-320, 1e308, -1e308, math.inf, -math.inf, math.nan, "", "x", "control", "udpin:", "MANUAL", "port",
         "0x10", "1e5", "NaN", "-.inf", "2024-13-45", "é" * 300, "x" * 5000, [], [1, 2], [[0, 0]] * 3,
         [math.nan, 1], {}, {"a": 1}, {"north_m": 1}]


#: every key of the sitl: section (docs/sitl.md's example), so that mutations reach them
FULL_SITL = {
    "plant_rate_hz": 200, "home": {"lat_deg": -35.363261, "lon_deg": 149.16523, "alt_m": 584.0},
    "epoch_unix_s": 1735689600, "truth_decimation_s": 0.1,
    "streams": {"heartbeat_hz": 1, "sys_status_hz": 1, "system_time_hz": 1, "pose_hz": "control",
                "gps_raw_int_hz": 5, "servo_output_raw_hz": 10, "vfr_hud_hz": 2},
    "sensors": {"ellipse": {"enabled": True, "rate_hz": 5},
                "ais": {"enabled": True, "rate_hz": 1, "min_length_m": 2.0, "mmsi_base": 990000000},
                "obstacle_distance": {"enabled": True, "rate_hz": 10, "max_range_m": 20, "min_range_m": 0.2,
                                      "noise_m": 0.01},
                "follow_target": {"enabled": True, "rate_hz": 5}},
    "disturbances": {"current": {"north_mps": 0.01, "east_mps": 0.0, "variation_mps": 0.01, "time_constant_s": 60},
                     "wind": {"force_n": 0.1, "from_deg": 30.0, "gust_n": 0.05, "gust_time_constant_s": 2.0,
                              "yaw_arm_m": 0.01},
                     "waves": {"drift_force_n": 0.05, "toward_deg": 90.0, "variation_n": 0.02,
                               "period_min_s": 4, "period_max_s": 30, "components": 8}},
    "noise": {"position_m": 0.01, "heading_deg": 0.5, "velocity_mps": 0.01, "yaw_rate_rad_s": 0.01},
    "faults": {"packet_loss": 0.01, "latency_s": 0.01, "jitter_s": 0.005,
               "pose_dropouts": [{"start_s": 0.2, "end_s": 0.4}],
               "gps_jump": {"at_s": 0.5, "north_m": 3.0, "east_m": 0.0, "duration_s": 5},
               "propeller_failure": {"at_s": 0.7, "propeller": "starboard"}},
    "params": {"SERVO1_FUNCTION": 73, "MOT_SLEWRATE": 0},
}


def bases() -> list[tuple[str, str, dict]]:
    """(kind, name, document) of every shipped file, plus variants that carry every key of the
    sections the shipped files leave out (a full sitl:, waypoints, hull collisions)."""
    out = [(kind, path.name, document(path)) for kind, path in shipped()]
    case1 = next(doc for kind, name, doc in out if name == "paper_sim_case1.yaml")
    full = copy.deepcopy(case1)
    full["sitl"] = copy.deepcopy(FULL_SITL)
    out.append(("scenario", "paper_sim_case1.yaml+sitl", full))
    wp = copy.deepcopy(case1)
    wp["target"] = {"north_m": 11.0, "east_m": 10.0, "hold_s": 0.2, "speed_mps": 0.1,
                    "waypoints": [{"north_m": 12.0, "east_m": 12.0}, {"north_m": 10.0, "east_m": 14.0}]}
    wp["simulation"].update({"collision_model": "hull", "seed": 3, "position_noise_m": 0.01,
                             "heading_noise_deg": 0.2, "stop_after_catch_s": 1.0})
    wp["plant"] = {"scale": {"m11": 1.1, "d2": 0.9}, "thruster_time_constant_s": 0.05,
                   "current": {"north_mps": 0.01, "east_mps": 0.0}}
    wp["estimator"] = {"estimate_current": True, "current_sigma": 0.01, "heading_sigma_deg": 0.2}
    out.append(("scenario", "paper_sim_case1.yaml+waypoints", wp))
    return out


@dataclass
class Case:
    """One mutated file: where it is, what was done and what came of it."""

    kind: str
    base: str
    mutations: list = field(default_factory=list)
    path: Optional[Path] = None
    text_level: bool = False       # mutated as bytes/text (a key path may not apply)
    outcome: str = ""              # valid | error | crash | consumer | hang | no-file | no-key
    detail: str = ""
    seconds: float = 0.0


# --- mutations of the document ------------------------------------------------------------
def _paths(node, prefix=()):
    """Every (container, key) pair in a document."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield node, k, prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield node, i, prefix + (i,)
            yield from _paths(v, prefix + (i,))


def _deep_text(text: str) -> str:
    """Replace each __DEEP_n__ marker by n nested flow lists and mappings."""
    def nest(m):
        n = int(m.group(1))
        opens = "".join("[" if i % 3 else "{k: " for i in range(n))
        closes = "".join("]" if i % 3 else "}" for i in reversed(range(n)))
        return opens + "1" + closes
    return re.sub(r"__DEEP_(\d+)__", nest, text)


def mutate_doc(doc: dict, rng: random.Random) -> tuple[dict, str]:
    doc = copy.deepcopy(doc)
    spots = list(_paths(doc))
    if not spots:
        return doc, "none"
    container, key, path = rng.choice(spots)
    where = ".".join(str(p) for p in path)
    op = rng.choice(["drop", "retype", "retype", "extreme", "extreme", "rename", "add", "duplicate_item",
                     "empty", "deep", "swap", "scale"])
    value = container[key]
    if op == "drop":
        del container[key]
    elif op == "retype":
        container[key] = copy.deepcopy(rng.choice(NASTY))
    elif op == "extreme":
        numeric = [(c, k, p) for c, k, p in spots if isinstance(c[k], (int, float)) and not isinstance(c[k], bool)]
        if numeric:
            container, key, path = rng.choice(numeric)
            where = ".".join(str(p) for p in path)
            x = container[key]
            xf = float(x) if abs(x) < 1e300 else 1e300
            container[key] = rng.choice([0, -x, xf * 1e6, xf * 1e-6, 1e308, -1e308, math.nan, math.inf,
                                         10 ** 400, 2 ** 64, -1, xf + 1e-9, 1e-300])
    elif op == "rename" and isinstance(container, dict):
        container[str(key) + rng.choice(["_", "s", "x", "_deg", "_rad"])] = container.pop(key)
    elif op == "add":
        target = rng.choice([c for c, _, _ in spots if isinstance(c, dict)] or [doc])
        target[rng.choice(["extra", "north_m", "inflation_m", "hull_margin_m", "yaw_deg", "yaw_rad",
                           "speed_mps", "course_deg", "velocity", "waypoints", "id", "camera", "sitl",
                           "dt_s", "seed"])] = copy.deepcopy(rng.choice(NASTY + [1.0, 0.5, 3]))
    elif op == "duplicate_item":
        lists = [c for c, _, _ in spots if isinstance(c, list) and c]
        if lists:
            lst = rng.choice(lists)
            lst.append(copy.deepcopy(rng.choice(lst)))
    elif op == "empty":
        container[key] = {} if isinstance(value, dict) else [] if isinstance(value, list) else None
    elif op == "deep":                              # written as flow text after dumping
        container[key] = f"__DEEP_{rng.choice([5, 38, 41, 100, 1000, 100000])}__"
    elif op == "swap" and isinstance(container, dict) and len(container) > 1:
        other = rng.choice([k for k in container if k != key])
        container[key], container[other] = container[other], container[key]
    elif op == "scale":
        container[key] = [value] * rng.choice([2, 50, 2000]) if not isinstance(value, dict) else value
    return doc, f"{op}@{where}"


# --- mutations of the text and bytes ------------------------------------------------------
def laughs(levels: int) -> str:
    items = ["&l0 [" + ",".join(['"lol"'] * 9) + "]"]
    items += [f"&l{i} [" + ",".join([f"*l{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "[" + ", ".join(items) + "]"


def mutate_text(text: str, rng: random.Random) -> tuple[bytes, str]:
    lines = text.splitlines(keepends=True)
    op = rng.choice(["dup_line", "dup_line", "del_line", "laughs", "recursive", "alias_section", "latin1",
                     "utf16", "flip", "nul", "truncate", "bom", "indent", "tabs", "huge", "docs"])
    if op == "dup_line" and lines:
        i = rng.randrange(len(lines))
        lines.insert(i, lines[i])
    elif op == "del_line" and lines:
        del lines[rng.randrange(len(lines))]
    elif op == "laughs":
        lines.append("description: " + laughs(rng.choice([3, 6, 9])) + "\n")
    elif op == "recursive":
        lines.append(rng.choice(["extra: &r [*r]\n", "planner: &p {dwell_s: *p}\n", "controller: &c [1, [*c]]\n"]))
    elif op == "alias_section":
        lines.insert(0, "x0: &anchor {lambda1: 1.0, id: 3}\n")
        lines.append(rng.choice(["controller: *anchor\n", "planner: *anchor\n", "link: *anchor\n",
                                 "model: *anchor\n", "y: [*anchor, *anchor]\n"]))
    elif op == "indent" and lines:
        i = rng.randrange(len(lines))
        lines[i] = " " * rng.choice([1, 3, 7]) + lines[i]
    elif op == "tabs" and lines:
        i = rng.randrange(len(lines))
        lines[i] = "\t" + lines[i]
    elif op == "docs":
        lines.append("---\nname: two\n")
    text = "".join(lines)
    data = text.encode("utf-8")
    if op == "latin1":
        data = (text + "description: caf\xe9\n").encode("latin-1")
    elif op == "utf16":
        data = text.encode("utf-16")
    elif op == "flip" and data:
        b = bytearray(data)
        for _ in range(rng.randint(1, 3)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        data = bytes(b)
    elif op == "nul" and data:
        i = rng.randrange(len(data))
        data = data[:i] + b"\x00" + data[i:]
    elif op == "truncate" and data:
        data = data[:rng.randrange(len(data))]
    elif op == "bom":
        data = b"\xef\xbb\xbf" + data
    elif op == "huge":
        data += b"# " + b"x" * (1 << 20) + b"\n"
    return data, op


# --- running a case -----------------------------------------------------------------------
class _Timeout(Exception):
    pass


@contextmanager
def time_limit(seconds: float):
    """SIGALRM-based limit (main thread, Unix); no limit elsewhere."""
    if not hasattr(signal, "setitimer"):
        yield
        return

    def _fire(signum, frame):
        raise _Timeout()
    old = signal.signal(signal.SIGALRM, _fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def loaders():
    from usv_companion.config import load_scenario, load_vessel
    from usv_companion.daemon.mission import load_mission
    return {"vessel": load_vessel, "scenario": load_scenario, "mission": load_mission}


def make_cases(n: int, seed: int, folder: Path) -> list[Case]:
    """`n` seeded mutated files written under `folder` (plus a few bad paths)."""
    rng = random.Random(seed)
    docs = bases()
    folder.mkdir(parents=True, exist_ok=True)
    cases = []
    for i in range(n):
        kind, name, doc = docs[i % len(docs)]
        case = Case(kind, name)
        target = folder / f"case{i:05d}_{kind}.yaml"
        roll = rng.random()
        if roll < 0.01:
            special = rng.choice(["dir", "fifo", "missing", "devnull"])
            case.mutations.append(f"path:{special}")
            case.text_level = True
            if special == "dir":
                target.mkdir()
            elif special == "fifo" and hasattr(os, "mkfifo"):
                os.mkfifo(target)
            elif special == "devnull":
                target = Path(os.devnull)
            case.path = target
            cases.append(case)
            continue
        text_mutation = rng.random() < 0.3
        for _ in range(rng.choice([1, 1, 2, 3])):
            if rng.random() < 0.7 or not (text_mutation or case.mutations):
                doc, what = mutate_doc(doc, rng)
                case.mutations.append(what)
        text = _deep_text(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True, width=100))
        data = text.encode("utf-8")
        if text_mutation:
            data, what = mutate_text(text, rng)
            case.mutations.append(f"text:{what}")
            case.text_level = True
        target.write_bytes(data)
        case.path = target
        cases.append(case)
    return cases


def run_case(case: Case, consumers: bool = True, limit_s: float = 20.0) -> Case:
    """Load the case in-process (and run its consumers if valid); fills outcome and detail."""
    from usv_companion.config import ConfigError
    t0 = time.perf_counter()
    level = logging.getLogger("usv_companion").level
    logging.getLogger("usv_companion").setLevel(logging.ERROR)
    try:
        with time_limit(limit_s):
            try:
                obj = loaders()[case.kind](case.path)
            except ConfigError as exc:
                case.outcome, case.detail = _judge_error(case, exc), str(exc)[:300]
            else:
                case.outcome = "valid"
                if consumers:
                    try:
                        consume(case.kind, obj)
                    except ConfigError as exc:      # checked later by the simulator (camera, params)
                        case.outcome, case.detail = _judge_error(case, exc), "usv-sitl: " + str(exc)[:300]
                    except _Timeout:
                        raise
                    except Exception:               # noqa: BLE001 - the finding itself
                        case.outcome, case.detail = "consumer", traceback.format_exc(limit=-4)[-1500:]
    except _Timeout:
        case.outcome, case.detail = "hang", f"over {limit_s} s"
    except Exception:                               # noqa: BLE001
        case.outcome, case.detail = "crash", traceback.format_exc(limit=-4)[-1500:]
    finally:
        logging.getLogger("usv_companion").setLevel(level)
    case.seconds = time.perf_counter() - t0
    return case


def _judge_error(case: Case, exc) -> str:
    if not exc.file:
        return "no-file"
    # the file itself, or a file it refers to (a mutated `vessel:` path) that cannot be read
    named = exc.file == str(case.path) or "cannot be read" in exc.expected or "regular file" in exc.expected
    if not named:
        return "no-file"
    if not exc.key and not case.text_level and not any(w in exc.expected for w in FILE_LEVEL):
        return "no-key"
    return "error"


# --- the consumers of a valid file --------------------------------------------------------
def consume(kind: str, obj) -> None:
    {"vessel": _pilot_steps, "scenario": _simulate_and_sitl, "mission": _companion}[kind](obj)


def _pilot_steps(vessel) -> None:
    from usv_companion.core.pilot import Pilot, PilotConfig
    from usv_companion.core.types import EllipseObstacle, Pose, TargetState
    pilot = Pilot(PilotConfig(vessel=vessel))
    ob = EllipseObstacle(1, 2.0, 0.2, 0.5, 0.3)
    for i in range(100):            # at 100 Hz: the vessel file allows time constants from 0.01 s
        pilot.step(i * 0.01, Pose(0.002 * i, 0.0, 0.0), TargetState(5.0, 0.0, 0.0, 0.0), [ob])


def _simulate_and_sitl(sc) -> None:
    from usv_companion.simulation.offline import simulate
    sim = dataclasses.replace(sc.simulation, duration_s=min(sc.simulation.duration_s, 1.0))
    simulate(dataclasses.replace(sc, simulation=sim), keep_log=False)
    from sitl import telemetry
    from sitl.config import sitl_config
    from sitl.runner import Runner
    from usv_companion.mavlink import dialect as d
    cfg = sitl_config(sc)
    runner = Runner(sc, cfg, sc.simulation.seed, [], lockstep=True)
    mav = d.MAVLink(None, srcSystem=1, srcComponent=1)
    try:
        for _ in range(3):
            for mid in telemetry.STREAMS:
                for m in runner.build(mid):
                    m.pack(mav)
            runner.advance()
    finally:
        runner.close()


def _companion(mission) -> None:
    from usv_companion.daemon.companion import Companion
    from usv_companion.mavlink import dialect as d
    if mission.inputs.camera is not None:          # as `usv-companion check` and `run` read it
        from usv_companion.config import Section
        from usv_companion.vision import camera_config_from
        camera_config_from(Section(mission.inputs.camera, mission.source, "inputs.camera"),
                           Path(mission.source).parent)
    comp = Companion(mission)
    tx = d.MAVLink(None, srcSystem=mission.link.target_system, srcComponent=mission.link.target_component or 1)
    rx = d.MAVLink(None)
    out_mav = d.MAVLink(None, srcSystem=mission.link.system_id, srcComponent=mission.link.component_id)

    def wire(msg):
        return rx.parse_buffer(msg.pack(tx))[0]
    msgs = [d.MAVLink_heartbeat_message(d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA, 129, 0, 4, 3),
            d.MAVLink_home_position_message(-353632610, 1491652300, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0)]
    for i in range(5):
        t = 0.05 * i
        msgs.append(d.MAVLink_odometry_message(int(t * 1e6), 1, 12, 0.01 * i, 0.0, 0.0, [1, 0, 0, 0], 0, 0, 0, 0, 0,
                                               0, [math.nan] * 21, [math.nan] * 21, 0, 0, 100))
        msgs.append(d.MAVLink_local_position_ned_message(int(t * 1000), 0.01 * i, 0, 0, 0, 0, 0))
        msgs.append(d.MAVLink_attitude_message(int(t * 1000), 0, 0, 0, 0, 0, 0))
    out = []
    for i, m in enumerate(msgs):
        out += comp.on_message(wire(m), 100.0 + 0.05 * i)
        out += comp.on_tick(100.0 + 0.05 * i)
    out += comp.on_stop(101.0)
    for o in out:
        mav_sys = o.source_system if getattr(o, "source_system", None) else mission.link.system_id
        out_mav.srcSystem = mav_sys
        o.msg.pack(out_mav)


def summary(cases: list[Case]) -> dict:
    counts: dict[str, int] = {}
    for c in cases:
        counts[c.outcome] = counts.get(c.outcome, 0) + 1
    return counts
