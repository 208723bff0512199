"""The protocol surface of usv-sitl: docs/sitl.md's tables checked against the code (every row
implemented, everything implemented in a row, each row's test present), and in-process checks of
the rows no wire test covers."""

import math
import re

import pytest

from sitl import telemetry
from sitl.config import sitl_config
from sitl.params import ParamTable
from sitl.streams import StreamSchedule
from sitl.testing import ROOT
from sitl.vehicle import COMMANDS, SUPPORTED_MODES, Vehicle
from usv_companion.config import load_scenario
from usv_companion.mavlink import dialect as d
from usv_companion.mavlink import messages as mm
from usv_companion.mavlink.modes import RoverMode

DOC = ROOT / "docs" / "sitl.md"
TESTS = ROOT / "tests"
CASE1 = ROOT / "config" / "scenarios" / "paper_sim_case1.yaml"


def table(heading: str) -> list[list[str]]:
    """The rows (cells) of the first table after a heading of docs/sitl.md."""
    text = DOC.read_text()
    i = text.index(heading + "\n")
    rows = []
    for line in text[i:].splitlines()[1:]:
        if rows and not line.startswith("|"):
            break
        if line.startswith("|") and not line.startswith("| ---"):
            cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            rows.append(cells)
    return rows[1:]                                              # without the header row


def handled_messages() -> set[str]:
    return {name[4:].upper() for name in dir(Vehicle) if name.startswith("_on_")}


def assert_tests_exist(rows, col):
    for row in rows:
        path, _, func = row[col].partition("::")
        src = (TESTS / path).read_text()
        assert re.search(rf"^def {re.escape(func)}\(", src, re.M), f"{row[0]}: no test {row[col]}"


def test_docs_message_table_is_the_implementation():
    rows = table("### Messages the vehicle acts on")
    assert {r[0] for r in rows} == handled_messages()
    assert_tests_exist(rows, 2)


def test_docs_command_table_is_the_implementation():
    rows = table("### Commands (COMMAND_LONG and COMMAND_INT)")
    documented = {getattr(d, "MAV_CMD_" + r[0]): int(r[1]) for r in rows}
    assert all(k == v for k, v in documented.items())            # names and ids agree
    assert set(documented) == set(COMMANDS)
    assert_tests_exist(rows, 3)


def test_docs_mode_table_is_the_implementation():
    rows = table("### Modes")
    assert {(r[0], int(r[1])) for r in rows} == {(m.name, int(m)) for m in SUPPORTED_MODES}
    assert all(int(RoverMode[r[0]]) == int(r[1]) for r in rows)
    assert_tests_exist(rows, 3)


def test_docs_stream_table_is_the_implementation():
    sc = load_scenario(CASE1)
    cfg = sitl_config(sc)
    rates = telemetry.default_rates(cfg)
    names = {v[1]: k for k, v in telemetry.STREAMS.items()}
    seen = set()
    for row in table("## Streams"):
        for name in (n.strip() for n in row[0].split(",")):
            seen.add(name)
            want = cfg.pose_hz if row[1] == "pose" else float(row[1])
            assert rates[names[name]] == want, name
    assert seen == set(names)


# --- rows without a wire test ---------------------------------------------------------------
class _Link:
    def __init__(self, cfg):
        self.schedule = StreamSchedule(telemetry.default_rates(cfg))


def _msg(m, src=255):
    m._header = d.MAVLink_header(m.id, srcSystem=src, srcComponent=190)
    return m


@pytest.fixture
def vehicle():
    sc = load_scenario(CASE1)
    return Vehicle(ParamTable(), sc.pilot.vessel, -35.363261, 149.165230), _Link(sitl_config(sc))


def test_housekeeping_messages_are_accepted_quietly(vehicle):
    v, link = vehicle
    for m in (d.MAVLink_heartbeat_message(d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
              d.MAVLink_system_time_message(1735689600000000, 0),
              d.MAVLink_mission_ack_message(1, 1, d.MAV_MISSION_ACCEPTED, 0)):
        assert v.handle(_msg(m), 0, link) == []
    assert not v.counters                                        # handled, not "ignored"
    v.handle(_msg(d.MAVLink_vibration_message(0, 0, 0, 0, 0, 0, 0)), 0, link)
    assert v.counters["ignored_messages"] == 1                   # the contrast


def test_request_data_stream_sets_a_group_on_that_link(vehicle):
    v, link = vehicle
    other = _Link(sitl_config(load_scenario(CASE1)))
    v.handle(_msg(d.MAVLink_request_data_stream_message(1, 1, d.MAV_DATA_STREAM_EXTRA1, 4, 1)), 0, link)
    assert link.schedule.interval_us[d.MAVLINK_MSG_ID_ATTITUDE] == 250_000
    assert other.schedule.interval_us[d.MAVLINK_MSG_ID_ATTITUDE] == 10_000       # pose rate, untouched
    v.handle(_msg(d.MAVLink_request_data_stream_message(1, 1, d.MAV_DATA_STREAM_EXTRA1, 4, 0)), 0, link)
    assert link.schedule.interval_us[d.MAVLINK_MSG_ID_ATTITUDE] == -1


def test_message_interval_is_reported(vehicle):
    v, link = vehicle
    out = v.handle(_msg(d.MAVLink_command_long_message(1, 1, d.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                                       d.MAVLINK_MSG_ID_SYS_STATUS, 0, 0, 0, 0, 0, 0)), 0, link)
    assert out[0].result == d.MAV_RESULT_ACCEPTED and out[1].interval_us == 1_000_000
    out = v.handle(_msg(d.MAVLink_command_long_message(1, 1, d.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0,
                                                       1, 0, 0, 0, 0, 0, 0)), 0, link)
    assert out == [out[0], d.MAVLINK_MSG_ID_AUTOPILOT_VERSION] and out[0].result == d.MAV_RESULT_ACCEPTED


def test_mission_start_and_rtl_commands(vehicle):
    v, link = vehicle

    def cmd(c, *p):
        p = list(p) + [0.0] * (7 - len(p))
        return v.handle(_msg(d.MAVLink_command_long_message(1, 1, c, 0, *p)), 0, link)[0].result

    assert cmd(d.MAV_CMD_MISSION_START) == d.MAV_RESULT_FAILED               # no mission
    lat, lon = mm.local_to_global(-35.363261, 149.165230, 2.0, 1.0)
    v.handle(_msg(d.MAVLink_mission_count_message(1, 1, 2, 0)), 0, link)
    for seq in range(2):
        v.handle(_msg(d.MAVLink_mission_item_int_message(1, 1, seq, 6, 16, 0, 1, 0, 0, 0, 0,
                                                         int(lat * 1e7), int(lon * 1e7), 0, 0)), 0, link)
    assert cmd(d.MAV_CMD_MISSION_START, 1, 2) == d.MAV_RESULT_DENIED         # first/last item: Rover says no
    assert cmd(d.MAV_CMD_MISSION_START) == d.MAV_RESULT_ACCEPTED and v.mode == RoverMode.AUTO
    assert cmd(d.MAV_CMD_NAV_RETURN_TO_LAUNCH) == d.MAV_RESULT_ACCEPTED and v.mode == RoverMode.RTL
    assert cmd(d.MAV_CMD_DO_SET_MODE, 1, 7) == d.MAV_RESULT_FAILED           # SIMPLE: not modelled
    assert cmd(d.MAV_CMD_DO_SET_MODE, 1, 11) == d.MAV_RESULT_ACCEPTED        # the same mode: fine


def test_mission_item_float_upload_and_request(vehicle):
    """The deprecated float forms: MISSION_ITEM uploads, MISSION_REQUEST gets MISSION_ITEM back."""
    v, link = vehicle
    lat, lon = mm.local_to_global(-35.363261, 149.165230, 3.0, -1.0)
    v.handle(_msg(d.MAVLink_mission_count_message(1, 1, 2, 0)), 0, link)
    for seq in range(2):
        out = v.handle(_msg(d.MAVLink_mission_item_message(1, 1, seq, 3, 16, 0, 1, 0, 0, 0, 0, lat, lon, 0, 0)),
                       0, link)
    assert out[0].get_type() == "MISSION_ACK" and out[0].type == d.MAV_MISSION_ACCEPTED
    item = v.handle(_msg(d.MAVLink_mission_request_message(1, 1, 1, 0)), 0, link)[0]
    assert item.get_type() == "MISSION_ITEM"
    assert (item.x, item.y) == (pytest.approx(lat, abs=1e-5), pytest.approx(lon, abs=1e-5))
    home = v.handle(_msg(d.MAVLink_mission_request_int_message(1, 1, 0, 0)), 0, link)[0]
    assert (home.x, home.y) == (-353632610, 1491652300)


def test_long_statustext_goes_out_in_chunks(vehicle):
    v, _ = vehicle
    text = "Ignoring SET_POSITION_TARGET_GLOBAL_INT; set ACC_IGNORE in mask"
    msgs = v.text(d.MAV_SEVERITY_INFO, text)
    assert len(msgs) == 2 and msgs[0].id == msgs[1].id != 0 and [m.chunk_seq for m in msgs] == [0, 1]
    assert "".join(m.text if isinstance(m.text, str) else m.text.decode() for m in msgs) == text
    short = v.text(d.MAV_SEVERITY_INFO, "Arming motors")
    assert len(short) == 1 and short[0].id == 0


def test_manual_control_out_of_range_is_counted_not_driven(vehicle):
    v, link = vehicle
    v.handle(_msg(d.MAVLink_manual_control_message(1, 0, 1500, 0, 0, 0)), 0, link)
    assert v.counters["invalid_field"] == 1 and not v.overrides
    v.handle(_msg(d.MAVLink_manual_control_message(1, 0, -1000, 1000, 0, 0)), 0, link)
    assert v.overrides[1][0] == 1000 and v.overrides[3][0] == 2000
    assert math.isclose(v.mixer.rc_input(3, lambda ch: v.rc(ch, 0)), 1.0)
