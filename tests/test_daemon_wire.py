"""Issue 11 over the wire: the SITL as its own process, the daemon over UDP loopback, and a
relay (sitl.testing.UdpRelay) that lets a test speak from the vehicle's own address. Judged by
the SITL's ground truth. Each test names the item it covers; each fails on the code before."""

import json
import socket
import time

import numpy as np
import pytest

from helpers import SCENARIOS, read_truth, wait_for, write_skid_mission
from sitl.testing import UdpRelay
from usv_companion.config import load_scenario
from usv_companion.daemon import demo
from usv_companion.daemon.demo import mission_for, run_demo, start_sitl, stop_process
from usv_companion.daemon.runner import Runner
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink.transport import free_udp_port

EXPERIMENT = SCENARIOS / "paper_experiment.yaml"

pytestmark = pytest.mark.slow          # the SITL as its own process


def through_relay(monkeypatch, relay_for):
    """Make run_demo's SITL send to a relay in front of the daemon's port."""
    relays = []
    real = demo.start_sitl

    def start(scenario_path, port, *args, **kwargs):
        relay = relay_for(port)
        relays.append(relay)
        return real(scenario_path, relay.port, *args, **kwargs)

    monkeypatch.setattr(demo, "start_sitl", start)
    return relays


def frame(msg, src=1, comp=1, key=None, timestamp=None) -> bytes:
    mav = d.MAVLink(None, srcSystem=src, srcComponent=comp)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.timestamp = timestamp
    return msg.pack(mav)


def vehicle_heartbeat(armed=True):
    base = d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (d.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return d.MAVLink_heartbeat_message(d.MAV_TYPE_SURFACE_BOAT, d.MAV_AUTOPILOT_ARDUPILOTMEGA, base, 0, 4, 3)


def bounded_run(runner, until, seconds):
    t0 = time.monotonic()
    runner.run(until=lambda c: until(c) or time.monotonic() - t0 > seconds)


# --- item 5: peer locking ---------------------------------------------------------------------
def test_item5_a_strangers_heartbeat_before_the_vehicle_speaks_does_not_keep_the_lock(tmp_path):
    port = free_udp_port()
    sc = load_scenario(EXPERIMENT)
    runner = Runner(mission_for(sc, f"udpin:127.0.0.1:{port}", log_dir=str(tmp_path)))
    sitl = None
    try:
        runner.open()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger:
            stranger.sendto(frame(vehicle_heartbeat()), ("127.0.0.1", port))
            bounded_run(runner, lambda c: runner.received > 0, 10.0)
        assert runner.received == 1
        sitl = start_sitl(EXPERIMENT, port, tmp_path / "truth.json", None, True, 60.0)
        bounded_run(runner, lambda c: c.caught_t is not None and (c.clock.now or 0) > c.caught_t + 1.0, 60.0)
    finally:
        runner.close()
        if sitl is not None:
            stop_process(sitl)
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["caught"] and not truth["collided"], truth.get("collided_with")


def test_item5_a_vehicle_restarted_on_a_new_port_is_followed(tmp_path):
    port = free_udp_port()
    sc = load_scenario(SCENARIOS / "paper_sim_case2.yaml")
    runner = Runner(mission_for(sc, f"udpin:127.0.0.1:{port}"))
    first = start_sitl(SCENARIOS / "paper_sim_case2.yaml", port, tmp_path / "t1.json", None, True, 100.0)
    second = None
    try:
        runner.open()
        # well past the clock's 1 s back-jump tolerance: the new SITL's clock runs on its own
        # (idle time) until the daemon steps it, by more than a second on a loaded machine
        bounded_run(runner, lambda c: (c.clock.now or 0.0) > 6.0, 60.0)
        before = runner.companion.steps
        stop_process(first)
        second = start_sitl(SCENARIOS / "paper_sim_case2.yaml", port, tmp_path / "t2.json", None, True, 100.0)
        bounded_run(runner, lambda c: c.clock.reboots > 0 and runner.companion.steps > before + 300, 40.0)
    finally:
        runner.close()
        stop_process(first)
        if second is not None:
            stop_process(second)
    assert runner.companion.clock.reboots == 1
    assert runner.companion.steps > before + 300
    assert json.loads((tmp_path / "t2.json").read_text())["path_length_m"] > 0.2


# --- item 6 and the signed link ---------------------------------------------------------------
def test_item6_signed_link_refuses_forged_unsigned_and_replayed_frames_and_flies(tmp_path, monkeypatch):
    """Forged frames (wrong key, a timestamp an hour ahead), unsigned frames and replays of
    genuine ones, all from the vehicle's address: refused and counted; the genuine stream is
    never locked out, so the mission flies."""
    from usv_companion.mavlink.transport import signing_key, signing_timestamp
    monkeypatch.setenv("USV_SIGNING_KEY", "correct horse")
    monkeypatch.setenv("USV_SITL_SIGNING_KEY", "correct horse")
    wrong = signing_key("wrong horse")
    seen = {"n": 0, "forged": 0, "unsigned": 0, "replayed": 0}
    genuine = []

    def mutate(data):
        seen["n"] += 1
        out = [data]
        if seen["n"] < 200:                      # once the link is up
            pass
        elif seen["n"] % 40 == 0:
            ahead = signing_timestamp() + 3600 * 100_000
            out.insert(0, frame(vehicle_heartbeat(armed=False), key=wrong, timestamp=ahead))
            seen["forged"] += 1
        elif seen["n"] % 40 == 10:
            out.append(frame(vehicle_heartbeat(armed=False)))
            seen["unsigned"] += 1
        elif seen["n"] % 40 == 20 and genuine:
            out.append(genuine[0])
            seen["replayed"] += 1
        if len(genuine) < 5:
            genuine.append(data)
        return out

    through_relay(monkeypatch, lambda port: UdpRelay(port, mutate))
    code, res = run_demo(EXPERIMENT, tmp_path, lockstep=True, quiet=True, plot=False)
    summary = {k: res[k] for k in ("caught", "collided", "daemon_counters")}
    assert res["caught"] and not res["collided"], summary
    refused = res["daemon_counters"].get("bad_signature", 0)
    injected = seen["forged"] + seen["unsigned"] + seen["replayed"]
    assert seen["forged"] > 10 and refused >= injected - 3, (seen, summary)   # (a few after the end)


def test_garbage_from_the_vehicles_address_changes_nothing(tmp_path, monkeypatch):
    """Junk datagrams, truncated frames and bit flips in valid frames from the vehicle's own
    address reach the parser: counted, never acted on, and the mission flies the same."""
    rng = np.random.default_rng(3)
    made = {"junk": 0}

    def mutate(data):
        out = [data]
        if rng.random() < 0.3:
            r = rng.random()
            if r < 0.4:
                junk = bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
                out.append(b"\xfd" + junk if rng.random() < 0.5 else junk)
            elif r < 0.7:
                out.append(data[:int(rng.integers(1, len(data)))])
            else:
                flipped = bytearray(data)
                flipped[int(rng.integers(0, len(data)))] ^= 1 << int(rng.integers(0, 8))
                out.append(bytes(flipped))
            made["junk"] += 1
        return out

    through_relay(monkeypatch, lambda port: UdpRelay(port, mutate))
    code, res = run_demo(EXPERIMENT, tmp_path, lockstep=True, quiet=True, plot=False)
    from test_daemon_e2e import offline_sequence, wire_sequence
    summary = {k: res[k] for k in ("caught", "collided", "daemon_counters", "foreign_datagrams")}
    assert res["caught"] and not res["collided"], summary
    assert wire_sequence(res) == offline_sequence(EXPERIMENT), summary
    counted = sum(v for k, v in res["daemon_counters"].items() if k == "bad_data" or k.startswith("dropped"))
    assert made["junk"] > 200 and counted >= made["junk"], (made, summary)
    assert not any(k.startswith("failsafe") for k in res["daemon_counters"]), summary


# --- item 9: a bounded stop after kill -9 -------------------------------------------------------
def test_item9_after_kill_9_the_thrust_stops_within_the_override_timeout(tmp_path):
    """`usv-companion run` (RC overrides) killed with -9 once under way: the autopilot's
    override timeout, which the daemon set to 0.5 s, stops the propellers."""
    import signal
    import subprocess
    import sys

    port = free_udp_port()
    mission = write_skid_mission(tmp_path / "mission.yaml", port, tmp_path)
    truth = tmp_path / "truth.json"
    from test_daemon_e2e import with_sitl
    scenario = with_sitl(tmp_path, "paper_sim_case2", {"truth_decimation_s": 0.02})
    sitl = start_sitl(scenario, port, truth, None, True, 200.0, ("--lockstep-timeout", "0.01", "--truth-every", "0.2"))
    daemon = subprocess.Popen([sys.executable, "-m", "usv_companion.cli", "run", "--config", str(mission)],
                              stderr=subprocess.DEVNULL)

    def doc():
        return read_truth(truth)

    try:
        assert wait_for(lambda: doc().get("path_length_m", 0.0) > 0.5, 60.0)
        daemon.send_signal(signal.SIGKILL)
        daemon.wait(10)
        t_kill = doc()["sim_time_s"]
        assert wait_for(lambda: doc().get("sim_time_s", 0.0) > t_kill + 5.0, 60.0)
    finally:
        if daemon.poll() is None:
            daemon.kill()
        stop_process(sitl)
    # Judged on the SITL's own record of the last override it received (on a loaded machine the
    # daemon's last commands may repeat a value, so the thrust trace alone does not date them).
    final = doc()
    rows, cols = np.array(final["trajectory"]), final["columns"]
    t = rows[:, cols.index("t")]
    thrust = np.abs(rows[:, cols.index("port_n")]) + np.abs(rows[:, cols.index("starboard_n")])
    timeouts = [e for e in final["events"] if e["event"] == "rc_override_timeout" and e["channel"] in (1, 3)]
    assert {e["channel"] for e in timeouts} == {1, 3}, final["events"]
    received = max(e["received_s"] for e in timeouts)
    stopped = max(e["t_s"] for e in timeouts)
    assert thrust[(t > received - 0.2) & (t < received)].max() > 0.0   # under way until then ...
    assert stopped - received <= 0.5 + 0.02, (received, stopped)      # RC_OVERRIDE_TIME 0.5 s
    assert thrust[t >= stopped + 0.02].max() == 0.0 and t[-1] > stopped + 1.0   # ... then stopped
