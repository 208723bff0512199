"""End to end: the SITL as a separate process in lockstep, the daemon over UDP loopback,
judged by the SITL's ground truth (hull against the real ellipses)."""

import dataclasses
import socket
import threading

import numpy as np
import pytest
import yaml

from helpers import SCENARIOS, read_truth, wait_for, write_skid_mission
from usv_companion.config import load_scenario
from usv_companion.daemon.demo import mission_for, run_demo
from usv_companion.mavlink.transport import free_tcp_port, free_udp_port
from usv_companion.simulation.offline import simulate

pytestmark = pytest.mark.slow          # the SITL as its own process


def offline_sequence(path):
    """The offline simulator's trajectory sequence with the daemon's planner settings."""
    sc = load_scenario(path)
    pilot = mission_for(sc, "udpin:127.0.0.1:1").pilot
    sim = dataclasses.replace(sc.simulation, duration_s=sc.simulation.duration_s * 1.5)
    m = simulate(dataclasses.replace(sc, pilot=pilot, simulation=sim), keep_log=False).metrics
    return [(t["obstacle_id"], t["direction"]) for t in m["trajectories"]]


def wire_sequence(res):
    return [(t["obstacle_id"], t["direction"]) for t in res["trajectories"]]


def with_sitl(tmp_path, name, sitl: dict):
    """A copy of a shipped scenario with a `sitl:` section (vessel path made absolute)."""
    doc = yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())
    doc["vessel"] = str((SCENARIOS / doc["vessel"]).resolve())
    doc["sitl"] = sitl
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


@pytest.mark.parametrize("name", ["paper_sim_case1", "paper_sim_case2", "paper_experiment"])
def test_paper_scenarios_over_mavlink_match_the_offline_sequence(tmp_path, name):
    code, res = run_demo(SCENARIOS / f"{name}.yaml", tmp_path, lockstep=True, quiet=True, plot=False)
    assert res["caught"] and not res["collided"], res
    assert code == 0
    assert wire_sequence(res) == offline_sequence(SCENARIOS / f"{name}.yaml")
    assert not any(k.startswith("dropped") for k in res["daemon_counters"])


def test_packet_loss_and_latency_cause_no_collision(tmp_path):
    # free-running (2x): a lossy, late link is a matter of real time, not of lockstep timeouts
    path = with_sitl(tmp_path, "paper_sim_case2", {"faults": {"packet_loss": 0.10, "latency_s": 0.05}})
    code, res = run_demo(path, tmp_path, speedup=2.0, quiet=True, plot=False)
    summary = {k: res[k] for k in ("caught", "catch_time_s", "collided", "min_clearance_m", "daemon_counters")}
    assert not res["collided"], summary
    assert res["caught"], summary


def test_a_pose_cut_stops_the_propellers_within_half_a_second(tmp_path):
    import json
    path = with_sitl(tmp_path, "paper_sim_case2", {"faults": {"pose_dropouts": [{"start_s": 20.0, "end_s": 23.0}]},
                                                   "truth_decimation_s": 0.02})
    code, res = run_demo(path, tmp_path, lockstep=True, quiet=True, plot=False,
                         sitl_args=("--lockstep-timeout", "0.05"))
    truth = json.loads((tmp_path / "truth.json").read_text())
    cols = truth["columns"]
    rows = np.array(truth["trajectory"])
    t, port, stbd = rows[:, cols.index("t")], rows[:, cols.index("port_n")], rows[:, cols.index("starboard_n")]
    thrust = np.abs(port) + np.abs(stbd)
    assert thrust[(t > 19.0) & (t < 20.0)].min() > 0.0              # driving before the cut
    assert np.all(thrust[(t >= 20.5) & (t < 23.0)] == 0.0)          # zero within 0.5 s
    assert thrust[(t > 23.5) & (t < 25.0)].max() > 0.0              # resumes
    assert res["caught"] and not res["collided"]


def test_datagrams_from_other_addresses_are_dropped_unparsed(tmp_path):
    """The peer filter (the parser's side: test_daemon_wire.py, from the vehicle's address)."""
    port = free_udp_port()
    stop = threading.Event()
    rng = np.random.default_rng(3)

    def spray():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _ in range(20000):                                   # bounded
                if stop.wait(0.002):
                    return
                junk = bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
                if rng.random() < 0.3:
                    junk = b"\xfd" + junk                            # looks like MAVLink 2
                s.sendto(junk, ("127.0.0.1", port))

    th = threading.Thread(target=spray, daemon=True)
    th.start()
    try:
        code, res = run_demo(SCENARIOS / "paper_experiment.yaml", tmp_path, lockstep=True, quiet=True,
                             plot=False, port=port)
    finally:
        stop.set()
        th.join()
    summary = {k: res[k] for k in ("caught", "catch_time_s", "collided", "daemon_counters", "foreign_datagrams")}
    assert res["caught"] and not res["collided"], summary
    assert wire_sequence(res) == offline_sequence(SCENARIOS / "paper_experiment.yaml"), summary
    assert res["foreign_datagrams"] > 50, summary                    # dropped before parsing
    assert not any(k.startswith("failsafe") for k in res["daemon_counters"]), summary


def test_the_daemon_reconnects_when_the_vehicle_restarts(tmp_path):
    """TCP link: the SITL dies and a new one starts on the same port (its clock from zero);
    the daemon reconnects, notices the restart, and flies on."""
    import subprocess
    import sys
    import time

    from usv_companion.daemon.demo import stop_process
    from usv_companion.daemon.runner import Runner

    port = free_tcp_port()

    def sitl(truth):
        proc = subprocess.Popen([sys.executable, "-m", "sitl.cli", str(SCENARIOS / "paper_sim_case2.yaml"),
                                 "--speedup", "2", "--out", f"tcpin:127.0.0.1:{port}", "--truth", str(truth), "-q"],
                                stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:                     # bounded wait for its listener
            try:
                with socket.create_connection(("127.0.0.1", port), 0.2):
                    return proc
            except OSError:
                proc.poll()
            time.sleep(0.05)
        stop_process(proc)
        raise AssertionError("SITL did not listen")

    first = sitl(tmp_path / "t1.json")
    runner = Runner(mission_for(load_scenario(SCENARIOS / "paper_sim_case2.yaml"), f"tcp:127.0.0.1:{port}"))
    second = None
    try:
        runner.open()
        runner.run(until=lambda c: (c.clock.now or 0.0) > 4.0)
        before = runner.companion.steps
        stop_process(first)
        second = sitl(tmp_path / "t2.json")
        t0 = time.monotonic()
        runner.run(until=lambda c: (c.clock.reboots > 0 and (c.clock.now or 0.0) > 8.0) or time.monotonic() - t0 > 60)
        after = runner.companion.steps
    finally:
        runner.close()
        stop_process(first)
        if second is not None:
            stop_process(second)
    assert runner.companion.clock.reboots == 1
    assert after - before > 200                                # ~100 commands a second again
    import json
    assert json.loads((tmp_path / "t2.json").read_text())["path_length_m"] > 0.2


def test_run_command_flies_and_stops_on_sigterm(tmp_path):
    """`usv-companion run` as its own process against `usv-sitl` (lockstep): it flies, and on
    SIGTERM it sends zero thrust before exiting 0."""
    import json
    import signal
    import subprocess
    import sys

    from usv_companion.daemon.demo import start_sitl, stop_process

    port = free_udp_port()
    mission = write_skid_mission(tmp_path / "mission.yaml", port, tmp_path, planner={"hull_margin_m": 0.0})
    truth = tmp_path / "truth.json"
    scenario = with_sitl(tmp_path, "paper_sim_case2", {"truth_decimation_s": 0.02})
    sitl = start_sitl(scenario, port, truth, None, True, 200.0,
                      ("--lockstep-timeout", "0.02", "--truth-every", "0.2"))
    daemon = subprocess.Popen([sys.executable, "-m", "usv_companion.cli", "run", "--config", str(mission)],
                              stderr=subprocess.PIPE, text=True)

    def truth_doc():
        return read_truth(truth)

    try:
        # under way: armed, in MANUAL and moving (setup takes a few wall seconds)
        assert wait_for(lambda: truth_doc().get("path_length_m", 0.0) > 0.3, 60.0)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger:   # item 8: counted at exit
            for i in range(50):
                stranger.sendto(b"\xfd\x09junk" + bytes([i]), ("127.0.0.1", port))
        sprayed_at = truth_doc().get("sim_time_s", 0.0)     # lockstep: time moves on the daemon's commands,
        assert wait_for(lambda: truth_doc().get("sim_time_s", 0.0) > sprayed_at + 1.0, 30.0)  # so it read on
        daemon.send_signal(signal.SIGTERM)
        code = daemon.wait(20.0)
        err = daemon.stderr.read()
        steps = [json.loads(line) for line in (tmp_path / "mission.jsonl").read_text().splitlines()
                 if '"type":"step"' in line]
        last_command_t = steps[-1]["t"]
        # the SITL steps on its lockstep timeout once the daemon is gone
        assert wait_for(lambda: truth_doc().get("sim_time_s", 0.0) > last_command_t + 0.3, 30.0)
    finally:
        if daemon.poll() is None:
            daemon.kill()
        stop_process(sitl)
    doc = truth_doc()
    cols, rows = doc["columns"], doc["trajectory"]
    assert code == 0, err
    assert not doc["collided"]
    after = [r for r in rows if r[cols.index("t")] > last_command_t + 0.1]
    assert after and all(r[cols.index("port_n")] == 0.0 and r[cols.index("starboard_n")] == 0.0 for r in after), err
    assert (tmp_path / "mission.tlog").stat().st_size > 10000
    # the daemon's own last word (its tlog): zero thrust (neutral), then the overrides released
    from sitl.testing import read_tlog
    sent = [(m.chan1_raw, m.chan3_raw) for _, m in read_tlog(tmp_path / "mission.tlog")
            if m.get_type() == "RC_CHANNELS_OVERRIDE" and m.get_srcSystem() == 255]
    assert sent[-1] == (0, 0) and sent[-2] == (1500, 1500), sent[-5:]
    assert any(ch != (1500, 1500) for ch in sent[:-3])                  # it did drive before
    # item 8: the exit line counts what was dropped, foreign datagrams included
    import re
    line = [ln for ln in err.splitlines() if "dropped:" in ln][-1]
    assert int(re.search(r"dropped: (\d+)", line).group(1)) >= 50 and "foreign_datagrams 50" in line, line


def test_guided_velocity_on_the_bundled_sitl_catches_the_target(tmp_path):
    """Issue 10 follow-up: in lockstep the SITL answered the daemon's request for a heartbeat
    (sent when GUIDED was accepted) with the heartbeat it had built before the mode change
    (MANUAL, disarmed): the daemon took that for the operator's mode change and held for good."""
    code, res = run_demo(SCENARIOS / "ardupilot_motorboat.yaml", tmp_path, lockstep=True, quiet=True,
                         plot=False, profile="guided_velocity")
    assert not any(k.startswith("held") for k in res["daemon_counters"]), res["daemon_counters"]
    assert res["caught"] and not res["collided"], res
    assert code == 0
