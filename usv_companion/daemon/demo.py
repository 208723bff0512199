"""`usv-companion demo [SCENARIO]`: the bundled SITL as a separate process, the daemon against
it over UDP loopback, a progress line, then the SITL's ground truth decides: exit 0 only if the
target was caught with no collision.

The mission is derived from the scenario: pose from ODOMETRY, target from FOLLOW_TARGET,
obstacles from the ellipse dialect message, thrust through the chosen output profile, arm and
MANUAL set by the daemon. On the wire the vessel is a hull, not a point, so the ellipses are
inflated by at least the hull's half-diagonal plus 3 cm (the SITL's truth judges the hull
rectangle against the real ellipses).
"""

from __future__ import annotations

import dataclasses
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Optional

from ..config import load_scenario
from ..mavlink.transport import free_udp_port
from ..paths import data_dir
from ..scenario import Scenario
from .mission import InputConfig, LinkConfig, LogConfig, Mission, OutputConfig, SafetyConfig
from .runner import Runner


HULL_MARGIN_M = 0.03


def default_scenario() -> Path:
    return data_dir() / "scenarios" / "paper_sim_case1.yaml"


def mission_for(scenario: Scenario, device: str, profile: str = "sitl_exact",
                log_dir: Optional[str] = None) -> Mission:
    """The daemon's mission for flying `scenario` against the bundled SITL."""
    pilot = scenario.pilot
    hull = math.hypot(pilot.vessel.length_m, pilot.vessel.beam_m) / 2.0 + HULL_MARGIN_M
    if pilot.planner.inflation_m < hull:
        pilot = dataclasses.replace(pilot, planner=dataclasses.replace(pilot.planner, inflation_m=hull))
    rate = 1.0 / scenario.simulation.control_period_s
    return Mission(
        name=f"demo-{scenario.name}", source=scenario.source, pilot=pilot,
        link=LinkConfig(connect=device, stream_rate_hz=rate),
        inputs=InputConfig(pose="odometry", target="follow_target", obstacles=("ellipse",),
                           merge_touching=False),
        output=OutputConfig(profile=profile),
        safety=SafetyConfig(arm=True, mode="GUIDED" if profile == "guided_velocity" else "MANUAL",
                            catch_radius_m=scenario.simulation.catch_radius_m,
                            watchdog_s=2.0),
        logs=LogConfig(directory=log_dir, step_every=1, named_values_hz=2.0))


def start_sitl(scenario_path: Path, port: int, truth: Path, speedup: Optional[float], lockstep: bool,
               duration_s: float, extra: tuple[str, ...] = ()) -> subprocess.Popen:
    """`usv-sitl` as a child process sending to udp:127.0.0.1:port; its log goes beside the
    truth file (a pipe nobody reads could fill and stall it)."""
    cmd = [sys.executable, "-m", "sitl.cli", str(scenario_path), "--out", f"udp:127.0.0.1:{port}",
           "--truth", str(truth), "--duration", f"{duration_s:g}", "-q", *extra]
    cmd += ["--lockstep"] if lockstep else ["--speedup", f"{speedup:g}"]
    with open(Path(truth).with_name("sitl.log"), "w") as log_file:
        return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log_file)


def stop_process(proc: subprocess.Popen, timeout: float = 10.0):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def run_demo(scenario_path: Path, out_dir: Path, speedup: float = 5.0, lockstep: bool = False,
             profile: str = "sitl_exact", timeout_factor: float = 2.0, after_catch_s: float = 3.0,
             quiet: bool = False, plot: bool = True, port: Optional[int] = None,
             sitl_args: tuple[str, ...] = (), mission_edit=None) -> tuple[int, dict]:
    """`mission_edit`: a function that changes the derived Mission (tests, measurements)."""
    scenario = load_scenario(scenario_path)
    out_dir.mkdir(parents=True, exist_ok=True)
    port = port or free_udp_port()
    truth_path = out_dir / "truth.json"
    limit = scenario.simulation.duration_s * timeout_factor
    sitl = start_sitl(Path(scenario.source), port, truth_path, speedup, lockstep, limit + 5.0, sitl_args)
    mission = mission_for(scenario, f"udpin:127.0.0.1:{port}", profile, str(out_dir))
    if mission_edit is not None:
        mission = mission_edit(mission)
    runner = Runner(mission)
    t_wall0 = time.monotonic()
    wall_limit = 60.0 + 4.0 * limit / (1.0 if lockstep else max(speedup, 1.0))   # a stuck run ends

    def done(c) -> bool:
        t = c.clock.now or 0.0
        if sitl.poll() is not None:
            return True
        if c.caught_t is not None and t >= c.caught_t + after_catch_s:
            return True
        return t >= limit or time.monotonic() - t_wall0 > wall_limit

    def progress(c):
        if quiet:
            return
        st = c.last_status
        t = c.clock.now or 0.0
        what = "waiting for the vehicle" if st is None else (
            f"{st.mode}{'' if st.obstacle_id is None else ' ' + str(st.obstacle_id)}"
            f"  distance {st.distance_to_target_m:6.2f} m")
        fs = f"  FAILSAFE: {c.failsafe}" if c.failsafe else ""
        print(f"\r  t = {t:6.1f} s  {what}{fs}   ", end="", file=sys.stderr, flush=True)

    try:
        runner.open()
        runner.run(until=done, progress=progress)
    finally:
        runner.close()
        stop_process(sitl)
        if not quiet:
            print(file=sys.stderr)
    truth = json.loads(truth_path.read_text()) if truth_path.exists() else {}
    result = {"scenario": scenario.name, "caught": truth.get("caught", False),
              "catch_time_s": truth.get("catch_time_s"), "collided": truth.get("collided", True),
              "collided_with": truth.get("collided_with", []), "min_clearance_m": truth.get("min_clearance_m", {}),
              "daemon_counters": dict(runner.companion.counters), "foreign_datagrams": runner.foreign,
              "sitl_stderr": _tail(truth_path.with_name("sitl.log")),
              "wall_time_s": time.monotonic() - t_wall0, "tlog": str(out_dir / f"{scenario_path.stem}.tlog"),
              "decisions": str(out_dir / f"{scenario_path.stem}.jsonl"), "truth": str(truth_path)}
    result["trajectories"] = [r for r in _records(Path(result["decisions"])) if r.get("type") == "switch"]
    if plot and Path(result["decisions"]).exists():
        from ..extras import MissingExtra
        try:
            from .plotlog import plot_log
            plot_log(Path(result["decisions"]), out_dir / f"{scenario_path.stem}.png",
                     truth_path if truth_path.exists() else None)
            result["plot"] = str(out_dir / f"{scenario_path.stem}.png")
        except MissingExtra as exc:          # the run itself is what the demo judges
            result["plot_skipped"] = str(exc)
            if not quiet:
                print(f"plot skipped: {exc}", file=sys.stderr)
    ok = bool(result["caught"]) and not result["collided"]
    return (0 if ok else 1), result


def _tail(path: Path, chars: int = 4000) -> str:
    try:
        return path.read_text()[-chars:]
    except OSError:
        return ""


def _records(path: Path) -> list[dict]:
    if not path.exists():
        return []
    from .logs import read_jsonl
    return read_jsonl(path)
