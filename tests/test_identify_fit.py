"""The fit of Eq. 26 from flights flown in-process against the plant (pose noise 3 mm and
0.15 degrees, propeller lag, a light current), starting from a guessed vessel file."""

import dataclasses
import math

import numpy as np
import pytest

from identify_support import COEFFICIENTS, guessed, relative_errors, small_flight, standard_flight, vessel
from usv_companion.identify.fit import FitSettings, fit
from usv_companion.identify.flight import default_conditions, straight_run
from usv_companion.identify.flightlog import FlightLog, LogError, phase_of

pytestmark = pytest.mark.slow          # fits of simulated flights


@pytest.mark.parametrize("name, period", [("paper_usv", 0.02), ("workboat_2m5", 0.05)])
def test_every_coefficient_within_the_acceptance(name, period):
    v, plan, log, truth, program = standard_flight(name, period)
    assert program.stopped == "complete"
    result = fit(log, guessed(v))
    err = relative_errors(result, v.model)
    for n in COEFFICIENTS:
        limit = 0.1 if n.startswith("alpha") else 0.10
        assert abs(err[n]) < limit, (n, err)
        assert result.estimates[n].status == "identified", result.estimates[n]
    # and much better than the acceptance asks, which a broken smoother or lag would not give
    assert max(abs(err[n]) for n in COEFFICIENTS if not n.startswith("alpha")) < 0.03, err
    tau = v.thruster_time_constant_s or 0.1
    assert result.time_constant_s == pytest.approx(tau, rel=0.2)
    assert result.current == pytest.approx((0.03, -0.02), abs=0.003)
    assert not result.warnings


def test_the_held_out_manoeuvre_is_predicted_and_was_not_fitted():
    v, log, truth, program = small_flight()
    result = fit(log, guessed(v))
    h = result.held_out
    assert h is not None and "zigzag" in h.label
    assert max(h.nrmse) < 0.05, h.nrmse
    # the held-out samples took no part: garbage there changes nothing
    sel = np.array([lb.startswith(h.label + ":") for lb in log.label])
    spoilt = dataclasses.replace(log, port_n=np.where(sel, 0.0, log.port_n))
    again = fit(spoilt, guessed(v))
    for n in COEFFICIENTS:
        assert again.estimates[n].value == pytest.approx(result.estimates[n].value, rel=1e-9)


def test_the_closed_loop_phases_are_left_out():
    v, log, truth, program = small_flight()
    base = fit(log, guessed(v), FitSettings(hold_out=""))
    sel = np.array([phase_of(lb) in ("return", "align") for lb in log.label])
    assert sel.sum() > 300
    spoilt = dataclasses.replace(log, starboard_n=np.where(sel, -log.starboard_n, log.starboard_n))
    again = fit(spoilt, guessed(v), FitSettings(hold_out=""))
    assert again.estimates["m33"].value == pytest.approx(base.estimates["m33"].value, rel=1e-9)
    with_them = fit(spoilt, guessed(v), FitSettings(hold_out="", closed_loop=True))
    assert abs(with_them.estimates["m33"].value / base.estimates["m33"].value - 1.0) > 0.05


def test_confidence_intervals_grow_with_the_noise_and_cover_the_truth():
    v, plan, log, truth, program = standard_flight("paper_usv", 0.02)
    rng = np.random.default_rng(5)
    n = len(log)
    # about 3x the acceptance noise, so that noise (which the intervals describe) dominates the
    # smoothing bias (which they do not); much noisier poses need longer smoothing windows
    noisy = dataclasses.replace(log, north=log.north + 0.01 * rng.standard_normal(n),
                                east=log.east + 0.01 * rng.standard_normal(n),
                                yaw=log.yaw + math.radians(0.6) * rng.standard_normal(n))
    base = fit(log, guessed(v), FitSettings(hold_out=""))
    worse = fit(noisy, guessed(v), FitSettings(hold_out=""))
    for n_ in COEFFICIENTS:
        hw = base.estimates[n_].half_width
        assert math.isfinite(hw) and 0 < hw < 0.05 * abs(base.estimates[n_].value), n_
        assert worse.estimates[n_].half_width > 2.0 * hw, n_
        # with noise dominating, the 95 % interval is not wildly optimistic
        err = abs(worse.estimates[n_].value - getattr(v.model, n_))
        assert err < 3.0 * worse.estimates[n_].half_width, (n_, err, worse.estimates[n_].half_width)


def test_a_straight_run_names_what_cannot_be_identified():
    v = vessel("paper_usv")
    log, _ = straight_run(v, 0.6, 8.0, default_conditions(2))
    result = fit(log, guessed(v))
    text = " ".join(result.warnings)
    assert "cannot be identified from this log: m22, m33, d2, d3, alpha2, alpha3" in text
    assert "no turning" in text
    assert "current not identified" in text
    g = guessed(v).model
    for n in ("m22", "m33", "d2", "d3", "alpha2", "alpha3"):
        assert result.estimates[n].status == "not identified"
        assert result.estimates[n].value == getattr(g, n)      # kept from the prior, not invented
    for n in ("m11", "d1", "alpha1"):
        assert result.estimates[n].status in ("identified", "poor")
    assert result.residuals["yaw"]["used"] is False


def test_without_a_measured_thrust_curve_only_ratios_are_known():
    """Forces off by a factor k (a guessed thruster curve): m and d scale by k, alpha does not,
    and the fit says the scale is unknown."""
    v, log, truth, program = small_flight()
    k = 0.7
    scaled = dataclasses.replace(log, port_n=log.port_n * k, starboard_n=log.starboard_n * k)
    a = fit(log, guessed(v), FitSettings(hold_out=""))
    b = fit(scaled, guessed(v), FitSettings(hold_out=""), force_scale="nominal")
    for n in COEFFICIENTS:
        ratio = b.estimates[n].value / a.estimates[n].value
        assert ratio == pytest.approx(1.0 if n.startswith("alpha") else k, rel=2e-3), n
    assert any("force scale unknown" in w for w in b.warnings)
    assert not any("force scale" in w for w in a.warnings)


def test_a_log_without_any_thrust_is_refused():
    v = vessel("paper_usv")
    n = 3000
    t = np.arange(n) * 0.01
    z = np.zeros(n)
    log = FlightLog(t, z, z, z, z, z, np.array([""] * n, dtype=object), "still.tlog")
    with pytest.raises(LogError, match="cannot identify anything"):
        fit(log, v)


def test_too_short_a_log_is_refused():
    v = vessel("paper_usv")
    t = np.arange(50) * 0.01
    z = np.zeros(50)
    with pytest.raises(LogError, match="long enough"):
        fit(FlightLog(t, z, z, z, z + 1, z + 1, np.array([""] * 50, dtype=object), "short.tlog"), v)
