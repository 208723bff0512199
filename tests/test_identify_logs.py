"""Reading flights: the daemon's tlog and decision log, the SITL's truth file; bad logs give a
clear error (exit 2 from the CLI) that names the file."""

import functools
import json
import math

import numpy as np
import pytest

from identify_support import daemon_logs, vessel
from usv_companion.cli import main
from usv_companion.daemon.logs import TlogWriter
from usv_companion.identify.excitation import ExcitationConfig, Manoeuvre
from usv_companion.identify.flight import default_conditions, fly_plan
from usv_companion.identify.flightlog import LogError
from usv_companion.identify.readers import read_logs
from usv_companion.mavlink import dialect as d

FENCE = ((-20.0, -20.0), (20.0, -20.0), (20.0, 20.0), (-20.0, 20.0))


@functools.lru_cache(maxsize=None)
def short_flight():
    v = vessel("paper_usv")
    cfg = ExcitationConfig((Manoeuvre("run", 0.6, duration_s=4.0, heading_rad=0.0),
                            Manoeuvre("turn", 0.4, 0.3, "port", 6.0)), start=(0.0, 0.0))
    log, truth, _ = fly_plan(cfg, v, FENCE, default_conditions(3))
    return log


def test_tlog_and_decision_log_read_back_what_was_flown(tmp_path):
    log = short_flight()
    tl, js = daemon_logs(log, tmp_path / "run")
    back = read_logs([tl, js])
    assert len(back) == len(log)
    assert np.max(np.abs(back.t - log.t)) < 1e-6
    assert np.max(np.abs(back.north - log.north)) < 1e-6
    assert np.max(np.abs(np.remainder(back.yaw - log.yaw + math.pi, 2 * math.pi) - math.pi)) < 1e-6
    assert np.array_equal(back.port_n.astype(np.float32), log.port_n.astype(np.float32))
    assert list(back.label) == list(log.label)
    assert any("USV_EXACT_THRUST" in n for n in back.notes)


def test_either_log_alone_is_enough_for_exact_thrust(tmp_path):
    log = short_flight()
    tl, js = daemon_logs(log, tmp_path / "run")
    only_tlog = read_logs([tl])
    assert set(only_tlog.label) == {""}                   # no labels without the decision log
    assert np.allclose(only_tlog.starboard_n, log.starboard_n, atol=1e-5)
    only_jsonl = read_logs([js])
    assert np.allclose(only_jsonl.port_n, log.port_n) and list(only_jsonl.label) == list(log.label)


def test_a_failsafe_event_means_zero_thrust_until_the_next_step(tmp_path):
    """With RC overrides in the tlog the forces come from the decision log's steps; where a
    failsafe left no steps (the daemon sent stops) the thrust is zero, not held."""
    log = short_flight()
    tl, js = daemon_logs(log, tmp_path / "run", thrust="rc")
    kept, inserted = [], False
    for ln in js.read_text().splitlines():
        rec = json.loads(ln)
        if rec.get("type") == "step" and 3.0 <= rec["t"] < 3.5:
            if not inserted:
                kept.append(json.dumps({"type": "event", "t": 3.0, "event": "failsafe", "reason": "pose stale"}))
                inserted = True
            continue
        kept.append(ln)
    js.write_text("\n".join(kept) + "\n")
    both = read_logs([tl, js])
    assert any("decision log" in n for n in both.notes)
    gap = (both.t >= 3.0) & (both.t < 3.5)
    assert gap.sum() > 20 and np.all(both.port_n[gap] == 0.0)        # poses from the tlog, thrust zero
    before = np.flatnonzero(both.t < 3.0)[-1]
    assert both.port_n[before] > 0.0 and both.port_n[np.flatnonzero(both.t >= 3.5)[0]] > 0.0


def test_samples_where_the_operator_had_taken_over_are_left_out(tmp_path):
    """HOLD (a mode change on the radio) or disarmed: the commands drove nothing."""
    log = short_flight()
    state = lambda t: (t < 12.0, 4 if 3.0 <= t < 6.0 else 0)                  # noqa: E731 HOLD, then disarmed
    tl, js = daemon_logs(log, tmp_path / "run", state=state)
    back = read_logs([tl, js])
    off = ~np.isfinite(back.port_n)
    assert np.all(off[(back.t >= 3.5) & (back.t < 6.0)]) and np.all(off[back.t >= 13.0])
    assert not off[(back.t > 1.0) & (back.t < 3.0)].any() and not off[(back.t > 7.0) & (back.t < 12.0)].any()
    assert any("left out" in n for n in back.notes)


def test_local_position_with_attitude_is_read(tmp_path):
    log = short_flight()
    ap = d.MAVLink(None, srcSystem=1, srcComponent=1)
    me = d.MAVLink(None, srcSystem=1, srcComponent=191)
    w = TlogWriter(tmp_path / "lp.tlog")
    for k in range(len(log)):
        ms = int(round(log.t[k] * 1000))
        w.packet(ms * 1000, d.MAVLink_attitude_message(ms, 0.0, 0.0, float(log.yaw[k]), 0, 0, 0).pack(ap))
        w.packet(ms * 1000, d.MAVLink_local_position_ned_message(ms, float(log.north[k]), float(log.east[k]), 0,
                                                                 0, 0, 0).pack(ap))
        w.packet(ms * 1000, d.MAVLink_usv_exact_thrust_message(ms * 1000, 1, 1, 0, float(log.port_n[k]),
                                                               float(log.starboard_n[k])).pack(me))
    w.close()
    back = read_logs([tmp_path / "lp.tlog"])
    assert "LOCAL_POSITION_NED" in back.notes[0]
    assert len(back) == len(log) and np.allclose(back.east, log.east, atol=1e-5)


def test_rc_overrides_alone_need_the_decision_log(tmp_path):
    log = short_flight()
    ap = d.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = d.MAVLink(None, srcSystem=255, srcComponent=191)
    w = TlogWriter(tmp_path / "rc.tlog")
    nan21 = [math.nan] * 21
    for k in range(0, len(log)):
        us = int(round(log.t[k] * 1e6))
        w.packet(us, d.MAVLink_odometry_message(us, 1, 12, float(log.north[k]), float(log.east[k]), 0,
                                                [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, nan21, nan21).pack(ap))
        w.packet(us, d.MAVLink_rc_channels_override_message(1, 1, 1500, 65535, 1600, *([65535] * 5),
                                                            *([0] * 10)).pack(gcs))
    w.close()
    with pytest.raises(LogError, match=r"rc\.tlog.*RC overrides.*\.jsonl"):
        read_logs([tmp_path / "rc.tlog"])


@pytest.mark.parametrize("content, problem", [
    (b"", "is empty"),
    (bytes(np.random.default_rng(0).integers(0, 256, 20000, dtype=np.uint8)), "no MAVLink messages|no pose messages"),
    (b"\x00" * 5000, "no MAVLink messages|no pose messages"),
])
def test_a_corrupt_or_empty_tlog_is_refused(tmp_path, content, problem):
    p = tmp_path / "bad.tlog"
    p.write_bytes(content)
    with pytest.raises(LogError, match=problem):
        read_logs([p])


def test_a_truncated_tlog_still_reads_what_it_holds(tmp_path):
    log = short_flight()
    tl, _ = daemon_logs(log, tmp_path / "run")
    data = tl.read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[:len(data) // 2 + 7] + b"\xfd\x99garbage" * 100)
    back = read_logs([cut])
    assert 0.4 * len(log) < len(back) < 0.6 * len(log)


@pytest.mark.parametrize("name, content, problem", [
    ("bad.jsonl", "not json\n{also not\n", "no control-step records"),
    ("bad.jsonl", json.dumps({"type": "config"}) + "\n", "no control-step records"),
    ("bad.json", "{]", "not a usv-sitl truth file"),
    ("bad.json", json.dumps({"columns": ["t"], "trajectory": [[0.0]]}), "not a usv-sitl truth file"),
    ("bad.csv", "t,north\n", "unknown kind of log"),
])
def test_other_bad_logs_are_refused(tmp_path, name, content, problem):
    p = tmp_path / name
    p.write_text(content)
    with pytest.raises(LogError, match=problem):
        read_logs([p])


def test_a_truth_file_is_a_log_with_exact_poses(tmp_path):
    log = short_flight()
    rows = [[float(log.t[k]), float(log.north[k]), float(log.east[k]), float(log.yaw[k]), 0, 0, 0,
             float(log.port_n[k]), float(log.starboard_n[k])] for k in range(len(log))]
    p = tmp_path / "truth.json"
    p.write_text(json.dumps({"columns": ["t", "north", "east", "yaw", "vx", "vy", "omega", "port_n", "starboard_n"],
                             "trajectory": rows}))
    back = read_logs([p])
    assert len(back) == len(log) and "truth file" in back.notes[0]


@pytest.mark.parametrize("content", [b"", b"\x01\x02garbage" * 300])
def test_the_cli_exits_2_on_a_corrupt_or_empty_log(tmp_path, capsys, content):
    p = tmp_path / "flight.tlog"
    p.write_bytes(content)
    code = main(["identify", "fit", str(p), "--vessel", "config/vessels/paper_usv.yaml",
                 "--out", str(tmp_path / "v.yaml")])
    err = capsys.readouterr().err
    assert code == 2
    assert "flight.tlog" in err and "bad input" in err
    assert not (tmp_path / "v.yaml").exists()


def test_the_cli_exits_2_on_a_missing_log(tmp_path, capsys):
    code = main(["identify", "fit", str(tmp_path / "nope.tlog"), "--vessel", "config/vessels/paper_usv.yaml",
                 "--out", str(tmp_path / "v.yaml")])
    assert code == 2 and "does not exist" in capsys.readouterr().err
