"""Paths the tests share (import them from here: `from helpers import SCENARIOS`; conftest.py is
pytest's, not a module to import from)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "config" / "scenarios"
VESSELS = ROOT / "config" / "vessels"
EXAMPLES = ROOT / "examples"
