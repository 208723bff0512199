"""Quintic ramps (Eqs. 5-6, 12-13) and the continuity blend (Eqs. 20-22)."""

import numpy as np
import pytest

from usv_companion.core.ramps import QuinticBlend, QuinticRamp


def test_ramp_meets_its_boundary_conditions():
    r = QuinticRamp.from_final(t0=3.0, duration=0.2, final=0.25)
    assert r.value(3.0) == pytest.approx(0.25 / 100)
    assert r.value(3.2) == pytest.approx(0.25)
    for t in (3.0, 3.2):
        assert r.rate(t) == 0.0 and r.accel(t) == 0.0
    # just inside the interval the rate and curvature also tend to zero
    assert abs(r.rate(3.0 + 1e-7)) < 1e-9 and abs(r.rate(3.2 - 1e-7)) < 1e-9
    assert abs(r.accel(3.0 + 1e-9)) < 1e-4 and abs(r.accel(3.2 - 1e-9)) < 1e-4
    assert r.value(2.0) == r.value(3.0) and r.value(10.0) == r.value(3.2)


def test_ramp_is_monotone_and_its_derivatives_are_consistent():
    r = QuinticRamp(0.0, 2.0, -1.0, 3.0)
    ts = np.linspace(0.001, 1.999, 400)
    values = [r.value(t) for t in ts]
    assert all(b > a for a, b in zip(values, values[1:]))
    h = 1e-6
    for t in ts[::37]:
        assert r.rate(t) == pytest.approx((r.value(t + h) - r.value(t - h)) / (2 * h), rel=1e-5, abs=1e-7)
        assert r.accel(t) == pytest.approx((r.rate(t + h) - r.rate(t - h)) / (2 * h), rel=1e-5, abs=1e-6)


@pytest.mark.parametrize("g0,r0,q0", [(0.5, -2.0, 3.0), (-1.2, 0.0, 0.0), (0.0, 4.0, -10.0)])
def test_blend_starts_at_given_state_and_vanishes_smoothly(g0, r0, q0):
    b = QuinticBlend(1.0, 1.5, g0, r0, q0)
    assert b.value(1.0) == pytest.approx(g0)
    assert b.rate(1.0) == pytest.approx(r0)
    assert b.accel(1.0) == pytest.approx(q0)
    end = 1.5 - 1e-12
    assert abs(b.value(end)) < 1e-9 and abs(b.rate(end)) < 1e-7 and abs(b.accel(end)) < 1e-4
    assert b.value(1.5) == b.rate(1.5) == b.accel(1.5) == 0.0
    h = 1e-6
    for t in np.linspace(1.01, 1.49, 9):
        assert b.rate(t) == pytest.approx((b.value(t + h) - b.value(t - h)) / (2 * h), rel=1e-5, abs=1e-6)
        assert b.accel(t) == pytest.approx((b.rate(t + h) - b.rate(t - h)) / (2 * h), rel=1e-5, abs=1e-5)
