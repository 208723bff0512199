"""The project's habits, checked by the suite as by .ci/run: ruff's lint and mypy on the core
find nothing (both come with the `test` extra), and tests import their helpers from modules."""

import re
import subprocess
import sys

from helpers import ROOT


def _tool(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_ruff_finds_nothing():
    done = _tool("ruff", "check", "--no-cache", ".")
    assert done.returncode == 0, done.stdout + done.stderr


def test_mypy_finds_nothing_in_the_core():
    done = _tool("mypy")                   # files and options: [tool.mypy] in pyproject.toml
    assert done.returncode == 0, done.stdout + done.stderr


def test_no_test_imports_from_conftest():
    """conftest.py is pytest's; shared helpers live in importable modules (tests/helpers.py)."""
    bad = [f"{p.name}:{i}" for p in sorted((ROOT / "tests").glob("*.py"))
           for i, line in enumerate(p.read_text().splitlines(), 1)
           if re.match(r"\s*(from conftest import|import conftest)\b", line)]
    assert bad == []
