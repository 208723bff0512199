"""Sliding-mode laws (Eqs. 27-35): the reaching condition holds on the nominal model, which
checks the lateral input coefficient b (the sign trap of docs/paper-notes.md, 3) and the drift term A."""

import math

import pytest

from usv_companion.core.controller import ControllerConfig, SlidingModeController, sat
from usv_companion.core.model import PAPER_MODEL, body_accelerations
from usv_companion.core.planner import Planner, PlannerConfig
from usv_companion.core.types import TargetState

P = PAPER_MODEL


# the sliding-mode laws alone: no blend to the heading law (band 0, blend angles at pi)
PURE_SMC = ControllerConfig(b_min=1e-6, uncertainty=0.0, lateral_band_mps=0.0,
                            heading_blend_start_rad=math.pi, heading_blend_end_rad=math.pi)


def setup(state, cfg=None, obstacles=()):
    cfg = cfg or PURE_SMC
    n, e, yaw, vx, vy, w = state
    planner = Planner(PlannerConfig(speed_cap_mps=10.0, barrier_rate=0.0, transition_s=0.2))
    c, s = math.cos(yaw), math.sin(yaw)
    vel = (vx * c - vy * s, vx * s + vy * c)
    planner.update(0.0, n, e, vel, TargetState(6.0, 4.0, 0.02, 0.05), obstacles)
    return planner, SlidingModeController(P, cfg)


def surfaces(planner, ctl, state, t, f):
    """(S1, S2, F'', A-free check) evaluated exactly as the controller does."""
    n, e, yaw, vx, vy, w = state
    c, s = math.cos(yaw), math.sin(yaw)
    vel = (vx * c - vy * s, vx * s + vy * c)
    F, dF, ddF0 = planner.derivatives(n, e, t, vel)
    ax, ay, _ = body_accelerations(P, vx, vy, w, f, 0.0)
    acc = (ax * c - ay * s - w * vel[1], ax * s + ay * c + w * vel[0])
    ja = planner.along(n, e, t, F, acc)
    ddF = (ddF0[0] + ja[0], ddF0[1] + ja[1])
    _, s1 = ctl.surge(yaw, vx, vy, w, F, dF)
    _, s2 = ctl.lateral(yaw, vx, vy, w, f, F, dF, ddF)
    return F, dF, ddF, s1, s2


def rk4(state, f, T, dt):
    def d(x):
        n, e, yaw, vx, vy, w = x
        ax, ay, aw = body_accelerations(P, vx, vy, w, f, T)
        return (vx * math.cos(yaw) - vy * math.sin(yaw), vx * math.sin(yaw) + vy * math.cos(yaw), w, ax, ay, aw)
    k1 = d(state)
    k2 = d([x + dt / 2 * k for x, k in zip(state, k1)])
    k3 = d([x + dt / 2 * k for x, k in zip(state, k2)])
    k4 = d([x + dt * k for x, k in zip(state, k3)])
    return [x + dt / 6 * (a + 2 * b + 2 * c + q) for x, a, b, c, q in zip(state, k1, k2, k3, k4)]


@pytest.mark.parametrize("state", [
    [0.0, 0.0, 0.6, 0.5, 0.05, 0.1],
    [1.0, -1.0, 0.2, 0.8, -0.1, -0.3],
    [0.5, 0.5, 1.2, 0.3, 0.0, 0.4],
])
def test_reaching_condition_holds_on_the_nominal_model(state):
    """With the exact model, dS_i/dt = -K_i sat(S_i/phi_i): the surfaces move as designed."""
    planner, ctl = setup(state)
    t = 1.0                                           # ramps and blend finished
    F, dF, ddF, s1, s2 = surfaces(planner, ctl, state, t, 0.0)
    out = ctl.compute(state[2], state[3], state[4], state[5], F, dF,
                      lambda f: surfaces(planner, ctl, state, t, f)[2])
    assert out.mode == "smc"
    h = 1e-4
    nxt = rk4(state, out.f, out.T, h)
    yaw, vx, vy = state[2], state[3], state[4]
    c, s = math.cos(yaw), math.sin(yaw)
    ctl.int_vx += h * (vx - (F[0] * c + F[1] * s))
    ctl.int_vy += h * (vy - (-F[0] * s + F[1] * c))
    *_, s1n, s2n = surfaces(planner, ctl, nxt, t + h, out.f)
    cfg = ctl.c
    K1 = cfg.eta1                                     # k_x / m11 with zero uncertainty
    assert (s1n - s1) / h == pytest.approx(-K1 * sat(s1 / cfg.boundary1), rel=0.02, abs=0.02)
    assert (s2n - s2) / h == pytest.approx(-cfg.eta2 * sat(s2 / cfg.boundary2), rel=0.02, abs=0.05)


def test_lateral_input_coefficient_is_measured_not_assumed():
    """d(dS2/dt)/dT, measured by stepping the model with two moments, equals
    b = (v_xd - (m11/m22) v_x)/m33 and has the opposite sign of the naive -m11 v_x/(m22 m33)."""
    state = [0.0, 0.0, 0.6, 0.5, 0.05, 0.1]
    planner, ctl = setup(state)
    t, h, f = 1.0, 1e-4, 0.3
    *_, s2 = surfaces(planner, ctl, state, t, f)
    rates = []
    for T in (0.0, 0.01):
        nxt = rk4(state, f, T, h)
        # S2 two steps on: T acts on S2 through omega_dot, which needs a step to show
        nxt2 = rk4(nxt, f, T, h)
        *_, s2b = surfaces(planner, ctl, nxt2, t + 2 * h, f)
        rates.append((s2b - s2) / (2 * h))
    measured = (rates[1] - rates[0]) / 0.01
    F = planner.desired(0.0, 0.0, t)
    vxd = F[0] * math.cos(0.6) + F[1] * math.sin(0.6)
    b = (vxd - P.m11 / P.m22 * state[3]) / P.m33
    naive = -P.m11 * state[3] / (P.m22 * P.m33)
    assert measured == pytest.approx(b, rel=0.05)
    assert math.copysign(1, measured) != math.copysign(1, naive)


def test_turn_around_guard_turns_toward_a_desired_velocity_astern():
    ctl = SlidingModeController(P, ControllerConfig())
    # heading north, desired velocity south-east: far off the bow
    out = ctl.compute(0.0, 0.2, 0.0, 0.0, (-0.5, 0.3), (0.0, 0.0), lambda f: (0.0, 0.0))
    assert out.mode == "guard" and out.T > 0                    # starboard turn toward it
    assert out.f < 0.0                 # backing off along the desired velocity while it turns
    ctl.integrate(0.01, 0.0, 0.2, 0.0, (-0.5, 0.3), saturated=False)
    assert ctl.int_vx == 0.0 and ctl.int_vy == 0.0                  # frozen in the guard
    out = ctl.compute(math.atan2(0.3, -0.5) - 0.2, 0.2, 0.0, 0.0, (-0.5, 0.3), (0.0, 0.0), lambda f: (0.0, 0.0))
    assert out.mode == "smc"


def test_integrators_freeze_while_saturated():
    ctl = SlidingModeController(P, ControllerConfig())
    ctl.integrate(0.01, 0.0, 0.0, 0.0, (1.0, 0.0), saturated=True)
    assert ctl.int_vx == 0.0
    ctl.integrate(0.01, 0.0, 0.0, 0.0, (1.0, 0.0), saturated=False)
    assert ctl.int_vx == pytest.approx(-0.01)


def test_the_surge_reserve_is_asked_for_only_by_a_boat_slow_to_follow_a_velocity_ahead():
    ctl = SlidingModeController(P, ControllerConfig(surge_reserve=0.5), speed_cap_mps=1.2)
    ahead = (0.8 * math.cos(0.3), 0.8 * math.sin(0.3))         # 0.8 m/s, 17 degrees off the bow
    assert ctl.surge_reserve(0.0, 0.05, ahead) == 0.5           # nearly still: get under way
    assert ctl.surge_reserve(0.0, 0.6, ahead) == 0.0            # under way: the moment first
    assert ctl.surge_reserve(0.0, 0.05, (0.0, 0.8)) == 0.0      # abeam: turn first
    assert ctl.surge_reserve(0.0, 0.0, (0.1, 0.0)) == 0.0       # barely asked to move (a cusp)
    off = SlidingModeController(P, ControllerConfig(surge_reserve=0.0), speed_cap_mps=1.2)
    assert off.surge_reserve(0.0, 0.05, ahead) == 0.0
