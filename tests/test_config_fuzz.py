"""Config fuzz (issue 11): seeded mutations of every shipped file give a valid load (and the
consumers then run) or an error naming the file and, where one applies, the key; never a
traceback, a crash of a consumer, or a hang. The bulk runs in-process, a sample through the
command lines. scripts/fuzz_config.py runs 10^4 cases and reports the counts."""

import socket
import subprocess
import sys

import pytest

from config_fuzz import make_cases, run_case, summary
from helpers import ROOT

pytestmark = pytest.mark.slow          # hundreds of mutated files and command lines

N_IN_PROCESS = 300


def _report(cases) -> str:
    return "\n".join(f"{c.outcome} {c.kind} {c.base} {c.mutations}\n{c.detail}" for c in cases)


def test_mutated_configs_load_or_fail_cleanly(tmp_path):
    cases = [run_case(c, limit_s=20.0) for c in make_cases(N_IN_PROCESS, seed=11, folder=tmp_path)]
    findings = [c for c in cases if c.outcome not in ("valid", "error")]
    assert findings == [], _report(findings)
    counts = summary(cases)
    assert counts["valid"] > 20 and counts["error"] > 150, counts        # both branches exercised
    kinds = {c.kind for c in cases if c.outcome == "valid"}
    assert kinds == {"vessel", "scenario", "mission"}


def _command(case, valid: bool, port: int) -> list:
    py = sys.executable
    if case.kind == "scenario" and valid:
        return [py, "-m", "sitl.cli", str(case.path), "--lockstep", "--lockstep-timeout", "0.001",
                "--duration", "0.3", "--out", f"udp:127.0.0.1:{port}", "-q"]
    if case.kind == "scenario":
        return [py, "-m", "usv_companion.cli", "simulate", str(case.path), "--quiet"]
    if case.kind == "mission" and not valid:
        return [py, "-m", "usv_companion.cli", "run", "--config", str(case.path)]
    return [py, "-m", "usv_companion.cli", "check", "--as", case.kind, str(case.path)]


def test_a_sample_through_the_command_lines(tmp_path):
    """Exit 0 for a valid file (usv-sitl runs it briefly), 2 with the file named for a bad one."""
    want = {(kind, outcome): n for kind in ("vessel", "scenario", "mission") for outcome, n in (("error", 1), ("valid", 1))}
    sample = []
    for c in make_cases(240, seed=12, folder=tmp_path):
        key = (c.kind, run_case(c).outcome)
        if want.get(key, 0) > 0:
            want[key] -= 1
            sample.append(c)
        if not any(want.values()):
            break
    assert len(sample) == 6
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    try:
        for c in sample:
            valid = c.outcome == "valid"
            r = subprocess.run(_command(c, valid, sink.getsockname()[1]), capture_output=True, text=True,
                               cwd=ROOT, timeout=120)
            what = f"{c.kind} {c.mutations}: exit {r.returncode}\n{r.stderr[-1500:]}"
            assert "Traceback" not in r.stderr, what
            assert r.returncode == (0 if valid else 2), what
            if not valid:
                assert ": " in r.stderr and (str(c.path) in r.stderr or "cannot be read" in r.stderr), what
    finally:
        sink.close()


@pytest.mark.parametrize("seed", [1, 2])
def test_the_cases_are_reproducible(tmp_path, seed):
    a = make_cases(30, seed, tmp_path / "a")
    b = make_cases(30, seed, tmp_path / "b")
    assert [c.mutations for c in a] == [c.mutations for c in b]
    assert [c.path.read_bytes() if c.path.is_file() else None for c in a] == \
        [c.path.read_bytes() if c.path.is_file() else None for c in b]
