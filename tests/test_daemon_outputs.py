"""Output profiles: the inverse of Rover's skid-steer input path, through the SITL's model of
that path (sitl.mixer, written from ArduPilot's behaviour), and the other profiles' messages."""

import math

import numpy as np
import pytest

from sitl import mixer
from usv_companion.core.types import Status, ThrustCommand
from usv_companion.core.vessel import Vessel
from usv_companion.daemon.mission import OutputConfig, SkidProfile
from usv_companion.daemon.outputs import (inverse_skid_mix, inverse_thrust_scaling, make_profile, rc_pwm)
from usv_companion.mavlink import dialect as d


def rover_motor_outputs(steer_pwm, thr_pwm, k: SkidProfile):
    """Rover's MANUAL path for the two RC inputs (Mode::get_pilot_input by PILOT_STEER_TYPE,
    the skid-steer scaling, the mix, MOT_THR_MIN/EXPO), from sitl.mixer, MOT_SLEWRATE 0."""
    params = {"RCMAP_ROLL": 1, "RCMAP_THROTTLE": 3, "PILOT_STEER_TYPE": k.pilot_steer_type, "MOT_SLEWRATE": 0}
    for ch in (1, 3):
        params.update({f"RC{ch}_MIN": k.rc_min, f"RC{ch}_TRIM": k.rc_trim, f"RC{ch}_MAX": k.rc_max,
                       f"RC{ch}_DZ": k.rc_dead_zone, f"RC{ch}_REVERSED": 0})
    rover = mixer.RoverMixer(params.__getitem__)
    st, th = rover.pilot({1: steer_pwm, 3: thr_pwm}.get, 0.02)
    left, right = mixer.skid_steer(st, th, k.thrust_asymmetry, 0.5)
    return (mixer.scaled_throttle(left, k.throttle_min_pct, k.thrust_expo),
            mixer.scaled_throttle(right, k.throttle_min_pct, k.thrust_expo))


@pytest.mark.parametrize("steer_type", [0, 1, 2, 3])
@pytest.mark.parametrize("k", [SkidProfile(), SkidProfile(thrust_asymmetry=2.0),
                               SkidProfile(thrust_expo=0.4, rc_dead_zone=30, rc_min=1100, rc_max=1900),
                               SkidProfile(thrust_expo=-0.3, thrust_asymmetry=1.5),
                               SkidProfile(rc_dead_zone=30)])
def test_skid_profile_inverts_rovers_mixer(k, steer_type):
    """Every PILOT_STEER_TYPE, forward and astern (types 0 and 2 reverse the steering while the
    throttle input is negative, 1 reads two paddles)."""
    import dataclasses
    k = dataclasses.replace(k, pilot_steer_type=steer_type)
    prof = make_profile(OutputConfig(profile="ardupilot_skid", skid=k), Vessel(), 1, 1)
    rng = np.random.default_rng(0)
    span = (k.rc_max - k.rc_trim - k.rc_dead_zone)
    for _ in range(500):
        port, stbd = rng.uniform(-1, 1, 2)
        ch = prof.channels(ThrustCommand(0, 0, port, stbd))
        left, right = rover_motor_outputs(ch[1], ch[3], k)
        # one microsecond of PWM is the resolution; the expo curve steepens it near zero
        tol = 2.5 / span if k.thrust_expo == 0 else 0.06
        if steer_type != 1 and k.thrust_expo == 0:
            # Rover reads these sticks in whole steps (1 % of throttle), times MOT_THST_ASYM astern
            tol = 0.011 * k.thrust_asymmetry + 2.5 / span
        assert left == pytest.approx(port, abs=tol) and right == pytest.approx(stbd, abs=tol)


def test_the_acceptance_example_of_the_sitl_in_reverse():
    # SITL acceptance: ch1 = 1700, ch3 = 1800 gives left/right 2000/1600 us, i.e. outputs 1.0/0.2
    prof = make_profile(OutputConfig(profile="ardupilot_skid"), Vessel(), 1, 1)
    assert prof.channels(ThrustCommand(0, 0, 1.0, 0.2)) == {1: 1700, 3: 1800}
    assert prof.channels(ThrustCommand.zero()) == {1: 1500, 3: 1500}


def test_throttle_minimum_dead_band_rounds():
    assert inverse_thrust_scaling(0.02, 5.0, 0.0) == 0.0
    assert inverse_thrust_scaling(0.04, 5.0, 0.0) > 0.0
    assert mixer.scaled_throttle(inverse_thrust_scaling(0.5, 5.0, 0.0), 5.0, 0.0) == pytest.approx(0.5)


def test_overrides_come_from_the_gcs_id_and_release_hands_back():
    prof = make_profile(OutputConfig(profile="ardupilot_skid", gcs_system_id=255), Vessel(), 1, 1)
    (out,) = prof.command(ThrustCommand(1.0, 0.5, 0.45, 0.23), None, 1000)
    assert out.source_system == 255 and out.msg.chan1_raw != 0xFFFF and out.msg.chan2_raw == 0xFFFF
    (rel,) = prof.release()
    assert rel.msg.chan1_raw == 0 and rel.msg.chan3_raw == 0


def test_passthrough_exact_and_guided_messages():
    v = Vessel()
    cmd = ThrustCommand(1.1, -0.55, 0.5, -0.25)
    (pt,) = make_profile(OutputConfig(profile="ardupilot_passthrough"), v, 1, 1).command(cmd, None, 0)
    assert (pt.msg.chan1_raw, pt.msg.chan3_raw) == (1750, 1375)
    (ex,) = make_profile(OutputConfig(profile="sitl_exact"), v, 1, 1).command(cmd, None, 2000)
    assert isinstance(ex.msg, d.MAVLink_usv_exact_thrust_message) and ex.msg.port_n == pytest.approx(1.1)
    (stop,) = make_profile(OutputConfig(profile="sitl_exact"), v, 1, 1).stop(0)
    assert stop.msg.flags & d.USV_THRUST_FLAGS_STOP
    status = Status(t=1.0, mode="target", obstacle_id=None, direction=None, desired_vn=0.3, desired_ve=0.4,
                    surge_force_n=0, yaw_moment_nm=0, s1=0, s2=0, saturated=False, distance_to_target_m=5.0)
    (gv,) = make_profile(OutputConfig(profile="guided_velocity"), v, 1, 1).command(cmd, status, 1000)
    m = gv.msg
    assert m.coordinate_frame == d.MAV_FRAME_LOCAL_NED and (m.vx, m.vy) == pytest.approx((0.3, 0.4))
    assert m.type_mask & d.POSITION_TARGET_TYPEMASK_X_IGNORE and not m.type_mask & d.POSITION_TARGET_TYPEMASK_VX_IGNORE
    assert m.type_mask & d.POSITION_TARGET_TYPEMASK_YAW_IGNORE and m.type_mask & d.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE


def test_guided_velocity_never_asks_rover_to_back_up():
    """Issue 10: Rover drives astern when a velocity comes with a yaw (or yaw rate) and vx < 0
    (GCS_MAVLink_Rover.cpp); the profile sends the velocity alone (Rover turns to it and drives
    forward), and its stop is zero velocity with a zero turn rate (not astern, no turn)."""
    prof = make_profile(OutputConfig(profile="guided_velocity"), Vessel(), 1, 1)
    for heading in np.linspace(-math.pi, math.pi, 13):
        vn, ve = 1.5 * math.cos(heading), 1.5 * math.sin(heading)
        status = Status(t=1.0, mode="target", obstacle_id=None, direction=None, desired_vn=vn, desired_ve=ve,
                        surge_force_n=0, yaw_moment_nm=0, s1=0, s2=0, saturated=False, distance_to_target_m=5.0)
        (m,) = [o.msg for o in prof.command(ThrustCommand.zero(), status, 1000)]
        yaw_used = not m.type_mask & d.POSITION_TARGET_TYPEMASK_YAW_IGNORE
        rate_used = not m.type_mask & d.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
        assert not ((yaw_used or rate_used) and m.vx < 0), (heading, m.type_mask, m.vx)
        assert (m.vx, m.vy) == pytest.approx((vn, ve)) and not yaw_used and not rate_used
    (stop,) = [o.msg for o in prof.stop(0)]
    assert (stop.vx, stop.vy, stop.yaw_rate) == (0.0, 0.0, 0.0)
    assert stop.type_mask & d.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    assert not stop.type_mask & d.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE


def test_rc_pwm_clips_and_respects_the_dead_zone():
    assert rc_pwm(0.0, 1100, 1500, 1900, 30) == 1500
    assert rc_pwm(1e-6, 1100, 1500, 1900, 30) == 1530
    assert rc_pwm(5.0, 1100, 1500, 1900, 30) == 1900
    assert rc_pwm(-1.0, 1100, 1500, 1900, 30) == 1100
    st, th = inverse_skid_mix(-0.5, 0.5, 2.0)
    assert (st, th) == pytest.approx((-0.375, 0.125))
