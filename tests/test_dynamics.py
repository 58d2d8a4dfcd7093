import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from ballbeam_gym import dynamics, fuzzy
from ballbeam_gym.integrator import (
    FUZZY,
    NOMINAL,
    SIMPLIFIED,
    integrate,
    rk4_step,
    state_derivative,
)
from ballbeam_gym.params import BallBeamParams

P = BallBeamParams()
C = P.coefficients()
STOP = P.x3_stop
NO_DF = (0.0, 0.0, 0.0, 0.0)

x1s = st.floats(0.0, P.l)
x2s = st.floats(-1.0, 1.0)
x3s = st.floats(-STOP, STOP)
x4s = st.floats(-3.0, 3.0)
us = st.floats(-P.u_max, P.u_max)


@settings(max_examples=300, deadline=None)
@given(x1s, x2s, x3s, x4s, us)
def test_nominal_equals_simplified_plus_modelling_error(x1, x2, x3, x4, u):
    """(7) = (8) + Delta_4 of (10): the reduced (7) against the printed (8) and (10)."""
    nominal = dynamics.beam_acceleration_nominal(x1, x2, x3, x4, u, C)
    simplified = dynamics.beam_acceleration_simplified(x1, x2, x3, x4, u, C)
    delta = dynamics.modelling_error(x1, x3, x4, u, C)
    assert nominal == pytest.approx(simplified + delta, rel=1e-9, abs=1e-9)


def test_nominal_against_the_printed_form_of_7():
    rng = np.random.default_rng(1)
    for _ in range(200):
        x1, x2, x3, x4, u = rng.uniform([0, -1, -STOP, -3, -12], [P.l, 1, STOP, 3, 12])
        s = P.l / P.d * math.sin(x3)
        printed = (
            P.B(x1)
            * math.cos(x3)
            * (
                P.C * math.cos(math.asin(s)) * u
                - P.D / math.sqrt(1 - s * s) * x4 * math.cos(x3) * math.cos(math.asin(s))
                - P.E
                - P.F * x1
            )
            - P.B(x1) * P.G * x1 * x2 * x4
        )
        assert dynamics.beam_acceleration_nominal(x1, x2, x3, x4, u, C) == pytest.approx(
            printed, rel=1e-10, abs=1e-10
        )


@pytest.mark.parametrize("x1", [0.0, 0.1, 0.2, 0.38])
def test_equilibrium_voltage_holds_the_beam(x1):
    for x3 in (-0.08, 0.0, 0.05):
        u = dynamics.equilibrium_voltage(x1, x3, C)
        assert dynamics.beam_acceleration_nominal(x1, 0.0, x3, 0.0, u, C) == pytest.approx(
            0.0, abs=1e-12
        )
    # Off the equilibrium voltage the beam accelerates.
    u = dynamics.equilibrium_voltage(x1, 0.0, C) + 0.1
    assert dynamics.beam_acceleration_nominal(x1, 0.0, 0.0, 0.0, u, C) > 1.0


def test_equilibrium_voltage_holds_a_ball_at_rest():
    u = dynamics.equilibrium_voltage(0.2, 0.0, C)
    assert u == pytest.approx(2.1437, abs=1e-4)
    state = (0.2, 0.0, 0.0, 0.0)
    for tick in range(2000):
        *state, _ = integrate(NOMINAL, *state, u, tick, 1, (0, 0, 0.0), C, 0.6, 1e-3, STOP)
    assert_allclose(state, (0.2, 0.0, 0.0, 0.0), atol=1e-9)


def _energy(x, p):
    """K + P of eq. (2)."""
    x1, x2, x3, x4 = x
    kinetic = 0.5 * ((p.J_B + p.J_b + p.m_B * x1**2) * x4**2 + (p.m_B + p.J_B / p.R**2) * x2**2)
    potential = 0.5 * p.l * p.m_b * p.g * math.sin(x3) + p.m_B * p.g * x1 * math.sin(x3)
    return kinetic + potential


def test_energy_is_conserved_without_motor():
    """With u = 0 and no back-EMF (D = 0) eqs. (6)-(7) conserve K + P of (2)."""
    c = C._replace(D=0.0)
    x = (0.1, 0.3, -0.09, 2.0)  # ball rolling out, beam thrown up: stays between the stops
    e0 = _energy(x, P)
    energies, angles = [], []
    for tick in range(100):
        *x, _ = integrate(NOMINAL, *x, 0.0, tick, 1, (0, 0, 0.0), c, 0.6, 1e-3, STOP)
        energies.append(_energy(x, P))
        angles.append(x[2])
    assert max(np.abs(angles)) < STOP  # never touched a stop
    assert np.ptp(angles) > 0.04  # and really moved
    assert_allclose(energies, e0, rtol=1e-9)
    # The same run with the text's J_b in place of J_B in A (erratum of (3)) does not conserve it.
    wrong = c._replace(A=1.0 / (1.0 + P.J_b / (P.m_B * P.R**2)))
    x = (0.1, 0.3, -0.09, 2.0)
    for tick in range(100):
        *x, _ = integrate(NOMINAL, *x, 0.0, tick, 1, (0, 0, 0.0), wrong, 0.6, 1e-3, STOP)
    assert abs(_energy(x, P) - e0) > 1e-4 * abs(e0)


def _trajectory(h, seconds=1.0, u=2.6):
    x = (0.2, 0.0, 0.02, 0.0)
    for _ in range(round(seconds / h)):
        x = rk4_step(NOMINAL, *x, u, 0.0, NO_DF, C, 0.6, h, STOP)
    return np.array(x)


def test_rk4_global_error_falls_16x_when_the_step_halves():
    reference = _trajectory(1e-3 / 64)
    errors = [np.abs(_trajectory(h) - reference).max() for h in (4e-3, 2e-3, 1e-3)]
    for coarse, fine in itertools.pairwise(errors):
        assert 12.0 < coarse / fine < 20.0


def test_rk4_agrees_with_scipy_on_a_smooth_trajectory():
    def rhs(t, x):
        return state_derivative(NOMINAL, *x, 2.6, 0.0, C)

    sol = solve_ivp(rhs, (0.0, 1.0), [0.2, 0.0, 0.02, 0.0], rtol=1e-12, atol=1e-12)
    assert_allclose(_trajectory(1e-3), sol.y[:, -1], rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("model", [NOMINAL, SIMPLIFIED, FUZZY])
def test_scalar_and_batch_evaluation_agree(model):
    rng = np.random.default_rng(0)
    xs = rng.uniform([0, -1, -STOP, -3], [P.l, 1, STOP, 3], size=(64, 4))
    u = rng.uniform(-12, 12, size=64)
    batch = state_derivative(model, *xs.T, u, 0.01, C)
    for i in range(64):
        single = state_derivative(model, *xs[i].tolist(), float(u[i]), 0.01, C)
        assert_allclose([b[i] for b in batch], single, rtol=1e-13, atol=1e-13)


def test_simplified_differs_from_nominal_near_the_stops():
    x = (0.2, 0.0, 0.09, 0.0)
    nominal = dynamics.beam_acceleration_nominal(*x, 5.0, C)
    simplified = dynamics.beam_acceleration_simplified(*x, 5.0, C)
    assert abs(nominal - simplified) > 1.0


# --- the T-S fuzzy model -----------------------------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(x1s, st.floats(-math.pi / 6, math.pi / 6), st.floats(-3.0, 3.0))
def test_memberships_and_rule_weights(x1, x3, x4):
    m11, m12, m21, m22 = fuzzy.memberships(x1, x3, x4, C)
    for m in (m11, m12, m21, m22):
        assert 0.0 <= m <= 1.0
    assert m11 + m12 == pytest.approx(1.0) and m21 + m22 == pytest.approx(1.0)
    h = fuzzy.rule_weights(x1, x3, x4, C)
    assert all(hi >= 0.0 for hi in h) and sum(h) == pytest.approx(1.0)
    _, sum_a2 = fuzzy.ts_coefficients(x1, x3, x4, C)
    ag = C.A * C.g
    assert -ag - 1e-12 <= sum_a2 <= -3 * ag / math.pi + 1e-12


@settings(max_examples=200, deadline=None)
@given(st.floats(-math.pi / 6, math.pi / 6))
def test_sector_bounds_of_fig_2(x3):
    ag = C.A * C.g
    z2 = ag * math.sin(x3)
    lo, hi = sorted((ag * x3, 3 * ag / math.pi * x3))
    assert lo - 1e-12 <= z2 <= hi + 1e-12
    # (23) reproduces z2 exactly inside the sector.
    _, _, m21, m22 = fuzzy.memberships(0.2, x3, 0.0, C)
    assert m21 * ag * x3 + m22 * 3 * ag / math.pi * x3 == pytest.approx(z2, abs=1e-12)


def test_membership_limit_at_zero_angle():
    _, _, m21, _ = fuzzy.memberships(0.2, 0.0, 0.0, C)
    assert m21 == 1.0
    _, _, m21_near, _ = fuzzy.memberships(0.2, 2e-4, 0.0, C)
    assert m21_near == pytest.approx(1.0 - (2e-4) ** 2 / 6 / (1 - 3 / math.pi), rel=1e-9)


def test_z1_membership_is_clipped_beyond_omega():
    m11, _, _, _ = fuzzy.memberships(0.4, 0.0, 2.0, C, omega=0.6)
    assert m11 == 1.0
    m11, _, _, _ = fuzzy.memberships(0.2, 0.0, 0.6, C, omega=0.6)
    assert m11 == pytest.approx(0.5)


def test_ts_ball_row_is_exact_when_the_beam_is_still():
    """With x4 = 0, z1 = 0 and (25) reduces to -z2 exactly; with x4 != 0 the minimum inference
    leaves a remainder (it belongs to Delta f_2 of (27))."""
    for x3 in np.linspace(-STOP, STOP, 21):
        ts = fuzzy.ball_acceleration_ts(0.3, x3, 0.0, 0.0, C)
        assert ts == pytest.approx(dynamics.ball_acceleration(0.3, x3, 0.0, 0.0, C), abs=1e-12)
    ts = fuzzy.ball_acceleration_ts(0.3, 0.05, 0.4, 0.0, C)
    assert ts != pytest.approx(dynamics.ball_acceleration(0.3, 0.05, 0.4, 0.0, C), abs=1e-4)


def test_fuzzy_beam_row_is_the_nominal_one():
    d_fuzzy = state_derivative(FUZZY, 0.3, 0.1, 0.07, 0.5, 4.0, 0.0, C)
    d_nominal = state_derivative(NOMINAL, 0.3, 0.1, 0.07, 0.5, 4.0, 0.0, C)
    assert d_fuzzy[3] == pytest.approx(d_nominal[3], rel=1e-10)


def test_consequents():
    (a11, a12, a13, a14), (a21, a22, a23, a24) = fuzzy.consequents(C, 0.6)
    assert a11 == a13 == pytest.approx(0.4 * C.A * 0.36) and a12 == a14 == 0.0
    assert a21 == a22 == pytest.approx(-C.A * 9.8)
    assert a23 == a24 == pytest.approx(-3 * C.A * 9.8 / math.pi)
