"""What a configuration problem looks like: `FILE: key.path: what was expected`."""

from __future__ import annotations

import logging
from typing import Any

log = logging.getLogger("usv_companion.config")

_SHOW = 60          # characters of a bad value quoted in a message


class ConfigError(ValueError):
    """A configuration problem: `file`, `key` path and what was expected."""

    def __init__(self, file: str, key: str, expected: str):
        self.file, self.key, self.expected = file, key, expected
        super().__init__(f"{file}: {key or '<top level>'}: {expected}")


def warn(file: str, key: str, text: str) -> None:
    """A value that is valid but unsafe: logged as `FILE: key.path: text` (the CLI shows it)."""
    log.warning("%s: %s: %s", file, key or "<top level>", text)


def shown(v: Any) -> str:
    """A bad value as quoted in a message: short, whatever its size."""
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, list):
        return "a list"
    if isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > 64:
        return f"an integer of {len(str(abs(v))) if v.bit_length() < 14000 else 'over 4000'} digits"
    text = repr(v)
    return text if len(text) <= _SHOW else text[:_SHOW - 5] + "...'"
