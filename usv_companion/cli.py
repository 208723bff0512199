"""`usv-companion` command line: simulate (offline closed loop) and the daemon's commands.

Exit codes: 0 ran, 2 bad input (the message names the file and key) or a missing extra (named), 1 internal
error.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import sys
from pathlib import Path

from .config import ConfigError, load_scenario
from .extras import MissingExtra
from .config.profiles import PROFILES

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2
KINDS = ("vessel", "scenario", "mission")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="usv-companion", description=__doc__.splitlines()[0])
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="run a scenario offline: Pilot against the SITL plant, no MAVLink")
    s.add_argument("scenario", help="scenario YAML (see docs/configuration.md)")
    s.add_argument("--metrics", help="write metrics JSON here")
    s.add_argument("--plot", help="write a PNG figure here")
    s.add_argument("--log", help="write the time series here (CSV)")
    s.add_argument("--seed", type=int, help="override the scenario's noise seed")
    s.add_argument("--quiet", action="store_true", help="print nothing on success")

    r = sub.add_parser("run", help="the daemon: MAVLink in, Pilot, thruster commands out")
    r.add_argument("--config", required=True, help="mission YAML (see docs/daemon.md)")
    r.add_argument("--connect", help="override link.connect: udpin:H:P, udp:H:P, tcp:H:P, /dev/ttyUSB0,57600")
    r.add_argument("--log-dir", help="override logs.directory")

    dm = sub.add_parser("demo", help="the bundled SITL and the daemon over UDP loopback")
    dm.add_argument("scenario", nargs="?", help="scenario YAML (default: the paper's case 1)")
    dm.add_argument("--speedup", type=float, default=5.0, help="SITL speed-up (default 5)")
    dm.add_argument("--lockstep", action="store_true", help="SITL in lockstep instead (deterministic)")
    dm.add_argument("--profile", default="sitl_exact", choices=PROFILES)
    dm.add_argument("--out", default="usv-demo", help="folder for tlog, decisions, truth and plot")

    ck = sub.add_parser("check", help="validate vessel, scenario or mission files (exit 2 on the first error); "
                                      "a scenario's sitl.camera is checked by usv-sitl")
    ck.add_argument("files", nargs="+", help="YAML files")
    ck.add_argument("--as", dest="kind", choices=KINDS, help="the kind of file (default: guessed from its keys)")

    cd = sub.add_parser("config-doc", help="the configuration key reference (Markdown), from the schema")
    mode = cd.add_mutually_exclusive_group()
    mode.add_argument("--write", metavar="FILE", help="replace the generated part of FILE (docs/configuration.md)")
    mode.add_argument("--check", metavar="FILE", help="exit 1 if FILE's generated part is out of date")

    from .campaign.cli import add_parser as add_campaign
    add_campaign(sub)

    pl = sub.add_parser("plot", help="draw a run from its decision log")
    pl.add_argument("log", help="the .jsonl decision log of a run")
    pl.add_argument("--truth", help="SITL truth JSON of the same run (true path)")
    pl.add_argument("-o", "--output", help="PNG path (default: beside the log)")

    lg = sub.add_parser("logdump", add_help=False,
                        help="pymavlink's mavlogdump with the project dialect (USV_* messages decoded)")
    lg.add_argument("mavlogdump_args", nargs=argparse.REMAINDER, help="LOG and mavlogdump's options")

    from .identify.cli import add_parsers as add_identify
    add_identify(sub)
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.command == "simulate":
            return _simulate(args)
        if args.command == "run":
            return _run(args)
        if args.command == "demo":
            return _demo(args)
        if args.command == "plot":
            return _plot(args)
        if args.command == "check":
            return _check(args)
        if args.command == "config-doc":
            return _config_doc(args)
        if args.command == "logdump":
            from .mavlink.logdump import main as logdump
            return logdump(args.mavlogdump_args)
        if args.command == "identify":
            from .identify.cli import run as identify
            return identify(args)
        if args.command == "campaign":
            from .campaign.cli import main as campaign_main
            return campaign_main(args)
    except ConfigError as exc:
        print(f"usv-companion: bad input: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MissingExtra as exc:
        print(f"usv-companion: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return EXIT_INTERNAL
    except Exception as exc:  # the CLI boundary: report, never a bare traceback for users
        logging.getLogger(__name__).debug("internal error", exc_info=True)
        print(f"usv-companion: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    return EXIT_INTERNAL


def _simulate(args) -> int:
    from .simulation.offline import LOG_COLUMNS, simulate

    scenario = load_scenario(args.scenario)
    for out in (args.metrics, args.plot, args.log):
        if out and not Path(out).resolve().parent.is_dir():
            raise ConfigError(out, "", "its directory does not exist")
    result = simulate(scenario, keep_log=bool(args.plot or args.log), seed=args.seed)
    m = result.metrics
    if args.metrics:
        Path(args.metrics).write_text(json.dumps(m, indent=2) + "\n")
    if args.log:
        with open(args.log, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(LOG_COLUMNS)
            w.writerows(result.log)
    if args.plot:
        from .plotting import plot_run

        cols = {c: [row[i] for row in result.log] for i, c in enumerate(LOG_COLUMNS)}
        plot_run(cols, result.snapshots, args.plot, title=scenario.name,
                 inflation_m=scenario.pilot.planner.inflation_m)
    if not args.quiet:
        seq = " -> ".join("target" if tr["kind"] == "target" else f"obstacle {tr['obstacle_id']} ({tr['direction']})"
                          for tr in m["trajectories"])
        switches = ", ".join(f"{tr['t_start_s']:.2f}" for tr in m["trajectories"][1:])
        caught = f"caught at {m['catch_time_s']:.2f} s" if m["caught"] else "not caught"
        clear = min((v for v in m["min_clearance_m"].values() if v is not None), default=float("nan"))
        print(f"{scenario.name}: {caught}; {len(m['trajectories'])} trajectories: {seq}")
        print(f"  switches at [{switches}] s; min clearance {clear:.3f} m; "
              f"collided: {m['collided']}; saturation {100 * m['saturation_fraction']:.1f} %; "
              f"{m['real_time_factor']:.0f}x real time")
    return EXIT_OK


def _run(args) -> int:
    import signal

    from .daemon.mission import load_mission
    from .daemon.runner import LinkSetupError, Runner

    mission = load_mission(args.config)
    runner = Runner(mission, device=args.connect, log_dir=args.log_dir)
    signal.signal(signal.SIGTERM, lambda *_: runner.stop())
    signal.signal(signal.SIGINT, lambda *_: runner.stop())
    try:
        runner.open()
    except LinkSetupError as exc:
        print(f"usv-companion: bad input: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"usv-companion: {mission.name} on {runner.device} ({mission.output.profile})", file=sys.stderr)
    try:
        runner.run()
    finally:
        runner.close()
        dropped = runner.dropped()
        detail = ", ".join(f"{k} {v}" for k, v in sorted(dropped.items()))
        lag = runner.companion.lag.summary()
        print(f"usv-companion: stopped; {runner.received} messages in, {runner.sent} out; "
              f"dropped: {sum(dropped.values())}{f' ({detail})' if detail else ''}; "
              f"lag max {lag['max_s'] * 1e3:.0f} ms", file=sys.stderr)
    return EXIT_OK


def _demo(args) -> int:
    from .daemon.demo import default_scenario, run_demo

    path = Path(args.scenario) if args.scenario else default_scenario()
    if not path.exists():
        raise ConfigError(str(path), "", "does not exist")
    code, res = run_demo(path, Path(args.out), speedup=args.speedup, lockstep=args.lockstep,
                         profile=args.profile)
    seq = " -> ".join("target" if r["trajectory"] == "target" else f"obstacle {r['obstacle_id']} ({r['direction']})"
                      for r in res["trajectories"])
    caught = f"caught at {res['catch_time_s']:.2f} s" if res["caught"] else "NOT caught"
    print(f"{res['scenario']} over MAVLink: {caught}; collided: {res['collided']}; trajectories: {seq}")
    print(f"  logs: {res['tlog']}, {res['decisions']}, {res['truth']}" + (f"; plot: {res['plot']}" if "plot" in res else ""))
    if code != 0 and res.get("sitl_stderr"):
        print(res["sitl_stderr"].strip()[-2000:], file=sys.stderr)
    return code


def _kind_of(path: str) -> str:
    from .config import read_yaml

    data = read_yaml(path)
    keys = set(data) if isinstance(data, dict) else set()
    if "model" in keys or "thrusters" in keys:
        return "vessel"
    if keys & {"link", "inputs", "output", "safety", "logs", "origin", "autopilot_params"}:
        return "mission"
    if keys & {"start", "target", "obstacles", "simulation", "plant", "sitl"}:
        return "scenario"
    raise ConfigError(path, "", "cannot tell whether this is a vessel, scenario or mission file; give --as")


def _check(args) -> int:
    from .config import load_vessel
    from .daemon.mission import load_mission

    loaders = {"vessel": load_vessel, "scenario": load_scenario, "mission": load_mission}
    for path in args.files:
        kind = args.kind or _kind_of(path)
        loaded = loaders[kind](path)
        if kind == "mission" and loaded.inputs.camera is not None:
            from .config import Section
            from .vision import camera_config_from      # OpenCV: only for a camera mission

            camera_config_from(Section(loaded.inputs.camera, str(path), "inputs.camera"), Path(path).parent)
        print(f"{path}: valid {kind}")
    return EXIT_OK


def reference_tables():
    """The tables of docs/configuration.md's key reference, in order."""
    from .config import pilot, scenario, simulator
    from .config.reference import Table
    from .daemon import mission

    return [
        Table("Vessel file", "vessel-file", pilot.VESSEL, "`config/vessels/*.yaml`."),
        Table("Scenario file", "scenario-file", scenario.SCENARIO, "`config/scenarios/*.yaml`: "
              "`usv-companion simulate` and `usv-sitl` read it."),
        Table("Obstacle", "obstacle", scenario.OBSTACLE, "An item of a scenario's `obstacles` or a "
              "mission's `inputs.chart`."),
        Table("Target", "target", scenario.TARGET, "A scenario's `target` or a mission's "
              "`inputs.target_motion`: it holds at its start for `hold_s`, then moves in one of three ways."),
        Table("Planner", "planner", pilot.PLANNER, "`planner:` of a scenario or mission (paper Section 2)."),
        Table("Controller", "controller", pilot.CONTROLLER, "`controller:` (paper Section 3, derivation in "
              "`usv_companion/core/controller.py`)."),
        Table("Estimator", "estimator", pilot.ESTIMATOR, "`estimator:` (the EKF, `usv_companion/core/estimator.py`)."),
        Table("The sitl: section", "sitl-section", simulator.SITL, "A scenario's `sitl:`: the MAVLink "
              "simulator's settings (docs/sitl.md). Every key is optional.", "sitl."),
        Table("Mission file", "mission-file", mission.MISSION, "`config/missions/*.yaml`: `usv-companion run "
              "--config` reads it (docs/daemon.md)."),
    ]


def _config_doc(args) -> int:
    from .config.reference import current_block, render, replace_block

    block = render(reference_tables())
    target = args.write or args.check
    if target is None:
        sys.stdout.write(block)
        return EXIT_OK
    from .config.yamlio import read_text

    text = read_text(Path(target))
    if args.check:
        if current_block(text) != block:
            print(f"usv-companion: {target} is out of date: run usv-companion config-doc --write {target}",
                  file=sys.stderr)
            return EXIT_INTERNAL
        return EXIT_OK
    new = replace_block(text, block)
    if new is None:
        raise ConfigError(target, "", "has no generated part (the BEGIN/END markers of usv-companion config-doc)")
    Path(target).write_text(new)
    return EXIT_OK


def _plot(args) -> int:
    from .daemon.plotlog import plot_log

    log = Path(args.log)
    if not log.exists():
        raise ConfigError(str(log), "", "does not exist")
    out = Path(args.output) if args.output else log.with_suffix(".png")
    try:
        plot_log(log, out, Path(args.truth) if args.truth else None)
    except (ValueError, KeyError) as exc:
        raise ConfigError(str(log), "", f"is not a usable decision log ({exc})") from None
    print(out)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
