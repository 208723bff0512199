"""Vessel model (Eq. 26, signed powers), allocation with yaw priority, thruster curves."""

import numpy as np
import pytest

from usv_companion.core.allocation import allocate
from usv_companion.core.model import PAPER_MODEL, body_accelerations, forces_to_wrench, spow
from usv_companion.core.vessel import ThrusterCurve


def test_signed_powers_make_the_model_port_starboard_symmetric():
    assert spow(-0.3, 1.5) == -spow(0.3, 1.5)
    a = body_accelerations(PAPER_MODEL, 0.4, 0.1, 0.2, 1.0, 0.05)
    b = body_accelerations(PAPER_MODEL, 0.4, -0.1, -0.2, 1.0, -0.05)   # mirrored: vy, w, T flip
    assert b == pytest.approx((a[0], -a[1], -a[2]))
    # reversing is damped, not amplified (the paper's v_x^alpha breaks for v_x < 0)
    assert body_accelerations(PAPER_MODEL, -0.5, 0.0, 0.0, 0.0, 0.0)[0] > 0


def test_port_propeller_turns_the_bow_to_starboard_in_ned():
    f, T = forces_to_wrench(1.0, 0.0, 0.07)
    assert f == 1.0 and T == pytest.approx(0.035)
    assert body_accelerations(PAPER_MODEL, 0.0, 0.0, 0.0, f, T)[2] > 0   # yaw rate grows: clockwise


def test_allocation_respects_limits_gives_yaw_priority_and_keeps_the_surge_side():
    rng = np.random.default_rng(5)
    B, F, R = 0.07, 2.2, 1.0
    for _ in range(2000):
        f, T = rng.uniform(-6, 6), rng.uniform(-0.3, 0.3)
        al = allocate(f, T, B, F, R)
        assert -R - 1e-12 <= al.port_n <= F + 1e-12 and -R - 1e-12 <= al.starboard_n <= F + 1e-12
        got_f, got_T = forces_to_wrench(al.port_n, al.starboard_n, B)
        span = min(F + R, 2 * R if f <= 0 else 2 * F)           # keeps f on its requested side
        if abs(T) <= span * B / 2:
            assert got_T == pytest.approx(T)                   # yaw first
        assert got_f * f >= -1e-12                             # never pushed the other way
        feasible = abs(2 * T / B) <= span and -2 * R + abs(2 * T / B) <= f <= 2 * F - abs(2 * T / B)
        if feasible:
            assert got_f == pytest.approx(f) and not al.saturated
        else:
            assert al.saturated


def test_a_surge_reserve_keeps_a_common_part_under_a_saturated_moment():
    rng = np.random.default_rng(6)
    B, F, R, k = 0.07, 2.2, 1.0, 0.5
    for _ in range(2000):
        f, T = rng.uniform(-6, 6), rng.uniform(-0.3, 0.3)
        kept = allocate(f, T, B, F, R, surge_reserve=k)
        assert -R - 1e-12 <= kept.port_n <= F + 1e-12 and -R - 1e-12 <= kept.starboard_n <= F + 1e-12
        got_f, got_T = forces_to_wrench(kept.port_n, kept.starboard_n, B)
        limit = F if f > 0 else R
        assert abs(got_f) >= min(abs(f), 2 * k * limit) - 1e-9 and got_f * f >= -1e-12
        plain = allocate(f, T, B, F, R)
        if not plain.saturated:                    # within the pair's reach nothing changes
            assert kept == plain
    # the moment's priority alone: a full turn leaves no common part at all
    f_plain, _ = forces_to_wrench(*allocate(2.0, 0.2, B, 2.2, 2.2)[:2], B)
    f_kept, T_kept = forces_to_wrench(*allocate(2.0, 0.2, B, 2.2, 2.2, surge_reserve=k)[:2], B)
    assert f_plain == pytest.approx(0.0) and f_kept == pytest.approx(2.0) and T_kept > 0.05
    # a forward-only boat asked to brake still turns (no reverse limit to keep a share of)
    assert forces_to_wrench(*allocate(-1.0, 0.02, B, 2.2, 0.0, surge_reserve=k)[:2], B)[1] > 0.0


def test_wrench_limits_apply_before_the_propellers():
    al = allocate(2.0, 0.1, 0.07, 0.6, 0.6, max_surge_n=0.59, max_moment_nm=0.042)
    f, T = forces_to_wrench(al.port_n, al.starboard_n, 0.07)
    assert T == pytest.approx(0.042) and f <= 0.59 + 1e-12 and al.saturated


def test_thruster_curve_round_trips_and_clips():
    curve = ThrusterCurve(((-1.0, -1.5), (-0.1, 0.0), (0.1, 0.0 + 1e-9), (0.6, 1.2), (1.0, 2.2)))
    for c in (-0.8, 0.3, 0.9):
        assert curve.command(curve.force(c)) == pytest.approx(c)
    assert curve.force(3.0) == 2.2 and curve.command(-10.0) == -1.0
    with pytest.raises(ValueError):
        ThrusterCurve(((0.0, 0.0), (0.5, -1.0)))


@pytest.mark.parametrize("disturbed", [False, True])
def test_the_plants_written_out_rk4_is_rk4_of_the_core_model(disturbed):
    """simulation.plant._rk4 inlines core.model.body_accelerations for speed: it must stay the
    classical RK4 of Eqs. 25-26 (plus current and a sway force, when given)."""
    import math

    from usv_companion.simulation.plant import _rk4
    rng = np.random.default_rng(5)
    m = PAPER_MODEL
    for _ in range(50):
        x = tuple(rng.uniform(-1.0, 1.0, 6) * (5, 5, 3, 1.5, 0.5, 1.5))
        f, T = rng.uniform(-3, 5), rng.uniform(-0.2, 0.2)
        sway, cn, ce = (rng.uniform(-0.5, 0.5), *rng.uniform(-0.3, 0.3, 2)) if disturbed else (0.0, 0.0, 0.0)

        def deriv(s):
            _, _, yaw, vx, vy, w = s
            ax, ay, aw = body_accelerations(m, vx, vy, w, f, T)
            c, si = math.cos(yaw), math.sin(yaw)
            return np.array([vx * c - vy * si + cn, vx * si + vy * c + ce, w, ax, ay + sway / m.m22, aw])

        dt = 0.01
        s0 = np.array(x)
        k1 = deriv(s0)
        k2 = deriv(s0 + 0.5 * dt * k1)
        k3 = deriv(s0 + 0.5 * dt * k2)
        k4 = deriv(s0 + dt * k3)
        expected = s0 + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        assert _rk4(x, dt, m, f, T, sway, cn, ce) == pytest.approx(tuple(expected), rel=1e-12, abs=1e-13)
