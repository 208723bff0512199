"""The safety filter's least correction (`core.halfplanes.nearest_feasible`): exact against a
brute-force search on seeded random constraint sets, and the cases a correction one constraint
at a time gets wrong."""

import math

import numpy as np
import pytest

from usv_companion.core.halfplanes import nearest_feasible


def _feasible(v, rows, slack=1e-9):
    return all(g1 * v[0] + g2 * v[1] >= c - slack * math.hypot(g1, g2) for g1, g2, c in rows)


def test_a_velocity_that_meets_every_constraint_is_kept():
    assert nearest_feasible(0.5, 0.2, [(1.0, 0.0, 0.0), (0.0, 1.0, -1.0)]) == (0.5, 0.2)


def test_one_violated_constraint_is_met_by_the_projection_onto_its_line():
    v = nearest_feasible(-1.0, 0.3, [(2.0, 0.0, 0.0)])
    assert v == pytest.approx((0.0, 0.3))


def test_two_constraints_that_undo_each_other_one_at_a_time_are_met_together():
    """F meets the second constraint (v_n - v_e >= 1) and not the first (v_e >= 0). Fixing the
    first alone breaks the second, and fixing that in turn breaks the first again: a
    correction one constraint at a time ends outside. The answer lies on both lines."""
    rows = [(0.0, 1.0, 0.0), (1.0, -1.0, 1.0)]
    sequential = [0.0, -1.0]
    for g1, g2, c in rows:
        deficit = c - (g1 * sequential[0] + g2 * sequential[1])
        if deficit > 0:
            k = deficit / (g1 * g1 + g2 * g2)
            sequential = [sequential[0] + k * g1, sequential[1] + k * g2]
    assert not _feasible(sequential, rows)                 # the first fix is undone
    assert _feasible((0.0, -1.0), rows[1:]) and not _feasible((0.0, -1.0), rows[:1])
    assert nearest_feasible(0.0, -1.0, rows) == pytest.approx((1.0, 0.0), abs=1e-12)


def test_constraints_no_velocity_meets_give_none():
    assert nearest_feasible(0.0, 0.0, [(1.0, 0.0, 1.0), (-1.0, 0.0, 1.0)]) is None


@pytest.mark.parametrize("seed", range(300))
def test_the_answer_is_the_nearest_feasible_velocity(seed):
    """Against a brute-force search: every grid velocity that meets all constraints is no
    nearer F than the answer (beyond the grid's resolution), and None only if none does."""
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 7))
    angles = rng.uniform(-math.pi, math.pi, m)
    rows = [(math.cos(a) * s, math.sin(a) * s, c)
            for a, s, c in zip(angles, rng.uniform(0.2, 3.0, m), rng.uniform(-1.0, 1.0, m))]
    f = tuple(rng.uniform(-1.5, 1.5, 2))
    grid = np.linspace(-4.0, 4.0, 401)
    gn, ge = np.meshgrid(grid, grid)
    ok = np.ones_like(gn, dtype=bool)
    for g1, g2, c in rows:
        ok &= g1 * gn + g2 * ge >= c
    v = nearest_feasible(f[0], f[1], rows)
    step = grid[1] - grid[0]
    if v is None:
        assert not ok.any()
        return
    assert _feasible(v, rows, slack=1e-7)
    if ok.any():
        brute = np.sqrt((gn[ok] - f[0]) ** 2 + (ge[ok] - f[1]) ** 2).min()
        assert math.hypot(v[0] - f[0], v[1] - f[1]) <= brute + 1e-9 or math.hypot(*v) > 4.0 - step
