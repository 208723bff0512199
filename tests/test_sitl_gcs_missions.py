"""Issue 15, items 2-4, end to end with pymavlink against a lockstep usv-sitl: missions as
ArduPilot Rover runs them (MISSION_ITEM_REACHED, MISSION_CURRENT with a mission state, resuming
AUTO, MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT, item 0 = home, a MAVSDK-style upload)."""

import math

import pytest

from gcs_harness import Gcs, latlon_e7, mavsdk_is_mission_finished, scenario
from sitl.testing import SitlProcess
from usv_companion.mavlink import dialect as d

pytestmark = pytest.mark.slow          # the SITL flown by a ground station

AUTO, HOLD, MANUAL = 10, 4, 0
A, B, C = (2.0, -1.5), (4.0, -2.0), (2.5, -4.0)


@pytest.fixture
def gcs(tmp_path):
    with SitlProcess(scenario(tmp_path), lockstep=True) as sim:
        yield Gcs(sim)


def test_mission_reports_items_reached_and_a_complete_state_mavsdk_reads(gcs):
    """Item 2: MISSION_ITEM_REACHED per waypoint, MISSION_CURRENT.mission_state NOT_STARTED ->
    ACTIVE -> COMPLETE and total without home, so MAVSDK's is_mission_finished() turns true."""
    assert gcs.upload([A, B, C]) == d.MAV_MISSION_ACCEPTED
    gcs.run(1.1)
    cur = gcs.mission_current()
    assert (cur.total, cur.mission_state) == (3, d.MISSION_STATE_NOT_STARTED)
    assert gcs.arm() == d.MAV_RESULT_ACCEPTED
    assert gcs.set_mode(AUTO) == d.MAV_RESULT_ACCEPTED
    gcs.run(2.0)
    assert gcs.mission_current().mission_state == d.MISSION_STATE_ACTIVE
    assert gcs.mission_current().mission_mode == 1                     # a mode that runs the mission
    assert not mavsdk_is_mission_finished(gcs, 3)
    assert gcs.run(60.0, until=lambda: mavsdk_is_mission_finished(gcs, 3))
    assert gcs.reached() == [1, 2, 3]
    assert "Reached waypoint #1" in gcs.texts() and "Mission Complete" in gcs.texts()
    cur = gcs.mission_current()
    assert (cur.seq, cur.total, cur.mission_state) == (3, 3, d.MISSION_STATE_COMPLETE)
    for wp in (A, B, C):
        assert gcs.closest_approach(*wp) <= 0.5                        # WP_RADIUS
    assert gcs.mode() == AUTO                                          # Rover holds in AUTO
    gcs.run(3.0)
    assert gcs.distance_to(*C) < 1.0


def test_auto_resumes_at_the_current_item_and_set_current_is_honoured(gcs):
    """Item 3: MIS_RESTART 0 resumes where AUTO was left; MISSION_SET_CURRENT answers with a
    MISSION_CURRENT of the seq asked for; DO_SET_MISSION_CURRENT is acknowledged."""
    gcs.upload([A, B, C])
    gcs.arm()
    gcs.set_mode(AUTO)
    assert gcs.run(30.0, until=lambda: gcs.reached() == [1])
    gcs.set_mode(HOLD)
    gcs.run(1.1)
    assert gcs.mission_current().seq == 2
    assert gcs.mission_current().mission_state == d.MISSION_STATE_NOT_STARTED   # stopped
    gcs.set_mode(AUTO)                                                 # resumes at item 2
    gcs.run(0.5)
    assert gcs.mission_current().seq == 2
    assert gcs.run(30.0, until=lambda: len(gcs.reached()) == 2)
    assert gcs.reached() == [1, 2]                                     # not item 1 again

    # MISSION_SET_CURRENT (a message, no ack): Rover answers with MISSION_CURRENT of that seq
    gcs.mav.mission_set_current_send(1, 1, 1)
    assert gcs.sim.wait("MISSION_CURRENT", lambda m: m.seq == 1).mission_state == d.MISSION_STATE_ACTIVE
    t1 = gcs.t_ms
    assert gcs.run(30.0, until=lambda: len(gcs.reached()) == 3)
    assert gcs.reached()[-1] == 1 and gcs.closest_approach(*A, since_ms=t1) <= 0.5

    # the command: valid items accepted, others denied
    assert gcs.command(d.MAV_CMD_DO_SET_MISSION_CURRENT, 3) == d.MAV_RESULT_ACCEPTED
    assert gcs.sim.wait("MISSION_CURRENT", lambda m: m.seq == 3)
    assert gcs.command(d.MAV_CMD_DO_SET_MISSION_CURRENT, 9) == d.MAV_RESULT_DENIED
    t2 = gcs.t_ms
    assert gcs.run(30.0, until=lambda: gcs.mission_current().mission_state == d.MISSION_STATE_COMPLETE)
    assert gcs.reached()[-1] == 3 and gcs.closest_approach(*C, since_ms=t2) <= 0.5
    assert gcs.closest_approach(*B, since_ms=t2) > 0.5                 # item 2 was skipped


def test_mis_restart_1_restarts_and_set_current_while_stopped(gcs):
    gcs.param("MIS_RESTART", 1)
    gcs.upload([A, B, C])
    gcs.arm()
    gcs.set_mode(AUTO)
    assert gcs.run(30.0, until=lambda: gcs.reached() == [1, 2])
    gcs.set_mode(HOLD)
    gcs.set_mode(AUTO)                                                 # MIS_RESTART 1: item 1 again
    gcs.run(0.5)
    assert gcs.mission_current().seq == 1
    gcs.set_mode(HOLD)
    gcs.param("MIS_RESTART", 0)
    gcs.mav.mission_set_current_send(1, 1, 3)                          # while stopped: resume there
    assert gcs.sim.wait("MISSION_CURRENT", lambda m: m.seq == 3)
    gcs.set_mode(AUTO)
    gcs.run(0.5)
    assert gcs.mission_current().seq == 3


def test_item_0_is_home_on_download_and_an_uploaded_item_0_is_dropped(gcs):
    """Item 4 (Rover's convention): a download returns home as item 0, whatever was uploaded
    there; home follows the boat while disarmed."""
    assert gcs.upload([A, B]) == d.MAV_MISSION_ACCEPTED
    items = gcs.download()
    assert len(items) == 3
    home_lat, home_lon = latlon_e7(0.0, 0.0)
    assert (items[0].x, items[0].y) == (home_lat, home_lon)
    assert [(i.x, i.y) for i in items[1:]] == [latlon_e7(*A), latlon_e7(*B)]
    assert all(i.command == d.MAV_CMD_NAV_WAYPOINT for i in items)
    # home is where the boat is while disarmed (and fixed once armed)
    gcs.set_mode(MANUAL)
    gcs.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    for _ in range(4):
        gcs.rc({1: 1500, 3: 1800})
        gcs.run(1.0)
    gcs.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    gcs.run(3.0)
    p = gcs.pose()
    assert math.hypot(p.x, p.y) > 1.0
    home = gcs.download()[0]
    assert abs(home.x - latlon_e7(p.x, p.y)[0]) < 100 and abs(home.y - latlon_e7(p.x, p.y)[1]) < 100
    assert gcs.command(d.MAV_CMD_GET_HOME_POSITION) == d.MAV_RESULT_ACCEPTED
    hp = gcs.sim.wait("HOME_POSITION")
    assert (hp.latitude, hp.longitude) == (home.x, home.y) and math.hypot(hp.x - p.x, hp.y - p.y) < 0.6


def test_mavsdk_style_upload_on_rover_loses_item_0_and_says_so(gcs):
    """MAVSDK's Mission plugin sends its first waypoint as item 0 (current = 1), no home item
    (mission_impl.cpp convert_to_int_items); ArduPilot's AP_Mission drops item 0. The SITL does
    the same by default, and says why in a STATUSTEXT."""
    assert gcs.upload([A, B, C], home_item=False, mavsdk_current=True) == d.MAV_MISSION_ACCEPTED
    assert gcs.sim.wait("STATUSTEXT", lambda m: "item 0 is home" in m.text)
    items = gcs.download()
    assert [(i.x, i.y) for i in items[1:]] == [latlon_e7(*B), latlon_e7(*C)]


def test_mavsdk_style_mission_with_sim_mis_item0_visits_all_three_and_finishes(tmp_path):
    """Acceptance: three waypoints, no home item, as MAVSDK's Mission plugin sends them; with
    SIM_MIS_ITEM0 = 1 (here from the scenario's sitl.params) all three are visited and
    MAVSDK's is_mission_finished() turns true; progress numbers are MAVSDK's (0..2 of 3)."""
    with SitlProcess(scenario(tmp_path, "  params: {SIM_MIS_ITEM0: 1}\n"), lockstep=True) as sim:
        gcs = Gcs(sim)
        assert gcs.upload([A, B, C], home_item=False, mavsdk_current=True) == d.MAV_MISSION_ACCEPTED
        assert [(i.x, i.y) for i in gcs.download()] == [latlon_e7(*p) for p in (A, B, C)]
        gcs.arm()
        assert gcs.set_mode(AUTO) == d.MAV_RESULT_ACCEPTED
        gcs.run(1.0)
        assert gcs.mission_current().seq == 0 and gcs.mission_current().total == 3
        assert gcs.run(60.0, until=lambda: mavsdk_is_mission_finished(gcs, 3))
        assert gcs.reached() == [0, 1, 2]
        for wp in (A, B, C):
            assert gcs.closest_approach(*wp) <= 0.5
        assert "Reached waypoint #0" in gcs.texts()              # a 0.5 s hold is 0 s to Rover
