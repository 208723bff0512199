"""`usv-companion identify plan|fit`: the command-line side of the identification.

    usv-companion identify plan --vessel V.yaml --out mission.yaml [--fence N,E N,E N,E ...]
    usv-companion identify fit RUN.tlog RUN.jsonl --vessel V.yaml --out vessel.yaml [--report r.md]

Bad input (a configuration or log problem) raises ConfigError, which the main CLI turns into
exit code 2 with the file and what is wrong.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

from ..config import ConfigError, load_vessel, read_yaml
from ..config.profiles import PROPELLER_PROFILES

EXIT_OK = 0


def add_parsers(sub) -> None:
    idp = sub.add_parser("identify", help="identify the vessel model (Eq. 26) from logs of your boat (docs/identify.md)")
    isub = idp.add_subparsers(dest="identify_command", required=True)
    p = isub.add_parser("plan", help="write a mission that flies the identification manoeuvres inside a geofence")
    p.add_argument("--vessel", required=True, help="vessel file: your first guess (sizes the manoeuvres; thruster curve, separation)")
    p.add_argument("--out", required=True, help="mission YAML to write")
    p.add_argument("--fence", metavar='"N,E N,E N,E ..."',
                   help="geofence vertices in local NED metres, one string (write --fence=\"-20,-20 20,-20 ...\" "
                        "when it starts with a minus); default: a square sized to the vessel")
    p.add_argument("--start", metavar="N,E", help="where each manoeuvre starts (default: the fence's centroid)")
    p.add_argument("--levels", default="0.3,0.6,1.0", help="propeller commands of the runs (default 0.3,0.6,1.0)")
    p.add_argument("--max-command", type=float, default=1.0, help="cap on every propeller command (default 1)")
    p.add_argument("--profile", choices=PROPELLER_PROFILES,
                   help="output profile (default ardupilot_skid; sitl_exact with --sitl)")
    p.add_argument("--connect", help="link.connect of the mission (default: /dev/serial0,921600, or the SITL's)")
    p.add_argument("--pose", choices=("local_position", "odometry", "global_position"), help="pose source")
    p.add_argument("--rate", type=float, default=50.0, help="pose/control rate in Hz (default 50)")
    p.add_argument("--log-dir", help="logs.directory of the mission (default: beside the mission)")
    p.add_argument("--sitl", action="store_true", help="for the bundled SITL: UDP 14551, sitl_exact, odometry, arm and MANUAL")
    p.add_argument("--sitl-scenario", help="also write a usv-sitl scenario to fly the mission against")
    p.add_argument("--no-preview", action="store_true", help="do not fly the plan with the vessel's model first")

    f = isub.add_parser("fit", help="fit the vessel model to logs of an identification flight")
    f.add_argument("logs", nargs="+", help="RUN.tlog and/or RUN.jsonl (the daemon's), or a usv-sitl truth .json")
    f.add_argument("--vessel", required=True, help="the vessel file the flight used (thruster curve, separation, prior)")
    f.add_argument("--out", required=True, help="fitted vessel file to write")
    f.add_argument("--report", help="markdown report to write (figures beside it)")
    f.add_argument("--thrust-curve", choices=("nominal", "measured"), default="nominal",
                   help="'measured': the vessel file's thruster curve is a bollard-pull measurement, so the "
                        "masses are absolute; 'nominal' (default): known only up to a force scale")
    f.add_argument("--name", help="name of the fitted vessel (default: the prior's + _identified)")
    f.add_argument("--hold-out", help="manoeuvre kept out of the fit to validate it (label or index; 'none')")
    f.add_argument("--compare", help="a vessel file with the true coefficients (SITL tests): adds an error column")
    f.add_argument("--smoothing", type=float, help="Savitzky-Golay window of the poses, s (default 0.6)")
    f.add_argument("--kernel", type=float, help="modulating kernel width, s (default 1.5)")
    f.add_argument("--no-current", action="store_true", help="assume no current")
    f.add_argument("--fixed-lag", action="store_true", help="keep the vessel file's thrusters.time_constant_s")
    f.add_argument("--no-plots", action="store_true", help="report without figures")

    c = isub.add_parser("check", help="fly a scenario offline with the fitted file in the Pilot and the "
                                      "scenario's vessel as the boat; compare with the scenario's own run")
    c.add_argument("fitted", help="the fitted vessel file")
    c.add_argument("--scenario", required=True, help="scenario YAML whose vessel is the true boat "
                                                     "(e.g. config/scenarios/paper_sim_case1.yaml)")


def run(args) -> int:
    if args.identify_command == "plan":
        return _plan(args)
    if args.identify_command == "check":
        return _check(args)
    return _fit(args)


def _check(args) -> int:
    from ..config import load_scenario
    from .check import compare

    res = compare(load_scenario(args.scenario), load_vessel(args.fitted))

    def line(r):
        seq = " -> ".join("target" if o is None else f"obstacle {o} ({d})" for o, d in r["sequence"])
        caught = f"caught at {r['catch_time_s']:.2f} s" if r["caught"] else "not caught"
        return f"{caught}; {seq}" + ("; COLLIDED" if r["collided"] else "")

    print(f"{res['scenario']} with its own vessel:   {line(res['true'])}")
    print(f"{res['scenario']} with {Path(args.fitted).name}: {line(res['fitted'])}")
    change = res["catch_time_change"]
    print(("agree" if res["agree"] else "DIFFER") + (f": catch time {100 * change:+.1f} %" if change is not None else ""))
    return EXIT_OK if res["agree"] else 1


def _point(text: str, what: str) -> tuple[float, float]:
    try:
        n, e = (float(x) for x in text.split(","))
    except ValueError:
        raise ConfigError(what, "", f"expected N,E in metres, got {text!r}") from None
    if not (math.isfinite(n) and math.isfinite(e)):
        raise ConfigError(what, "", f"expected finite numbers, got {text!r}")
    return n, e


def _out_dir_ok(path: str):
    if not Path(path).resolve().parent.is_dir():
        raise ConfigError(path, "", "its directory does not exist")


def _plan(args) -> int:
    from .mission_file import mission_yaml, sitl_scenario_yaml
    from .plan import PlanRequest, default_fence, design, preview

    vessel = load_vessel(args.vessel)
    _out_dir_ok(args.out)
    if args.sitl_scenario:
        _out_dir_ok(args.sitl_scenario)
    fence = tuple(_point(p, "--fence") for p in args.fence.replace(";", " ").split()) if args.fence \
        else default_fence(vessel)
    if len(fence) < 3:
        raise ConfigError("--fence", "", f"a polygon needs at least 3 vertices, got {len(fence)}")
    start = _point(args.start, "--start") if args.start else None
    try:
        levels = tuple(float(x) for x in args.levels.split(","))
    except ValueError:
        raise ConfigError("--levels", "", f"expected commands like 0.3,0.6,1.0, got {args.levels!r}") from None
    if not all(0 < abs(x) <= 1 for x in levels) or not 0 < args.max_command <= 1:
        raise ConfigError("--levels", "", "commands must lie in (0, 1]")
    if not args.rate > 0:
        raise ConfigError("--rate", "", "expected a rate > 0 Hz")
    try:
        plan = design(vessel, PlanRequest(fence, start, levels, args.max_command))
    except ValueError as exc:
        raise ConfigError(args.out, "", str(exc)) from None
    pv = None if args.no_preview else preview(plan, vessel, control_period_s=1.0 / args.rate)
    out = Path(args.out)
    text = mission_yaml(plan, vessel, Path(args.vessel), out, args, pv)
    out.write_text(text)
    print(f"{out}: {len(plan.config.manoeuvres)} manoeuvres inside a {len(fence)}-vertex fence, "
          f"start ({plan.config.start[0]:g}, {plan.config.start[1]:g}), fence margin {plan.config.fence_margin_m:g} m")
    if pv is not None:
        print(f"  predicted with {vessel.name}'s model: {pv['duration_s'] / 60:.1f} min, closest to the fence "
              f"{pv['min_fence_clearance_m']:.1f} m" + (f"; cut short at the margin: {', '.join(pv['cut_short'])}"
                                                        if pv["cut_short"] else "")
              + ("" if pv["completed"] else f"; NOT completed: {pv['stopped']}"))
    for n in plan.notes:
        print(f"  note: {n}")
    if args.sitl_scenario:
        sp = Path(args.sitl_scenario)
        sp.write_text(sitl_scenario_yaml(plan, Path(args.vessel), sp, args.rate,
                                         (pv or {}).get("duration_s", 600.0)))
        print(f"  SITL scenario: {sp}")
    return EXIT_OK


def _fit(args) -> int:
    import dataclasses

    from .fit import FitSettings, fit
    from .flightlog import LogError
    from .readers import read_logs
    from .report import write_outputs

    prior = load_vessel(args.vessel)
    truth = load_vessel(args.compare) if args.compare else None
    _out_dir_ok(args.out)
    if args.report:
        _out_dir_ok(args.report)
    settings = FitSettings()
    if args.smoothing is not None:
        settings = dataclasses.replace(settings, smoothing_s=_positive(args.smoothing, "--smoothing"))
    if args.kernel is not None:
        settings = dataclasses.replace(settings, kernel_s=_positive(args.kernel, "--kernel"))
    hold = None if args.hold_out is None else ("" if args.hold_out.lower() == "none" else args.hold_out)
    settings = dataclasses.replace(settings, hold_out=hold, estimate_current=not args.no_current,
                                   estimate_lag=not args.fixed_lag)
    try:
        log = read_logs(args.logs)
        result = fit(log, prior, settings, force_scale=args.thrust_curve)
    except LogError as exc:
        raise ConfigError(exc.file, "", exc.problem) from None
    name = args.name or f"{prior.name}_identified"
    raw = read_yaml(Path(args.vessel))
    mass = raw.get("hull", {}).get("mass_kg") if isinstance(raw, dict) and isinstance(raw.get("hull"), dict) else None
    sources = ", ".join(os.path.basename(p) for p in args.logs)
    written = write_outputs(result, prior, Path(args.out), Path(args.report) if args.report else None,
                            sources, name, mass, truth, log, plots=not args.no_plots)
    load_vessel(args.out)                 # the file must be a valid vessel file
    _summary(result, truth, written)
    return EXIT_OK


def _positive(x: float, what: str) -> float:
    if not (math.isfinite(x) and x > 0):
        raise ConfigError(what, "", f"expected a number > 0, got {x}")
    return x


def _summary(result, truth, written):
    from .report import COEFFICIENTS
    print(f"{written['vessel']}: fitted from {result.samples} samples over {result.duration_s:.0f} s")
    for n in COEFFICIENTS:
        e = result.estimates[n]
        ci = f"± {e.half_width:.3g}" if math.isfinite(e.half_width) else "(no interval)"
        err = ""
        if truth is not None:
            tv = getattr(truth.model, n)
            err = f"   truth {tv:.4g} ({e.value - tv:+.3f})" if n.startswith("alpha") else \
                f"   truth {tv:.4g} ({100 * (e.value - tv) / tv:+.1f} %)"
        print(f"  {n:7s} {e.value:10.4g} {ci:12s} {e.status}{err}")
    tau = result.estimates["time_constant_s"]
    print(f"  lag {tau.value:.3f} s; current ({result.current[0]:+.3f}, {result.current[1]:+.3f}) m/s")
    if result.held_out is not None:
        h = result.held_out
        print(f"  held out {h.label}: error/range surge {100 * h.nrmse[0]:.1f} %, sway {100 * h.nrmse[1]:.1f} %, "
              f"yaw rate {100 * h.nrmse[2]:.1f} %")
    for k in ("report",):
        if k in written:
            print(f"  report: {written[k]}")
    for w in result.warnings:
        print(f"usv-companion: warning: {w}", file=sys.stderr)
