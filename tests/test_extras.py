"""A missing optional extra ([plot], [camera]) is named in a clear error, never an internal
error; the demo judges the run and skips only its figure (issue 13's extras)."""

import subprocess
import sys

import pytest

from helpers import ROOT, SCENARIOS

HIDE_MATPLOTLIB = "import sys; sys.modules['matplotlib'] = None; from usv_companion.cli import main; sys.exit(main({}))"


def _cli_without_matplotlib(args, cwd, timeout=300):
    return subprocess.run([sys.executable, "-c", HIDE_MATPLOTLIB.format(repr([str(a) for a in args]))],
                          cwd=cwd, capture_output=True, text=True, timeout=timeout)


def test_a_plot_without_matplotlib_is_a_named_missing_extra(tmp_path):
    r = _cli_without_matplotlib(["simulate", SCENARIOS / "paper_experiment.yaml", "--plot", tmp_path / "x.png"],
                                tmp_path)
    assert r.returncode == 2, r.stderr
    assert "usv-companion[plot]" in r.stderr and "internal error" not in r.stderr


@pytest.mark.slow
def test_the_demo_without_matplotlib_flies_and_skips_only_its_figure(tmp_path):
    r = _cli_without_matplotlib(["demo", SCENARIOS / "paper_experiment.yaml", "--lockstep", "--out",
                                 tmp_path / "demo"], ROOT)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "plot skipped" in r.stderr and "usv-companion[plot]" in r.stderr
    assert not list((tmp_path / "demo").glob("*.png"))
