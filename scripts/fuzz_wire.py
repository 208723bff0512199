#!/usr/bin/env python3
"""MAVLink fuzzing over the wire, from the vehicle's own address, at scale (issue 11).

Flies a scenario again and again (`usv-sitl` in lockstep as its own process, the daemon over
UDP loopback) through a relay that mutates the vehicle's datagrams (sitl.testing.WireFuzzer:
fields at extremes re-packed with a valid CRC, bit flips, truncations, replays, junk), until
`--mutants` mutated datagrams have reached the daemon. Each run must end (no hang), must log
no traceback, and must catch the target with no collision by the SITL's truth.

A well-formed heartbeat saying "disarmed" (or another mode) is an operator's action, which the
daemon obeys by releasing the vehicle: a run under a stream of such forgeries cannot be caught.
So the main runs forge none (WireFuzzer(operator_actions=False): all other fields, replays of
everything else), and `--forgery-runs` further runs forge them too; those must end with no
collision, and the daemon's releases are counted. Prints the figures; exit 0 only if every run
passed.

    python scripts/fuzz_wire.py [--mutants 100000] [--rate 1.0] [--forgery-runs 3]
                                [--scenario paper_experiment] [--seed 0]
"""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sitl.testing import UdpRelay, WireFuzzer  # noqa: E402
from usv_companion.daemon import demo  # noqa: E402


class TracebackCounter(logging.Handler):
    def __init__(self):
        super().__init__(logging.ERROR)
        self.records: list[str] = []

    def emit(self, record):
        if record.exc_info:
            self.records.append(self.format(record))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mutants", type=int, default=100_000)
    ap.add_argument("--rate", type=float, default=1.0, help="mutants per genuine datagram (0..1)")
    ap.add_argument("--scenario", default="paper_experiment")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--forgery-runs", type=int, default=3, help="runs that also forge operator actions")
    args = ap.parse_args()
    scenario = ROOT / "config" / "scenarios" / f"{args.scenario}.yaml"
    tracebacks = TracebackCounter()
    logging.getLogger().addHandler(tracebacks)
    logging.getLogger().setLevel(logging.ERROR)
    kinds, counters = Counter(), Counter()
    runs = failed = 0
    total = 0
    t0 = time.monotonic()
    real_start = demo.start_sitl
    forged_runs = forged_failed = 0
    forged_counters = Counter()
    while total < args.mutants or forged_runs < args.forgery_runs:
        forging = total >= args.mutants
        fuzz = WireFuzzer(seed=args.seed + runs + forged_runs, rate=args.rate, operator_actions=forging)
        relays = []

        def start(path, port, *a, **k):
            relays.append(UdpRelay(port, fuzz))
            return real_start(path, relays[-1].port, *a, **k)

        demo.start_sitl = start
        out = Path(tempfile.mkdtemp(prefix=f"fuzz-wire-{runs}-"))
        w0 = time.monotonic()
        try:
            code, res = demo.run_demo(scenario, out, lockstep=True, quiet=True, plot=False)
        finally:
            demo.start_sitl = real_start
            for r in relays:
                r.stop()
        sitl_tb = "Traceback" in res.get("sitl_stderr", "")
        if forging:
            forged_runs += 1
            forged_counters.update(res["daemon_counters"])
            ok = not res["collided"] and not sitl_tb
            forged_failed += not ok
            held = sum(v for k, v in res["daemon_counters"].items() if k.startswith("held_"))
            print(f"forgery run {forged_runs}: {'ok' if ok else 'FAILED'}  caught {res['catch_time_s']}  "
                  f"collided {res['collided']}  released {held} times  mutants {fuzz.mutants}  "
                  f"wall {time.monotonic() - w0:.1f} s", flush=True)
            continue
        runs += 1
        total += fuzz.mutants
        kinds.update(fuzz.counters)
        counters.update(res["daemon_counters"])
        ok = res["caught"] and not res["collided"]
        failed += not ok
        print(f"run {runs}: {'ok' if ok else 'FAILED'}  caught {res['catch_time_s']}  collided {res['collided']}  "
              f"mutants {fuzz.mutants}  wall {time.monotonic() - w0:.1f} s"
              f"{'  SITL traceback' if sitl_tb else ''}", flush=True)
        failed += sitl_tb
    wall = time.monotonic() - t0
    dropped = {k: v for k, v in counters.items() if k in ("bad_data", "bad_signature", "stale_backlog")
               or k.startswith(("dropped_", "pose_rejected_", "held_", "failsafe_", "param_out"))}
    print(f"\n{total} mutated datagrams from the vehicle's address in {runs} runs of {args.scenario}, "
          f"{wall:.0f} s wall")
    print(f"  mutants by kind: {dict(sorted(kinds.items()))}")
    print(f"  daemon: {dict(sorted(dropped.items()))}")
    print(f"  runs caught with no collision: {runs - failed} of {runs}; tracebacks logged: {len(tracebacks.records)}")
    if forged_runs:
        released = {k: v for k, v in forged_counters.items() if k.startswith(("held_", "engaged"))}
        print(f"  with forged operator actions too: {forged_runs - forged_failed} of {forged_runs} runs ended "
              f"with no collision; {dict(sorted(released.items()))}")
    for tb in tracebacks.records[:3]:
        print(tb)
    return 0 if failed == 0 and forged_failed == 0 and not tracebacks.records else 1


if __name__ == "__main__":
    sys.exit(main())
