"""Wall time of `usv-companion identify fit` on a standard log (no speed is asserted in tests).

    PYTHONPATH=. python scripts/bench_identify.py [--vessel config/vessels/paper_usv.yaml] [--rate 50]

Flies `identify plan`'s flight of the vessel in-process (pose noise 3 mm / 0.15 deg, propeller
lag, a light current), writes it as the daemon's tlog and decision log, then times each stage
of the fit as the CLI runs it: reading the logs, the fit, the report with its figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from identify_support import daemon_logs, guessed  # noqa: E402
from usv_companion.config import load_vessel  # noqa: E402
from usv_companion.identify.fit import fit  # noqa: E402
from usv_companion.identify.flight import default_conditions, fly_plan  # noqa: E402
from usv_companion.identify.plan import PlanRequest, default_fence, design  # noqa: E402
from usv_companion.identify.readers import read_logs  # noqa: E402
from usv_companion.identify.report import write_outputs  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vessel", default=str(ROOT / "config" / "vessels" / "paper_usv.yaml"))
    ap.add_argument("--rate", type=float, default=50.0, help="pose rate of the log, Hz")
    a = ap.parse_args(argv)
    v = load_vessel(a.vessel)
    g = guessed(v)
    plan = design(g, PlanRequest(default_fence(g)))
    cond = dataclasses.replace(default_conditions(1), control_period_s=1.0 / a.rate,
                               plant_dt_s=min(0.01, 1.0 / a.rate),
                               thruster_time_constant_s=v.thruster_time_constant_s or 0.1)
    log, _, _ = fly_plan(plan.config, v, plan.fence, cond)
    with tempfile.TemporaryDirectory() as tmp:
        tl, js = daemon_logs(log, Path(tmp) / "identify")
        mb = (tl.stat().st_size + js.stat().st_size) / 1e6
        t0 = time.perf_counter()
        back = read_logs([tl, js])
        t1 = time.perf_counter()
        res = fit(back, g, force_scale="measured")
        t2 = time.perf_counter()
        write_outputs(res, g, Path(tmp) / "fitted.yaml", Path(tmp) / "report.md", "bench", "bench", None, None, back)
        t3 = time.perf_counter()
    print(f"{v.name}: {len(log)} poses over {log.duration_s:.0f} s at {a.rate:g} Hz ({mb:.1f} MB of logs)")
    print(f"  read logs {t1 - t0:5.2f} s")
    print(f"  fit       {t2 - t1:5.2f} s ({res.iterations} iterations)")
    print(f"  report    {t3 - t2:5.2f} s (figures)")
    print(f"  total     {t3 - t0:5.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
