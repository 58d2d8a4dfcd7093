"""The power-consistent plant, model="consistent" (this project's, not the paper's)."""

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

import ballbeam_gym  # noqa: F401
from ballbeam_gym import BallBeamEnv, Pulse, dynamics
from ballbeam_gym.integrator import (
    CONSISTENT,
    MODELS,
    NOMINAL,
    integrate,
    model_code,
    rk4_step,
    state_derivative,
)
from ballbeam_gym.params import BallBeamParams
from ballbeam_gym.vector_env import BallBeamVectorEnv

P = BallBeamParams()
P0 = dataclasses.replace(P, J_m=0.0)
C, C0 = P.coefficients(), P0.coefficients()
STOP = P.x3_stop
NO_DF = (0.0, 0.0, 0.0, 0.0)
H = 1e-3
HEAVIEST_BALL = {"mass": 0.032, "radius": 0.010}  # the top of the randomised ranges

BACKENDS = [
    "python",
    pytest.param(
        "numba",
        marks=pytest.mark.skipif(
            __import__("importlib").util.find_spec("numba") is None, reason="numba not installed"
        ),
    ),
]


def test_model_name_and_rotor_inertia_parameter():
    assert model_code("consistent") == CONSISTENT and MODELS["consistent"] == CONSISTENT
    assert P.J_m == 1.1e-5 and C.J_m_n2 == pytest.approx(1.1e-5 * 4.2**2)
    assert P0.coefficients().J_m_n2 == 0.0  # 0 neglects the rotor and is accepted
    for bad in (-1e-6, math.nan, math.inf):
        with pytest.raises(
            ValueError, match=r"BallBeamParams\.J_m must be a finite real number >= 0 kg m\^2"
        ):
            dataclasses.replace(P, J_m=bad)


# --- the lever ---------------------------------------------------------------------------------
def _theta(alpha, p=P):
    """The large gear's angle from d sin(theta) = l sin(alpha), independently of the module."""
    return math.asin(p.l / p.d * math.sin(alpha))


def _central_difference(f, a, h=1e-6):
    """(f(a + h) - f(a - h)) / 2h: truncation error ~ h^2, rounding ~ 1e-16 / h."""
    return (f(a + h) - f(a - h)) / (2.0 * h)


@pytest.mark.parametrize("alpha", np.linspace(-STOP, STOP, 13).tolist())
def test_lever_ratio_and_its_derivative_against_finite_differences(alpha):
    r = _central_difference(_theta, alpha)
    assert dynamics.lever_ratio(alpha, C) == pytest.approx(r, rel=1e-8)
    r_prime = _central_difference(lambda a: dynamics.lever_ratio(a, C), alpha)
    assert dynamics.lever_ratio_derivative(alpha, C) == pytest.approx(r_prime, rel=1e-6, abs=1e-6)


def test_lever_values_at_zero_and_at_the_stop():
    assert dynamics.lever_ratio(0.0, C) == 10.0 and dynamics.lever_ratio_derivative(0.0, C) == 0.0
    cos_theta = dynamics.lever_cos_theta(STOP, C)
    assert cos_theta == pytest.approx(0.3166, abs=1e-4)
    assert dynamics.lever_ratio(STOP, C) == pytest.approx(31.45, abs=0.01)
    # The rotor seen from the beam: as much as the beam itself at 0, ten times it at the stop.
    rotor_0 = dynamics.beam_inertia_consistent(0.0, 0.0, C) - dynamics.beam_inertia_consistent(
        0.0, 0.0, C0
    )
    rotor_stop = dynamics.beam_inertia_consistent(0.0, STOP, C) - P0.J_B - P0.J_b
    assert rotor_0 == pytest.approx(0.0194, abs=1e-4) and P.J_b == pytest.approx(rotor_0, rel=0.1)
    assert rotor_stop == pytest.approx(0.192, abs=1e-3)


# --- power balance -----------------------------------------------------------------------------
def _lever(x3, p):
    s = p.l / p.d * math.sin(x3)
    cos_theta = math.sqrt(1.0 - s * s)
    return cos_theta, p.l / p.d * math.cos(x3) / cos_theta


def _energy(x, p, rotor):
    """Kinetic + potential energy (J); the rotor's J_m omega_m^2 / 2 with omega_m = n theta'."""
    x1, x2, x3, x4 = x
    _, r = _lever(x3, p)
    kinetic = 0.5 * (p.m_B + p.J_B / p.R**2) * x2**2 + 0.5 * (p.J_B + p.J_b + p.m_B * x1**2) * x4**2
    if rotor:
        kinetic += 0.5 * p.J_m * (p.n * r * x4) ** 2
    return kinetic + p.g * math.sin(x3) * (p.m_B * x1 + 0.5 * p.m_b * p.l)


def _power(x, u, p):
    """``u i - R_a i^2`` with ``i = (u - K_b n theta') / R_a`` (W), and cos(theta)."""
    cos_theta, r = _lever(x[2], p)
    i = (u - p.K_b * p.n * r * x[3]) / p.R_a
    return u * i - p.R_a * i * i, cos_theta


def _driven_trajectory(model, p, seconds=1.5):
    """The beam driven through +-0.07 rad at 1 Hz by a time-varying voltage, RK4 at 1 ms.

    Returns per 1 ms step: the change of energy, the electrical power's work ``u i - R_a i^2``
    over the step (Simpson's rule on the step's start, RK4 midpoint and end, the voltage held),
    the same work weighted by cos(theta)^2, cos(theta) at the midpoint, and the states.
    """
    c = p.coefficients()
    x = (0.2, 0.0, 0.0, 0.0)
    rotor = model == CONSISTENT
    rows = []
    for tick in range(round(seconds / H)):
        reference = 0.07 * math.sin(2.0 * math.pi * tick * H)
        u = min(max((p.E + p.F * x[0]) / p.C + 60.0 * (reference - x[2]), -12.0), 12.0)
        mid = rk4_step(model, *x, u, 0.0, NO_DF, c, 0.6, 0.5 * H, p.x3_stop)
        *end, _ = integrate(model, *x, u, tick, 1, (0, 0, 0.0), c, 0.6, H, p.x3_stop)
        (p0, c0), (pm, cm), (p1, c1) = (_power(y, u, p) for y in (x, mid, end))
        work = H / 6.0 * (p0 + 4.0 * pm + p1)
        work_7 = H / 6.0 * (p0 * c0**2 + 4.0 * pm * cm**2 + p1 * c1**2)
        rows.append((_energy(end, p, rotor) - _energy(x, p, rotor), work, work_7, cm, *end))
        x = tuple(end)
    d_energy, work, work_7, cos_theta, *states = np.array(rows).T
    return d_energy, work, work_7, cos_theta, np.array(states)


@pytest.mark.parametrize("params", [P, P0], ids=["J_m typical", "J_m = 0"])
def test_power_balance_of_the_consistent_plant(params):
    """u i = R_a i^2 + d/dt (kinetic + potential energy, rotor included), step by step."""
    d_energy, work, _, cos_theta, x = _driven_trajectory(CONSISTENT, params)
    assert np.abs(x[2]).max() < 0.9 * STOP and 0.0 < x[0].min() < x[0].max() < P.l
    assert (cos_theta**2).min() < 0.6  # far from x3 = 0, where (7) would balance as well
    scale = np.abs(work).max()  # 0.3 mJ per step
    assert_allclose(d_energy, work, rtol=0, atol=2e-6 * scale)
    assert abs(d_energy.sum() - work.sum()) < 1e-5 * np.abs(work).sum()


def test_model_7_delivers_cos2_theta_of_the_motor_power():
    """Under (7) the beam receives cos(theta)^2 of u i - R_a i^2, and the balance fails by it."""
    d_energy, work, work_7, cos_theta, x = _driven_trajectory(NOMINAL, P0)
    assert np.abs(x[2]).max() < 0.9 * STOP
    scale = np.abs(work).max()
    assert_allclose(d_energy, work_7, rtol=0, atol=2e-6 * scale)
    assert np.abs(d_energy - work).max() > 0.1 * scale  # the consistent balance fails ...
    big = np.abs(work) > 0.1 * scale
    assert_allclose(d_energy[big] / work[big], cos_theta[big] ** 2, rtol=0, atol=1e-4)
    assert (cos_theta[big] ** 2).min() < 0.6  # ... by a factor far from 1


# --- agreement with (7) and finiteness ---------------------------------------------------------
x1s = st.floats(0.0, P.l)
x2s = st.floats(-1.0, 1.0)
x3s = st.floats(-STOP, STOP)
x4s = st.floats(-5.0, 5.0)
us = st.floats(-P.u_max, P.u_max)


@settings(max_examples=300, deadline=None)
@given(x1s, x2s, x4s, us, st.floats(-0.05, 0.05))
def test_consistent_equals_nominal_at_zero_angle_without_rotor(x1, x2, x4, u, tau_B):
    for x3 in (0.0, -0.0):
        consistent = state_derivative(CONSISTENT, x1, x2, x3, x4, u, tau_B, C0)
        assert consistent == state_derivative(NOMINAL, x1, x2, x3, x4, u, tau_B, C0)
    # With the rotor only the inertia differs at x3 = 0 (r' = 0 there).
    with_rotor = dynamics.beam_acceleration_consistent(x1, x2, 0.0, x4, u, C)
    nominal = dynamics.beam_acceleration_nominal(x1, x2, 0.0, x4, u, C)
    assert with_rotor * dynamics.beam_inertia_consistent(x1, 0.0, C) == pytest.approx(
        nominal / dynamics.inverse_inertia(x1, C), rel=1e-12, abs=1e-12
    )


def test_consistent_and_nominal_differ_away_from_zero():
    x = (0.2, 0.0, 0.06, 0.0)
    u = dynamics.equilibrium_voltage(0.2, 0.06, C)  # holds (7) still at 0.06 rad ...
    assert dynamics.beam_acceleration_nominal(*x, u, C) == pytest.approx(0.0, abs=1e-12)
    assert dynamics.beam_acceleration_consistent(*x, u, C0) > 10.0  # ... lifts the lever's beam


@settings(max_examples=300, deadline=None)
@given(st.floats(-0.1, P.l + 0.1), x2s, x3s, x4s, us, st.sampled_from([C, C0]))
def test_no_nan_inside_the_stops(x1, x2, x3, x4, u, c):
    derivative = state_derivative(CONSISTENT, x1, x2, x3, x4, u, 0.0, c)
    assert all(math.isfinite(v) for v in derivative)
    *x, _ = integrate(CONSISTENT, x1, x2, x3, x4, u, 0, 10, (0, 0, 0.0), c, 0.6, H, STOP)
    assert all(math.isfinite(v) for v in x) and abs(x[2]) <= STOP


@pytest.mark.parametrize("mass,radius", [(0.018, 0.008), (0.0282, 0.0095), (0.032, 0.010)])
def test_back_emf_damping_stays_inside_rk4s_stability_at_the_stops(mass, radius):
    """The back-EMF damps the beam at the rate D (cos x3 / cos theta)^2 / J, largest at the stop
    with the ball at the pivot. Without the rotor it grows as 1 / cos(theta)^2 and at the default
    stop h times it is 1.15, inside RK4's real-axis limit 2.785 (stops beyond about 0.098 rad
    would leave it); with the rotor it tends to K_t K_b / (R_a J_m) = 107 1/s at any stop."""
    for params in (P, P0):
        c = params.with_ball({"mass": mass, "radius": radius}).coefficients()
        ratio = math.cos(STOP) / dynamics.lever_cos_theta(STOP, c)
        rate = c.D * ratio**2 / dynamics.beam_inertia_consistent(0.0, STOP, c)
        assert H * rate < (1.2 if params.J_m == 0.0 else 0.11) < 2.785
    limit = P.K_t * P.K_b / (P.R_a * P.J_m)
    near_singular = P.x3_singular - 1e-6
    ratio = math.cos(near_singular) / dynamics.lever_cos_theta(near_singular, C)
    rate = C.D * ratio**2 / dynamics.beam_inertia_consistent(0.0, near_singular, C)
    assert rate == pytest.approx(limit, rel=1e-3) and H * limit < 0.11


def test_scalar_and_batch_evaluation_agree():
    rng = np.random.default_rng(0)
    xs = rng.uniform([0, -1, -STOP, -3], [P.l, 1, STOP, 3], size=(64, 4))
    u = rng.uniform(-12, 12, size=64)
    batch = state_derivative(CONSISTENT, *xs.T, u, 0.01, C)
    for i in range(64):
        single = state_derivative(CONSISTENT, *xs[i].tolist(), float(u[i]), 0.01, C)
        assert_allclose([b[i] for b in batch], single, rtol=1e-13, atol=1e-13)


# --- stops and supply --------------------------------------------------------------------------
def test_supply_beats_the_weights_everywhere_inside_the_stops():
    """The lever's authority C (cos x3 / cos theta) u_max is least at x3 = 0 and grows toward the
    stops, where (7)'s vanishes; the heaviest ball at the far end is the largest weight."""
    c = P.with_ball(HEAVIEST_BALL).coefficients()
    x3 = np.linspace(-STOP, STOP, 201)
    authority = c.C * P.u_max / dynamics.lever_cos_theta(x3, c)  # per cos x3, like the weights
    weights = c.E + c.F * P.l
    assert authority.min() == pytest.approx(c.C * P.u_max) and authority.min() > 5.0 * weights
    assert authority.max() > 16.0 * weights


@pytest.mark.parametrize("x1", [0.0, P.l])
@pytest.mark.parametrize("stop", [-1.0, 1.0], ids=["lower", "upper"])
def test_heaviest_ball_beam_driven_off_either_stop(stop, x1):
    """12 V drives the beam with the heaviest ball off either stop (J_m at its default)."""
    x0 = [x1, 0.0, stop * STOP, 0.0]
    env = gym.make("BallBeam-v0", model="consistent", x0=x0, ball=HEAVIEST_BALL)
    env.reset(seed=0)
    env.step(np.array([-stop * P.u_max], dtype=np.float32))
    x = env.unwrapped.state
    assert abs(x[2]) < STOP and np.sign(x[3]) == -stop
    if stop < 0:  # without voltage the weights keep it there
        env.reset(seed=0)
        env.step(np.array([0.0], dtype=np.float32))
        assert env.unwrapped.state[2] == -STOP


# --- environments ------------------------------------------------------------------------------
@pytest.mark.parametrize("backend", BACKENDS)
def test_random_voltage_episodes_stay_finite(backend):
    env = gym.make("BallBeam-v0", model="consistent", backend=backend)
    env.action_space.seed(0)
    on_stop = 0
    for episode in range(3):
        env.reset(seed=episode)
        for _ in range(2000):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert np.isfinite(obs).all() and np.isfinite(env.unwrapped.state).all()
            assert np.isfinite(reward) and abs(env.unwrapped.state[2]) <= STOP
            on_stop += bool(info["beam_on_stop"])
            if terminated or truncated:
                break
    assert on_stop > 0  # random voltages put the beam on its stops
    env.close()


@pytest.mark.parametrize("backend", BACKENDS)
def test_vector_rows_equal_single_envs(backend):
    kwargs = dict(
        model="consistent",
        randomize_ball=True,
        x0_low=(0.05, -0.2, -0.09, -0.5),
        x0_high=(0.35, 0.2, 0.09, 0.5),
        disturbance=Pulse(0.05, 0.1, 0.03),
        frame_skip=3,
        episode_seconds=0.3,
    )
    vec = BallBeamVectorEnv(4, backend=backend, **kwargs)
    sync = SyncVectorEnv(
        [lambda: BallBeamEnv(backend="python", **kwargs) for _ in range(4)],
        autoreset_mode=AutoresetMode.NEXT_STEP,
    )
    obs_v, _ = vec.reset(seed=5)
    obs_s, _ = sync.reset(seed=5)
    assert_array_equal(obs_v, obs_s)
    rng = np.random.default_rng(5)
    n_done = 0
    for _ in range(250):
        actions = rng.uniform(-12.0, 12.0, size=(4, 1)).astype(np.float32)
        ov, rv, tv, cv, _ = vec.step(actions)
        os_, rs, ts, cs, _ = sync.step(actions)
        assert_array_equal(ov, os_)
        assert_allclose(rv, rs, rtol=1e-12, atol=1e-12)
        assert_array_equal(tv, ts)
        assert_array_equal(cv, cs)
        states = np.array([e.unwrapped.state for e in sync.envs])
        assert_allclose(vec.state, states, rtol=0, atol=1e-12)
        n_done += int(tv.sum() + cv.sum())
    assert n_done > 4  # through terminations, truncations and autoresets
    vec.close()
    sync.close()
