"""The two ODE fields: Lyapunov decrease (Eqs. 23-24, Lemma 2), invariance of the ellipse,
direction of rotation, bounded phase rate late in a run (docs/paper-notes.md, 2.1), target velocity."""

import math

import numpy as np
import pytest

from usv_companion.core.fields import LimitCycleField, TargetField
from usv_companion.core.geometry import level
from usv_companion.core.model import wrap_angle
from usv_companion.core.ramps import QuinticRamp
from usv_companion.core.types import EllipseObstacle, TargetState

MOVING = EllipseObstacle(4, 2.0, 3.0, 2.0, 1.0, math.pi / 2, vn=0.005, ve=0.008, turn_rate=-0.003)


def cycle(ob=MOVING, k=0.04, omega=0.05, direction=1, t0=0.0, ramp=0.2):
    return LimitCycleField(ob, 0.0, QuinticRamp.from_final(t0, ramp, k),
                           QuinticRamp.from_final(t0, ramp, omega), direction)


def ell_rate_along(field, ob, n, e, t, h=1e-5):
    """d ell/dt of the moving ellipse's level function along the field, by central difference."""
    vn, ve = field.velocity(n, e, t)
    return (level(ob.at(t + h), n + vn * h, e + ve * h) - level(ob.at(t - h), n - vn * h, e - ve * h)) / (2 * h)


def test_lyapunov_function_decreases_outside_the_moving_rotating_ellipse():
    rng = np.random.default_rng(0)
    field = cycle()
    t = 5.0                                    # ramps finished: k = 0.04
    ob = MOVING.at(t)
    for _ in range(200):
        n, e = rng.uniform(-8, 12, 2)
        ell = level(ob, n, e)
        rate = ell_rate_along(field, MOVING, n, e, t)
        # Eq. 24 with k1 = k2 = k: dV/dt = -k ell a^2 b^2 (ell + 1), V = a^2 b^2 ell / 2
        assert rate == pytest.approx(-2 * 0.04 * ell * (ell + 1), rel=1e-5, abs=1e-9)
        if ell > 0:
            assert rate < 0


def test_ellipse_is_invariant_and_traversed_in_the_chosen_direction():
    for direction in (1, -1):
        field = cycle(omega=0.3, direction=direction)
        c, s = math.cos(MOVING.orientation), math.sin(MOVING.orientation)
        n, e = MOVING.north + 2.0 * c, MOVING.east + 2.0 * s        # end of the major axis
        t, dt = 0.0, 0.01
        swept = 0.0
        prev = math.atan2(e - MOVING.east, n - MOVING.north)
        for _ in range(4000):                  # 40 s, RK4
            def f(nn, ee, tt):
                return field.velocity(nn, ee, tt)
            k1 = f(n, e, t)
            k2 = f(n + dt / 2 * k1[0], e + dt / 2 * k1[1], t + dt / 2)
            k3 = f(n + dt / 2 * k2[0], e + dt / 2 * k2[1], t + dt / 2)
            k4 = f(n + dt * k3[0], e + dt * k3[1], t + dt)
            n += dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            e += dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            t += dt
            ob = MOVING.at(t)
            assert abs(level(ob, n, e)) < 1e-6
            ang = math.atan2(e - ob.east, n - ob.north)
            swept += wrap_angle(ang - prev)
            prev = ang
        # NED: positive angle from north toward east is clockwise on a north-up map
        assert swept * direction > 1.0


def test_points_inside_move_out_to_the_cycle():
    field = cycle(ob=EllipseObstacle(1, 0.0, 0.0, 2.0, 1.0, 0.3))
    ob = field.obstacle
    for n, e in ((0.5, 0.2), (-1.0, 0.3), (0.1, -0.6)):
        assert ell_rate_along(field, ob, n, e, 3.0) > 0          # Remark 4


def test_phase_rate_stays_bounded_late_in_a_run():
    # the paper's factor (Omega + Omega_dot * t) with absolute t spikes during a late ramp
    ob = EllipseObstacle(1, 0.0, 0.0, 2.0, 1.0)
    field = cycle(ob=ob, omega=0.05, t0=1000.0)
    peak = max(math.hypot(*field.velocity(2.0, 0.0, t)) for t in np.linspace(1000.0, 1000.3, 61))
    assert peak <= 0.05 * 2.0 + 1e-12           # |Omega| times the largest semi-axis


def test_target_field_includes_the_target_velocity_and_decreases_distance():
    tgt = TargetState(11.0, 10.0, 0.0, 0.08)
    field = TargetField(tgt, 0.0, QuinticRamp.from_final(0.0, 0.2, 0.25))
    n, e, t, dt = 0.0, 0.0, 0.0, 0.01
    prev = None
    for _ in range(6000):
        vn, ve = field.velocity(n, e, t)
        x1, x2 = n - tgt.north, e - (tgt.east + tgt.ve * t)
        # Lemma 2: d/dt (|x|^2 / 2) = -k |x|^2 in the target's frame
        k = field.gain.value(t)
        assert x1 * (vn - tgt.vn) + x2 * (ve - tgt.ve) == pytest.approx(-k * (x1 * x1 + x2 * x2))
        n, e, t = n + vn * dt, e + ve * dt, t + dt
        d = math.hypot(n - tgt.north, e - (tgt.east + tgt.ve * t))
        assert prev is None or d < prev
        prev = d
    assert prev < 1e-3                           # caught: no steady lag of v_t / k
