"""The scripts in examples/ run as a user runs them (subprocesses, small arguments)."""

import subprocess
import sys

from helpers import EXAMPLES, ROOT


def run(script: str, *args: str) -> str:
    done = subprocess.run([sys.executable, str(EXAMPLES / script), *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_the_pilot_in_your_own_loop_writes_a_decision_log_that_the_reader_reads(tmp_path):
    log = tmp_path / "run.jsonl"
    out = run("pilot_loop.py", "--seconds", "12", "--log", str(log))
    assert "planner: obstacle" in out and log.is_file()
    summary = run("read_decision_log.py", str(log))
    assert "limit cycle around" in summary and "steps from t=0.00" in summary


def test_a_custom_obstacle_source_is_tracked_and_avoided():
    out = run("custom_obstacle_source.py", "--seconds", "6")
    assert "tracks created:" in out and "planner: track" in out
    closest = float(out.split("closest to a true ellipse: ")[1].split(" m")[0])
    assert closest > 0.0                                   # never inside a real ellipse
