"""End to end: `identify plan --sitl` writes the mission, the daemon flies its excitation
program against usv-sitl (a separate process, lockstep, UDP loopback; pose noise 3 mm and
0.15 degrees, propeller lag, a light current), `identify fit` reads the daemon's tlog and
decision log, and the fitted coefficients are compared with the SITL's."""

import json

import pytest
import yaml

from helpers import VESSELS
from usv_companion.cli import main
from usv_companion.config import load_vessel
from usv_companion.daemon.demo import free_udp_port, start_sitl, stop_process
from usv_companion.daemon.mission import load_mission
from usv_companion.daemon.runner import Runner

pytestmark = pytest.mark.slow          # the SITL as its own process

COEFFICIENTS = ("m11", "m22", "m33", "d1", "d2", "d3", "alpha1", "alpha2", "alpha3")
KEEP = ("run+60", "run+100", "run-60", "turn_starboard+60", "turn_port+60", "zigzag", "pivot_starboard")


def test_plan_fly_fit_through_the_sitl_and_the_daemon(tmp_path, capsys):
    mission_path, world = tmp_path / "identify.yaml", tmp_path / "world.yaml"
    assert main(["identify", "plan", "--vessel", str(VESSELS / "paper_usv.yaml"), "--out", str(mission_path),
                 "--sitl", "--sitl-scenario", str(world), "--rate", "20", "--log-dir", str(tmp_path),
                 "--no-preview"]) == 0
    # a shorter flight than the plan's (one manoeuvre of each kind), to keep the suite quick
    doc = yaml.safe_load(mission_path.read_text())
    doc["excitation"]["manoeuvres"] = [m for m in doc["excitation"]["manoeuvres"]
                                       if any(_label(m).startswith(k) for k in KEEP)]
    doc["excitation"]["manoeuvres"] = list({_label(m): m for m in doc["excitation"]["manoeuvres"]}.values())
    mission_path.write_text(yaml.safe_dump(doc))

    port = free_udp_port()
    sitl = start_sitl(world, port, tmp_path / "truth.json", None, True, 900.0, ("--truth-every", "5"))
    mission = load_mission(mission_path)
    assert mission.excitation is not None and len(mission.excitation.manoeuvres) == 7
    runner = Runner(mission, device=f"udpin:127.0.0.1:{port}")
    try:
        runner.open()
        runner.run(until=lambda c: c.pilot.done or sitl.poll() is not None or (c.clock.now or 0.0) > 900.0)
    finally:
        runner.close()
        stop_process(sitl)
    program = runner.companion.pilot
    assert program.stopped == "complete", program.events[-5:]
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["sim_time_s"] > 100 and not truth["collided"]

    capsys.readouterr()
    assert main(["identify", "fit", str(tmp_path / "identify.tlog"), str(tmp_path / "identify.jsonl"),
                 "--vessel", str(VESSELS / "paper_usv.yaml"), "--out", str(tmp_path / "fitted.yaml"),
                 "--thrust-curve", "measured", "--no-plots", "--report", str(tmp_path / "r.md")]) == 0
    fitted, true = load_vessel(tmp_path / "fitted.yaml"), load_vessel(VESSELS / "paper_usv.yaml")
    for n in COEFFICIENTS:
        tv, ev = getattr(true.model, n), getattr(fitted.model, n)
        assert (abs(ev - tv) < 0.1) if n.startswith("alpha") else (abs(ev - tv) / tv < 0.1), (n, ev, tv)
    assert "held out for validation: **" in (tmp_path / "r.md").read_text()
    # the operator saw each manoeuvre announced, and the end
    texts = _statustexts(tmp_path / "identify.tlog")
    assert sum(t.startswith("USV identify ") for t in texts) == 7
    assert "USV identify: all stop: complete" in texts


def _label(m: dict) -> str:
    pct = f"{round(100 * m['thrust']):+d}"
    kind = m["kind"]
    if kind == "run":
        return f"run{pct}"
    if kind == "zigzag":
        return f"zigzag{pct}"
    return f"{kind}_{m['direction']}{pct}"


def _statustexts(path):
    from usv_companion.mavlink import mavutil
    log = mavutil.mavlink_connection(str(path))
    out = []
    while True:
        m = log.recv_match(type="STATUSTEXT")
        if m is None:
            break
        out.append(m.text)
    return out
