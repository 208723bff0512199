"""`Section`: a YAML mapping being read key by key, leftovers reported as unknown keys.

The schema (`schema.py`) reads whole sections declaratively; `Section`'s own readers remain for
the hand-written parts of other packages (camera, calibration), with the same error format.
"""

from __future__ import annotations

import difflib
import math
from typing import Any, Iterable, Optional

from .errors import ConfigError, shown


def as_finite(v: Any) -> Optional[float]:
    """`v` as a finite float, or None if it is not a finite real number (bools are not)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    try:
        x = float(v)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


class Section:
    """A YAML mapping being read: values are taken by key, leftovers are errors in `done()`."""

    def __init__(self, data: Any, file: str, path: str = ""):
        if not isinstance(data, dict):
            raise ConfigError(file, path, f"expected a mapping, got {_kind(data)}")
        self.data, self.file, self.path = dict(data), file, path
        self._used: set = set()

    def _key(self, key) -> str:
        return f"{self.path}.{key}" if self.path else str(key)

    def error(self, key, expected: str) -> ConfigError:
        return ConfigError(self.file, self._key(key) if key else self.path, expected)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        if key not in self.data:
            if default is ...:
                raise ConfigError(self.file, self._key(key), "is required")
            return default
        self._used.add(key)
        return self.data[key]

    def number(self, key: str, default: Any = ..., minimum: Optional[float] = None,
               maximum: Optional[float] = None, positive: bool = False) -> float:
        v = self.raw(key, default)
        if v is default and default is not ...:
            return v
        x = as_finite(v)
        if x is None:
            raise ConfigError(self.file, self._key(key), f"expected a finite number, got {shown(v)}")
        if positive and x <= 0:
            raise ConfigError(self.file, self._key(key), f"expected a number > 0, got {shown(v)}")
        if minimum is not None and x < minimum:
            raise ConfigError(self.file, self._key(key), f"expected a number >= {minimum}, got {shown(v)}")
        if maximum is not None and x > maximum:
            raise ConfigError(self.file, self._key(key), f"expected a number <= {maximum}, got {shown(v)}")
        return x

    def angle(self, name: str, default: Any = ...) -> float:
        """`name_deg` or `name_rad` (not both), returned in radians."""
        deg, rad = f"{name}_deg", f"{name}_rad"
        if deg in self.data and rad in self.data:
            raise ConfigError(self.file, self._key(deg), f"give {deg} or {rad}, not both")
        if deg in self.data:
            return math.radians(self.number(deg))
        if rad in self.data:
            return self.number(rad)
        if default is ...:
            raise ConfigError(self.file, self._key(deg), f"is required (or {rad})")
        return default

    def integer(self, key: str, default: Any = ...) -> int:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise ConfigError(self.file, self._key(key), f"expected an integer, got {shown(v)}")
        return v

    def string(self, key: str, default: Any = ..., choices: Optional[tuple] = None) -> str:
        v = self.raw(key, default)
        if not isinstance(v, str):
            raise ConfigError(self.file, self._key(key), f"expected a string, got {shown(v)}")
        if choices and v not in choices:
            raise ConfigError(self.file, self._key(key), f"expected one of {', '.join(choices)}, got {shown(v)}")
        return v

    def boolean(self, key: str, default: Any = ...) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            raise ConfigError(self.file, self._key(key), f"expected true or false, got {shown(v)}")
        return v

    def section(self, key: str, required: bool = False) -> "Section":
        if key not in self.data:
            if required:
                raise ConfigError(self.file, self._key(key), "is required")
            return Section({}, self.file, self._key(key))
        return Section(self.raw(key), self.file, self._key(key))

    def items(self, key: str) -> list:
        v = self.raw(key, [])
        if not isinstance(v, list):
            raise ConfigError(self.file, self._key(key), f"expected a list, got {_kind(v)}")
        return v

    def unknown(self, allowed: Iterable[str]) -> None:
        """An error for the first key not in `allowed`, with the nearest allowed spelling."""
        allowed = list(allowed)
        for k in self.data:
            if k not in allowed:
                raise ConfigError(self.file, self._key(k), unknown_key(k, allowed))

    def done(self):
        self.unknown(self._used)


def unknown_key(key, allowed: Iterable[str]) -> str:
    near = difflib.get_close_matches(str(key), list(allowed), n=1) if isinstance(key, str) else []
    hint = f"; did you mean {near[0]}?" if near else ""
    return f"unknown key{hint} (see docs/configuration.md)"


def _kind(v: Any) -> str:
    return {dict: "a mapping", list: "a list", str: "a string"}.get(type(v), shown(v))
