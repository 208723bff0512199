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
    """Rover's MANUAL path for the two RC inputs, from sitl.mixer."""
    st = mixer.rc_normalised(steer_pwm, k.rc_min, k.rc_trim, k.rc_max, k.rc_dead_zone)
    th = mixer.rc_normalised(thr_pwm, k.rc_min, k.rc_trim, k.rc_max, k.rc_dead_zone)
    s = abs(st) + abs(th)
    if s > 1.0:
        st, th = st / s, th / s
    left, right = mixer.skid_steer(st, th, k.thrust_asymmetry, 0.5)
    return (mixer.scaled_throttle(left, k.throttle_min_pct, k.thrust_expo),
            mixer.scaled_throttle(right, k.throttle_min_pct, k.thrust_expo))


@pytest.mark.parametrize("k", [SkidProfile(), SkidProfile(thrust_asymmetry=2.0),
                               SkidProfile(thrust_expo=0.4, rc_dead_zone=30, rc_min=1100, rc_max=1900),
                               SkidProfile(thrust_expo=-0.3, thrust_asymmetry=1.5)])
def test_skid_profile_inverts_rovers_mixer(k):
    prof = make_profile(OutputConfig(profile="ardupilot_skid", skid=k), Vessel(), 1, 1)
    rng = np.random.default_rng(0)
    span = (k.rc_max - k.rc_trim - k.rc_dead_zone)
    for _ in range(500):
        port, stbd = rng.uniform(-1, 1, 2)
        ch = prof.channels(ThrustCommand(0, 0, port, stbd))
        left, right = rover_motor_outputs(ch[1], ch[3], k)
        # one microsecond of PWM is the resolution; the expo curve steepens it near zero
        tol = 2.5 / span if k.thrust_expo == 0 else 0.06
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
    assert m.yaw == pytest.approx(math.atan2(0.4, 0.3))
    assert m.type_mask & d.POSITION_TARGET_TYPEMASK_X_IGNORE and not m.type_mask & d.POSITION_TARGET_TYPEMASK_VX_IGNORE


def test_rc_pwm_clips_and_respects_the_dead_zone():
    assert rc_pwm(0.0, 1100, 1500, 1900, 30) == 1500
    assert rc_pwm(1e-6, 1100, 1500, 1900, 30) == 1530
    assert rc_pwm(5.0, 1100, 1500, 1900, 30) == 1900
    assert rc_pwm(-1.0, 1100, 1500, 1900, 30) == 1100
    st, th = inverse_skid_mix(-0.5, 0.5, 2.0)
    assert (st, th) == pytest.approx((-0.375, 0.125))
