"""usv-sitl: run a scenario as a MAVLink vehicle (ArduPilot Rover boat semantics).

    usv-sitl SCENARIO.yaml [--speedup N | --lockstep [--lockstep-timeout S] [--idle-speedup N]]
             [--out udp:127.0.0.1:14550 ...]
             [--truth PATH] [--seed N] [--duration S] [--signing-key-file F]

Exit codes: 0 stopped normally (end of --duration, SIGINT, SIGTERM); 2 bad input (the message
names the file and key); 1 internal error.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import sys
from pathlib import Path

ENV_KEY = "USV_SITL_SIGNING_KEY"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="usv-sitl", description=__doc__.split("\n\n")[0])
    p.add_argument("scenario", help="scenario YAML (its sitl: section configures the simulator)")
    timing = p.add_mutually_exclusive_group()
    timing.add_argument("--speedup", type=float, default=1.0,
                        help="free-running at N x real time (inf: as fast as possible); default 1")
    timing.add_argument("--lockstep", action="store_true",
                        help="advance one control period per thruster command received")
    p.add_argument("--lockstep-timeout", type=float, default=0.5, metavar="S",
                   help="lockstep: after S wall seconds without a thruster command nobody is stepping "
                        "the world, and it runs on its own (0: never)")
    p.add_argument("--idle-speedup", type=float, default=1.0, metavar="N",
                   help="lockstep: while nobody steps it, run at N x real time (default 1; "
                        "0: one control period per --lockstep-timeout)")
    p.add_argument("--out", action="append", metavar="DEVICE",
                   help="link: udp:H:P (send to), udpin:H:P, tcpin:H:P, tcp:H:P, /dev/tty[:BAUD]; "
                        "repeatable; default udp:127.0.0.1:14550")
    p.add_argument("--truth", metavar="PATH", help="write ground truth JSON here (periodically and on exit)")
    p.add_argument("--truth-every", type=float, default=1.0, metavar="S", help="truth write period, wall s")
    p.add_argument("--seed", type=int, help="random seed (default: the scenario's simulation.seed)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S simulated seconds")
    p.add_argument("--signing-key-file", metavar="F",
                   help=f"MAVLink 2 signing key: 64 hex digits or a passphrase (also ${ENV_KEY})")
    p.add_argument("--camera", metavar="[HOST:]PORT", nargs="?", const="127.0.0.1:8554",
                   help="serve an overhead camera of the scene as MJPEG at http://HOST:PORT/stream.mjpg "
                        "(settings: the scenario's sitl.camera section); default 127.0.0.1:8554")
    p.add_argument("--camera-record", metavar="DIR", help="also write every camera frame to DIR")
    p.add_argument("-v", "--verbose", action="count", default=0)
    p.add_argument("-q", "--quiet", action="store_true")
    return p


def _signing_key(args) -> bytes | None:
    from usv_companion.mavlink import signing_key
    text = None
    if args.signing_key_file:
        try:
            text = Path(args.signing_key_file).read_text()
        except OSError as exc:
            raise _BadInput(f"{args.signing_key_file}: cannot read signing key ({exc.strerror})")
        if not text.strip():
            raise _BadInput(f"{args.signing_key_file}: signing key file is empty")
    elif os.environ.get(ENV_KEY, "").strip():
        text = os.environ[ENV_KEY]
    return signing_key(text) if text is not None else None


class _BadInput(Exception):
    pass


def _camera(args, scenario, cfg):
    """The --camera IP camera (sitl.camera.SitlCamera), started, or None."""
    if args.camera is None:
        return None
    from .camera import CameraSettings, SitlCamera
    host, _, port = args.camera.rpartition(":")
    try:
        port_n = int(port)
    except ValueError:
        raise _BadInput(f"--camera: expected [HOST:]PORT, got {args.camera!r}") from None
    cam = SitlCamera(scenario, cfg.camera or CameraSettings(), host or "127.0.0.1", port_n,
                     record_dir=args.camera_record)
    try:
        cam.start()
    except OSError as exc:
        raise _BadInput(f"--camera: cannot serve on {args.camera} ({exc.strerror})") from None
    return cam


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    level = logging.WARNING if args.quiet else (logging.DEBUG if args.verbose > 1 else logging.INFO)
    logging.basicConfig(level=level, format="%(asctime)s usv-sitl %(levelname)s %(name)s: %(message)s")
    try:
        from usv_companion.config import ConfigError, load_scenario

        from .config import sitl_config
        from .link import LinkError
        from .runner import Runner
    except Exception as exc:                         # noqa: BLE001
        print(f"usv-sitl: internal error while starting: {exc!r}", file=sys.stderr)
        return 1
    if not (args.speedup > 0 and not math.isnan(args.speedup)):
        print("usv-sitl: --speedup: expected a number > 0 (or inf)", file=sys.stderr)
        return 2
    if args.lockstep_timeout < 0 or not math.isfinite(args.lockstep_timeout):
        print("usv-sitl: --lockstep-timeout: expected a number >= 0", file=sys.stderr)
        return 2
    if not args.idle_speedup >= 0:
        print("usv-sitl: --idle-speedup: expected a number >= 0 (or inf)", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.scenario)
        cfg = sitl_config(scenario)
        key = _signing_key(args)
        seed = scenario.simulation.seed if args.seed is None else args.seed
        camera = _camera(args, scenario, cfg)
        runner = Runner(scenario, cfg, seed, args.out or ["udp:127.0.0.1:14550"],
                        lockstep=args.lockstep, speedup=args.speedup,
                        lockstep_timeout_s=args.lockstep_timeout, idle_speedup=args.idle_speedup,
                        truth_path=args.truth,
                        signing_key=key, truth_every_s=args.truth_every, duration_s=args.duration,
                        camera=camera)
    except ConfigError as exc:
        print(f"usv-sitl: {exc}", file=sys.stderr)
        return 2
    except (LinkError, _BadInput) as exc:
        print(f"usv-sitl: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:                         # noqa: BLE001
        logging.getLogger("sitl").exception("internal error while starting")
        print(f"usv-sitl: internal error: {exc!r}", file=sys.stderr)
        return 1

    def _stop(signum, frame):
        runner.stop()

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    if camera is not None:
        print(f"usv-sitl: camera at {camera.url}", file=sys.stderr, flush=True)
    mode = "lockstep" if args.lockstep else f"x{args.speedup:g}"
    print(f"usv-sitl: {scenario.name} ({mode}, seed {seed}) on {', '.join(ep.device for ep in runner.endpoints)}",
          file=sys.stderr, flush=True)
    code = 0
    try:
        runner.run()
    except Exception as exc:                         # noqa: BLE001
        logging.getLogger("sitl").exception("internal error")
        print(f"usv-sitl: internal error: {exc!r}", file=sys.stderr)
        code = 1
    finally:
        runner.write_truth()
        bad = runner.counters()["bad_input_total"]
        print(f"usv-sitl: stopped at t={runner.world.t:.3f} s; bad input ignored: {bad}",
              file=sys.stderr, flush=True)
        runner.close()
        if camera is not None:
            camera.stop()
    return code


if __name__ == "__main__":
    raise SystemExit(main())
