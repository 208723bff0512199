"""Configuration test cases derived from the schema, for tests/test_config_schema.py, the fuzz
test and scripts/fuzz_config.py: the shipped files as documents, every numeric key's path, and
setting a value at a path (creating what the path needs on the way)."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import yaml

ROOT = Path(__file__).resolve().parent.parent
VESSELS = ROOT / "config" / "vessels"
SCENARIOS = ROOT / "config" / "scenarios"
MISSIONS = ROOT / "config" / "missions"


def shipped() -> list[tuple[str, Path]]:
    """(kind, path) of every shipped configuration file."""
    return ([("vessel", p) for p in sorted(VESSELS.glob("*.yaml"))]
            + [("scenario", p) for p in sorted(SCENARIOS.glob("*.yaml"))]
            + [("mission", p) for p in sorted(MISSIONS.glob("*.yaml"))])


def document(path: Path) -> dict:
    """A shipped file as a document, its `vessel:` reference and log directory made absolute
    (so that a copy can be written anywhere)."""
    doc = yaml.safe_load(path.read_text())
    if isinstance(doc.get("vessel"), str):
        doc["vessel"] = str((path.parent / doc["vessel"]).resolve())
    logs = doc.get("logs")
    if isinstance(logs, dict) and isinstance(logs.get("directory"), str):
        logs["directory"] = str((path.parent / logs["directory"]).resolve())
    return doc


def top_records():
    """kind -> (top-level Record, a shipped file to start from)."""
    from usv_companion.config import pilot, scenario
    from usv_companion.daemon import mission
    return {"vessel": (pilot.VESSEL, VESSELS / "paper_usv.yaml"),
            "scenario": (scenario.SCENARIO, SCENARIOS / "paper_sim_case1.yaml"),
            "mission": (mission.MISSION, MISSIONS / "ardupilot_boat.yaml")}


@dataclass(frozen=True)
class NumericKey:
    kind: str                      # vessel | scenario | mission
    parts: tuple                   # path: str keys and int list indices
    spec: Any                      # Num, Int or Angle
    fillers: tuple                 # (depth, value) to create where a list must have an item
    alternatives: tuple = ()       # other spellings of the last key, removed before setting

    @property
    def path(self) -> str:
        out = ""
        for p in self.parts:
            out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
        return out

    def outside(self) -> list:
        """Out-of-range values in the unit of this spelling."""
        from usv_companion.config.schema import Angle
        values = self.spec.outside()
        if isinstance(self.spec, Angle) and "_rad" in self.parts[-1]:
            values = [v * math.pi / 180.0 for v in values]
        return values


def numeric_keys() -> Iterator[NumericKey]:
    """Every numeric key of every file kind, with each of its spellings."""
    for kind, (record, _) in top_records().items():
        yield from _walk(kind, record, (), ())


def _walk(kind, record, parts, fillers):
    from usv_companion.config.schema import Angle, Int, Items, Names, Num, Pair, Record, Sub
    for name, spec in record.keys.items():
        keys = spec.keys(name)
        if isinstance(spec, Sub):
            yield from _walk(kind, spec.record, parts + (keys[0],), fillers)
        elif isinstance(spec, Items) and isinstance(spec.item, Record):
            example = spec.example if spec.example is not None else example_of(spec.item)
            yield from _walk(kind, spec.item, parts + (keys[0], 0), fillers + ((len(parts) + 1, example),))
        elif isinstance(spec, Items) and isinstance(spec.item, Pair):
            pair = [spec.item.first.range.inside(), spec.item.second.range.inside()]
            for i, sub in enumerate((spec.item.first, spec.item.second)):
                yield NumericKey(kind, parts + (keys[0], 0, i), sub, fillers + ((len(parts) + 1, pair),))
        elif isinstance(spec, Names) and isinstance(spec.value, (Num, Int)):
            yield NumericKey(kind, parts + (keys[0], spec.example), spec.value, fillers)
        elif isinstance(spec, (Num, Int)):
            for k in keys:
                others = tuple(x for x in keys if x != k)
                if isinstance(spec, Angle) or k == keys[0]:
                    yield NumericKey(kind, parts + (k,), spec, fillers, others)


def example_of(record) -> dict:
    """A minimal valid mapping for `record`: its required keys, each with a value in range."""
    from usv_companion.config.schema import REQUIRED, Choice, Int, Num
    out = {}
    for name, spec in record.keys.items():
        if record.default(name) is not REQUIRED:
            continue
        key = spec.keys(name)[0]
        if isinstance(spec, (Num, Int)):
            v = spec.range.inside()
            out[key] = int(v) if isinstance(spec, Int) else v
        elif isinstance(spec, Choice):
            out[key] = spec.options[0]
    return out


def set_path(doc: dict, key: NumericKey, value) -> dict:
    """A copy of `doc` with `value` at `key`'s path, creating mappings and list items on the way."""
    doc = copy.deepcopy(doc)
    fill = dict(key.fillers)
    node = doc
    parts = key.parts
    for depth, part in enumerate(parts[:-1]):
        nxt = parts[depth + 1]
        if isinstance(part, int):
            while len(node) <= part:
                node.append(copy.deepcopy(fill[depth]) if depth in fill else {})
            if not isinstance(node[part], (dict, list)):
                node[part] = [] if isinstance(nxt, int) else {}
            node = node[part]
        else:
            want = list if isinstance(nxt, int) else dict
            if not isinstance(node.get(part), want):
                node[part] = want()
            node = node[part]
    last = parts[-1]
    if isinstance(last, int):
        while len(node) <= last:
            node.append(0.0)
        node[last] = value
    else:
        for other in key.alternatives:
            node.pop(other, None)
        node[last] = value
    return doc
