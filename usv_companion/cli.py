"""`usv-companion` command line: simulate (offline closed loop) and the daemon's commands.

Exit codes: 0 ran, 2 bad input (the message names the file and key), 1 internal error.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import sys
from pathlib import Path

from .config import ConfigError, load_scenario

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2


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
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.command == "simulate":
            return _simulate(args)
    except ConfigError as exc:
        print(f"usv-companion: bad input: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return EXIT_INTERNAL
    except Exception as exc:  # the CLI boundary: report, never a bare traceback for users
        logging.getLogger(__name__).debug("internal error", exc_info=True)
        print(f"usv-companion: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    return EXIT_INTERNAL


def _simulate(args) -> int:
    from .simulate import LOG_COLUMNS, simulate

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


if __name__ == "__main__":
    sys.exit(main())
