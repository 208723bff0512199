"""Where the shipped configuration lives: beside the sources in a checkout, or under
`sys.prefix/share/usv-companion/config` after a plain install (pyproject's data-files)."""

from __future__ import annotations

import sys
from pathlib import Path


def data_dir() -> Path:
    """The shipped `config/` folder (scenarios, vessels, missions)."""
    here = Path(__file__).resolve().parents[1] / "config"
    if (here / "scenarios").is_dir():
        return here
    return Path(sys.prefix) / "share" / "usv-companion" / "config"
