"""The declarative schema: one `Record` per YAML section, one `Spec` per key.

A spec states the key's type, range, unit and meaning; its default comes from the dataclass the
record builds (written once, in the dataclass) unless the spec gives one. From the same objects
come the loader (`Record.read`, `Record.build`), the error messages (`FILE: key.path: what was
expected`) and the tables of docs/configuration.md (`reference.py`).

    PLANNER = Record(PlannerConfig, {
        "transition_s": Num("[0.01, 60]", "s", "ramp and blend period (Eqs. 5-6, 20-22)"),
        ...
    }, checks=[Below("guard_exit_rad", "guard_enter_rad")])

Ranges are intervals: `[a, b]` includes both ends, `(a, b]` excludes a. A dataclass field named
`*_rad` (or `*_rad_s`) is an `Angle`: YAML gives it as `*_deg` (`*_deg_s`) or `*_rad`, and the
range is written in degrees. Reading checks every key given (type and range) before it reports
a missing one, then the cross-field checks, so an error names the key the user wrote.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any, Callable, Iterable, Optional, Sequence

from .errors import ConfigError, shown
from .section import Section, as_finite


class _Marker:
    def __init__(self, name: str):
        self.name = name

    def __repr__(self) -> str:
        return self.name


REQUIRED = _Marker("required")
FROM_FIELD = _Marker("the dataclass default")

FLOAT32_MAX = 3.4028234663852886e38


def fmt(x: float) -> str:
    """A number as the docs and messages write it."""
    if x == math.inf:
        return "inf"
    if x == -math.inf:
        return "-inf"
    if x == int(x) and abs(x) < 1e16:
        digits = str(int(x))
        head = digits.rstrip("0")
        if len(digits) - len(head) >= 5 and len(head.lstrip("-")) == 1:
            return f"{head}e{len(digits) - len(head)}"            # 100000 -> 1e5
        return digits
    return f"{x:.6g}"


@dataclasses.dataclass(frozen=True)
class Range:
    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False

    _RX = re.compile(r"^\s*([\[(])\s*([^,\s]+)\s*,\s*([^\])\s]+)\s*([\])])\s*$")

    @classmethod
    def parse(cls, text: str) -> "Range":
        m = cls._RX.match(text)
        if not m:
            raise ValueError(f"not an interval: {text!r}")
        lo, hi = float(m.group(2)), float(m.group(3))
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"an interval needs finite ends, low < high: {text!r}")
        return cls(lo, hi, m.group(1) == "(", m.group(4) == ")")

    def __contains__(self, x: float) -> bool:
        above = x > self.lo if self.lo_open else x >= self.lo
        below = x < self.hi if self.hi_open else x <= self.hi
        return above and below

    def scaled(self, k: float) -> "Range":
        return Range(self.lo * k, self.hi * k, self.lo_open, self.hi_open)

    def words(self) -> str:
        """As a message says it: 'from 0 to 1', '> 0 and <= 60'."""
        if not self.lo_open and not self.hi_open:
            return f"from {fmt(self.lo)} to {fmt(self.hi)}"
        lo = f"> {fmt(self.lo)}" if self.lo_open else f">= {fmt(self.lo)}"
        hi = f"< {fmt(self.hi)}" if self.hi_open else f"<= {fmt(self.hi)}"
        return f"{lo} and {hi}"

    def doc(self) -> str:
        return f"{'(' if self.lo_open else '['}{fmt(self.lo)}, {fmt(self.hi)}{')' if self.hi_open else ']'}"

    def outside(self, integer: bool = False) -> list[float]:
        """Values just and well outside the range (for the generated out-of-range test)."""
        if integer:
            return [self.lo - 1, self.hi + 1]
        out = [self.lo - max(abs(self.lo), 1.0), self.hi + max(abs(self.hi), 1.0)]
        if self.lo_open:
            out.append(self.lo)
        elif self.lo > 0:
            out.append(self.lo / 2)
        if self.hi_open:
            out.append(self.hi)
        return out

    def inside(self) -> float:
        """A value in the range (examples)."""
        if 1.0 in self:
            return 1.0
        if 0.0 in self:
            return 0.0
        return (self.lo + self.hi) / 2


class Spec:
    """One key: its meaning, its default, its YAML spelling(s) and how a value is checked."""

    kind = "value"
    unit = ""

    def __init__(self, meaning: str = "", default: Any = FROM_FIELD, *, key: Optional[str] = None,
                 default_doc: Optional[str] = None, nullable: bool = False):
        self.meaning, self.default, self.key = meaning, default, key
        self.default_doc, self.nullable = default_doc, nullable

    def keys(self, name: str) -> tuple[str, ...]:
        """The YAML keys this value may be given as (the first is the documented one)."""
        return (self.key or name,)

    def read(self, raw: Any, file: str, path: str, given: str) -> Any:
        if raw is None and self.nullable:
            return None
        return self.check(raw, file, path, given)

    def check(self, raw: Any, file: str, path: str, given: str) -> Any:
        return raw

    def absent(self, default: Any, file: str, path: str) -> Any:
        """The value when the key is not given: `default` (already resolved)."""
        return default

    # --- docs -----------------------------------------------------------------------------
    def doc_range(self) -> str:
        return self.kind

    def doc_default(self, default: Any) -> str:
        if self.default_doc is not None:
            return self.default_doc
        return _doc_value(default)


def _doc_value(v: Any) -> str:
    if v is REQUIRED:
        return "required"
    if v is None:
        return "none"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return fmt(v)
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_doc_value(x) for x in v) + "]" if v else "[]"
    if isinstance(v, str):
        return f"`{v}`" if v else '""'
    return str(v)


class Num(Spec):
    """A finite real number in `range` (an interval string), in `unit`."""

    kind = "number"

    def __init__(self, range: str, unit: str = "", meaning: str = "", default: Any = FROM_FIELD, *,
                 special: Optional[dict] = None, **kw):
        super().__init__(meaning, default, **kw)
        self.range, self.unit, self.special = Range.parse(range), unit, special or {}

    def _unit(self) -> str:
        return f" ({self.unit})" if self.unit else ""

    def _expect(self, rng: Range, unit: str, finite: bool = False) -> str:
        words = f"a {'finite ' if finite else ''}number {rng.words()}{unit}"
        if self.special:
            words = " or ".join(f"'{k}'" for k in self.special) + " or " + words
        if self.nullable:
            words = "null or " + words
        return words

    def check(self, raw, file, path, given):
        if isinstance(raw, str) and raw in self.special:
            return self.special[raw]
        return self._number(raw, file, path, self.range, self._unit(), 1.0)

    def _number(self, raw, file, path, rng: Range, unit: str, scale: float) -> float:
        x = as_finite(raw)
        if x is None:
            what = ("an integer too large for a float" if isinstance(raw, int) and not isinstance(raw, bool)
                    else shown(raw))
            raise ConfigError(file, path, f"expected {self._expect(rng, unit, finite=True)}, got {what}")
        if x not in rng:
            raise ConfigError(file, path, f"expected {self._expect(rng, unit)}, got {shown(raw)}")
        return x * scale

    def doc_range(self) -> str:
        out = self.range.doc()
        if self.special:
            out = ", ".join(f"`{k}`" for k in self.special) + " or " + out
        return out

    def outside(self) -> list:
        return self.range.outside()


class Angle(Num):
    """An angle (or angular rate) in radians in the code; YAML `*_deg` or `*_rad`. The range is
    in degrees (degrees per second for a rate)."""

    def __init__(self, range: str, meaning: str = "", default: Any = FROM_FIELD, **kw):
        super().__init__(range, "deg", meaning, default, **kw)

    @staticmethod
    def _stem(name: str) -> tuple[str, str]:
        for suffix in ("_rad_s", "_rad"):
            if name.endswith(suffix):
                return name[:-len(suffix)], suffix.replace("_rad", "")
        raise ValueError(f"an Angle's field name ends with _rad or _rad_s: {name}")

    def keys(self, name):
        stem, rate = self._stem(self.key or name)
        return (f"{stem}_deg{rate}", f"{stem}_rad{rate}")

    def check(self, raw, file, path, given):
        rate = "/s" if given.endswith("_s") else ""
        if "_deg" in given.rsplit(".", 1)[-1]:
            return self._number(raw, file, path, self.range, f" (deg{rate})", math.pi / 180.0)
        return self._number(raw, file, path, self.range.scaled(math.pi / 180.0), f" (rad{rate})", 1.0)

    def doc_default(self, default):
        if self.default_doc is not None:
            return self.default_doc
        if isinstance(default, float):
            return fmt(round(math.degrees(default), 9))
        return _doc_value(default)


class Int(Spec):
    """A whole number in `range` (YAML integers only: 1.0 and true are not integers)."""

    kind = "integer"

    def __init__(self, range: str, meaning: str = "", default: Any = FROM_FIELD, unit: str = "", **kw):
        super().__init__(meaning, default, **kw)
        self.range, self.unit = Range.parse(range), unit

    def check(self, raw, file, path, given):
        rng = self.range
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ConfigError(file, path, f"expected an integer {rng.words()}, got {shown(raw)}")
        if raw not in rng:
            raise ConfigError(file, path, f"expected an integer {rng.words()}, got {shown(raw)}")
        return raw

    def doc_range(self) -> str:
        return f"integer {self.range.doc()}"

    def outside(self) -> list:
        return self.range.outside(integer=True)


class Flag(Spec):
    kind = "true, false"

    def check(self, raw, file, path, given):
        if not isinstance(raw, bool):
            raise ConfigError(file, path, f"expected true or false, got {shown(raw)}")
        return raw


class Text(Spec):
    """A string of at most `max_len` characters (`nonempty`: at least one)."""

    kind = "text"

    def __init__(self, meaning: str = "", default: Any = FROM_FIELD, *, max_len: int = 200,
                 nonempty: bool = False, **kw):
        super().__init__(meaning, default, **kw)
        self.max_len, self.nonempty = max_len, nonempty

    def check(self, raw, file, path, given):
        if not isinstance(raw, str):
            raise ConfigError(file, path, f"expected a string{' or null' if self.nullable else ''}, got {shown(raw)}")
        if len(raw) > self.max_len:
            raise ConfigError(file, path, f"expected at most {self.max_len} characters, got {len(raw)}")
        if self.nonempty and not raw.strip():
            raise ConfigError(file, path, "expected a non-empty string")
        return raw


class Choice(Spec):
    def __init__(self, options: Sequence[str], meaning: str = "", default: Any = FROM_FIELD, **kw):
        super().__init__(meaning, default, **kw)
        self.options = tuple(options)

    def check(self, raw, file, path, given):
        if not isinstance(raw, str) or raw not in self.options:
            raise ConfigError(file, path, f"expected one of {', '.join(self.options)}, got {shown(raw)}")
        return raw

    def doc_range(self) -> str:
        return ", ".join(f"`{o}`" for o in self.options)


class Raw(Spec):
    """A mapping passed on unchecked: another part of the program validates it (named in
    `meaning`)."""

    kind = "mapping"

    def check(self, raw, file, path, given):
        if not isinstance(raw, dict):
            raise ConfigError(file, path, f"expected a mapping, got {shown(raw)}")
        return raw


class Pair(Spec):
    """`[a, b]`: two numbers, e.g. `[north_m, east_m]`."""

    def __init__(self, first: Num, second: Num, names: tuple[str, str], meaning: str = "", **kw):
        super().__init__(meaning, **kw)
        self.first, self.second, self.names = first, second, names

    def check(self, raw, file, path, given):
        if not isinstance(raw, list) or len(raw) != 2:
            raise ConfigError(file, path, f"expected [{self.names[0]}, {self.names[1]}], got {shown(raw)}")
        return (self.first.read(raw[0], file, f"{path}[0]", ""), self.second.read(raw[1], file, f"{path}[1]", ""))

    def doc_range(self) -> str:
        return (f"[{self.names[0]} {self.first.range.doc()}, {self.names[1]} {self.second.range.doc()}]")


class Sub(Spec):
    """A nested mapping read by `record`. Absent: the record's defaults (`optional`: None;
    `required`: an error)."""

    kind = "mapping"

    def __init__(self, record: "Record", meaning: str = "", *, optional: bool = False,
                 required: bool = False, **kw):
        super().__init__(meaning, REQUIRED if required else (None if optional else FROM_FIELD), **kw)
        self.record, self.optional = record, optional

    def check(self, raw, file, path, given):
        return self.record.build(Section(raw, file, path))

    def absent(self, default, file, path):
        if default is None and self.optional:
            return None
        return self.record.build(Section({}, file, path))


class Items(Spec):
    """A list of up to `max_len` items, each an `item` spec or a `Record` mapping. `unique`:
    a key of the item records that must differ between items."""

    kind = "list"

    def __init__(self, item, meaning: str = "", default: Any = FROM_FIELD, *, max_len: int = 100,
                 min_len: int = 0, unique: Optional[str] = None, example: Any = None, **kw):
        super().__init__(meaning, default, **kw)
        self.item, self.max_len, self.min_len, self.unique = item, max_len, min_len, unique
        self.example = example

    def check(self, raw, file, path, given):
        if not isinstance(raw, list):
            raise ConfigError(file, path, f"expected a list, got {shown(raw)}")
        if not self.min_len <= len(raw) <= self.max_len:
            if self.min_len:
                raise ConfigError(file, path, f"expected {self.min_len} to {self.max_len} items, got {len(raw)}")
            raise ConfigError(file, path, f"expected at most {self.max_len} items, got {len(raw)}")
        out = []
        for i, v in enumerate(raw):
            p = f"{path}[{i}]"
            if isinstance(self.item, Record):
                out.append(self.item.build(Section(v, file, p)))
            else:
                out.append(self.item.read(v, file, p, ""))
        if self.unique:
            seen: dict = {}
            for i, v in enumerate(raw):
                uid = v.get(self.unique)
                if uid in seen:
                    raise ConfigError(file, f"{path}[{i}].{self.unique}",
                                      f"{self.unique} {shown(uid)} is used twice ({path}[{seen[uid]}] has it too)")
                seen[uid] = i
        return tuple(out)

    def absent(self, default, file, path):
        return () if default is REQUIRED else default

    def doc_range(self) -> str:
        what = f"up to {self.max_len}"
        if self.unique:
            what += f", unique `{self.unique}`"
        if isinstance(self.item, Pair):
            return f"{what} of {self.item.doc_range()}"
        return what


class Names(Spec):
    """A mapping of free names (checked by `name_ok`, described by `name_rule`) to `value`s;
    read as a tuple of (name, value) pairs in file order."""

    kind = "mapping"

    def __init__(self, value: Spec, name_ok: Callable[[Any], bool], name_rule: str, meaning: str = "",
                 default: Any = FROM_FIELD, *, example: str = "NAME", max_len: int = 500, **kw):
        super().__init__(meaning, default, **kw)
        self.value, self.name_ok, self.name_rule = value, name_ok, name_rule
        self.example, self.max_len = example, max_len

    def check(self, raw, file, path, given):
        if not isinstance(raw, dict):
            raise ConfigError(file, path, f"expected a mapping of {self.name_rule} to values, got {shown(raw)}")
        if len(raw) > self.max_len:
            raise ConfigError(file, path, f"expected at most {self.max_len} entries, got {len(raw)}")
        out = []
        for name, v in raw.items():
            p = f"{path}.{name}"
            if not self.name_ok(name):
                raise ConfigError(file, p, f"expected {self.name_rule}")
            out.append((name, self.value.read(v, file, p, "")))
        return tuple(out)

    def doc_range(self) -> str:
        return f"{self.name_rule}: {self.value.doc_range()}"


# --- cross-field checks -----------------------------------------------------------------------
class Check:
    """A rule over keys `names` of one record: `fn(values)` returns None or (name, message).
    `doc` is a template over the names' YAML keys: "{0} < {1}"."""

    def __init__(self, doc: str, names: Sequence[str], fn: Callable[["Values"], Optional[tuple[str, str]]]):
        self.doc, self.names, self.fn = doc, tuple(names), fn

    def render(self, record: "Record", prefix: str = "") -> str:
        return self.doc.format(*(f"`{prefix}{record.keys[n].keys(n)[0]}`" for n in self.names))


def Below(a: str, b: str, strict: bool = True) -> Check:
    """`a` below (`strict`) or at most `b`, when both are set; the error names `a`."""
    def fn(v: "Values"):
        if v[a] is None or v[b] is None:
            return None
        if (v[a] >= v[b]) if strict else (v[a] > v[b]):
            return a, f"must {'be below' if strict else 'not exceed'} {v.key_of(b)} ({v.shown(b)})"
        return None
    return Check("{0} < {1}" if strict else "{0} ≤ {1}", (a, b), fn)


def After(a: str, b: str, word: str = "above") -> Check:
    """`a` strictly above `b` (`word`: "after" for times); the error names `a`."""
    def fn(v: "Values"):
        if v[a] is None or v[b] is None or v[a] > v[b]:
            return None
        return a, f"must be {word} {v.key_of(b)} ({v.shown(b)})"
    return Check("{0} > {1}", (a, b), fn)


def Differ(a: str, b: str, why: str = "") -> Check:
    """`b` different from `a`; the error names `b`."""
    def fn(v: "Values"):
        return (b, f"must differ from {v.key_of(a)}{' (' + why + ')' if why else ''}") if v[a] == v[b] else None
    return Check("{1} ≠ {0}", (a, b), fn)


def NotBoth(a: str, b: str) -> Check:
    """At most one of `a` and `b` given; the error names `b`."""
    def fn(v: "Values"):
        if a in v.given and b in v.given:
            return b, f"give {v.key_of(a)} or {v.key_of(b)}, not both"
        return None
    return Check("{0} or {1}, not both", (a, b), fn)


# --- records ----------------------------------------------------------------------------------
class Values(dict):
    """The values of one record read from a section: name -> value, with the YAML keys used."""

    def __init__(self, record: "Record", sec: Section):
        super().__init__()
        self.record, self.sec = record, sec
        self.given: dict[str, str] = {}

    def key_of(self, name: str) -> str:
        """The YAML key a value was given as (or its documented spelling)."""
        return self.given.get(name) or self.record.keys[name].keys(name)[0]

    def path(self, name: str) -> str:
        return self.sec._key(self.key_of(name))

    def shown(self, name: str) -> str:
        spec, v = self.record.keys[name], self[name]
        if isinstance(spec, Angle) and isinstance(v, float) and "_deg" in self.key_of(name):
            return fmt(round(math.degrees(v), 9))
        return fmt(v) if isinstance(v, float) else shown(v)

    def error(self, name: str, expected: str) -> ConfigError:
        return ConfigError(self.sec.file, self.path(name), expected)


class Record:
    """The schema of one YAML mapping. `cls`: the dataclass it builds (keys named like its
    fields take its defaults; other keys are extras, read and checked but left to the caller);
    `filled`: fields the code supplies, not the YAML; `make(values)`: builds the result instead
    (for YAML shaped unlike the type)."""

    def __init__(self, cls, keys: dict[str, Spec], *, checks: Iterable[Check] = (),
                 filled: Iterable[str] = (), make: Optional[Callable[["Values"], Any]] = None, doc: str = ""):
        self.cls, self.keys, self.checks = cls, dict(keys), tuple(checks)
        self.filled, self.make, self.doc = tuple(filled), make, doc
        self._fields = {f.name: f for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else {}

    # --- defaults -------------------------------------------------------------------------
    def default(self, name: str) -> Any:
        spec = self.keys[name]
        if spec.default is not FROM_FIELD:
            return spec.default
        f = self._fields.get(name)
        if f is None:
            return REQUIRED if not isinstance(spec, Sub) else None
        if f.default is not dataclasses.MISSING:
            return f.default
        if f.default_factory is not dataclasses.MISSING:
            return f.default_factory()
        return REQUIRED

    def allowed(self) -> list[str]:
        return [k for name, spec in self.keys.items() for k in spec.keys(name)]

    # --- reading --------------------------------------------------------------------------
    def read(self, sec: Section, defaults: Optional[dict] = None) -> Values:
        """Every key's value (given or default), checked; unknown keys are errors. The keys given
        are checked before a missing one is reported, then the cross-field checks run."""
        sec.unknown(self.allowed())
        values = Values(self, sec)
        missing = [name for name in self.keys if not self._given(sec, name, defaults, values)]
        for name in missing:
            values[name] = self._absent(sec, name, defaults)
        for check in self.checks:
            bad = check.fn(values)
            if bad:
                raise values.error(*bad)
        return values

    def value(self, sec: Section, name: str, defaults: Optional[dict] = None) -> Any:
        """One key's value (given or default), for loaders that read keys in their own order."""
        values = Values(self, sec)
        if self._given(sec, name, defaults, values):
            return values[name]
        return self._absent(sec, name, defaults)

    def _given(self, sec: Section, name: str, defaults: Optional[dict], values: Values) -> bool:
        spec = self.keys[name]
        present = [k for k in spec.keys(name) if k in sec.data]
        if len(present) > 1:
            raise ConfigError(sec.file, sec._key(present[0]), f"give {present[0]} or {present[1]}, not both")
        if not present:
            return False
        k = present[0]
        raw = sec.data[k]
        if isinstance(spec, Sub) and isinstance(raw, dict):
            values[name] = spec.record.build(Section(raw, sec.file, sec._key(k)), _below(defaults, name))
        else:
            values[name] = spec.read(raw, sec.file, sec._key(k), k)
        values.given[name] = k
        return True

    def _absent(self, sec: Section, name: str, defaults: Optional[dict]) -> Any:
        spec = self.keys[name]
        d = defaults[name] if defaults and name in defaults else self.default(name)
        keys = spec.keys(name)
        if d is REQUIRED and not isinstance(spec, Items):
            alt = f" (or {keys[1]})" if len(keys) > 1 else ""
            raise ConfigError(sec.file, sec._key(keys[0]), f"is required{alt}")
        if isinstance(spec, Sub) and not (d is None and spec.optional):
            return spec.record.build(Section({}, sec.file, sec._key(keys[0])), _below(defaults, name))
        return spec.absent(d, sec.file, sec._key(keys[0]))

    def build(self, sec: Section, defaults: Optional[dict] = None, **filled):
        """`make(values)`, or `cls(**values)` (with the `filled` fields), or the Values."""
        values = self.read(sec, defaults)
        if self.make is not None:
            return self.make(values)
        if self.cls is None or not self._fields:
            return values
        kwargs = {k: v for k, v in values.items() if k in self._fields}
        kwargs.update(filled)
        return self.cls(**kwargs)

    def extras(self) -> list[str]:
        """Keys that are not fields of the dataclass."""
        return [k for k in self.keys if self._fields and k not in self._fields]


def _below(defaults: Optional[dict], name: str) -> Optional[dict]:
    """The `name.`-prefixed entries of `defaults`, prefix removed (defaults of a nested record)."""
    if not defaults:
        return None
    pre = name + "."
    return {k[len(pre):]: v for k, v in defaults.items() if k.startswith(pre)} or None


def field_default(cls, name: str) -> Any:
    """The default of dataclass field `cls.name` (for records whose YAML shape differs)."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            if f.default is not dataclasses.MISSING:
                return f.default
            if f.default_factory is not dataclasses.MISSING:
                return f.default_factory()
            return REQUIRED
    raise KeyError(name)
