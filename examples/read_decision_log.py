"""Reading a decision log: what the planner chose, when, and what the propellers did.

A decision log is JSONL, one record a line, each with a `type`: `config` (the mission), `switch`
(a new trajectory: the target, or the limit cycle around an obstacle, with the obstacles then
known), `event` (engaged, held, failsafe, caught, inside, ...) and `step` (the state, the plan
and the propeller forces of a control step). The daemon writes one per run (`logs.directory`;
`usv-companion demo` leaves it in ./usv-demo/), and so does `pilot_loop.py --log`.

    python examples/read_decision_log.py usv-demo/paper_sim_case1.jsonl
"""

from __future__ import annotations

import argparse
from collections import Counter

from usv_companion.daemon.logs import read_jsonl


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", help="a .jsonl decision log")
    a = ap.parse_args(argv)

    records = read_jsonl(a.log)
    kinds = Counter(r.get("type") for r in records)
    print(f"{a.log}: " + ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())))
    for r in records:
        if r["type"] == "config":
            print(f"mission {r.get('mission')}, profile {r.get('profile')}")
        elif r["type"] == "switch":
            what = "target" if r["obstacle_id"] is None else f"limit cycle around {r['obstacle_id']} ({r['direction']})"
            print(f"t={r['t']:7.2f} s  {what}")
        elif r["type"] == "event":
            t = f"t={r['t']:7.2f} s" if r.get("t") is not None else " " * 11
            extra = {k: v for k, v in r.items() if k not in ("type", "t", "event")}
            print(f"{t}  {r['event']} {extra if extra else ''}".rstrip())
    steps = [r for r in records if r["type"] == "step"]
    if steps:
        peak = max(max(abs(s["port_n"]), abs(s["starboard_n"])) for s in steps)
        last = steps[-1]
        print(f"{len(steps)} steps from t={steps[0]['t']:.2f} to {last['t']:.2f} s; peak propeller force "
              f"{peak:.2f} N; last mode {last.get('mode')}, distance to the target {last.get('distance_m')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
