"""Fly `identify plan`'s mission against the bundled SITL in lockstep (a separate process,
the daemon over UDP loopback), then `identify fit` the daemon's logs and compare with the truth.

    python scripts/identify_sitl.py config/vessels/paper_usv.yaml --out /tmp/id-paper [--guess G.yaml]
        [--rate 50] [--profile sitl_exact|ardupilot_skid]

Prints the fitted coefficients against the SITL's, and the wall time of each stage.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from usv_companion.cli import main as cli  # noqa: E402
from usv_companion.daemon.demo import free_udp_port, start_sitl, stop_process  # noqa: E402
from usv_companion.daemon.mission import load_mission  # noqa: E402
from usv_companion.config.profiles import PROPELLER_PROFILES  # noqa: E402
from usv_companion.daemon.runner import Runner  # noqa: E402


def fly(mission_path: Path, world: Path, out: Path, timeout_s: float = 900.0) -> dict:
    """The daemon flies the mission against usv-sitl (lockstep) until the program is done."""
    port = free_udp_port()
    truth = out / "truth.json"
    sitl = start_sitl(world, port, truth, None, True, 3600.0, ("--truth-every", "5", "--lockstep-timeout", "0.5"))
    mission = load_mission(mission_path)
    runner = Runner(mission, device=f"udpin:127.0.0.1:{port}", log_dir=str(out))
    t0 = time.monotonic()
    try:
        runner.open()
        runner.run(until=lambda c: getattr(c.pilot, "done", False) or sitl.poll() is not None
                   or time.monotonic() - t0 > timeout_s)
    finally:
        runner.close()
        stop_process(sitl)
    program = runner.companion.pilot
    return {"wall_s": time.monotonic() - t0, "stopped": program.stopped, "vehicle_s": runner.companion.clock.now,
            "counters": dict(runner.companion.counters)}


#: a user's first guess: masses near the dry mass (no added mass), damping from a guessed top
#: speed, quadratic drag (tests/identify_support.py uses the same factors)
GUESS = dict(m11=0.92, m22=0.83, m33=1.5, d1=0.7, d2=0.6, d3=1.5, alpha1=1.32, alpha2=1.145, alpha3=1.256)


def write_guess(vessel: Path, out: Path) -> Path:
    import yaml
    doc = yaml.safe_load(vessel.read_text())
    doc["name"] = doc.get("name", vessel.stem)
    for k, f in GUESS.items():
        doc["model"][k] = round(doc["model"][k] * f, 4)
    out.write_text("# a first guess (scripts/identify_sitl.py): the true model scaled by " +
                   ", ".join(f"{k} x{f}" for k, f in GUESS.items()) + "\n" + yaml.safe_dump(doc, sort_keys=False))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("vessel")
    ap.add_argument("--out", required=True)
    ap.add_argument("--guess", help="the vessel file the plan and fit start from (default: the vessel); "
                                    "'auto': the vessel's model scaled as a user's first guess might be")
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--profile", default="sitl_exact", choices=PROPELLER_PROFILES)
    ap.add_argument("--fence", help="passed to identify plan")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    guess = a.guess or a.vessel
    if guess == "auto":
        guess = str(write_guess(Path(a.vessel), out / "guess.yaml"))
    t0 = time.monotonic()
    plan_args = ["identify", "plan", "--vessel", guess, "--out", str(out / "identify.yaml"), "--sitl",
                 "--sitl-scenario", str(out / "world.yaml"), "--rate", f"{a.rate:g}", "--profile", a.profile,
                 "--log-dir", str(out)]
    if a.fence:
        plan_args.append(f"--fence={a.fence}")
    if cli(plan_args) != 0:
        return 2
    # the SITL's boat is the true vessel, whatever the guess
    import yaml
    world = out / "world.yaml"
    doc = yaml.safe_load(world.read_text())
    doc["vessel"] = str(Path(a.vessel).resolve())
    world.write_text(yaml.safe_dump(doc, sort_keys=False))
    t1 = time.monotonic()
    res = fly(out / "identify.yaml", world, out)
    t2 = time.monotonic()
    print(f"flown: {res['vehicle_s']:.0f} s of vehicle time in {res['wall_s']:.1f} s wall; program: {res['stopped']}; "
          f"counters {res['counters']}")
    logs = [str(out / "identify.tlog"), str(out / "identify.jsonl")]
    code = cli(["identify", "fit", *logs, "--vessel", guess, "--out", str(out / "fitted.yaml"),
                "--report", str(out / "report.md"), "--thrust-curve", "measured", "--compare", a.vessel])
    t3 = time.monotonic()
    print(f"wall: plan {t1 - t0:.1f} s, flight {t2 - t1:.1f} s, fit {t3 - t2:.1f} s")
    return code


if __name__ == "__main__":
    sys.exit(main())
